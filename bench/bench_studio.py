"""The studio stays fluid on long pieces (issue 16): playback of the 3-D view in headless Chromium
at 1280×720 for a 10-minute dance (goal ≥ 50 frames/s), and an edit → updated timeline for a
5-minute piece (goal ≤ 300 ms).

Playback: a 10-minute choreography for robodancer (examples/piece.score.toml composed and
retargeted, its 24 s looped 25 times with blended joins by ``robodance.compose.edit.loop``) is
opened in the studio; the page plays it at 1× for ``PLAY_S`` s in Debian's Chromium, headless,
viewport 1280×720 (the robot canvas is the page's left two thirds). Frames/s = frames the page
drew (its requestAnimationFrame loop: 3-D view, stick figure, timeline) per second of wall time,
per 1-s window; the median window is the figure. Also measured: the script time per frame of each
view, and the same page with ``?quality=high`` (antialiased at the device pixel ratio; the default
is low quality on a software renderer such as this one).

Edit: a 5-minute score (50 adavu sections of one adi cycle at 80 bpm) is opened; the page moves a
section ``EDITS`` times through its own code path (API call, new timeline, redraw) and measures from
the request to the redrawn timeline (``window.__studio.timeEdit``). Measured twice: with no render
running (edits 150 ms apart, so the debounced render never starts), and while the server renders
the piece in the background (the real case right after an edit burst). The server's share (the
``Studio.edit`` call alone: score edit, parse, layout) is timed in-process too.

Run: ``nice -n 10 .venv/bin/python bench/bench_studio.py`` (about 10 minutes on 2 loaded cores).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import REPO, verdict, write_section

CHROMIUM = "/usr/bin/chromium"
PLAY_S = 12.0
EDITS = 20
GOAL_FPS = 50.0
GOAL_EDIT_MS = 300.0
LONG_S = 600.0


def long_choreography(folder: Path) -> Path:
    """A 10-minute choreography (the example piece, looped)."""
    from robodance.compose import compose, load_score, to_choreography
    from robodance.compose.edit import dance_of, loop
    from robodance.retarget import load_model
    from robodance.robot.choreo import Choreography, save_choreography
    from robodance.robot.config import load_robot

    robot = load_robot("robodancer")
    model = load_model(robot)
    chor = to_choreography(compose(load_score(REPO / "examples" / "piece.score.toml")), robot, model=model)
    d = dance_of(chor)
    n = int(np.ceil(LONG_S / d.duration))
    looped = loop(d, n)
    frames = round(LONG_S * d.fps)
    long = Choreography(robot.name, d.joints, looped.values[:frames], d.fps, source={"kind": "bench"})
    return save_choreography(folder / "ten-minutes.chor.json", long)


def five_minute_score(folder: Path) -> Path:
    body = 'format = "robodance.score"\nversion = "1.0"\ntitle = "five minutes"\ntempo = 80\nthala = "adi"\n'
    families = ["tatta", "natta", "visharu", "tirmana", "kuditta_mettu", "joining"]
    for i in range(50):
        body += f'\n[[section]]\nname = "s{i + 1}"\nadavu = "{families[i % len(families)]}"\ncycles = 1\n'
    path = folder / "five-minutes.score.toml"
    path.write_text(body)
    return path


def windows(times_ms: list[float]) -> list[float]:
    """Frames/s in each whole 1-s window of frame timestamps (ms)."""
    out = []
    t0 = times_ms[0]
    while t0 + 1000 <= times_ms[-1]:
        n = sum(1 for t in times_ms if t0 <= t < t0 + 1000)
        out.append(float(n))
        t0 += 1000
    return out


def playback(browser: Any, url: str, query: str) -> dict[str, Any]:
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(url + query)
    page.wait_for_function(
        "window.__studio && window.__studio.ready && window.__studio.renderKey", timeout=900_000
    )
    renderer = page.evaluate(
        "(() => { const gl = document.getElementById('robot').getContext('webgl2');"
        " const e = gl.getExtension('WEBGL_debug_renderer_info');"
        " return e ? gl.getParameter(e.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER); })()"
    )
    size = page.evaluate("[document.getElementById('robot').width, document.getElementById('robot').height]")
    frames = page.evaluate("window.__studio.timeline.frames")
    quality = page.evaluate("window.__studio.quality")
    page.evaluate("window.__studio.seek(100); window.__studio.costs.robot.length = 0")
    page.evaluate("window.__studio.frameTimes.length = 0; window.__studio.play(true)")
    page.wait_for_timeout(PLAY_S * 1000)
    page.evaluate("window.__studio.play(false)")
    times = page.evaluate("window.__studio.frameTimes.slice()")
    costs = page.evaluate("window.__studio.costs")
    page.close()
    w = windows(times)
    return {
        "query": query,
        "quality": quality,
        "renderer": renderer,
        "canvas": size,
        "dance_frames": frames,
        "fps_windows": w,
        "fps_median": statistics.median(w),
        "fps_min": min(w),
        "script_ms": {k: round(statistics.median(v), 3) for k, v in costs.items() if v},
    }


def baseline(browser: Any) -> float:
    """Frames/s of an empty page's requestAnimationFrame loop (no drawing): this host's ceiling now."""
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto("about:blank")
    rate = page.evaluate(
        "() => new Promise(res => { let n = 0; const t0 = performance.now();"
        " function f() { n++; if (performance.now() - t0 < 3000) requestAnimationFrame(f);"
        " else res(n / ((performance.now() - t0) / 1000)); } requestAnimationFrame(f); })"
    )
    page.close()
    return float(rate)


def edits(browser: Any, url: str) -> dict[str, Any]:
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(url)
    page.wait_for_function("window.__studio && window.__studio.ready", timeout=900_000)
    frames = page.evaluate("window.__studio.timeline.frames")
    idle = []
    for i in range(EDITS):
        a, b = (3, 40) if i % 2 == 0 else (40, 3)
        idle.append(page.evaluate(f"window.__studio.timeEdit('move', {{from: {a}, to: {b}}})"))
        page.wait_for_timeout(150)
    page.wait_for_timeout(1500)  # the debounced render of the last edit starts
    busy = []
    rendering = []
    for i in range(EDITS // 2):
        a, b = (5, 30) if i % 2 == 0 else (30, 5)
        rendering.append(page.evaluate("window.__studio.rendering"))
        busy.append(page.evaluate(f"window.__studio.timeEdit('move', {{from: {a}, to: {b}}})"))
        page.wait_for_timeout(1000)
    page.close()
    return {"frames": frames, "idle_ms": idle, "busy_ms": busy, "rendering_during_busy": rendering}


def server_share(score: Path) -> dict[str, float]:
    from robodance.studio.files import Folder
    from robodance.studio.state import Studio

    st = Studio(Folder.at(score.parent))
    st.open(score.name)
    times = []
    for i in range(EDITS):
        a, b = (3, 40) if i % 2 == 0 else (40, 3)
        t0 = time.perf_counter()
        st.edit("move", {"from": a, "to": b})
        times.append((time.perf_counter() - t0) * 1000)
    return {"median_ms": statistics.median(times), "max_ms": max(times)}


def main() -> None:
    from playwright.sync_api import sync_playwright

    from robodance.studio.server import StudioOptions, StudioServer

    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        chor = long_choreography(folder)
        score = five_minute_score(folder)
        prep = time.perf_counter() - t0
        share = server_share(score)
        results: dict[str, Any] = {"prepare_s": prep, "server_edit": share}
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--enable-unsafe-swiftshader"])
            srv = StudioServer(StudioOptions(file=chor))
            srv.start()
            t0 = time.perf_counter()
            results["playback"] = playback(browser, srv.url, "")
            results["open_10min_s"] = time.perf_counter() - t0
            results["playback_high"] = playback(browser, srv.url, "&quality=high")
            results["empty_page_raf"] = baseline(browser)
            srv.stop()
            srv = StudioServer(StudioOptions(file=score))
            srv.start()
            results["edit"] = edits(browser, srv.url)
            srv.stop()
            browser.close()
    results["load_average"] = [load0, os.getloadavg()[0]]
    pb, ph, ed = results["playback"], results["playback_high"], results["edit"]
    idle = [x for x in ed["idle_ms"] if x >= 0]
    busy = [x for x in ed["busy_ms"] if x >= 0]
    fps_ok = pb["fps_median"] >= GOAL_FPS
    edit_ok = statistics.median(idle) <= GOAL_EDIT_MS
    md = f"""
`bench/bench_studio.py`: the studio (`robodance studio`) in Debian's Chromium ({pb["renderer"]}),
headless, viewport 1280×720, driven by Playwright; the load average was {load0:.1f} at the start
and {results["load_average"][1]:.1f} at the end (2 cores shared with other jobs).

**Playback of a 10-minute dance** ({pb["dance_frames"]} frames at 30 fps; the robot canvas
{pb["canvas"][0]}×{pb["canvas"][1]} px), played at 1× for {PLAY_S:g} s; frames the page drew per
second (3-D view + stick figure + timeline each frame):

| page | median fps | worst 1-s window | script per frame: 3-D / stick / timeline (ms) |
|---|---|---|---|
| default (quality chosen: {pb["quality"]}) | {pb["fps_median"]:.1f} | {pb["fps_min"]:.0f} | {pb["script_ms"].get("robot", 0):.2f} / {pb["script_ms"].get("stick", 0):.2f} / {pb["script_ms"].get("timeline", 0):.2f} |
| `?quality=high` (antialiased, device pixel ratio) | {ph["fps_median"]:.1f} | {ph["fps_min"]:.0f} | {ph["script_ms"].get("robot", 0):.2f} / {ph["script_ms"].get("stick", 0):.2f} / {ph["script_ms"].get("timeline", 0):.2f} |

On a software renderer the page draws without antialiasing at pixel ratio 1 unless asked for
`?quality=high` (on a GPU it antialiases); while playing, the robot is drawn between the dance's
frames too (as its controller moves it), so each drawn frame is a new pose.

An empty page's requestAnimationFrame loop ran at {results["empty_page_raf"]:.1f} /s on this host at
the same time (the ceiling for any page here). The page's own script costs about 1 ms a frame;
the rest of a frame is Chromium drawing the WebGL canvas in software (SwiftShader: there is no
GPU here) and compositing, on 2 cores shared with other jobs.

Opening it (choreography check, forward kinematics of every frame, arrays to the page, first
draw) took {results["open_10min_s"]:.1f} s. Goal ≥ {GOAL_FPS:g} fps: {verdict(fps_ok)}.

**Edit → updated timeline, 5-minute piece** ({ed["frames"]} frames, 50 sections): a section moved
by the page's own code path, from the request to the redrawn timeline:

| | median (ms) | max (ms) | n |
|---|---|---|---|
| no render running | {statistics.median(idle):.0f} | {max(idle):.0f} | {len(idle)} |
| while the server renders the piece | {statistics.median(busy) if busy else float("nan"):.0f} | {max(busy) if busy else float("nan"):.0f} | {len(busy)} |
| server alone (`Studio.edit`: edit, parse, layout) | {share["median_ms"]:.1f} | {share["max_ms"]:.1f} | {EDITS} |

Goal ≤ {GOAL_EDIT_MS:g} ms (no render running): {verdict(edit_ok)}. While a render runs, the
server's Python threads share the interpreter with it, so an edit waits for its turn.
"""
    path = write_section("studio", "Studio: playback and editing", md, results)
    print(path.read_text())


if __name__ == "__main__":
    main()
