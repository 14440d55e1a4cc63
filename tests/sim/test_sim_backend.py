"""SimBackend on every robot: loads and matches its config, tracks with the servo model's lag,
holds and relaxes, and fails with one-line errors on a bad model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from robodance.backends.base import Backend
from robodance.errors import ConfigError
from robodance.play import play
from robodance.robot.config import RobotConfig, load_robot
from robodance.telemetry import Telemetry
from tests.sim.conftest import TINYBOT
from tests.sim.dances import sway, sway_direction

pytest.importorskip("mujoco")

from robodance.backends.sim import SimBackend


def test_loads_the_scene_and_maps_every_config_joint(robot: RobotConfig) -> None:
    be = SimBackend(robot)
    assert isinstance(be, Backend)
    assert be.path == (robot.scene or robot.mjcf)  # no scene file: one is derived from the MJCF
    assert be.joint_names == robot.joint_names and not be.realtime
    m = be.model
    for i, j in enumerate(robot.joints):
        jid = m.joint(j.model_joint).id
        assert be.robot_model.qpos_adr[i] == m.jnt_qposadr[jid]
        assert m.actuator_trnid[be.robot_model.actuator_ids[i], 0] == jid
    s = be.read_state()
    np.testing.assert_allclose(s.positions, robot.home)
    np.testing.assert_array_equal(s.velocities, np.zeros(robot.num_joints))
    assert s.errors == ()
    assert not be.torque_enabled  # as on the servos: torque off until armed


def _measure_lag(robot: RobotConfig, hz: float = 1.0, seconds: float = 4.0) -> np.ndarray:
    """(J,) delay in s between a commanded sine and the simulated joint, by least squares over
    candidate delays (commands are held for a control period, hence the half-period shift)."""
    dt = 1.0 / robot.control_rate
    a = sway_direction(robot, 0.4) / 2  # one-sided, clear of the body
    centre = robot.home + a
    t = np.arange(0.0, seconds, dt)
    cmd = centre + a * np.sin(2 * np.pi * hz * t)[:, None]
    be = SimBackend(robot)
    be.reset(centre)
    be.arm(centre)
    meas = []
    for c in cmd:
        be.send(c)
        be.advance(dt)
        meas.append(be.read_state().positions)
    q = np.array(meas)
    tm = t + dt
    use = tm > 1.0  # after the start transient
    delays = np.arange(0.0, 0.2, 0.001)
    lags = np.zeros(robot.num_joints)
    for j in range(robot.num_joints):
        if abs(a[j]) < 0.02:
            lags[j] = np.nan
            continue
        err = [np.mean((q[use, j] - np.interp(tm[use] - d, t + dt / 2, cmd[:, j])) ** 2) for d in delays]
        lags[j] = delays[int(np.argmin(err))]
    return lags


def test_tracks_a_sine_with_the_servo_lag(robot: RobotConfig) -> None:
    lags = _measure_lag(robot)
    moving = ~np.isnan(lags)
    assert moving.sum() >= robot.num_joints // 2
    # The lag is what the config says it is (play sends commands that much early): the built-in
    # XL430/XM430 models have damping/kp ≈ 45 ms plus armature and friction loss.
    lo, hi = 0.4 * robot.servo_lag, 1.8 * robot.servo_lag
    assert np.all((lags[moving] >= lo) & (lags[moving] <= hi)), dict(
        zip(robot.joint_names, lags, strict=True)
    )


def test_step_response_settles_near_the_goal(robot: RobotConfig) -> None:
    a = sway_direction(robot, 0.2)
    be = SimBackend(robot)
    be.arm(robot.home)
    be.advance(0.5)
    q0 = be.read_state().positions
    be.send(robot.home + a)
    t63 = np.full(robot.num_joints, np.nan)
    for k in range(1, 501):
        be.advance(0.001)
        q = be.read_state().positions
        reached = (np.abs(q - q0) >= 0.63 * np.abs(a)) & np.isnan(t63) & (np.abs(a) > 0.02)
        t63[reached] = k * 1e-3
    moving = np.abs(a) > 0.02
    # A first-order servo reaches 63 % in about its lag (the config's servo_lag).
    assert np.all((t63[moving] >= 0.3 * robot.servo_lag) & (t63[moving] <= 2.5 * robot.servo_lag)), t63
    err = np.abs(be.read_state().positions - (robot.home + a))
    # Gravity against kp leaves a small steady-state error (about 0.02 rad on the XL430 model).
    assert np.all(err[moving] < 0.06), err
    efforts = be.read_state().efforts
    assert efforts is not None and np.all(np.abs(efforts) <= robot.max_torque + 1e-9)


def _sag(be: SimBackend, q: np.ndarray) -> np.ndarray:
    """(J,) rad each config joint's servo gives way under gravity at ``q``: |gravity torque| / kp."""
    import mujoco

    rm = be.robot_model
    m = rm.model
    d = mujoco.MjData(m)
    d.qpos[:] = rm.qpos(q)
    mujoco.mj_forward(m, d)
    gravity = np.abs(d.qfrc_bias[rm.dof_adr])
    kp = np.abs(m.actuator_gainprm[rm.actuator_ids, 0]) + 1e-9
    return np.asarray(gravity / kp)


def test_relax_drops_and_hold_holds(robot: RobotConfig) -> None:
    pose = robot.home + sway_direction(robot, 0.4)
    held = SimBackend(robot)
    held.reset(pose)
    held.arm(pose)
    held.advance(0.3)
    held.stop("hold")
    before = held.read_state().positions
    held.advance(1.0)
    # Holding the pose it stopped at, a position servo sags by gravity / kp at most.
    assert np.all(np.abs(held.read_state().positions - before) < np.maximum(0.02, 1.5 * _sag(held, before)))

    limp = SimBackend(robot)
    limp.reset(pose)
    limp.arm(pose)
    limp.advance(0.3)
    limp.stop("relax")
    assert not limp.torque_enabled
    before = limp.read_state().positions
    limp.advance(1.0)
    s = limp.read_state()
    assert np.max(np.abs(s.positions - before)) > 0.05  # the arms fall under gravity
    assert s.efforts is not None and np.all(s.efforts == 0.0)


def test_close_applies_the_stop_policy_once() -> None:
    robot = load_robot(TINYBOT)  # stop_policy = "relax"
    with SimBackend(robot) as be:
        be.arm(robot.home)
        assert be.torque_enabled
    assert not be.torque_enabled
    be.close()  # idempotent


def test_advance_keeps_time_exactly() -> None:
    be = SimBackend(load_robot(TINYBOT))
    for _ in range(10):
        be.advance(0.003)  # not a multiple of the 2 ms timestep: the remainder carries over
    assert be.time == pytest.approx(0.030, abs=0.002)
    for _ in range(90):
        be.advance(0.003)
    assert be.time == pytest.approx(0.300, abs=0.002)


def test_play_loop_drives_the_simulation(robot: RobotConfig) -> None:
    chor = sway(robot, seconds=1.5)
    tel = Telemetry(robot.joint_names)
    with SimBackend(robot) as be:
        rep = play(chor, robot, be, telemetry=tel)
        assert be.time == pytest.approx(rep.ticks / robot.control_rate, abs=0.003)
    assert rep.completed
    assert np.degrees(rep.tracking_rms.max()) < 3.0
    assert "efforts" in tel.arrays() and "velocities" in tel.arrays()


def test_model_path_override_and_missing_joint(tmp_path: Path) -> None:
    robot = load_robot(TINYBOT)
    be = SimBackend(robot, model_path=robot.mjcf)
    assert be.path == robot.mjcf and be.model.ncam == 0
    renamed = dataclasses.replace(robot.joints[0], mjcf_joint="no_such_joint")
    bad = dataclasses.replace(robot, joints=(renamed, *robot.joints[1:]))
    with pytest.raises(ConfigError, match="joint 'right_pitch' is not in tinybot.xml") as e:
        SimBackend(bad)
    assert "\n" not in str(e.value)


def test_mjcf_that_does_not_load(tmp_path: Path) -> None:
    broken = tmp_path / "broken.xml"
    broken.write_text('<mujoco><worldbody><body name="a"><joint name="j" type="hinge" bogus="1"/>'
                      "</body></worldbody></mujoco>")  # fmt: skip
    robot = dataclasses.replace(load_robot(TINYBOT), mjcf=broken, scene=None)
    with pytest.raises(ConfigError) as e:
        SimBackend(robot)
    msg = str(e.value)
    assert str(broken) in msg and "bogus" in msg and "\n" not in msg
