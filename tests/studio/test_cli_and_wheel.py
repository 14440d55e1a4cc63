"""`robodance studio` on the command line (user mistakes: one line, exit 2) and the wheel: it
carries the built page, and the studio serves it from an installed wheel without Node.js."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO, assert_one_line_error
from tests.studio.conftest import EXAMPLES


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["nothere.score.toml"], "no such file or folder"),
        ([str(REPO / "README.md")], "the studio opens scores"),
        ([str(EXAMPLES / "piece.score.toml"), "--port", "70000"], "--port must be from 0 to 65535"),
        ([str(EXAMPLES / "piece.score.toml"), "--music", "no.ogg"], "no such song"),
        ([str(EXAMPLES / "piece.score.toml"), "--robot", "nobot"], "nobot"),
    ],
)
def test_user_mistakes_are_one_line(cli, args: list[str], needle: str) -> None:  # type: ignore[no-untyped-def]
    code, _out, err = cli("studio", "--no-browser", *args)
    assert code == 2
    assert_one_line_error(err, needle)


def test_the_wheel_ships_the_page_and_serves_it_without_node(tmp_path: Path) -> None:
    static = REPO / "robodance" / "studio" / "static"
    assert (static / "index.html").is_file(), "the studio's page is not built: `make web`"
    subprocess.run([sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(tmp_path)], cwd=REPO,
                   check=True, capture_output=True)  # fmt: skip
    wheel = next(tmp_path.glob("robodance-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        z.extractall(tmp_path / "site")
    assert "robodance/studio/static/index.html" in names
    built = {p.relative_to(REPO).as_posix() for p in static.rglob("*") if p.is_file()}
    assert built <= names, built - names
    assert not [n for n in names if n.startswith(("web/", "robodance/studio/static/node_modules"))]
    # The unpacked wheel (first on the path), no Node.js on PATH: the server answers with the page.
    script = (
        "import json, sys, http.client\n"
        "import robodance\n"
        "from robodance.studio.server import StudioOptions, StudioServer\n"
        "s = StudioServer(StudioOptions(file=sys.argv[1]))\n"
        "s.start()\n"
        "c = http.client.HTTPConnection(*s.address)\n"
        "c.request('GET', '/?token=' + s.token)\n"
        "r = c.getresponse()\n"
        "page = r.read().decode()\n"
        "js = page.split('src=\"')[1].split('\"')[0]\n"
        "c.request('GET', js)\n"
        "r2 = c.getresponse()\n"
        "print(json.dumps([robodance.__file__, r.status, 'robodance studio' in page, r2.status, len(r2.read())]))\n"
        "s.stop()\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site"), "PATH": "/nonexistent"}
    res = subprocess.run([sys.executable, "-c", script, str(EXAMPLES / "piece.score.toml")], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
    assert res.returncode == 0, res.stderr
    where, status, has_title, js_status, js_len = json.loads(res.stdout.strip().splitlines()[-1])
    assert where.startswith(str(tmp_path / "site"))
    assert (status, has_title, js_status) == (200, True, 200) and js_len > 100_000


@pytest.mark.parametrize("display", [None, ":0"])
def test_it_prints_the_address_and_opens_a_browser_only_with_a_display(cli, monkeypatch: pytest.MonkeyPatch,
                                                                       display: str | None) -> None:  # type: ignore[no-untyped-def]  # fmt: skip
    import webbrowser

    from robodance.studio import server as srv

    opened: list[str] = []
    monkeypatch.setattr(webbrowser, "open", lambda url: opened.append(url))
    monkeypatch.setattr(srv.StudioServer, "run", lambda self: self.socket.close())  # serve nothing
    monkeypatch.setattr(srv.sys, "platform", "linux")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:
        monkeypatch.setenv("DISPLAY", display)
    code, out, err = cli("studio", EXAMPLES / "piece.score.toml")
    assert code == 0, err
    url = next(line.split("open ", 1)[1] for line in out.splitlines() if "open http" in line)
    assert url.startswith("http://127.0.0.1:") and "?token=" in url and len(url.split("token=")[1]) >= 40
    assert opened == ([url] if display else [])
    code, out, _ = cli("studio", EXAMPLES / "piece.score.toml", "--no-browser")
    assert code == 0 and len(opened) == (1 if display else 0)


def test_another_host_prints_a_warning(cli, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    from robodance.studio import server as srv

    monkeypatch.setattr(srv.StudioServer, "run", lambda self: self.socket.close())
    code, out, err = cli("studio", EXAMPLES / "piece.score.toml", "--no-browser", "--host", "0.0.0.0")
    assert code == 0 and "serving on 0.0.0.0, not only this computer" in err and "open http://0.0.0.0:" in out
