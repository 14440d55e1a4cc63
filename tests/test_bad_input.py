"""Bad input across the CLI that used to crash (issue 10, section 2): each one exits 2 with one
line naming the option (and the size where it is one), no traceback, nothing left behind and
the input untouched. The ranges come from :mod:`robodance.limits`, shared with the library."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robodance import limits
from robodance.errors import UsageError
from robodance.pose.sequence import PoseSequence, save_poses
from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import load_robot
from tests.conftest import assert_one_line_error
from tests.pose.samples import wave_sequence

Cli = Callable[..., tuple[int, str, str]]


def _digest(folder: Path) -> dict[str, str]:
    """Every file below ``folder`` (hidden ones too) with its content hash."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def poses_file(tmp_path: Path) -> Path:
    p = tmp_path / "dance.npz"
    save_poses(p, wave_sequence(60))
    return p


@pytest.fixture
def empty_poses(tmp_path: Path) -> Path:
    p = tmp_path / "empty.npz"
    save_poses(p, PoseSequence(np.zeros((0, 18, 3), np.float32), 30.0, frame="normalized"))
    return p


@pytest.fixture
def chor_file(tmp_path: Path) -> Path:
    robot = load_robot("robodancer")
    t = np.arange(31) / 30.0
    q = robot.home + 0.1 * np.sin(np.pi * t)[:, None]
    p = tmp_path / "sway.chor.json"
    save_choreography(p, Choreography(robot.name, robot.joint_names, q, 30.0))
    return p


def _refused(cli: Cli, tmp_path: Path, args: list[object], *needles: str) -> str:
    """Run ``args``; assert exit 2, the one-line contract, and that no file appeared or changed."""
    before = _digest(tmp_path)
    code, out, err = cli(*args)
    assert code == 2, (out, err)
    assert_one_line_error(err, *needles)
    assert _digest(tmp_path) == before  # nothing written, nothing left behind, input untouched
    return err.strip()


# --- absurd sizes: a range for every size option ---------------------------------------------


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["poses", "clean", "{poses}", "-o", "c.npz", "--fps", "1e9"], ["--fps", "1e9", "at most 1000 fps"]),
        (["poses", "show", "{poses}", "-o", "s.mp4", "--fps", "1e9"], ["--fps", "1e9", "at most 1000 fps"]),
        (["generate", "--seconds", "1e9", "-o", "g.npz"], ["--seconds", "1e+09", "at most 3600 s"]),
        (["evaluate", "--real", "{poses}", "--seconds", "1e9"], ["--seconds", "1e+09", "at most 3600 s"]),
        (["play", "--sim", "--seconds", "1e9", "--no-viewer", "--record", "p.mp4"],
         ["--seconds", "1e+09", "at most 3600 s"]),
        (["check", "{chor}", "--speed", "1e-9"], ["--speed", "1e-09", "between 0.05 and 20"]),
        (["play", "{chor}", "--sim", "--speed", "1e-9", "--no-viewer", "--record", "p.mp4"],
         ["--speed", "1e-09", "between 0.05 and 20"]),
        (["play", "{chor}", "--port", "/dev/null", "--speed", "1e-9"], ["--speed", "1e-09", "between 0.05 and 20"]),
        (["generate", "--seconds", "2", "--bpm", "1e9", "-o", "g.npz"], ["--bpm", "between 30 and 300 BPM"]),
        (["vbus", "--baud", "12345"], ["--baud 12345", "no Dynamixel runs at that rate", "57600", "1000000"]),
        (["poses", "clean", "{poses}", "-o", "c.npz", "--outlier-window", "1000000001"],
         ["--outlier-window", "between 3 and 1001 frames"]),
        (["poses", "clean", "{poses}", "-o", "c.npz", "--smooth", "savgol", "--savgol-window", "1000000001"],
         ["--savgol-window", "between 3 and 1001 frames"]),
        (["evaluate", "--real", "{poses}", "--samples", "1000000000"], ["--samples", "between 1 and 1000"]),
    ],
    ids=["poses-clean-fps", "poses-show-fps", "generate-seconds", "evaluate-seconds", "play-sim-seconds",
         "check-speed", "play-sim-speed", "play-port-speed", "generate-bpm", "vbus-baud", "outlier-window",
         "savgol-window", "evaluate-samples"],
)  # fmt: skip
def test_absurd_sizes_are_refused_up_front(
    cli: Cli, tmp_path: Path, poses_file: Path, chor_file: Path, args: list[str], needles: list[str]
) -> None:
    argv = [a.format(poses=poses_file, chor=chor_file) for a in args]
    _refused(cli, tmp_path, argv, *needles)
    assert not Path("out").exists()


def test_memory_budget_refuses_before_allocating(
    cli: Cli, tmp_path: Path, poses_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Within its range, a value can still ask for too much: 1000 fps from 30 fps is fine for a
    2 s sequence, but not under a 1 MiB budget. The message names the option and the size."""
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, str(1 / 1024))
    err = _refused(cli, tmp_path, ["poses", "clean", poses_file, "-o", "c.npz", "--fps", "1000"],
                   "fps 1000", "2000 frames", "MiB of memory", "budget of 1.0 MiB", limits.MEMORY_BUDGET_ENV)  # fmt: skip
    assert "Traceback" not in err
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, "64")
    code, _, err = cli("poses", "clean", poses_file, "-o", "c.npz", "--fps", "1000")
    assert code == 0, err


def test_memory_budget_of_a_slow_feasibility_check(
    cli: Cli, tmp_path: Path, chor_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, str(0.1 / 1024))
    _refused(
        cli, tmp_path, ["check", chor_file, "--speed", "0.05"], "speed 0.05", "20 s of play", "of memory"
    )


def test_memory_budget_of_a_wide_outlier_window(monkeypatch: pytest.MonkeyPatch) -> None:
    from robodance.pose.clean import reject_outliers

    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, str(1 / 1024))
    with pytest.raises(
        UsageError, match=r"outlier window 1001 \(60 frames\) needs about 1\d\.\d MiB of memory"
    ):
        reject_outliers(wave_sequence(60), window=1001)
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, "1")
    assert reject_outliers(wave_sequence(60), window=1001).num_frames == 60


def test_ranges_agree_between_cli_and_library() -> None:
    """The library refuses the same values with the same words (the studio calls it directly)."""
    from robodance.generate.runtime import Generator

    with pytest.raises(UsageError, match=r"seconds must be > 0 and at most 3600 s, got 1e\+09"):
        Generator.load().generate(1e9, 0)
    robot = load_robot("robodancer")
    chor = Choreography(robot.name, robot.joint_names, np.tile(robot.home, (3, 1)), 30.0)
    from robodance.robot.feasibility import check_feasibility

    with pytest.raises(UsageError, match="speed must be between 0.05 and 20, got 1e-09"):
        check_feasibility(chor, robot, speed=1e-9)
    assert limits.SPEED.contains(0.05) and limits.SPEED.contains(20) and not limits.SPEED.contains(20.01)
    assert limits.FPS.contains(1000) and not limits.FPS.contains(0) and not limits.FPS.contains(float("nan"))
    assert limits.BPM.contains(29.999999999999993)  # a fitted 30 BPM
    from robodance.music.tap import BPM_MAX, BPM_MIN

    assert (limits.BPM.lo, limits.BPM.hi) == (BPM_MIN, BPM_MAX)
    from robodance.backends.vbus.servo import BAUD_RATES

    assert tuple(BAUD_RATES.values()) == limits.XSERIES_BAUDS


@pytest.mark.parametrize("budget", ["lots", "0", "-1", "nan"])
def test_a_bad_memory_budget_is_a_usage_error(monkeypatch: pytest.MonkeyPatch, budget: str) -> None:
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, budget)
    with pytest.raises(UsageError, match=limits.MEMORY_BUDGET_ENV):
        limits.memory_budget()


# --- zero frames, a choreography missing a joint ---------------------------------------------


def test_zero_frame_pose_file_retarget(cli: Cli, tmp_path: Path, empty_poses: Path) -> None:
    _refused(cli, tmp_path, ["retarget", empty_poses, "--robot", "robodancer", "-o", "e.chor.json"],
             "empty.npz", "has no frames")  # fmt: skip


def test_zero_frame_pose_file_play_sim(cli: Cli, tmp_path: Path, empty_poses: Path) -> None:
    _refused(cli, tmp_path, ["play", empty_poses, "--sim", "--no-viewer", "--record", "e.mp4"],
             "empty.npz", "has no frames")  # fmt: skip
    assert not Path("out").exists()


@pytest.mark.parametrize("command", [["check"], ["play", "--sim", "--no-viewer", "--record", "m.mp4"]])
def test_choreography_missing_a_joint_names_the_file(cli: Cli, tmp_path: Path, command: list[str]) -> None:
    robot = load_robot("robodancer")
    names = robot.joint_names[:-1]
    path = tmp_path / "short.chor.json"
    save_choreography(path, Choreography(robot.name, names, np.tile(robot.home[:-1], (5, 1)), 30.0))
    _refused(
        cli, tmp_path, [command[0], path, *command[1:]], "short.chor.json", f"missing {robot.joint_names[-1]}"
    )


# --- the port ----------------------------------------------------------------------------------


def test_play_port_with_a_bad_port_leaves_no_folder(cli: Cli, tmp_path: Path, chor_file: Path) -> None:
    _refused(
        cli,
        tmp_path,
        ["play", chor_file, "--port", "/dev/ttyNOPE7"],
        "serial port /dev/ttyNOPE7 does not exist",
    )
    assert not Path("out").exists()


def _calibrate(stdin: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``robodance calibrate`` (interactive) in a child whose stdin is closed or /dev/null."""
    cmd = [sys.executable, "-m", "robodance", "calibrate", "--port", "/dev/null", "--robot", "robodancer",
           "-o", str(tmp_path / "cal.toml")]  # fmt: skip
    if stdin == "closed":
        return subprocess.run(cmd, capture_output=True, text=True, timeout=120, stdin=None,
                              preexec_fn=lambda: os.close(0))  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("stdin", ["closed", "devnull"])
def test_calibrate_without_stdin_says_so_in_one_line(tmp_path: Path, stdin: str) -> None:
    p = _calibrate(stdin, tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stdout == ""  # no prompt printed first
    assert_one_line_error(
        p.stderr, "interactive calibration needs answers on a terminal", "--from-current-pose"
    )
    assert not (tmp_path / "cal.toml").exists()
