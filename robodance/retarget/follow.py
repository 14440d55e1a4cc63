"""Arm mode: which of the dancer's arms a single robot arm follows.

A robot arm on a base (no humanoid torso) maps one chain of keypoints, shoulder → elbow → wrist,
under one side's names (``r_shoulder``, ``r_elbow``, ``r_wrist``, or the ``l_`` ones). The
``follow`` retarget option says which of the dancer's arms it follows:

* ``"mapped"`` (the default): each robot keypoint follows the dancer's keypoint of the same name
  (a humanoid's two arms, an arm named ``r_`` follows the dancer's right arm);
* ``"right_arm"`` / ``"left_arm"``: that arm of the dancer. An arm named for the other side
  follows it as its mirror image (the dancer seen in a mirror, :func:`body_plane` with
  ``mirror``), since a single arm has no left or right of its own;
* ``"auto"``: the more expressive arm, the one whose upper arm and forearm turn more in the image
  over the dance (:func:`expressiveness`).

The mapping itself is the retargeter's: the robot's upper-arm link (shoulder → elbow keypoint)
is turned along the dancer's upper-arm direction by whatever joints move it (on a desk arm the
base yaw and the shoulder), its forearm link (elbow → wrist keypoint) along the dancer's forearm
(the elbow, and a forearm roll where the arm has one); joints that move no keypoint (wrist pitch
and roll past the wrist keypoint, a gripper) stay at home. ``docs/robots.md`` has the picture.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Final, Literal

import numpy as np

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import MIRROR, index_of
from robodance.retarget.lifting import body_plane

if TYPE_CHECKING:
    from robodance.robot.model import RobotModel

__all__ = [
    "FOLLOW",
    "MOUNTS",
    "Side",
    "best_reachable",
    "expressiveness",
    "follow_mirror",
    "robot_arm_side",
    "upright",
]

#: Values of the ``follow`` retarget option.
FOLLOW: Final[tuple[str, ...]] = ("mapped", "right_arm", "left_arm", "auto")
#: Values of the ``arm_mount`` retarget option.
MOUNTS: Final[tuple[str, ...]] = ("hanging", "upright")

Side = Literal["r", "l"]


def robot_arm_side(keypoints: set[str]) -> Side | None:
    """The side whose names a single arm's keypoints use, or None for a robot with two arms (or
    with no complete arm)."""
    right = {"r_shoulder", "r_elbow"} <= keypoints
    left = {"l_shoulder", "l_elbow"} <= keypoints
    if right == left:
        return None
    return "r" if right else "l"


def expressiveness(poses: PoseSequence, side: Side, *, confidence: float) -> float:
    """How much the dancer's ``side`` arm moves: the mean over frames of how far its upper arm and
    forearm turn in the image from one frame to the next (rad per frame), where both ends of a
    bone are seen in both frames."""
    yz = body_plane(poses)
    conf = poses.confidence
    total, count = 0.0, 0
    for parent, child in (("shoulder", "elbow"), ("elbow", "wrist")):
        ip, ic = index_of(f"{side}_{parent}"), index_of(f"{side}_{child}")
        v = yz[:, ic] - yz[:, ip]
        seen = (conf[:, ip] >= confidence) & (conf[:, ic] >= confidence) & (np.linalg.norm(v, axis=1) > 0)
        angle: F64 = np.arctan2(v[:, 1], v[:, 0])
        both = seen[1:] & seen[:-1]
        if both.any():
            turn = np.abs(np.angle(np.exp(1j * (angle[1:] - angle[:-1]))))
            total += float(turn[both].sum())
            count += int(both.sum())
    return total / count if count else 0.0


def follow_mirror(follow: str, keypoints: set[str], poses: PoseSequence, *, confidence: float,
                  where: str) -> tuple[bool, str | None]:  # fmt: skip
    """Whether the dancer must be mirrored for a robot arm to follow the arm ``follow`` asks for,
    and which arm that is (``"right_arm"``/``"left_arm"``; None for ``"mapped"``).

    Raises:
        ConfigError: ``follow`` names an arm but the robot does not have exactly one arm.
    """
    if follow == "mapped":
        return False, None
    side = robot_arm_side(keypoints)
    if side is None:
        raise ConfigError(
            f"{where}: follow = {follow!r} is for a robot with one arm (keypoints of one side's shoulder and "
            f"elbow); this one maps {'both arms' if {'l_shoulder', 'r_shoulder'} <= keypoints else 'no arm'}: "
            'use follow = "mapped"'
        )
    if follow == "auto":
        r = expressiveness(poses, "r", confidence=confidence)
        lft = expressiveness(poses, "l", confidence=confidence)
        dancer: Side = side if abs(r - lft) <= 1e-12 else ("r" if r > lft else "l")
    else:
        dancer = "r" if follow == "right_arm" else "l"
    return dancer != side, "right_arm" if dancer == "r" else "left_arm"


def upright(mount: str, keypoints: set[str], *, where: str) -> bool:
    """Whether a single arm follows the dancer's arm turned upside down (``arm_mount = "upright"``).

    A dancer's arm hangs from the shoulder; a desk arm stands up from its base. Upright, the arm
    follows every direction of the dancer's arm with its vertical part reversed: the dancer's arm
    hanging at the side is the arm standing straight up, an arm held out sideways or to the front
    stays so, and a raised arm reaches down toward the table (as far as the arm's range lets it).
    The accuracy metric compares in the same view (:func:`~robodance.retarget.metrics.bone_angle_errors`
    with ``upright``). ``"hanging"`` follows the directions as they are (an arm mounted from
    above, or a humanoid).

    Raises:
        ConfigError: ``"upright"`` on a robot that has not exactly one arm.
    """
    if mount == "hanging":
        return False
    if robot_arm_side(keypoints) is None:
        raise ConfigError(f'{where}: arm_mount = "upright" is for a robot with one arm; use "hanging"')
    return True


def best_reachable(dancer: PoseSequence, rm: RobotModel, *, mirror: bool, upright: bool,
                   step: float = math.radians(4.0), confidence: float = 0.3, clear: bool = True) -> dict[str, F64]:  # fmt: skip
    """What a single arm could reach at best: per frame, the upper-arm and forearm errors (deg,
    as :func:`~robodance.retarget.metrics.bone_angle_errors` measures them) of the arm's pose
    that matches the dancer best, searched over a grid of every joint that moves its keypoints.

    The grid (``step`` rad) spans the config limits of those joints; with ``clear`` a pose counts
    only where every collision pair, the support plane's among them, is apart (as the servos hold
    it: slow, some ms a pose); without, every pose counts (a looser bound). The pose chosen per frame
    minimizes the sum of the two bones' angles. This is a bound on any retargeter (up to the
    grid's resolution): an arm whose joints cannot turn its links along the dancer's bones (a
    one-way elbow, a base yaw of less than a half turn) misses them by at least this much.

    Args:
        dancer: The dancer's keypoints.
        rm: A single arm's model (its keypoints of one side, :func:`robot_arm_side`).
        mirror: Compare with the mirrored dancer (as retargeted: ``source["mirrored"]``).
        upright: Compare in the view turned upside down (``source["upright"]``).
        step: Grid step, rad.
        confidence: Dancer keypoints below this confidence are not compared.
        clear: Count only poses clear of collisions.

    Returns:
        ``{"<side>_upper_arm": (n,), "<side>_forearm": (n,)}`` over the frames where the dancer's
        bone is seen.
    """
    import itertools

    import mujoco

    from robodance.robot.collision import PairSet, collision_pairs, moving_pairs, pair_distances

    side = robot_arm_side(set(rm.sites))
    if side is None:
        raise ConfigError(f"{rm.config.path or rm.config.name}: best_reachable is for a robot with one arm")
    cfg, m = rm.config, rm.model
    d = mujoco.MjData(m)
    names = [f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist"]
    sites = [rm.sites[n] for n in names if n in rm.sites]
    d.qpos[:] = rm.qpos(cfg.home)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jac = np.zeros((3, m.nv))
    moves = np.zeros(cfg.num_joints, dtype=bool)
    for s in sites:
        mujoco.mj_jacSite(m, d, jac, None, s)
        moves |= np.abs(jac[:, rm.dof_adr]).max(axis=0) > 1e-9
    axes = [np.arange(cfg.lower[j], cfg.upper[j] + 1e-9, step) if moves[j] else np.array([cfg.home[j]])
            for j in range(cfg.num_joints)]  # fmt: skip
    pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
    near = PairSet(m, pairs)
    dirs: list[F64] = []
    for q in itertools.product(*axes):
        d.qpos[:] = rm.qpos(np.array(q))
        mujoco.mj_kinematics(m, d)
        close = near.near(d, 0.0) if clear else []
        if close and float(pair_distances(m, d, close, 0.0).min()) < 0.0:
            continue
        p = d.site_xpos[sites][:, 1:].copy()  # the front view's (y, z)
        if upright:
            p[:, 1] = -p[:, 1]
        dirs.append(np.arctan2(*(p[1:] - p[:-1])[:, ::-1].T))
    reach = np.array(dirs)  # (P, bones) image angles of the robot's bones
    yz = body_plane(dancer, mirror=mirror)
    conf = dancer.confidence[:, MIRROR] if mirror else dancer.confidence
    ids = [index_of(n) for n in names[: len(sites)]]
    seen = np.all(conf[:, ids] >= confidence, axis=1)
    want = np.arctan2(*(yz[:, ids[1:]] - yz[:, ids[:-1]])[..., ::-1].transpose(2, 0, 1))  # (T, bones)
    out = np.zeros((dancer.num_frames, len(ids) - 1))
    for t in np.flatnonzero(seen):
        err = np.abs(np.angle(np.exp(1j * (reach - want[t]))))
        out[t] = err[int(np.argmin(err.sum(axis=1)))]
    bones = [f"{side}_upper_arm", f"{side}_forearm"][: len(ids) - 1]
    return {b: np.degrees(out[seen, k]) for k, b in enumerate(bones)}
