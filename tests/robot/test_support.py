"""The support plane: what a robot stands on, raised by how far its links sag under gravity.

The robot-only model that retargeting and checking plan with carries a plane at the scene's floor
plus :func:`~robodance.robot.model.gravity_sag`, a collision geom like any other: the IK, the servo
tracker and the checker keep every link the config joints move above it, so that a desk arm that
follows a dancer's raised arm down toward its table still keeps its gripper off the table when it
sags in simulation (or on the servos)."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.pose.sequence import PoseSequence
from robodance.retarget import retarget_poses
from robodance.robot.choreo import Choreography
from robodance.robot.collision import RETARGET_CLEARANCE, SUPPORT, collision_pairs, moving_pairs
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


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_the_plan_model_has_the_support_plane_and_the_scene_its_floor(toml: str) -> None:
    cfg = load_robot(toml)
    rm = load_model(cfg)
    m = rm.model
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT)
    assert g >= 0 and int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)
    assert rm.floor == 0.0 and rm.sag > 0.0
    assert float(m.geom_pos[g, 2]) == pytest.approx(rm.floor + rm.sag)
    # It counts in the one definition of a collision, against every link a config joint moves.
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
    with_plane = {b for a, b in pairs if a == g} | {a for a, b in pairs if b == g}
    assert with_plane and with_plane <= set(_moved_geoms(rm))
    # The scene the simulation steps has the real floor and no raised plane; nor has the MJCF as it is.
    for other in (load_model(cfg, scene=True), load_model(cfg, support=False)):
        assert mujoco.mj_name2id(other.model, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT) < 0
        assert other.model.nq == m.nq and other.sag == 0.0


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_gravity_sag_bounds_the_sag_in_simulation(toml: str) -> None:
    """Held for 1 s at random poses (clear of any contact) on the MJCF's position servos, no
    collision geom a config joint moves sinks further below its commanded place than the sag."""
    from robodance.backends.sim import SimBackend

    cfg = load_robot(toml)
    sag = load_model(cfg).sag
    rng = np.random.default_rng(7)
    worst, held = 0.0, 0
    with SimBackend(cfg) as be:
        m, d = be.model, be.data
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
            low = np.array([_lowest(m, d, k) for k in geoms])
            want = np.array([_lowest(m, ref, k) for k in geoms])
            worst = max(worst, float((want - low).max()))
            held += 1
    assert held >= 10
    assert worst <= sag, (worst, sag)


def _lowest(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> float:
    """Height of geom ``g``'s lowest point (its distance to a horizontal plane through the origin)."""
    pos, rot, size = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
    kind = int(m.geom_type[g])
    if kind == int(mujoco.mjtGeom.mjGEOM_SPHERE):
        return float(pos[2] - size[0])
    if kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
        return float(pos[2] - abs(rot[2, 2]) * size[1] - size[0])
    if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
        return float(pos[2] - np.abs(rot[2]) @ size)
    return float(pos[2] - m.geom_rbound[g])


def _raised_arms(fps: float = 30.0, seconds: float = 8.0) -> PoseSequence:
    """A dancer facing the camera who raises both straight arms from hanging, out to the side and
    up overhead, and back (a desk arm following it upside down reaches down to its table)."""
    angle = (0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, int(fps * seconds)))) * 0.95 * np.pi
    return sideways_arms({"r": angle, "l": angle}, fps)


def _lowest_over(rm: RobotModel, positions: np.ndarray) -> float:
    """Lowest point over the frames of any geom that counts against the support plane (those a
    config joint can lower: not a base turning on the spot), m above the floor."""
    m = rm.model
    d = mujoco.MjData(m)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT)
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
    geoms = [b if a == g else a for a, b in pairs if g in (a, b)]
    low = np.inf
    for q in positions:
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        low = min(low, min(_lowest(m, d, g) for g in geoms))
    return float(low - (rm.floor or 0.0))


@pytest.mark.parametrize("toml", ARMS, ids=robot_id)
def test_an_arm_reaching_down_keeps_above_the_support_plane(toml: str) -> None:
    """Following a dancer's raised arm upside down, a desk arm reaches toward its table: it stops
    at the support plane (the floor plus its sag, plus the retargeter's clearance) at every frame,
    the checker finds no collision, and it does reach down (it is not just held high). Planned on the
    MJCF without the support plane, the same dance goes into the table, and the checker says so."""
    cfg = load_robot(toml)
    rm = load_model(cfg)
    poses = _raised_arms()
    chor = retarget_poses(poses, cfg, model=rm, verify=False)
    low = _lowest_over(rm, chor.positions)
    assert rm.sag + RETARGET_CLEARANCE <= low < rm.sag + 0.05, (low, rm.sag)
    # Limits and collisions (the table among them); the torque of this fast sweep is another
    # matter (the WX250s's doubled shoulder goes up to 5 % over, with or without the plane).
    assert check_feasibility(chor, cfg, checks=("limits", "speed", "accel", "collision")).ok
    bare = retarget_poses(poses, cfg, model=load_model(cfg, support=False), verify=False)
    assert _lowest_over(rm, bare.positions) < 0.0  # into the table
    report = check_feasibility(Choreography(cfg.name, cfg.joint_names, bare.positions, bare.fps), cfg)
    assert any(v.kind == "collision" and SUPPORT in v.where for v in report.violations)
