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
