"""The complete ``robodance play --port <pty>`` in a separate process: no torch or mujoco needed,
Ctrl-C stops the robot by its policy, and a frozen host is stopped by the servos' watchdogs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus import VBus
from robodance.robot.config import RobotConfig

pytestmark = pytest.mark.xdist_group("serial")

# Runs the CLI; "block" makes torch and mujoco unimportable, as on a machine without them.
RUNNER = r"""
import sys
mode = sys.argv[1]
if mode == "block":
    sys.modules["torch"] = None
    sys.modules["mujoco"] = None
from robodance.cli import main
code = main(sys.argv[2:])
loaded = [m for m in ("torch", "mujoco", "onnxruntime") if sys.modules.get(m) is not None]
print("loaded:", ",".join(loaded) or "-")
sys.exit(code)
"""


def _run(mode: str, *args: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", RUNNER, mode, *map(str, args)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def test_play_port_needs_neither_torch_nor_mujoco(
    robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, timing=True)
    p = _run("block", "play", dance_file(0.5), "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "(completed)" in out and "loaded: -" in out
    assert Path("t.npz").exists() and Path("t.png").exists()
    # With everything installed, play --port still never imports torch.
    p = _run("free", "play", dance_file(0.3), "--port", vb.port, "-q")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "torch" not in out.split("loaded:")[-1]


def _wait_armed(vb: VBus, after: float, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while vb.bus.t_armed is None or vb.server.now() - vb.bus.t_armed < after:
        assert time.monotonic() - t0 < timeout, "the play never armed the servos"
        time.sleep(0.01)


def armed_play(vb: VBus, dance: Path) -> subprocess.Popen[str]:
    """``play DANCE --port`` in a child, returned once the dance has run 0.5 s past torque-on."""
    p = _run("free", "play", dance, "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    _wait_armed(vb, 0.5)
    return p


@pytest.mark.parametrize(
    ("sig", "status", "reason"), [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_ctrl_c_stops_by_the_policy_and_keeps_telemetry(
    robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], sig: int, status: int,
    reason: str,
) -> None:  # fmt: skip
    vb = make_vbus(robot, timing=True)
    p = armed_play(vb, dance_file(4.0))
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    assert p.returncode == status, err  # 128 + the signal's number, as a shell reports it
    assert f"({reason})" in out and Path("t.npz").exists() and Path("t.png").exists()
    assert all(vb.torques().values())  # hold
    assert all(s.get(Reg.BUS_WATCHDOG) == 0 for s in vb.bus.servos.values())


def test_frozen_host_is_stopped_by_the_watchdog(
    robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, timing=True)
    p = armed_play(vb, dance_file(4.0))
    try:
        os.kill(p.pid, signal.SIGSTOP)  # the host freezes mid-dance
        time.sleep(0.4)
        servos = list(vb.bus.servos.values())
        assert all(s.watchdog_tripped for s in servos)
        frozen = [s.pos for s in servos]
        time.sleep(0.1)
        assert [s.pos for s in servos] == pytest.approx(frozen, abs=0.5)  # stopped, not drifting
    finally:
        os.kill(p.pid, signal.SIGCONT)
    _out, err = p.communicate(timeout=120)
    assert p.returncode == 2
    last = err.strip().splitlines()[-1]
    assert last.startswith("robodance: error: ") and "stopped by the Bus Watchdog" in last
    assert "robot stopped (holding its pose)" in last and Path("t.npz").exists()
    assert all(s.get(Reg.BUS_WATCHDOG) == 0 and s.torque for s in vb.bus.servos.values())
