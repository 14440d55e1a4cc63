"""How closely a robot dance reproduces the dancer, as the camera sees it.

The measure is the angle between each of the dancer's bones in the image and the matching robot
bone projected to the same view (:func:`~robodance.retarget.views.forward_keypoints`). Angles are
scale-free, so the dancer's and the robot's proportions and image scales do not matter.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import MIRROR, index_of
from robodance.retarget.lifting import body_plane

__all__ = [
    "EVAL_BONES",
    "bone_angle_errors",
    "bone_angle_errors_3d",
    "limit_proximity",
    "mirror_errors",
    "summarize",
]


#: (name, parent, child) of the bones compared; "arm" bones and the shoulder line always, the
#: head where both sides have it.
EVAL_BONES: Final[tuple[tuple[str, str, str], ...]] = (
    ("r_upper_arm", "r_shoulder", "r_elbow"),
    ("r_forearm", "r_elbow", "r_wrist"),
    ("l_upper_arm", "l_shoulder", "l_elbow"),
    ("l_forearm", "l_elbow", "l_wrist"),
    ("shoulders", "r_shoulder", "l_shoulder"),
    ("head", "neck", "nose"),
)


def bone_angle_errors(
    dancer: PoseSequence,
    robot: PoseSequence,
    *,
    confidence: float = 0.3,
    mirror: bool = False,
    upright: bool = False,
) -> dict[str, F64]:
    """Per bone, the (n,) angles in degrees between dancer and robot bones, frames where both exist.

    Args:
        dancer: The input keypoints (any frame convention).
        robot: The robot's keypoints, same number of frames.
        confidence: Dancer keypoints below this confidence are not compared.
        mirror: The dance was retargeted mirrored: compare with the mirrored dancer.
        upright: A single arm followed the dancer upside down (``arm_mount = "upright"``,
            :func:`robodance.retarget.follow.upright`): compare in the view turned upside down.
    """
    if dancer.num_frames != robot.num_frames:
        raise ValueError(f"frame counts differ: dancer {dancer.num_frames}, robot {robot.num_frames}")
    a = body_plane(dancer, mirror=mirror)
    b = body_plane(robot)
    if upright:
        b[..., 1] = -b[..., 1]
    ca = dancer.confidence[:, MIRROR] if mirror else dancer.confidence
    cb = robot.confidence
    out: dict[str, F64] = {}
    for name, p, c in EVAL_BONES:
        ip, ic = index_of(p), index_of(c)
        ok = (ca[:, ip] >= confidence) & (ca[:, ic] >= confidence) & (cb[:, ip] > 0) & (cb[:, ic] > 0)
        if not ok.any():
            continue
        va = a[ok, ic] - a[ok, ip]
        vb = b[ok, ic] - b[ok, ip]
        cross = va[:, 0] * vb[:, 1] - va[:, 1] * vb[:, 0]
        dot = np.sum(va * vb, axis=-1)
        out[name] = np.degrees(np.abs(np.arctan2(cross, dot)))
    return out


def summarize(errors: dict[str, F64]) -> dict[str, dict[str, float]]:
    """Median, p90 and frame count per bone, plus ``"arms"`` (all four arm bones pooled)."""
    res = {k: {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "n": int(v.size)}
           for k, v in errors.items() if v.size}  # fmt: skip
    arms = [errors[k] for k in ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm") if k in errors]
    if arms:
        allv = np.concatenate(arms)
        res["arms"] = {
            "median": float(np.median(allv)),
            "p90": float(np.percentile(allv, 90)),
            "n": int(allv.size),
        }
    return res


def limit_proximity(positions: F64, lower: F64, upper: F64, within: float) -> F64:
    """(J,) the fraction of frames in which each joint lies within ``within`` rad of a limit.

    Args:
        positions: (T, J) joint angles, rad.
        lower: (J,) lower limits, rad.
        upper: (J,) upper limits, rad.
        within: Distance to a limit that counts as "on the limit", rad.
    """
    q = np.asarray(positions, dtype=np.float64)
    gap = np.minimum(q - lower, upper - q)
    return np.asarray((gap < within).mean(axis=0), dtype=np.float64)


def mirror_errors(positions: F64, mirrored_positions: F64, partner: npt.NDArray[np.int64], sign: F64) -> F64:
    """(T, J) degrees: how far the dance retargeted from the mirrored input is from the mirror
    image of the dance retargeted from the input.

    ``positions`` (T, J) rad came from a pose sequence, ``mirrored_positions`` (T, J) from its
    mirror image; ``partner``/``sign`` are the robot's mirror convention
    (:class:`~robodance.retarget.symmetry.MirrorMap`): the mirror image of ``q`` has
    ``q'[partner[j]] = sign[j]·q[j]``. Column ``j`` of the result compares joint ``j`` of the
    mirror image with ``mirrored_positions``.
    """
    q = np.asarray(positions, dtype=np.float64)
    want = np.empty_like(q)
    want[:, partner] = q * sign
    return np.asarray(np.degrees(np.abs(np.asarray(mirrored_positions) - want)), dtype=np.float64)


def bone_angle_errors_3d(
    dancer: PoseSequence, robot: PoseSequence, *, confidence: float = 0.3
) -> dict[str, F64]:
    """Per arm bone, the (n,) angles in degrees between the dancer's and the robot's 3-D bone
    directions, where both sequences have ``keypoints_3d`` (camera frame) and both ends are seen.

    The image cannot tell a bone's depth sign; this says how often the retargeter's depth prior
    and branch choice got it right, on data whose 3-D truth is known (the procedural corpus, the
    Kinect takes). Empty when either sequence lacks ``keypoints_3d``.
    """
    if dancer.keypoints_3d is None or robot.keypoints_3d is None:
        return {}
    if dancer.num_frames != robot.num_frames:
        raise ValueError(f"frame counts differ: dancer {dancer.num_frames}, robot {robot.num_frames}")
    a, b = dancer.keypoints_3d.astype(np.float64), robot.keypoints_3d.astype(np.float64)
    out: dict[str, F64] = {}
    for name, p, c in EVAL_BONES[:4]:
        ip, ic = index_of(p), index_of(c)
        ok = (dancer.confidence[:, ip] >= confidence) & (dancer.confidence[:, ic] >= confidence)
        ok &= (robot.confidence[:, ip] > 0) & (robot.confidence[:, ic] > 0)
        va, vb = a[ok, ic] - a[ok, ip], b[ok, ic] - b[ok, ip]
        na, nb = np.linalg.norm(va, axis=-1), np.linalg.norm(vb, axis=-1)
        good = (na > 1e-9) & (nb > 1e-9)
        cos = np.sum(va[good] * vb[good], axis=-1) / (na[good] * nb[good])
        out[name] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out
