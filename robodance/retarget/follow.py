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

from typing import Final, Literal

import numpy as np

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import index_of
from robodance.retarget.lifting import body_plane

__all__ = ["FOLLOW", "MOUNTS", "Side", "expressiveness", "follow_mirror", "robot_arm_side", "upright"]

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
