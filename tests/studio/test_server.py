"""The studio's API against a real server: the token, the folder, the bind address, and the edits,
render and export that go through the CLI's own library."""

from __future__ import annotations

import logging
import os
import socket
from pathlib import Path

import numpy as np
import pytest

from robodance.compose import load_score
from robodance.studio.files import PathRefused
from robodance.studio.server import DEFAULT_HOST, StudioOptions, StudioServer
from tests.studio.conftest import EXAMPLES, Client

ROUTES = [
    ("GET", "/api/state"),
    ("GET", "/api/robot"),
    ("GET", "/api/render"),
    ("GET", "/api/song"),
    ("GET", "/api/song/audio"),
    ("GET", "/api/render/0123456789abcdef/bodies.bin"),
    ("POST", "/api/open"),
    ("POST", "/api/edit"),
    ("POST", "/api/undo"),
    ("POST", "/api/redo"),
    ("POST", "/api/save"),
    ("POST", "/api/export"),
]


@pytest.mark.parametrize(("method", "path"), ROUTES)
def test_every_api_route_refuses_a_request_without_the_token(client: Client, method: str, path: str) -> None:
    status, body = client.request(method, path, {} if method == "POST" else None, token=None)
    assert status == 403 and "token" in body["error"]
    status, body = client.request(method, path, {} if method == "POST" else None, token="not-the-token")
    assert status == 403 and "token" in body["error"]


def test_the_token_in_the_url_is_accepted_and_the_page_needs_it(client: Client) -> None:
    status, body = client.get(f"/api/state?token={client.server.token}", token=None)
    assert status == 200 and body["timeline"]["path"] == "piece.score.toml"
    status, page = client.get("/", token=None)
    assert status == 403
    status, page = client.get(f"/?token={client.server.token}", token=None)
    assert status == 200 and b"robodance studio" in page


def test_a_foreign_host_header_is_refused(client: Client) -> None:
    """A page elsewhere pointing its own domain at 127.0.0.1 (DNS rebinding) gets nothing."""
    status, body = client.get("/api/state", headers={"Host": f"evil.example:{client.server.port}"})
    assert status == 403 and "Host" in body["error"]


def test_it_binds_to_loopback_by_default(server: StudioServer) -> None:
    assert StudioOptions().host == DEFAULT_HOST == "127.0.0.1"
    host, port = server.address
    assert host == "127.0.0.1" and port == server.port
    assert server.url.startswith(f"http://127.0.0.1:{port}/?token=")
    # Not reachable on this machine's other addresses.
    others = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)} - {"127.0.0.1"}
    for addr in sorted(a for a in others if not a.startswith("127.")):
        with socket.socket() as s, pytest.raises(OSError):
            s.settimeout(2)
            s.connect((addr, port))


def test_another_host_is_served_only_when_asked_and_with_a_warning(project: Path,
                                                                    caplog: pytest.LogCaptureFixture) -> None:  # fmt: skip
    with caplog.at_level(logging.WARNING, logger="robodance.studio.server"):
        s = StudioServer(StudioOptions(file=project, host="0.0.0.0"))
    try:
        assert s.address[0] == "0.0.0.0"
        assert any("not only this computer" in r.getMessage() for r in caplog.records)
    finally:
        s.socket.close()


@pytest.mark.parametrize(
    ("path", "why"),
    [
        ("../piece.score.toml", "'..'"),
        ("clips/../../x.score.toml", "'..'"),
        ("/etc/passwd", "absolute"),
        ("C:/Windows/win.ini", "absolute"),
        (".hidden.score.toml", "hidden"),
        ("", "relative"),
        ("nothere.score.toml", "no such file"),
    ],
)
def test_paths_outside_the_folder_are_refused(client: Client, path: str, why: str) -> None:
    status, body = client.post("/api/open", {"path": path})
    assert status == 403 and why in body["error"], body
    if why != "no such file":  # writing is refused the same way
        status, body = client.post("/api/export", {"path": path.replace(".score.toml", ".chor.json")})
        assert status in (400, 403) and "error" in body


def test_a_link_out_of_the_folder_is_refused(client: Client, project: Path, tmp_path: Path) -> None:
    outside = tmp_path / "secret.score.toml"
    outside.write_text((project / "piece.score.toml").read_text())
    (project / "link.score.toml").symlink_to(outside)
    (project / "linked_dir").symlink_to(tmp_path, target_is_directory=True)
    try:
        for path in ("link.score.toml", "linked_dir/secret.score.toml"):
            status, body = client.post("/api/open", {"path": path})
            assert status == 403 and "outside" in body["error"]
        status, body = client.post("/api/save", {"path": "linked_dir/copy.score.toml"})
        assert status == 403 and not (tmp_path / "copy.score.toml").exists()
        status, state = client.get("/api/state")
        assert not [f for f in state["files"] if "secret" in f["path"] or f["path"].startswith("link")]
    finally:
        os.unlink(project / "link.score.toml")
        os.unlink(project / "linked_dir")


def _names(timeline: dict) -> list[str]:  # type: ignore[type-arg]
    return [s["name"] for s in timeline["sections"] if "order" in s]


def test_edit_undo_redo_through_the_api(client: Client) -> None:
    status, before = client.get("/api/state")
    t0 = before["timeline"]
    status, t1 = client.post("/api/edit", {"op": "move", "args": {"from": 1, "to": 4}})
    assert status == 200, t1
    names0 = _names(t0)
    assert _names(t1) == [names0[0], *names0[2:5], names0[1], *names0[5:]]
    assert t1["can_undo"] and not t1["can_redo"] and t1["dirty"]
    status, t2 = client.post("/api/undo")
    assert status == 200 and _names(t2) == names0 and t2["can_redo"]
    status, t3 = client.post("/api/redo")
    assert _names(t3) == _names(t1)
    status, t4 = client.post("/api/undo")
    # A refused edit changes nothing and says why in one line.
    status, body = client.post("/api/edit", {"op": "mirror", "args": {"index": 2}})
    assert status == 400 and "only adavu and clip sections" in body["error"]
    status, body = client.post("/api/edit", {"op": "set", "args": {"index": 1, "laya": 5}})
    assert status == 400 and "laya must be 1, 2 or 3" in body["error"]
    status, after = client.get("/api/state")
    assert _names(after["timeline"]) == names0 and after["timeline"]["revision"] == t4["revision"]


def test_render_arrays_match_the_choreography(client: Client) -> None:
    status, meta = client.get("/api/render")
    assert status == 200, meta
    frames, nbody = meta["arrays"]["bodies"][:2]
    status, raw = client.get(f"/api/render/{meta['key']}/bodies.bin")
    bodies = np.frombuffer(raw, "<f4").reshape(frames, nbody, 7)
    assert np.allclose(np.linalg.norm(bodies[:, :, 3:], axis=2), 1.0, atol=1e-4)  # unit quaternions
    status, raw = client.get(f"/api/render/{meta['key']}/joints.bin")
    q = np.frombuffer(raw, "<f4").reshape(frames, len(meta["joints"]))
    assert np.ptp(q, axis=0).max() > 0.1  # the robot dances
    assert meta["frames"] == frames and meta["feasible"] is True
    status, body = client.get(f"/api/render/{meta['key']}/secret.bin")
    assert status == 400 and "unknown array" in body["error"]
    status, _ = client.get("/api/render/../../state/bodies.bin")
    assert status in (400, 403, 404)


def test_export_writes_a_choreography_that_robodance_check_passes(client: Client, project: Path, cli) -> None:  # type: ignore[no-untyped-def]
    status, body = client.post("/api/export", {"path": "out.chor.json"})
    assert status == 200 and body["feasible"], body
    code, out, err = cli("check", project / "out.chor.json")
    assert code == 0, out + err
    status, body = client.post("/api/export", {"path": "out.txt"})
    assert status == 400 and ".chor.json" in body["error"]


TINY = """format = "robodance.score"
version = "1.0"
tempo = 120
thala = "adi"

[[section]]
pose = "natyarambhe"
beats = 2

[[section]]
adavu = "tatta"
beats = 2
"""


def test_an_infeasible_export_needs_saying_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Fault injection: the checker finds a violation; export refuses until forced, then marks it."""
    import robodance.robot.feasibility as feas

    real = feas.check_feasibility

    def one_violation(chor, robot, **kw):  # type: ignore[no-untyped-def]
        rep = real(chor, robot, **kw)
        v = feas.Violation("speed", robot.joint_names[2], 1.0, 30, 9.0, 5.0, "rad/s", 1.2, 1.1, 6)
        return feas.FeasibilityReport(rep.robot, rep.frames, rep.duration, rep.checked, rep.skipped, (v,))

    monkeypatch.setattr(feas, "check_feasibility", one_violation)
    (tmp_path / "tiny.score.toml").write_text(TINY)
    server = StudioServer(StudioOptions(file=tmp_path / "tiny.score.toml"))
    server.start()
    try:
        client = Client(server)
        status, meta = client.get("/api/render")
        assert (
            meta["feasible"] is False and meta["marks"][0]["kind"] == "speed" and meta["marks"][0]["bodies"]
        )
        status, body = client.post("/api/export", {"path": "bad.chor.json"})
        assert status == 409 and "not feasible" in body["error"] and not (tmp_path / "bad.chor.json").exists()
        status, body = client.post("/api/export", {"path": "bad.chor.json", "force": True})
        assert status == 200 and body["feasible"] is False
    finally:
        server.stop()
    from robodance.robot.choreo import load_choreography

    chor = load_choreography(tmp_path / "bad.chor.json")
    assert "1 violation" in chor.metadata["studio"]["exported_infeasible"]


def test_save_round_trips_and_moves_relative_paths(client: Client, project: Path) -> None:
    status, body = client.post("/api/edit", {"op": "duplicate", "args": {"index": 1}})
    # natta twice would push the tirmana past its `at = "4:1"`: the library refuses, as the CLI would
    assert (
        status == 400
        and "at 4:1" in body["error"]
        and "before the end of the previous section" in body["error"]
    )
    status, body = client.post("/api/edit", {"op": "duplicate", "args": {"index": 6}})
    assert status == 200, body
    status, body = client.post("/api/save", {"path": "sub/piece2.score.toml"})
    assert status == 403 and "does not exist" in body["error"]  # no folder is made
    (project / "sub").mkdir()
    status, body = client.post("/api/save", {"path": "sub/piece2.score.toml"})
    assert status == 200 and body["saved"] == "sub/piece2.score.toml" and not body["timeline"]["dirty"]
    saved = load_score(project / "sub" / "piece2.score.toml")
    clip = next(s for s in saved.sections if s.kind == "clip")
    assert saved.resolve(clip.part.file).resolve() == (project / "clips" / "visharu_take.npz").resolve()  # type: ignore[union-attr]
    assert [s.name for s in saved.sections][-2:] == ["rest 7", "rest 7 (copy)"]
    client.post("/api/undo")
    status, body = client.post("/api/open", {"path": "piece.score.toml"})
    assert status == 200 and body["path"] == "piece.score.toml"


def test_the_song_waveform_and_beat_grid(client: Client) -> None:
    status, t = client.post("/api/open", {"path": "song.score.toml"})
    assert status == 200, t
    assert t["song"] == "drums.ogg"
    status, song = client.get("/api/song")
    assert song["song"] == "drums.ogg" and len(song["min"]) == len(song["max"]) > 100
    assert all(lo <= hi for lo, hi in zip(song["min"], song["max"], strict=True))
    bt = np.asarray(t["beat_times"])
    assert np.all(np.diff(bt) > 0) and abs(60 / np.median(np.diff(bt)) - 84) < 3  # the drum loop's tempo
    assert t["sections"][0]["kind"] in ("lead-in", "rest")
    status, audio = client.get("/api/song/audio")
    assert status == 200 and audio == (client.server.studio.folder.root / "drums.ogg").read_bytes()
    client.post("/api/open", {"path": "piece.score.toml"})


def test_a_scores_song_outside_the_folder_is_refused_but_music_given_on_the_command_line_is_not(
    tmp_path: Path,
) -> None:
    (tmp_path / "inner").mkdir()
    text = (EXAMPLES / "song.score.toml").read_text().replace('song = "drums.ogg"', 'song = "../drums.ogg"')
    (tmp_path / "inner" / "s.score.toml").write_text(text)
    (tmp_path / "drums.ogg").write_bytes((EXAMPLES / "drums.ogg").read_bytes())
    with pytest.raises(PathRefused, match="lies outside"):
        StudioServer(StudioOptions(file=tmp_path / "inner" / "s.score.toml"))
    s = StudioServer(StudioOptions(file=tmp_path / "inner" / "s.score.toml", music=tmp_path / "drums.ogg"))
    try:
        t = s.studio.timeline()
        assert t["song"] == "drums.ogg" and t["beats"] > 0
        assert s.studio.song()["song"] == "drums.ogg"
    finally:
        s.socket.close()
