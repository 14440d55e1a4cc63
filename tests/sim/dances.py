"""Choreographies built from a robot config (no joint names assumed)."""

from __future__ import annotations

import numpy as np

from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig

FPS = 30.0


def hold(
    robot: RobotConfig, seconds: float = 1.0, fps: float = FPS, pose: np.ndarray | None = None
) -> Choreography:
    """Hold ``pose`` (default home) for ``seconds``."""
    n = round(seconds * fps)
    q = np.tile(robot.home if pose is None else pose, (n, 1))
    return Choreography(robot.name, robot.joint_names, q, fps, source={"test": "hold"})


def min_jerk(q0: np.ndarray, q1: np.ndarray, n: int) -> np.ndarray:
    """(n, J) minimum-jerk path from q0 to q1 (both included)."""
    tau = np.linspace(0.0, 1.0, n)[:, None]
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    return q0 + s * (q1 - q0)


def visit(robot: RobotConfig, pose: np.ndarray, *, move: float = 3.0, stay: float = 0.5,
          fps: float = FPS) -> tuple[Choreography, tuple[float, float]]:  # fmt: skip
    """Home -> ``pose`` (min-jerk, ``move`` s) -> stay -> home. Returns the dance and the
    (start, end) time of the stay."""
    n = round(move * fps)
    k = round(stay * fps)
    go = min_jerk(robot.home, pose, n)
    q = np.vstack([go, np.tile(pose, (k, 1)), go[::-1]])
    return Choreography(robot.name, robot.joint_names, q, fps), (n / fps, (n + k - 1) / fps)


def _contact_free(robot: RobotConfig, pose: np.ndarray) -> bool:
    """No penetration > 1 mm between non-adjacent bodies at ``pose`` (plain mj_forward)."""
    import mujoco

    from robodance.robot.collision import collision_pairs, moving_pairs
    from robodance.robot.model import load_model

    rm = load_model(robot)
    m, d = rm.model, mujoco.MjData(rm.model)
    moving = {frozenset(p) for p in moving_pairs(m, collision_pairs(m), rm.dof_adr)}
    d.qpos[:] = rm.qpos(pose)  # joints the config does not list at the reference pose
    mujoco.mj_forward(m, d)
    for c in d.contact[: d.ncon]:
        if frozenset((int(c.geom1), int(c.geom2))) not in moving:
            continue  # no config joint changes this pair's distance (two fingers of a held gripper)
        w1, w2 = (int(m.body_weldid[m.geom_bodyid[g]]) for g in (c.geom1, c.geom2))
        adjacent = (
            w1 == w2 or m.body_weldid[m.body_parentid[w1]] == w2 or m.body_weldid[m.body_parentid[w2]] == w1
        )
        if not adjacent and c.dist < -1e-3:
            return False
    return True


def sway_direction(robot: RobotConfig, amp: float) -> np.ndarray:
    """(J,) signed amplitude per joint: the side of home a single-joint move of ``amp`` rad
    (less where a limit is nearer) stays contact-free, 0 where neither side is."""
    out = np.zeros(robot.num_joints)
    for j in range(robot.num_joints):
        for sign, room in ((1.0, robot.upper[j] - robot.home[j]), (-1.0, robot.home[j] - robot.lower[j])):
            a = min(amp, room)
            pose = robot.home.copy()
            pose[j] += sign * a
            if a > 0.02 and _contact_free(robot, pose):
                out[j] = sign * a
                break
    return out


def sway(robot: RobotConfig, seconds: float = 2.0, fps: float = FPS, amp: float = 0.2,
         hz: float = 0.5) -> Choreography:  # fmt: skip
    """Every joint swings gently from home to one side and back (the side that stays clear of
    the body), at most ``amp`` rad: small and slow, feasible on every robot."""
    t = np.arange(round(seconds * fps)) / fps
    a = sway_direction(robot, amp)
    q = robot.home + a * (1 - np.cos(2 * np.pi * hz * t))[:, None] / 2
    return Choreography(robot.name, robot.joint_names, q, fps, source={"test": "sway"})
