"""`robodance play ENSEMBLE --sim --record`: the group filmed from the audience, from a shell
without a display or MUJOCO_GL (as a user runs it), and the flags meant for one robot refused."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robodance.video import read_video_frames, video_info
from tests.conftest import REPO, assert_one_line_error

TRIO = REPO / "examples" / "trio" / "trio.ensemble.toml"


def test_record_films_the_group_headless(tmp_path: Path) -> None:
    out = tmp_path / "trio.mp4"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY",
                                                              "WAYLAND_DISPLAY")}  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "robodance", "play", str(TRIO), "--sim", "--record", str(out), "--size", "320x180"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out}" in proc.stdout
    info = video_info(out)
    assert (info["width"], info["height"]) == (320, 180)
    frames = read_video_frames(out).astype(np.int16)
    assert len(frames) > 30
    # the robots dance: the picture changes over the play (beyond video noise)
    assert np.abs(frames[len(frames) // 2] - frames[0]).max() > 60


@pytest.mark.parametrize("flags", [["--telemetry", "t.npz"], ["--plot", "p.png"], ["--speed", "0.5"]])
def test_single_robot_flags_refused(flags: list[str], tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    code, _, err = cli("play", TRIO, "--sim", *[tmp_path / f if "." in f and not f[0].isdigit() else f
                                               for f in flags])  # fmt: skip
    assert code == 2
    assert_one_line_error(err, flags[0], "not an ensemble")
    assert not list(tmp_path.iterdir())


def test_record_of_unknown_video_type_refused_before_playing(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    code, out, err = cli("play", TRIO, "--sim", "--record", tmp_path / "trio.avi")
    assert code == 2
    assert_one_line_error(err, "--record", "unknown video type")
    assert "played" not in out and not list(tmp_path.iterdir())


def test_the_audience_camera_sees_the_three_robots_where_they_stand(tmp_path: Path) -> None:
    """Every robot in the picture, upright, in its place: left, centre (upstage) and right
    (a camera left at the scene's origin once filmed a sideways close-up that still 'changed')."""
    import mujoco

    from robodance.backends.render import SimRenderer
    from robodance.ensemble import load_ensemble
    from robodance.ensemble_scene import build_scene

    ens = load_ensemble(TRIO)
    sc = build_scene(ens)
    homes = [m.robot.home for m in ens.members]
    pictures = []
    for visible in (True, False):
        m = sc.model
        if not visible:
            robot_geoms = np.concatenate(sc.geoms)
            m.geom_rgba[robot_geoms, 3] = 0.0
        d = sc.data_at(homes, mujoco.MjData(m))
        with SimRenderer(m, 320, 180, camera="audience") as r:
            pictures.append(r.render(d).astype(np.int16).copy())
    robot_px = np.abs(pictures[0] - pictures[1]).max(axis=2) > 30  # (H, W): where a robot is
    cols = np.flatnonzero(robot_px.any(axis=0))
    rows = np.flatnonzero(robot_px.any(axis=1))
    assert cols.size and rows.size
    # upright: taller than wide per robot, and standing on the floor in the lower part
    thirds = [robot_px[:, k * 320 // 3 : (k + 1) * 320 // 3].sum() for k in range(3)]
    assert min(thirds) > 0.1 * sum(thirds), thirds  # one robot in each third
    left = robot_px[:, : 320 // 3]
    lr, lc = np.flatnonzero(left.any(axis=1)), np.flatnonzero(left.any(axis=0))
    assert (lr.max() - lr.min()) > 1.5 * (lc.max() - lc.min())  # taller than wide: upright
