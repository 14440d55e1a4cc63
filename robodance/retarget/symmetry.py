"""Left-right symmetry: a robot's mirror convention, derived from its kinematics, and mirrored dances.

A robot is mirror-symmetric when reflecting it through its sagittal plane (the x-z plane of the
robot frame: ``y -> -y``) maps it onto itself. Then every joint ``j`` has a *partner* ``p(j)``
(itself for a joint on the plane, such as a neck pan) and a sign ``s_j`` such that the pose
``q'`` with ``q'_{p(j)} = s_j·q_j`` is the mirror image of ``q``. The sign follows from the axes:
a reflection ``M`` turns a rotation by θ about ``a`` into a rotation by −θ about ``M·a`` (an axis
is a pseudovector), so a hinge whose partner's axis is ``+M·a`` has ``s = −1`` and one whose
partner's axis is ``−M·a`` has ``s = +1`` (for a slide joint it is the other way round).

:func:`mirror_map` derives ``p`` and ``s`` from the MJCF (joint anchors and axes at the zero pose)
and then *verifies* it: at a few pseudorandom poses every keypoint site of ``q'`` must be the
reflection of its mirrored keypoint's site in ``q``. No joint names are used, so it holds for
robodancer ("same sign = same motion") and marionette (NAO-style: abduction + left, − right)
alike, and it says ``None`` for a robot that is not symmetric.

:func:`mirror_poses` is the dancer's side of the same operation: keypoints swapped with
:data:`~robodance.pose.skeleton.MIRROR` and ``x`` flipped. :func:`symmetrize_poses` makes a dancer
whose two sides are mirror images of each other (up to independent detector noise), to measure
whether the retargeter treats both arms alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Final

import numpy as np

from robodance._types import F64, I64
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES, MIRROR
from robodance.robot.model import RobotModel

__all__ = ["MirrorMap", "mirror_map", "mirror_poses", "symmetrize_poses"]


#: The reflection through the robot's sagittal plane.
_M: Final[F64] = np.diag([1.0, -1.0, 1.0])
#: Tolerances of the derivation: anchors (m), axes (unit vectors), verified sites (m).
_ANCHOR_TOL: Final[float] = 1e-4
_AXIS_TOL: Final[float] = 1e-4
_SITE_TOL: Final[float] = 1e-5


@dataclass(frozen=True)
class MirrorMap:
    """A robot's mirror convention: ``mirror(q)[partner[j]] = sign[j] · q[j]``.

    Attributes:
        partner: (J,) int64, the config index of each joint's mirror partner (an involution).
        sign: (J,) float64, ±1.
    """

    partner: I64
    sign: F64

    def apply(self, positions: F64) -> F64:
        """(..., J) joint angles -> the (..., J) angles of the mirror-image pose."""
        q = np.asarray(positions, dtype=np.float64)
        out = np.empty_like(q)
        out[..., self.partner] = q * self.sign
        return out

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """``(j, partner[j])`` for every joint with another joint as partner, ``j < partner[j]``."""
        return [(j, int(p)) for j, p in enumerate(self.partner) if j < p]


def _axes(rm: RobotModel, positions: F64) -> tuple[F64, F64, F64]:
    """(J, 3) world anchors, (J, 3) world axes and (S, 3) keypoint sites at ``positions``."""
    import mujoco

    m = rm.model
    d = mujoco.MjData(m)
    d.qpos[:] = rm.qpos(positions)
    mujoco.mj_kinematics(m, d)
    return (np.array(d.xanchor[rm.joint_ids]), np.array(d.xaxis[rm.joint_ids]), np.array(d.site_xpos))


def mirror_map(rm: RobotModel, *, checks: int = 4) -> MirrorMap | None:
    """The robot's mirror convention, or ``None`` when the robot is not mirror-symmetric.

    Args:
        rm: The robot model.
        checks: Pseudorandom poses (inside the config limits) at which the map is verified by
            forward kinematics of the keypoint sites.
    """
    import mujoco

    cfg = rm.config
    n = cfg.num_joints
    anchor, axis, _ = _axes(rm, np.zeros(n))
    partner = np.full(n, -1, dtype=np.int64)
    sign = np.zeros(n)
    slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
    for j in range(n):
        ma, mx = _M @ anchor[j], _M @ axis[j]
        for k in range(n):
            if np.linalg.norm(anchor[k] - ma) > _ANCHOR_TOL:
                continue
            same, opposite = np.linalg.norm(axis[k] - mx), np.linalg.norm(axis[k] + mx)
            if min(same, opposite) > _AXIS_TOL:
                continue
            s = -1.0 if same <= opposite else 1.0
            if int(rm.model.jnt_type[rm.joint_ids[j]]) == slide:
                s = -s
            partner[j], sign[j] = k, s
            break
        if partner[j] < 0:
            return None
    if not np.array_equal(partner[partner], np.arange(n)) or not np.array_equal(sign[partner], sign):
        return None
    mm = MirrorMap(partner, sign)
    # Verify on the keypoint sites: q' = mirror(q) must put each keypoint where the reflection of
    # its mirrored keypoint is in q.
    pairs = [(rm.sites[k], rm.sites[KEYPOINT_NAMES[int(MIRROR[i])]]) for i, k in enumerate(KEYPOINT_NAMES)
             if k in rm.sites and KEYPOINT_NAMES[int(MIRROR[i])] in rm.sites]  # fmt: skip
    if not pairs:
        return None
    rng = np.random.default_rng(0)
    for _ in range(checks):
        q = rng.uniform(cfg.lower, cfg.upper)
        _, _, sites = _axes(rm, q)
        _, _, mirrored = _axes(rm, mm.apply(q))
        for a, b in pairs:
            if np.linalg.norm(mirrored[a] - _M @ sites[b]) > _SITE_TOL:
                return None
    return mm


def mirror_poses(poses: PoseSequence) -> PoseSequence:
    """The dancer's mirror image: left and right keypoints swapped, ``x`` flipped.

    Pixel frames flip about the image's vertical centre line (``x -> width − x``), normalised
    frames about ``x = 0``; ``keypoints_3d`` (camera frame) flip ``x`` too. Labels and metadata
    are kept; ``metadata["mirrored"]`` says it was mirrored.
    """
    kp = poses.keypoints[:, MIRROR].copy()
    if poses.frame == "pixels":
        assert poses.image_size is not None  # the contract: pixel frames carry their image size
        kp[..., 0] = poses.image_size[0] - kp[..., 0]
    else:
        kp[..., 0] = -kp[..., 0]
    k3 = None
    if poses.keypoints_3d is not None:
        k3 = poses.keypoints_3d[:, MIRROR].copy()
        k3[..., 0] = -k3[..., 0]
    return dataclasses.replace(poses, keypoints=kp, keypoints_3d=k3,
                               metadata={**poses.metadata, "mirrored": True})  # fmt: skip


def symmetrize_poses(
    poses: PoseSequence, *, keep: str = "r", noise: float = 0.0, seed: int = 0
) -> PoseSequence:
    """A dancer whose ``1 − keep`` side is the mirror image of its ``keep`` side, frame by frame.

    The kept side's keypoints are reflected onto the other side (with their confidences) about
    one vertical line, ``x = `` the median of the neck's ``x`` where it is seen, and the midline
    points (nose, neck) are put on the line. One fixed line, so that the reflection commutes with
    everything the retargeter does to keypoints over time (filtering included): the bone vectors
    of the two sides are mirror images, and so is every retargeted pose, exactly, at no noise. ``noise`` adds independent Gaussian noise (input units, e.g. px)
    to the reflected side's coordinates, so that the two arms differ as a detector would make
    them differ; a retargeter that treats both arms alike then gives mirror-image joint angles up
    to that noise. ``keypoints_3d`` are dropped (they would no longer match).
    """
    if keep not in ("l", "r"):
        raise ValueError(f"keep must be 'l' or 'r', got {keep!r}")
    kp = poses.keypoints.astype(np.float64).copy()
    neck = KEYPOINT_NAMES.index("neck")
    seen = kp[:, neck, 2] > 0
    centre = float(np.median(kp[seen, neck, 0])) if seen.any() else float(np.median(kp[..., 0]))
    rng = np.random.default_rng(seed)
    for i, name in enumerate(KEYPOINT_NAMES):
        j = int(MIRROR[i])
        if j == i:
            kp[:, i, 0] = centre
        elif name.startswith(f"{'l' if keep == 'r' else 'r'}_"):
            src = poses.keypoints[:, j].astype(np.float64)
            kp[:, i, 0] = 2.0 * centre - src[:, 0]
            kp[:, i, 1] = src[:, 1]
            kp[:, i, 2] = src[:, 2]
            if noise > 0:
                kp[:, i, :2] += rng.normal(0.0, noise, size=(kp.shape[0], 2))
    return dataclasses.replace(poses, keypoints=kp.astype(np.float32), keypoints_3d=None,
                               metadata={**poses.metadata, "symmetrized": keep})  # fmt: skip
