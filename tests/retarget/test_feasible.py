"""Retargeted dances are feasible: they pass the checker on every robot, keep their clearance when
the dancer's hand goes through the robot's body, respect the acceleration and torque limits on a
step, and the retargeter and the checker share one definition of a self-collision."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from robodance.pose.corpus import synthesize
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import NUM_KEYPOINTS, index_of
from robodance.retarget import load_model, retarget_poses
from robodance.retarget.ik import _clearance_limit_class
from robodance.retarget.motion import ServoTracker
from robodance.robot.choreo import Choreography
from robodance.robot.collision import (
    COLLISION_TOLERANCE,
    IK_CLEARANCE,
    RETARGET_CLEARANCE,
    collision_pairs,
    distance_jacobian,
    moving_pairs,
    pair_distances,
    pair_names,
)
from robodance.robot.config import RobotConfig, load_robot
from robodance.robot.feasibility import _Dynamics, check_feasibility
from robodance.robot.model import RobotModel
from robodance.robot.torque import TorqueBudget
from tests.robots import ALL_ROBOTS, TWO_ARMED, robot_id

mujoco = pytest.importorskip("mujoco")

ROBOTS = ALL_ROBOTS


@pytest.fixture(scope="module", params=ROBOTS, ids=robot_id)
def robot(request: pytest.FixtureRequest) -> tuple[RobotConfig, RobotModel]:
    cfg = load_robot(request.param)
    return cfg, load_model(cfg)


def _samples(chor: Choreography, rate: float) -> np.ndarray:
    """(K, J) the choreography at the control rate, linearly interpolated (as played)."""
    t = chor.frame_times
    ts = np.union1d(np.arange(t[0], t[-1], 1.0 / rate), t)
    return np.stack([np.interp(ts, t, chor.positions[:, i]) for i in range(chor.positions.shape[1])], axis=1)


def _min_distance(rm: RobotModel, qs: np.ndarray) -> float:
    """Smallest distance (m) between any self-collision pair over the poses ``qs`` (K, J)."""
    m = rm.model
    d = mujoco.MjData(m)
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)  # the checker's pairs
    best = np.inf
    for q in qs:
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        best = min(best, float(pair_distances(m, d, pairs, 0.1).min()))
    return best


@pytest.mark.parametrize(
    "motion",
    ["calibrated", "hand_tuned"],
)
def test_a_retargeted_corpus_dance_passes_every_check(
    robot: tuple[RobotConfig, RobotModel], motion: str
) -> None:
    # 24 s of corpus; before the servo tracker this take hit the torso and the torque limit on
    # robodancer (12 violations) and the torso on marionette (bench/results/feasibility.md).
    # Both the calibrated corpus (the default) and the hand-tuned one (generator 1) are checked.
    # The WX250s shoulder went over its torque at 2 frames of the calibrated take until the servo
    # tracker bounded the torque with all joints accelerating together (the coupling).
    cfg, rm = robot
    (poses,) = synthesize(0.4, 0, motion=motion)
    chor = retarget_poses(poses, cfg, model=rm)
    report = check_feasibility(chor, cfg)
    assert report.checked == ("limits", "speed", "accel", "torque", "collision") and not report.skipped
    assert report.counts() == dict.fromkeys(report.checked, 0), report.table()
    assert chor.source["feasibility"] == report.summary()
    # within the position limits by the margin, everywhere
    margin = chor.source["options"]["limit_margin"]
    assert np.all(chor.positions >= cfg.lower + margin - 1e-9)
    assert np.all(chor.positions <= cfg.upper - margin + 1e-9)
    assert _min_distance(rm, _samples(chor, cfg.control_rate)) >= RETARGET_CLEARANCE


def _hand_through_the_body(fps: float = 30.0) -> PoseSequence:
    """A dancer facing the camera: 1 s with both arms hanging straight (every bone in the image
    plane, so the bone lengths calibrate), then the right forearm swings up and inward to
    horizontal, straight across the belly at full length (in the image plane: through the body),
    and holds there."""
    n_hang, n_move, n_hold = int(fps), int(fps), int(1.5 * fps)
    t = n_hang + n_move + n_hold
    kp = np.zeros((t, NUM_KEYPOINTS, 3), dtype=np.float32)

    def put(name: str, x: float | np.ndarray, y: float | np.ndarray) -> None:
        kp[:, index_of(name), 0], kp[:, index_of(name), 1], kp[:, index_of(name), 2] = x, y, 1.0

    put("nose", 320.0, 105.0)
    put("neck", 320.0, 160.0)
    put("r_shoulder", 260.0, 160.0)  # the dancer's right is image left
    put("l_shoulder", 380.0, 160.0)
    put("r_hip", 285.0, 330.0)
    put("l_hip", 355.0, 330.0)
    put("r_elbow", 260.0, 250.0)
    put("l_elbow", 380.0, 250.0)
    put("l_wrist", 380.0, 330.0)
    s = np.concatenate([np.zeros(n_hang), np.linspace(0.0, 1.0, n_move), np.ones(n_hold)])
    s = s * s * (3 - 2 * s)  # smooth start and stop
    angle = s * np.pi / 2  # 0: hanging down; pi/2: pointing across the body (image right)
    put("r_wrist", 260.0 + 80.0 * np.sin(angle), 250.0 + 80.0 * np.cos(angle))
    return PoseSequence(keypoints=kp, fps=fps, frame="pixels", image_size=(640, 480))


@pytest.mark.parametrize("name", TWO_ARMED, ids=robot_id)
def test_a_hand_driven_through_the_torso_stays_clear(name: str) -> None:
    """(Robots with a torso between two arms: a single arm has no body to drive a hand through.)"""
    cfg = load_robot(name)
    rm = load_model(cfg)
    poses = _hand_through_the_body()
    free = retarget_poses(poses, cfg, model=rm, collision=False, verify=False)
    safe = retarget_poses(poses, cfg, model=rm)
    # The input really asks for the impossible: followed without avoidance, the arm penetrates.
    assert _min_distance(rm, free.positions) < -0.01
    assert _min_distance(rm, _samples(safe, cfg.control_rate)) >= RETARGET_CLEARANCE
    assert check_feasibility(safe, cfg).ok


def _clear_step(rm: RobotModel, j: int) -> float:
    """A target for joint ``j`` about 1.2 rad from home (inside its limits) whose straight path
    from home keeps 2 cm clear of every collision pair (a step into the torso would be stopped
    short by the clearance, rightly)."""
    cfg = rm.config
    for size in (1.2, -1.2, 0.8, -0.8, 0.5, -0.5):
        step = float(np.clip(cfg.home[j] + size, cfg.lower[j] + 0.05, cfg.upper[j] - 0.05))
        path = np.tile(cfg.home, (25, 1))
        path[:, j] = np.linspace(cfg.home[j], step, 25)
        if abs(step - cfg.home[j]) > 0.3 and _min_distance(rm, path) >= 0.02:
            return step
    pytest.fail(f"no clear step for {cfg.joint_names[j]}")


def test_the_acceleration_limit_holds_on_a_step(robot: tuple[RobotConfig, RobotModel]) -> None:
    cfg, rm = robot
    fps, margin = 30.0, 0.95
    tracker = ServoTracker(rm, fps, speed_margin=margin, torque_margin=0.9, limit_margin=0.01, collision=True)
    j = int(np.argmax(cfg.upper - cfg.lower))
    target = np.tile(cfg.home, (90, 1))
    step = _clear_step(rm, j)
    target[10:, j] = step  # a jump at frame 10
    out, _ = tracker.run(target)
    v = np.diff(np.vstack([out[:1], out]), axis=0) * fps  # speed 0 before the first frame
    a = np.diff(v, axis=0) * fps
    assert np.all(np.abs(v) <= margin * cfg.max_speed * (1 + 1e-9))
    assert np.all(np.abs(a) <= margin * cfg.max_accel * (1 + 1e-9))
    direction = np.sign(step - cfg.home[j])
    assert np.all(direction * (out[:, j] - step) <= 1e-9)  # approached without overshoot
    assert out[-1, j] == pytest.approx(step, abs=1e-3)  # and arrived
    chor = Choreography(cfg.name, cfg.joint_names, out, fps)
    assert check_feasibility(chor, cfg).ok


def test_the_torque_budget_is_the_checkers_inverse_dynamics(robot: tuple[RobotConfig, RobotModel]) -> None:
    """At the ends of :meth:`TorqueBudget.interval` the checker's torque (same inverse dynamics,
    its v and a at the frame) is at the budget, up to the Coriolis change it leaves out."""
    cfg, rm = robot
    budget = TorqueBudget(rm, 0.9)
    rng = np.random.default_rng(3)
    dt = 1 / 30
    for _ in range(20):
        q = rng.uniform(cfg.lower, cfg.upper)
        v_in = rng.uniform(-0.5, 0.5, cfg.num_joints) * cfg.max_speed
        a_prev = rng.uniform(-0.3, 0.3, cfg.num_joints) * cfg.max_accel
        lo, hi = budget.interval(q, v_in, a_prev, dt)
        assert np.all(lo < hi)
        for j in range(cfg.num_joints):
            for edge, sign in ((hi, 1.0), (lo, -1.0)):
                v_out = v_in.copy()
                v_out[j] = edge[j]
                a = a_prev.copy()
                a[j] = (v_out[j] - v_in[j]) / dt
                tau = budget.torque(q, 0.5 * (v_in + v_out), a)[j]
                assert tau == pytest.approx(sign * budget.available[j], abs=0.03 * cfg.max_torque[j])


def test_distance_jacobian_matches_finite_differences(robot: tuple[RobotConfig, RobotModel]) -> None:
    cfg, rm = robot
    m = rm.model
    d = mujoco.MjData(m)
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(30):
        q = rng.uniform(cfg.lower, cfg.upper)
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        fromto = np.zeros((len(pairs), 6))
        dist = pair_distances(m, d, pairs, 1.0, fromto)
        rows = distance_jacobian(m, d, pairs, dist, fromto, rm.dof_adr)
        dq = rng.normal(0.0, 1.0, cfg.num_joints)
        h = 1e-5
        d.qpos[:] = rm.qpos(q + h * dq)
        mujoco.mj_kinematics(m, d)
        ahead = pair_distances(m, d, pairs, 1.0)
        # Where the nearest features change within the step (edges, faces), the distance is not
        # differentiable; compare where it is (most pairs, most poses).
        fd = (ahead - dist) / h
        ok = np.abs(fd - rows @ dq) <= 1e-3 * (1 + np.abs(fd))
        checked += int(ok.sum())
        assert ok.mean() > 0.8
    assert checked > 0.8 * 30 * len(pairs)


def test_checker_and_retargeter_count_the_same_pairs(robot: tuple[RobotConfig, RobotModel]) -> None:
    cfg, rm = robot
    dyn = _Dynamics.load(cfg)
    pairs, names = dyn.collision_pairs()
    assert pairs == moving_pairs(rm.model, collision_pairs(rm.model), rm.dof_adr)
    assert names == pair_names(rm.model, pairs)
    # A pose that penetrates: the checker reports exactly the pairs the shared distance says.
    rng = np.random.default_rng(11)
    m, d = rm.model, mujoco.MjData(rm.model)
    for _ in range(500):
        q = rng.uniform(cfg.lower, cfg.upper)
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        dist = pair_distances(m, d, pairs, 0.0)
        if dist.min() < -0.01:
            break
    else:
        pytest.fail("no penetrating pose found")
    want = {names[i] for i in np.flatnonzero(dist < -COLLISION_TOLERANCE)}
    got = dyn.penetrations(q[None, :])
    assert set(got) == want
    for name, depth in got.items():
        assert depth[0] == pytest.approx(-dist[names.index(name)])


def test_the_ik_clearance_bound_is_a_distance_not_a_speed() -> None:
    """mink 1.3.0's CollisionAvoidanceLimit bounds a step's displacement by gain·(d − d_min)/dt;
    robodance's ClearanceLimit by gain·(d − d_min), whatever the step."""
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    import mink

    m = copy.copy(rm.model)
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
    limit = _clearance_limit_class()(m, pairs, min_distance=IK_CLEARANCE, detection=0.05, gain=0.85)
    conf = mink.Configuration(m)
    q = cfg.home.copy()
    q[cfg.index("r_shoulder_roll")] = -0.25  # upper arm pressed toward the torso
    conf.update(rm.qpos(q))
    d = mujoco.MjData(m)
    d.qpos[:] = rm.qpos(q)
    mujoco.mj_kinematics(m, d)
    dist = pair_distances(m, d, pairs, 0.05)
    close = dist < 0.05
    assert close.any()
    for dt in (1 / 60, 1 / 30, 1.0):
        c = limit.compute_qp_inequalities(conf, dt)
        room = dist[close] - IK_CLEARANCE
        np.testing.assert_allclose(np.sort(c.h), np.sort(np.where(room > 0, 0.85 * room, 0.5 * room)))


def test_retarget_options_for_the_new_stages_are_validated() -> None:
    from robodance.errors import UsageError

    cfg = load_robot("robodancer")
    poses = _hand_through_the_body()
    with pytest.raises(UsageError, match=r"torque_margin must lie in \[0, 1\]"):
        retarget_poses(poses, cfg, torque_margin=1.5)
    with pytest.raises(UsageError, match="verify must be true or false"):
        retarget_poses(poses, cfg, verify=1)
    tight = dataclasses.replace(cfg)  # options come from kwargs only here
    chor = retarget_poses(poses, tight, verify=False)
    assert chor.source["feasibility"] == "not checked"
