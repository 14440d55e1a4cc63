"""The feasibility checker catches each injected violation kind on the right joint at the right
time, on every robot; ``fix_choreography`` output passes; without MuJoCo the kinematic checks
still run and the report says what was skipped."""

from __future__ import annotations

import dataclasses
import json
import math
import sys

import numpy as np
import pytest

from robodance.errors import ChoreographyError, UsageError
from robodance.robot.choreo import Choreography, load_choreography, save_choreography
from robodance.robot.config import RobotConfig, load_robot
from robodance.robot.feasibility import CHECKS, check_feasibility, fix_choreography
from tests.sim.conftest import TINYBOT
from tests.sim.dances import FPS, hold, min_jerk, sway, sway_direction, visit

mujoco = pytest.importorskip("mujoco")


def _kinds(report, kind: str) -> list:  # type: ignore[no-untyped-def]
    return [v for v in report.violations if v.kind == kind]


def _widest_joint(robot: RobotConfig) -> int:
    return int(np.argmax(robot.upper - robot.lower))


def test_home_hold_and_gentle_sway_are_feasible(robot: RobotConfig) -> None:
    for chor in (hold(robot), sway(robot)):
        rep = check_feasibility(chor, robot)
        assert rep.ok, rep.table()
        assert rep.checked == CHECKS and not rep.skipped
        assert rep.summary() == "feasible: no violations of limits, speed, accel, torque, collision"


def test_limit_violation_on_the_right_joint_and_frames(robot: RobotConfig) -> None:
    j = _widest_joint(robot)
    chor = hold(robot, 2.0)
    q = chor.positions.copy()
    # A slow excursion 0.2 rad past the upper limit, peaking at frame 40.
    target = q[0].copy()
    target[j] = robot.upper[j] + 0.2
    q[:41] = min_jerk(q[0], target, 41)
    q[41:] = target
    rep = check_feasibility(Choreography(robot.name, robot.joint_names, q, FPS), robot, checks=("limits",))
    lim = _kinds(rep, "limits")
    assert [v.where for v in lim] == [robot.joint_names[j]]
    first = int(np.argmax(q[:, j] > robot.upper[j] + 2e-6))
    assert lim[0].frame == first and lim[0].time == pytest.approx(first / FPS)
    assert lim[0].value == pytest.approx(robot.upper[j] + 0.2) and lim[0].limit == robot.upper[j]
    assert lim[0].end == pytest.approx((len(q) - 1) / FPS) and lim[0].unit == "rad"


def test_speed_violation_on_the_right_joint_and_time(robot: RobotConfig) -> None:
    j = _widest_joint(robot)
    v = 1.5 * robot.max_speed[j]
    chor = hold(robot, 2.0)
    q = chor.positions.copy()
    # Frames 20..26 move joint j at 1.5x its speed limit (6 segments), inside its limits.
    start = np.clip(robot.home[j], robot.lower[j], robot.upper[j] - 6 * v / FPS)
    q[:, j] = start
    q[20:27, j] = start + v * np.arange(7) / FPS
    q[27:, j] = q[26, j]
    assert q[:, j].max() <= robot.upper[j] and q[:, j].min() >= robot.lower[j]
    rep = check_feasibility(Choreography(robot.name, robot.joint_names, q, FPS), robot, checks=("speed",))
    (sp,) = _kinds(rep, "speed")
    assert sp.where == robot.joint_names[j]
    assert sp.frame == 20 and sp.time == pytest.approx(20 / FPS)
    assert sp.end == pytest.approx(25 / FPS) and sp.samples == 6
    assert sp.value == pytest.approx(v) and sp.limit == robot.max_speed[j]


def test_acceleration_spike_on_the_right_joint_and_time(robot: RobotConfig) -> None:
    j = _widest_joint(robot)
    chor = hold(robot, 2.0)
    q = chor.positions.copy()
    # One frame off by half a speed-limit step: speed stays legal, acceleration does not.
    bump = 0.5 * robot.max_speed[j] / FPS
    sign = 1.0 if robot.home[j] + bump <= robot.upper[j] else -1.0
    q[30, j] += sign * bump
    rep = check_feasibility(Choreography(robot.name, robot.joint_names, q, FPS), robot,
                            checks=("speed", "accel"))  # fmt: skip
    assert not _kinds(rep, "speed")
    (acc,) = _kinds(rep, "accel")
    assert acc.where == robot.joint_names[j]
    assert acc.peak_time == pytest.approx(30 / FPS)  # the bump itself: 2·bump·fps²
    assert acc.value == pytest.approx(2 * bump * FPS**2)
    assert acc.time == pytest.approx(29 / FPS) and acc.end == pytest.approx(31 / FPS)


def _gravity_torque(robot: RobotConfig, pose: np.ndarray) -> np.ndarray:
    """(J,) gravity torques at rest from MuJoCo's forward pass (qfrc_bias), not mj_inverse."""
    from robodance.robot.model import load_model

    rm = load_model(robot)
    d = mujoco.MjData(rm.model)
    d.qpos[rm.qpos_adr] = pose
    mujoco.mj_forward(rm.model, d)
    return np.asarray(d.qfrc_bias[rm.dof_adr])


def _loaded_pose(robot: RobotConfig) -> np.ndarray:
    """Home moved to the sway's extreme: off the hanging rest, so gravity loads some joint."""
    return robot.home + sway_direction(robot, 0.2)


def test_torque_violation_with_a_lowered_limit(robot: RobotConfig) -> None:
    pose = _loaded_pose(robot)
    bias = _gravity_torque(robot, pose)
    j = int(np.argmax(np.abs(bias)))
    assert abs(bias[j]) > 1e-2
    weak = dataclasses.replace(robot.joints[j], max_torque=0.5 * abs(float(bias[j])))
    weak_robot = dataclasses.replace(robot, joints=(*robot.joints[:j], weak, *robot.joints[j + 1 :]))
    chor = hold(robot, 1.0, pose=pose)
    rep = check_feasibility(chor, weak_robot, checks=("torque",))
    (tq,) = _kinds(rep, "torque")
    assert tq.where == robot.joint_names[j]
    assert tq.time == 0.0 and tq.end == pytest.approx(chor.duration)
    # The friction-loss constraint can add at most its own magnitude at rest.
    assert tq.value == pytest.approx(abs(bias[j]), abs=0.11) and tq.unit == "N·m"
    assert check_feasibility(chor, robot, checks=("torque",)).ok


def test_torque_of_a_horizontal_arm_matches_statics() -> None:
    """tinybot holds its right arm straight forward: shoulder torque = m·g·(horizontal COM
    distance from the shoulder), from the model's masses and COM, not from inverse dynamics."""
    robot = load_robot(TINYBOT)
    from robodance.robot.model import load_model

    rm = load_model(robot)
    m, d = rm.model, mujoco.MjData(rm.model)
    pose = np.zeros(robot.num_joints)
    pose[robot.index("right_pitch")] = np.pi / 2
    d.qpos[rm.qpos_adr] = pose
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    arm = m.body("right_shoulder").id
    mass = m.body_subtreemass[arm]
    lever = d.subtree_com[arm][0] - d.xanchor[m.joint("right_pitch").id][0]
    expected = mass * 9.81 * lever
    assert lever > 0.05
    rep = check_feasibility(hold(robot, 0.5, pose=pose), robot, checks=("torque",))
    assert rep.ok
    weak = dataclasses.replace(robot.joints[0], max_torque=0.9 * expected)
    rep = check_feasibility(hold(robot, 0.5, pose=pose), dataclasses.replace(robot, joints=(weak, *robot.joints[1:])),
                            checks=("torque",))  # fmt: skip
    (tq,) = rep.violations
    assert tq.where == "right_pitch"
    assert tq.value == pytest.approx(expected, rel=0.01, abs=0.071)  # + friction loss at most


def test_fast_swing_of_an_arm_exceeds_the_servo_torque() -> None:
    """Within speed and acceleration limits, a fast swing of tinybot's heavy arm (200 g forearm)
    needs more torque than the XL430 has: the damping (back-EMF) term eats most of it near
    no-load speed, gravity the rest. Held still, the same arm is fine."""
    robot = load_robot(TINYBOT)
    j = robot.index("right_pitch")
    n = 60
    t = np.arange(n) / FPS
    q = np.tile(robot.home, (n, 1))
    # 0.8 Hz, amplitude 0.95 rad about horizontal: peak 4.8 rad/s (< 5) and 24 rad/s² (< 40);
    # it starts at rest at its top, where the slow lead-in ends.
    q[:, j] = np.pi / 2 + 0.95 * np.cos(2 * np.pi * 0.8 * t)
    q = np.vstack([min_jerk(robot.home, q[0], 45), q])
    chor = Choreography(robot.name, robot.joint_names, q, FPS)
    rep = check_feasibility(chor, robot)
    assert not _kinds(rep, "speed") and not _kinds(rep, "accel") and not _kinds(rep, "limits")
    tq = _kinds(rep, "torque")
    assert tq and {v.where for v in tq} == {"right_pitch"}
    assert all(v.time >= 45 / FPS - 0.05 for v in tq)  # during the swing, not the slow lead-in
    held = q.copy()
    held[:, j] = np.pi / 2
    assert check_feasibility(
        Choreography(robot.name, robot.joint_names, held, FPS), robot, checks=("torque",)
    ).ok


def _first_colliding_pose(robot: RobotConfig) -> tuple[np.ndarray, set[str]]:
    """A random in-limit pose where two non-adjacent bodies penetrate by > 5 mm (found with a
    plain mj_forward here, independently of the checker)."""
    from robodance.robot.model import load_model

    rm = load_model(robot)
    m, d = rm.model, mujoco.MjData(rm.model)
    rng = np.random.default_rng(1)

    def weld(b: int) -> int:
        return int(m.body_weldid[b])

    from robodance.robot.collision import collision_pairs, moving_pairs, pair_names

    moving = {frozenset(p) for p in moving_pairs(m, collision_pairs(m), rm.dof_adr)}
    for _ in range(3000):
        pose = rng.uniform(robot.lower, robot.upper)
        d.qpos[:] = rm.qpos(pose)
        mujoco.mj_forward(m, d)
        pairs = set()
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            w1, w2 = weld(b1), weld(b2)
            if w1 == w2 or weld(m.body_parentid[w1]) == w2 or weld(m.body_parentid[w2]) == w1:
                continue
            if frozenset((int(c.geom1), int(c.geom2))) not in moving:
                continue  # no config joint changes this pair's distance
            if c.dist < -0.005:
                g = (int(c.geom1), int(c.geom2))
                pairs.add(pair_names(m, [(min(g), max(g))])[0])
        if pairs:
            return pose, pairs
    raise AssertionError(f"no self-colliding pose found for {robot.name}")


def test_collision_driven_through_the_body(robot: RobotConfig) -> None:
    pose, pairs = _first_colliding_pose(robot)
    chor, (t0, t1) = visit(robot, pose, move=3.0, stay=0.5)
    rep = check_feasibility(chor, robot)
    col = _kinds(rep, "collision")
    found = {v.where for v in col}
    assert pairs <= found, (pairs, found)
    for pair in pairs:  # each pair is in contact for the whole stay
        eps = [v for v in col if v.where == pair]
        assert any(v.time <= t0 + 1e-9 and v.end >= t1 - 1e-9 for v in eps), eps
        assert all(v.value > 0 and v.limit == 0 and v.unit == "mm" for v in eps)
        assert all(v.joint is None for v in eps)
    # The visit itself is slow and within limits.
    assert not _kinds(rep, "limits") and not _kinds(rep, "speed")


def test_fix_output_passes_the_check(robot: RobotConfig, tmp_path) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    n = 90
    t = np.arange(n) / FPS
    # Fast, jerky and partly out of range: every kinematic kind violated.
    centre = (robot.lower + robot.upper) / 2
    span = (robot.upper - robot.lower) / 2
    q = centre + 0.4 * span * np.sin(2 * np.pi * 1.5 * t)[:, None] * rng.uniform(0.5, 1.0, robot.num_joints)
    q[40, 0] = robot.upper[0] + 0.3
    q[60:63] += 0.05 * rng.standard_normal((3, robot.num_joints))
    chor = Choreography(robot.name, robot.joint_names, q, FPS)
    before = check_feasibility(chor, robot, checks=("limits", "speed", "accel", "torque"))
    assert {"limits", "speed", "accel"} <= {v.kind for v in before.violations}
    fixed, changes = fix_choreography(chor, robot)
    assert any(c.startswith("clamped ") for c in changes)
    assert any("segments for speed" in c for c in changes)
    assert any(c.startswith("duration ") for c in changes)
    # Through the file format (rounded to 1e-6) it still passes.
    path = save_choreography(tmp_path / "fixed.chor.json", fixed)
    again = load_choreography(path)
    rep = check_feasibility(again, robot, checks=("limits", "speed", "accel", "torque"))
    assert rep.ok, rep.table()
    assert again.num_frames == n and again.duration > chor.duration
    assert np.all(again.positions >= robot.lower) and np.all(again.positions <= robot.upper)
    assert again.metadata["feasibility_fix"] == changes


def test_fix_of_a_feasible_dance_changes_nothing(robot: RobotConfig) -> None:
    chor = sway(robot)
    fixed, changes = fix_choreography(chor, robot)
    assert changes == []
    assert fixed.times is None and np.array_equal(fixed.positions, chor.positions)


def _weakened(robot: RobotConfig, j: int, max_torque: float) -> RobotConfig:
    weak = dataclasses.replace(robot.joints[j], max_torque=max_torque)
    return dataclasses.replace(robot, joints=(*robot.joints[:j], weak, *robot.joints[j + 1 :]))


def test_fix_pulls_a_pose_gravity_alone_overloads_toward_home(robot: RobotConfig) -> None:
    """Retiming cannot fix gravity; --fix then moves the pose toward home just far enough."""
    from robodance.robot.feasibility import _Dynamics
    from tests.sim.dances import _contact_free

    friction = _Dynamics.load(robot).friction
    need_home = np.abs(_gravity_torque(robot, robot.home)) + friction
    best, pose, j = 0.0, robot.home, 0
    for k in range(robot.num_joints):  # the one-joint move whose gravity most outweighs home's
        for angle in np.linspace(robot.lower[k], robot.upper[k], 13):
            p = robot.home.copy()
            p[k] = angle
            gain = abs(float(_gravity_torque(robot, p)[k])) / (need_home[k] / 0.85)
            if gain > best and _contact_free(robot, p):
                best, pose, j = gain, p, k
    assert best > 1.1, "no pose loads a joint more than home does"
    limit = need_home[j] / 0.85 * math.sqrt(best)  # between what home needs and what the pose does
    weak_robot = _weakened(robot, j, limit)
    chor = hold(robot, 1.0, pose=pose)
    assert check_feasibility(chor, weak_robot).counts()["torque"] > 0
    fixed, changes = fix_choreography(chor, weak_robot)
    assert any(c.startswith("pulled") and "gravity" in c for c in changes), changes
    assert check_feasibility(Choreography.from_json(fixed.to_json()), weak_robot).ok
    # toward home along the way back, not to it: the servo carries more than at home
    moved = (fixed.positions[0] - robot.home) @ (pose - robot.home) / np.sum((pose - robot.home) ** 2)
    assert 0.0 < moved < 1.0
    np.testing.assert_allclose(fixed.positions[0], robot.home + moved * (pose - robot.home), atol=1e-6)
    assert abs(_gravity_torque(robot, fixed.positions[0])[j]) > need_home[j] - friction[j] + 1e-3


def test_fix_refuses_a_home_gravity_overloads(robot: RobotConfig) -> None:
    from robodance.errors import ConfigError

    bias = _gravity_torque(robot, robot.home)
    j = int(np.argmax(np.abs(bias)))
    weak_robot = _weakened(robot, j, 0.5 * abs(float(bias[j])))
    with pytest.raises(ConfigError, match="the home pose is not feasible") as e:
        fix_choreography(hold(robot, 1.0, pose=_loaded_pose(robot)), weak_robot)
    assert "\n" not in str(e.value)


def test_wrong_joints_and_bad_checks(robot: RobotConfig) -> None:
    chor = hold(robot)
    wrong = Choreography(robot.name, (*robot.joint_names[:-1], "nope"), chor.positions, FPS)
    with pytest.raises(ChoreographyError, match="nope"):
        check_feasibility(wrong, robot)
    with pytest.raises(UsageError, match="unknown feasibility check 'torq'"):
        check_feasibility(chor, robot, checks=("torq",))
    with pytest.raises(UsageError, match="speed must be > 0"):
        check_feasibility(chor, robot, speed=0)


def test_speed_factor_scales_time(robot: RobotConfig) -> None:
    chor = sway(robot, amp=0.25, hz=0.5)
    peak = float(np.max(np.abs(np.diff(chor.positions, axis=0)) * FPS / robot.max_speed))
    fast = check_feasibility(chor, robot, checks=("speed",), speed=1.2 / peak)
    assert not fast.ok and fast.duration == pytest.approx(chor.duration * peak / 1.2)


def test_without_mujoco_only_kinematics(monkeypatch: pytest.MonkeyPatch, robot: RobotConfig,
                                        caplog: pytest.LogCaptureFixture) -> None:  # fmt: skip
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now raises ImportError
    chor = hold(robot)
    rep = check_feasibility(chor, robot)
    assert rep.ok and rep.checked == ("limits", "speed", "accel")
    assert set(rep.skipped) == {"torque", "collision"}
    assert "not checked: torque, collision (mujoco is not installed" in rep.summary()
    assert "skipping the torque and collision checks" in caplog.text
    _, changes = fix_choreography(chor, robot)
    assert changes == [
        "torque and collisions not fixed (mujoco is not installed: pip install 'robodance[sim]')"
    ]


def test_robot_without_mjcf_skips_dynamics(robot: RobotConfig) -> None:
    bare = dataclasses.replace(robot, mjcf=None, scene=None)
    rep = check_feasibility(hold(bare), bare)
    assert rep.skipped == {k: f"robot {robot.name!r} has no MJCF model" for k in ("torque", "collision")}


def test_report_table_and_json(robot: RobotConfig) -> None:
    j = _widest_joint(robot)
    q = hold(robot, 1.0).positions.copy()
    q[10:12, j] = robot.upper[j] + 0.1
    rep = check_feasibility(Choreography(robot.name, robot.joint_names, q, FPS), robot, checks=("limits",))
    name = robot.joint_names[j]
    assert rep.summary() == "1 violation: limits 1"
    lines = rep.table().splitlines()
    assert lines[0].split() == [
        "kind",
        "joint",
        "/",
        "geoms",
        "time",
        "[s]",
        "frame",
        "worst",
        "limit",
        "unit",
    ]
    assert lines[1].split()[:4] == ["limits", name, "0.333-0.367", "10"]
    assert lines[-1].endswith("1 violation: limits 1")
    doc = json.loads(json.dumps(rep.to_json()))
    assert doc["ok"] is False and doc["counts"] == {"limits": 1}
    assert doc["violations"][0]["where"] == name and doc["violations"][0]["frame"] == 10
    assert rep.violations[0].describe().startswith(f"limits {name} at 0.33-0.37 s (frame 10)")
