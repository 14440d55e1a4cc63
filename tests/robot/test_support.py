"""The support plane: the floor the robot stands on, in the model retargeting and checking plan with.

The robot-only model carries a plane at the scene's floor, a collision geom like any other, and a
link's distance to it is measured at the pose as the position servos really hold it under gravity
(:func:`~robodance.robot.collision.sagged`): the IK, the servo tracker and the checker keep every
link the config joints move that far above it, so that a desk arm that follows a dancer's raised
arm down toward its table keeps its gripper off the table although it sags in simulation (or on
the servos)."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.pose.sequence import PoseSequence
from robodance.retarget import retarget_poses
from robodance.robot.choreo import Choreography
from robodance.robot.collision import (
    RETARGET_CLEARANCE,
    SUPPORT,
    collision_pairs,
    moving_pairs,
    pair_distances,
    sagged,
)
from robodance.robot.config import load_robot
from robodance.robot.feasibility import check_feasibility
from robodance.robot.model import RobotModel, load_model
from tests.retarget.trajectories import sideways_arms
from tests.robots import ALL_ROBOTS, ARMS, robot_id

mujoco = pytest.importorskip("mujoco")


def _moved_geoms(rm: RobotModel) -> list[int]:
    """Collision geoms of the bodies a config joint moves."""
    m = rm.model
    moved = {int(m.jnt_bodyid[j]) for j in rm.joint_ids}
    for b in range(1, m.nbody):  # bodies come after their parents
        if int(m.body_parentid[b]) in moved:
            moved.add(b)
    return [
        g
        for g in range(m.ngeom)
        if int(m.geom_bodyid[g]) in moved and (m.geom_contype[g] or m.geom_conaffinity[g])
    ]


def _support_pairs(rm: RobotModel) -> list[tuple[int, int]]:
    m = rm.model
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT)
    return [p for p in moving_pairs(m, collision_pairs(m), rm.dof_adr) if g in p]


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_the_plan_model_has_the_support_plane_and_the_scene_its_floor(toml: str) -> None:
    cfg = load_robot(toml)
    rm = load_model(cfg)
    m = rm.model
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT)
    assert g >= 0 and int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)
    assert rm.floor == 0.0 and float(m.geom_pos[g, 2]) == 0.0
    # It counts in the one definition of a collision, against links a config joint moves.
    with_plane = {b if a == g else a for a, b in _support_pairs(rm)}
    assert with_plane and with_plane <= set(_moved_geoms(rm))
    # The scene the simulation steps has the real floor and no plane of ours; nor has the MJCF as it is.
    for other in (load_model(cfg, scene=True), load_model(cfg, support=False)):
        assert mujoco.mj_name2id(other.model, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT) < 0
        assert other.model.nq == m.nq


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_the_sagged_pose_is_how_the_simulation_holds_it(toml: str) -> None:
    """Held for 1 s at random poses (clear of any contact) on the MJCF's position servos, no
    collision geom a config joint moves comes nearer the floor than at :func:`sagged`'s pose (to
    5 mm: measured 0.1 mm on the arms and the built-ins, 3.2 mm on the G1, cause not found),
    however far it sank."""
    from robodance.backends.sim import SimBackend

    cfg = load_robot(toml)
    rng = np.random.default_rng(7)
    held, sank = 0, 0.0
    with SimBackend(cfg) as be:
        m, d = be.model, be.data
        floor = next(g for g in range(m.ngeom) if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE))
        geoms = _moved_geoms(be.robot_model)
        ref = mujoco.MjData(m)
        for _ in range(30):
            q = cfg.lower + (cfg.upper - cfg.lower) * rng.uniform(0.15, 0.85, cfg.num_joints)
            be.reset(q)
            be.arm(q)
            be.advance(1.0)
            if any(int(c.geom1) in geoms or int(c.geom2) in geoms for c in d.contact[: d.ncon]):
                continue  # leaning on something: not sag
            ref.qpos[:] = d.qpos
            ref.qpos[be.robot_model.qpos_adr] = q
            mujoco.mj_kinematics(m, ref)
            commanded = np.array([mujoco.mj_geomDistance(m, ref, floor, g, 5.0, None) for g in geoms])
            real = np.array([mujoco.mj_geomDistance(m, d, floor, g, 5.0, None) for g in geoms])
            low = sagged(m, ref)
            predicted = np.array([mujoco.mj_geomDistance(m, low, floor, g, 5.0, None) for g in geoms])
            # Never nearer the floor than predicted (friction loss, taken at its worst, may leave
            # the servo short of where gravity would take it: then it is further).
            assert float((predicted - real).max()) <= 5e-3, (predicted - real).max()
            sank = max(sank, float((commanded - real).max()))
            held += 1
    assert held >= 10
    if toml in ARMS:
        assert sank > 5e-3  # the arms sink, so the comparison means something


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_the_sag_moves_no_geom_further_than_its_bound(toml: str) -> None:
    """:func:`pair_distances` skips the sagged pose for a support pair beyond distmax by more than
    the sag can move its geoms: the bound must hold at any pose, and the distances must be the same
    as with the sagged pose always computed."""
    from robodance.robot import collision

    cfg = load_robot(toml)
    rm = load_model(cfg)
    m = rm.model
    d = mujoco.MjData(m)
    reach = collision._sag_of(m).reach
    pairs = _support_pairs(rm)
    rng = np.random.default_rng(3)
    for _ in range(40):
        d.qpos[:] = rm.qpos(cfg.lower + (cfg.upper - cfg.lower) * rng.uniform(0, 1, cfg.num_joints))
        mujoco.mj_kinematics(m, d)
        before = d.geom_xpos.copy()
        low = sagged(m, d)
        moved = np.linalg.norm(low.geom_xpos - before, axis=1)
        assert np.all(moved <= reach + 1e-12), (moved - reach).max()
        for distmax in (0.02, 0.1, 0.5):
            got = pair_distances(m, d, pairs, distmax)
            want = [
                min(
                    mujoco.mj_geomDistance(m, d, a, b, distmax, None),
                    mujoco.mj_geomDistance(m, low, a, b, distmax, None),
                )
                for a, b in pairs
            ]
            assert got.tolist() == want


def _raised_arms(fps: float = 30.0, seconds: float = 8.0) -> PoseSequence:
    """A dancer facing the camera who raises both straight arms from hanging, out to the side and
    up overhead, and back (a desk arm following it upside down reaches down to its table)."""
    angle = (0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, int(fps * seconds)))) * 0.95 * np.pi
    return sideways_arms({"r": angle, "l": angle}, fps)


def _clearance_over(rm: RobotModel, positions: np.ndarray) -> tuple[float, float]:
    """Over the frames, the least distance (m) of a link to the support plane as the servos hold
    it (what the planner keeps) and as the joint angles put it (the commanded pose)."""
    m = rm.model
    d = mujoco.MjData(m)
    pairs = _support_pairs(rm)
    held, commanded = np.inf, np.inf
    for q in positions:
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        held = min(held, float(pair_distances(m, d, pairs, 1.0).min()))
        commanded = min(commanded, min(mujoco.mj_geomDistance(m, d, a, b, 1.0, None) for a, b in pairs))
    return held, commanded


@pytest.mark.parametrize("toml", ARMS, ids=robot_id)
def test_an_arm_reaching_down_keeps_above_the_support_plane(toml: str) -> None:
    """Following a dancer's raised arm upside down, a desk arm reaches toward its table: it stops
    at the table as its servos hold it (sagged), plus the retargeter's clearance, at every frame;
    the checker finds no collision, and it does reach down (it is not just held high). Planned on
    the MJCF without the support plane, the same dance goes into the table, and the checker says so."""
    cfg = load_robot(toml)
    rm = load_model(cfg)
    poses = _raised_arms()
    chor = retarget_poses(poses, cfg, model=rm, verify=False)
    held, commanded = _clearance_over(rm, chor.positions)
    assert RETARGET_CLEARANCE <= held < 0.04 and held <= commanded, (held, commanded)
    # Limits and collisions (the table among them); the torque of this sweep is another matter
    # (the WX250s's doubled shoulder goes up to 18 % over, with or without the plane).
    assert check_feasibility(chor, cfg, checks=("limits", "speed", "accel", "collision")).ok
    bare = retarget_poses(poses, cfg, model=load_model(cfg, support=False), verify=False)
    assert _clearance_over(rm, bare.positions)[1] < 0.0  # into the table
    report = check_feasibility(Choreography(cfg.name, cfg.joint_names, bare.positions, bare.fps), cfg)
    assert any(v.kind == "collision" and SUPPORT in v.where for v in report.violations)
