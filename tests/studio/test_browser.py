"""End to end in a real browser: Debian's Chromium, headless, driven by Playwright, against a real
studio on a copy of examples/piece.score.toml.

One page goes through a choreographer's session in order: open, see the robot move with the
playhead, drag a section, undo, mirror one, insert an improvisation and try another, export and
check the file with ``robodance check``, and a screenshot for docs/studio.md (written to docs/img/
when ROBODANCE_DOCS_SCREENSHOTS=1, else to the test's folder).
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from robodance.studio.server import StudioOptions, StudioServer
from tests.conftest import REPO
from tests.studio.conftest import copy_examples

CHROMIUM = Path("/usr/bin/chromium")
#: How long the page may take to render a piece (compose, retarget, check) on a loaded 2-core host, ms.
RENDER_WAIT = 180_000

pytestmark = pytest.mark.xdist_group("studio-browser")


@pytest.fixture(scope="module")
def studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[StudioServer, Path]]:
    project = copy_examples(tmp_path_factory.mktemp("browser"))
    server = StudioServer(StudioOptions(file=project / "piece.score.toml"))
    server.start()
    yield server, project
    server.stop()


@pytest.fixture(scope="module")
def page(studio: tuple[StudioServer, Path]) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.exists(), "Chromium is missing: `make setup` installs Debian's chromium"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--enable-unsafe-swiftshader"])
        pg = browser.new_page(viewport={"width": 1280, "height": 720})
        errors: list[str] = []
        console: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on(
            "console",
            lambda m: console.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None,
        )
        pg.goto(studio[0].url)
        try:  # ready after the first render (compose, retarget, check on the server)
            pg.wait_for_function("window.__studio && window.__studio.ready", timeout=RENDER_WAIT)
        except Exception as e:
            status = pg.evaluate(
                "document.getElementById('status') && document.getElementById('status').textContent"
            )
            raise AssertionError(
                f"the page never got ready: status {status!r}, errors {errors}, console {console[-8:]}"
            ) from e
        yield pg
        assert not errors, errors
        browser.close()


def _rendered(page: Any) -> None:
    page.wait_for_function("window.__studio.renderKey && !window.__studio.rendering", timeout=RENDER_WAIT)


def _names(page: Any) -> list[str]:
    return list(
        page.evaluate("window.__studio.timeline.sections.filter(s => s.order !== undefined).map(s => s.name)")
    )


def _robot_pixels(page: Any) -> bytes:
    url = page.evaluate("document.getElementById('robot').toDataURL('image/png')")
    return base64.b64decode(url.split(",", 1)[1])


def _show(page: Any, t: float, frame: int) -> None:
    """Seek to ``t`` s and wait until the page has drawn ``frame`` there (a draw after the seek)."""
    drawn = page.evaluate("window.__studio.drawn")
    page.evaluate(f"window.__studio.seek({t})")
    page.wait_for_function(f"window.__studio.frame === {frame} && window.__studio.drawn > {drawn}")


def _wait_names(page: Any, names: list[str]) -> None:
    """Wait until the timeline's sections are ``names``, in order (the server has answered the edit)."""
    page.wait_for_function(
        "want => JSON.stringify(window.__studio.timeline.sections.filter(s => s.order !== undefined)"
        ".map(s => s.name)) === want",
        arg=json.dumps(names, separators=(",", ":")),
    )


def _click_block(page: Any, order: int) -> None:
    x, y = page.evaluate(f"window.__studio.blockCenter({order})")
    page.mouse.click(x, y)


def _status(page: Any) -> str:
    return str(page.locator("#status").text_content())


def test_1_the_page_opens_the_score_and_draws_the_robot(page: Any) -> None:
    _rendered(page)
    assert page.locator("#title").text_content().startswith("Natta, improvisation")
    assert _names(page)[:3] == ["opening", "natta", "improvisation"]
    assert page.locator("#feasibility").text_content() == "feasible"
    _show(page, 0.0, 0)
    still = _robot_pixels(page)
    _show(page, 4.0, 120)  # mid-natta: the arms are elsewhere
    moved = _robot_pixels(page)
    assert still != moved
    _show(page, 4.0 + 0.5 / 30, 120)  # half way to frame 121: drawn between the two, as the robot moves
    assert _robot_pixels(page) != moved
    _show(page, 0.0, 0)
    assert _robot_pixels(page) == still  # the same frame draws the same picture


def test_1b_software_webgl_draws_in_low_quality_unless_asked(
    page: Any, studio: tuple[StudioServer, Path]
) -> None:
    assert "SwiftShader" in page.evaluate("window.__studio.renderer")  # headless Chromium has no GPU
    assert page.evaluate("window.__studio.quality") == "low"
    assert "antialiasing" in str(page.locator("#robot").get_attribute("title"))
    high = page.context.browser.new_page(viewport={"width": 640, "height": 480})
    try:
        high.goto(studio[0].url + "&quality=high")
        high.wait_for_function("window.__studio && window.__studio.ready", timeout=60_000)
        assert high.evaluate("window.__studio.quality") == "high"
    finally:
        high.close()


def test_2_play_advances_the_playhead(page: Any) -> None:
    page.click("#play")
    page.wait_for_function("window.__studio.time > 0.5", timeout=30_000)
    page.click("#play")
    t = page.evaluate("window.__studio.time")
    page.wait_for_timeout(300)
    assert page.evaluate("window.__studio.time") == t  # paused


def test_3_drag_a_section_then_undo(page: Any) -> None:
    before = _names(page)
    x0, y0 = page.evaluate("window.__studio.blockCenter(1)")  # natta
    x1, _ = page.evaluate("window.__studio.blockCenter(4)")  # onto visharu's right half
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, y0, steps=5)
    page.mouse.move(x1 + 20, y0, steps=5)
    page.mouse.up()
    # The server's answer, whenever it comes (the drop only sends the move): natta after visharu.
    _wait_names(page, [before[0], *before[2:5], before[1], *before[5:]])
    assert "moved 'natta'" in _status(page)
    page.click("#undo")
    _wait_names(page, before)


def test_4_mirror_a_section(page: Any) -> None:
    _click_block(page, 1)
    page.click("#mirror")
    page.wait_for_function("window.__studio.timeline.sections.find(s => s.order === 1).mirror === true")
    assert "mirrored 'natta'" in _status(page)


def test_5_insert_an_improvisation_and_try_another(page: Any) -> None:
    n = len(_names(page))
    _click_block(
        page, 1
    )  # before the tirmana's `at = "4:1"`: the score would not hold; refused, as the CLI would
    page.click("#improvise")
    page.wait_for_function("document.getElementById('status').className === 'error'")
    assert "at 4:1" in _status(page) and len(_names(page)) == n
    _click_block(page, 5)  # after the tirmana
    page.fill("#seed", "5")
    page.click("#improvise")
    page.wait_for_function(
        f"window.__studio.timeline.sections.filter(s => s.order !== undefined).length === {n + 1}"
    )
    assert _names(page)[6] == "improvisation (seed 5)"
    page.click("#another")
    page.wait_for_function("window.__studio.timeline.sections.find(s => s.order === 6).seed === 6")
    assert _names(page)[6] == "improvisation (seed 6)"


def test_6_export_and_check(page: Any, studio: tuple[StudioServer, Path], cli) -> None:  # type: ignore[no-untyped-def]
    _rendered(page)
    page.fill("#export-name", "from-the-studio.chor.json")
    page.click("#export")
    page.wait_for_function(
        "document.getElementById('status').textContent.startsWith('exported')", timeout=RENDER_WAIT
    )
    out = studio[1] / "from-the-studio.chor.json"
    code, text, err = cli("check", out)
    assert code == 0, text + err
    from robodance.robot.choreo import load_choreography

    names = load_choreography(out).metadata["labels"]["names"]["section"]
    assert names.index("improvisation (seed 6)") == 7  # after the lead-in entry and six sections


def test_7_screenshot_for_the_docs(page: Any, tmp_path: Path) -> None:
    page.check("#traces")
    _click_block(page, 1)
    _show(page, 5.0, 150)
    docs = os.environ.get("ROBODANCE_DOCS_SCREENSHOTS") == "1"
    target = (REPO / "docs" / "img") if docs else tmp_path
    target.mkdir(parents=True, exist_ok=True)
    shot = target / "studio.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 20_000  # a picture, not a blank page
