"""From 2-D keypoints to 3-D bone directions: gate, fill, filter, calibrate, lift.

The image carries no depth, so each bone's 3-D direction is recovered from its foreshortening
(Taylor, "Reconstruction of articulated objects from point correspondences in a single
uncalibrated image", CVIU 2000): a bone of true length ℓ whose image is the 2-D vector ``p`` has
``|depth| = sqrt(ℓ² − |p|²)``. The dancer's bone lengths are *self-calibrated* from the sequence
(the 98th percentile of each bone's image length, pooled over both sides: every bone lies almost
parallel to the image at least now and then), so no camera intrinsics or body height are needed.
The sign of the depth is a prior: "in front" (toward the camera), right for most dance. Where the
input has 3-D points (``keypoints_3d``: every BVH import, the corpus), they give each bone's lean
out of the image instead (:func:`with_3d_depth`); the image direction still comes from the 2-D.

Coordinates: the **body plane** of the robot is its frontal y-z plane. A dancer facing the camera
and a robot facing the camera agree when image right is the robot's +y (its left) and image up is
+z. So pixel frames map ``(u, v) -> (y, z) = (u, -v)`` and normalised frames (y already up) map
``(x, y) -> (y, z) = (x, y)``. Depth ``x`` points from the body toward the camera.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from typing import Final

import numpy as np

from robodance._types import F64, I64, Bool
from robodance.errors import FormatError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES, MIRROR, index_of
from robodance.retarget.filters import fill_gaps, one_euro, one_euro_zero_phase

__all__ = [
    "BONES",
    "DEPTH_SOURCES",
    "Bone",
    "LiftedPoses",
    "body_plane",
    "bone_directions",
    "calibrate_lengths",
    "depth_from_3d",
    "lift",
    "prepare_keypoints",
    "with_3d_depth",
]

#: Where the depth of each bone comes from (the ``depth`` retarget option): ``auto`` uses the
#: input's 3-D points where it has them and :data:`AUTO_WITHOUT_3D` for 2-D-only input; ``3d``
#: insists on 3-D points; ``lifter`` lifts the 2-D with the learned lifter
#: (:mod:`robodance.retarget.lifter`) even when 3-D points are there; ``prior`` ignores both
#: ("in front" foreshortening only).
DEPTH_SOURCES: Final[tuple[str, ...]] = ("auto", "3d", "lifter", "prior")
#: What ``auto`` uses without 3-D points: the lifter only where it beats the prior on real dance
#: (the Kinect takes from 2-D only, ``bench/bench_depth.py --lifter``); see docs/retargeting.md §3b.
AUTO_WITHOUT_3D: Final[str] = "prior"
#: A bone whose image is shorter than this fraction of its length points almost at the camera:
#: its in-plane direction is noise, so the whole direction is taken from the 3-D points.
_SHORT_IN_IMAGE: Final[float] = 0.15

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Bone:
    """A retargeted bone: from keypoint ``parent`` to keypoint ``child``.

    ``group`` pools the length calibration (left and right upper arms share one length).
    """

    name: str
    parent: str
    child: str
    group: str


#: The bones robodance retargets, in solve order (parents before children).
BONES: Final[tuple[Bone, ...]] = (
    Bone("r_upper_arm", "r_shoulder", "r_elbow", "upper_arm"),
    Bone("r_forearm", "r_elbow", "r_wrist", "forearm"),
    Bone("l_upper_arm", "l_shoulder", "l_elbow", "upper_arm"),
    Bone("l_forearm", "l_elbow", "l_wrist", "forearm"),
    Bone("head", "neck", "nose", "head"),
)

#: Fallback dancer bone lengths as fractions of the shoulder width (Drillis & Contini 1966:
#: shoulder width ≈ 0.259 H, upper arm 0.186 H, forearm 0.146 H; neck to nose ≈ 0.13 H), used when
#: a bone is seen in too few frames to calibrate.
_FALLBACK_RATIO: Final[dict[str, float]] = {"upper_arm": 0.72, "forearm": 0.56, "head": 0.5}
#: Calibration needs at least this many frames with the bone visible.
_MIN_CALIBRATION_FRAMES: Final[int] = 10
_ARM_KEYPOINTS: Final[tuple[str, ...]] = ("shoulder", "elbow", "wrist")


def body_plane(poses: PoseSequence, *, mirror: bool = False) -> F64:
    """(T, 18, 2) keypoints in the robot's body plane ``(y, z)``, in the sequence's own units.

    ``mirror`` swaps the dancer's left and right (the robot then moves like the dancer's mirror
    image, as a class follows a teacher who faces it).
    """
    xy = poses.xy.astype(np.float64)
    yz = np.empty_like(xy)
    if poses.frame == "pixels":
        yz[..., 0], yz[..., 1] = xy[..., 0], -xy[..., 1]
    else:
        yz[..., 0], yz[..., 1] = xy[..., 0], xy[..., 1]
    if mirror:
        yz = yz[:, MIRROR]
        yz[..., 0] = -yz[..., 0]
    return yz


def _with_neck(yz: F64, good: Bool) -> Bool:
    """Where the neck is missing but both shoulders are seen, put it between them (in place).

    OpenPose's COCO neck *is* the shoulder midpoint; other sources (BVH, BODY_25 conversions) may
    lack it. Returns the updated (T, 18) mask.
    """
    n, rs, ls = index_of("neck"), index_of("r_shoulder"), index_of("l_shoulder")
    fill = ~good[:, n] & good[:, rs] & good[:, ls]
    if fill.any():
        yz[fill, n] = 0.5 * (yz[fill, rs] + yz[fill, ls])
        good = good.copy()
        good[fill, n] = True
    return good


def prepare_keypoints(
    poses: PoseSequence,
    *,
    confidence: float,
    max_gap: int,
    min_cutoff: float,
    beta: float,
    d_cutoff: float,
    zero_phase: bool,
    mirror: bool = False,
) -> tuple[F64, Bool, Bool, float]:
    """Gate, fill and filter the keypoints.

    Returns:
        ``(points, good, usable, scale)``: (T, 18, 2) float64 body-plane points, (T, 18) bool
        which points were seen with confidence ≥ ``confidence`` (or, for the neck, placed between
        two seen shoulders), (18,) bool whether a keypoint was ever seen, and the scale used to make the
        filter unit-free (the median shoulder width, in input units). ``beta`` is applied to
        speeds in shoulder widths per second.
    """
    yz = body_plane(poses, mirror=mirror)
    conf = poses.confidence.astype(np.float64)
    if mirror:
        conf = conf[:, MIRROR]
    good = _with_neck(yz, conf >= confidence)  # (T, 18)
    t_count = yz.shape[0]
    flat = yz.reshape(t_count, -1)
    valid = np.repeat(good, 2, axis=1)
    filled, usable2 = fill_gaps(flat, valid, max_gap)
    usable: Bool = (
        np.asarray(usable2[:, ::2].all(axis=0)) if t_count else np.zeros(len(KEYPOINT_NAMES), dtype=bool)
    )
    rs, ls = index_of("r_shoulder"), index_of("l_shoulder")
    both = good[:, rs] & good[:, ls]
    if both.any():
        scale = float(np.median(np.linalg.norm(yz[both, rs] - yz[both, ls], axis=-1)))
    else:
        scale = float(np.ptp(filled[:, usable2[0]])) if usable2[0].any() else 1.0
    scale = scale if scale > 1e-9 else 1.0
    if t_count > 1 and min_cutoff > 0:
        filt = one_euro_zero_phase if zero_phase else one_euro
        cols = np.flatnonzero(usable2[0])
        filled[:, cols] = scale * filt(
            filled[:, cols] / scale, poses.fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff
        )
    return filled.reshape(t_count, -1, 2), good, usable, scale


def calibrate_lengths(points: F64, good: Bool, scale: float, bones: tuple[Bone, ...] = BONES,
                      proportional: dict[str, float] | None = None) -> dict[str, float]:  # fmt: skip
    """The dancer's bone lengths per group, in input units.

    By default the 98th percentile of the bone's image lengths: the bone lies nearly parallel to
    the image in at least 2 % of the frames. A group in ``proportional`` is instead
    ``proportional[group] · scale`` (a fraction of the dancer's shoulder width). The head needs
    this: the nose is always in front of the neck, so the neck-nose bone is never parallel to the
    image and its image lengths say nothing about its true length.

    Args:
        points: (T, 18, 2) body-plane points.
        good: (T, 18) bool, which points were actually seen (not filled in).
        scale: The dancer's shoulder width (input units).
        proportional: Optional bone length per shoulder width, per group.
    """
    fixed = proportional or {}
    samples: dict[str, list[F64]] = {}
    for b in bones:
        p, c = index_of(b.parent), index_of(b.child)
        seen = good[:, p] & good[:, c]
        samples.setdefault(b.group, []).append(np.linalg.norm(points[seen, c] - points[seen, p], axis=-1))
    lengths: dict[str, float] = {}
    for group, parts in samples.items():
        d = np.concatenate(parts)
        if group in fixed:
            lengths[group] = fixed[group] * scale
        elif d.size >= _MIN_CALIBRATION_FRAMES and np.percentile(d, 98) > 1e-9:
            lengths[group] = float(np.percentile(d, 98))
        else:
            lengths[group] = _FALLBACK_RATIO[group] * scale
            log.debug("bone %s seen in %d frames only: length from anthropometry", group, d.size)
    return lengths


def bone_directions(points: F64, lengths: dict[str, float], bones: tuple[Bone, ...] = BONES,
                    *, depth_sign: float = 1.0) -> F64:  # fmt: skip
    """(T, B, 3) unit 3-D bone directions ``(x, y, z)`` in the robot frame (x toward the camera).

    The in-plane part is the image bone over its calibrated length (clipped to length 1); the
    depth part is ``depth_sign · sqrt(1 − |b|²)`` ("in front" for ``depth_sign = +1``).
    """
    parents, children = _bone_index(bones)
    length = np.array([lengths[b.group] for b in bones])[:, None]
    v = (points[:, children] - points[:, parents]) / length  # (T, B, 2), every bone at once
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(n > 1.0, v / np.maximum(n, 1e-12), v)
    out = np.empty((points.shape[0], len(bones), 3))
    out[..., 0] = depth_sign * np.sqrt(np.clip(1.0 - np.sum(v * v, axis=-1), 0.0, 1.0))
    out[..., 1:] = v
    return out


@functools.lru_cache(maxsize=16)
def _bone_index(bones: tuple[Bone, ...]) -> tuple[I64, I64]:
    """The keypoint indices of each bone's parent and child."""
    return (np.array([index_of(b.parent) for b in bones], dtype=np.int64),
            np.array([index_of(b.child) for b in bones], dtype=np.int64))  # fmt: skip


def robot_frame_3d(poses: PoseSequence, *, mirror: bool = False) -> F64 | None:
    """(T, 18, 3) ``keypoints_3d`` in the robot frame (x toward the camera, y the robot's left =
    image right, z up), or None without 3-D points. ``mirror`` as in :func:`body_plane`."""
    if poses.keypoints_3d is None:
        return None
    k3 = poses.keypoints_3d.astype(np.float64)  # camera frame: x right, y up, z toward the camera
    out = np.stack([k3[..., 2], k3[..., 0], k3[..., 1]], axis=-1)
    if mirror:
        out = out[:, MIRROR]
        out[..., 1] = -out[..., 1]
    return out


def depth_from_3d(
    poses: PoseSequence,
    *,
    confidence: float,
    max_gap: int,
    min_cutoff: float,
    beta: float,
    d_cutoff: float,
    zero_phase: bool,
    mirror: bool,
    bones: tuple[Bone, ...] = BONES,
) -> tuple[F64, Bool] | None:
    """Each bone's 3-D direction from ``keypoints_3d``, gated, filled and filtered like the 2-D.

    A keypoint counts where its confidence is at least ``confidence`` (the 3-D shares the 2-D's
    mask); gaps up to ``max_gap`` frames are interpolated, and the One-Euro filter runs on the
    points in shoulder widths, as :func:`prepare_keypoints` does for the image.

    Returns:
        ``(directions, known)``: (T, B, 3) unit bone directions in the robot frame and (T, B)
        bool, where both ends were seen or filled within ``max_gap``; None without 3-D points.
    """
    pts = robot_frame_3d(poses, mirror=mirror)
    if pts is None:
        return None
    conf = poses.confidence.astype(np.float64)
    if mirror:
        conf = conf[:, MIRROR]
    good = conf >= confidence
    t_count = pts.shape[0]
    rs, ls = index_of("r_shoulder"), index_of("l_shoulder")
    both = good[:, rs] & good[:, ls]
    scale = float(np.median(np.linalg.norm(pts[both, rs] - pts[both, ls], axis=-1))) if both.any() else 1.0
    scale = scale if scale > 1e-9 else 1.0
    flat = pts.reshape(t_count, -1)
    filled, usable = fill_gaps(flat, np.repeat(good, 3, axis=1), max_gap)
    # Where a gap was longer than max_gap, fill_gaps held a value: that is not evidence.
    near = np.zeros_like(good)
    for k in range(good.shape[1]):
        idx = np.flatnonzero(good[:, k])
        if idx.size:
            pos = np.searchsorted(idx, np.arange(t_count))
            prev = idx[np.clip(pos - 1, 0, idx.size - 1)]
            nxt = idx[np.clip(pos, 0, idx.size - 1)]
            here = np.arange(t_count)
            inside = (prev <= here) & (nxt >= here) & (nxt - prev <= max_gap + 1)
            near[:, k] = good[:, k] | inside
    if t_count > 1 and min_cutoff > 0:
        filt = one_euro_zero_phase if zero_phase else one_euro
        cols = np.flatnonzero(usable[0])
        filled[:, cols] = scale * filt(
            filled[:, cols] / scale, poses.fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff
        )
    p3 = filled.reshape(t_count, -1, 3)
    out = np.zeros((t_count, len(bones), 3))
    known = np.zeros((t_count, len(bones)), dtype=bool)
    for k, b in enumerate(bones):
        p, c = index_of(b.parent), index_of(b.child)
        v = p3[:, c] - p3[:, p]
        n = np.linalg.norm(v, axis=-1)
        ok = near[:, p] & near[:, c] & (n > 1e-9)
        out[ok, k] = v[ok] / n[ok, None]
        known[:, k] = ok
    return out, known


def with_3d_depth(directions: F64, points: F64, lengths: dict[str, float], from_3d: F64, known: Bool,
                  bones: tuple[Bone, ...] = BONES) -> F64:  # fmt: skip
    """Bone directions whose in-plane direction comes from the image and whose angle out of the
    image plane comes from the 3-D points, where ``known``; elsewhere ``directions`` (the prior).

    The image anchors the front view: the bone's image direction is kept exactly, and the 3-D
    says how far it leans toward or away from the camera, ``u = (sin φ, cos φ · p/|p|)``. A bone
    that points almost at the camera (image shorter than :data:`_SHORT_IN_IMAGE` of its length)
    takes its whole direction from the 3-D points.
    """
    out = directions.copy()
    for k, b in enumerate(bones):
        p, c = index_of(b.parent), index_of(b.child)
        img = points[:, c] - points[:, p]  # (T, 2) body plane
        n = np.linalg.norm(img, axis=-1)
        sin_phi = np.clip(from_3d[:, k, 0], -1.0, 1.0)
        cos_phi = np.sqrt(1.0 - sin_phi**2)
        use = known[:, k]
        inplane = use & (n > _SHORT_IN_IMAGE * lengths[b.group])
        out[inplane, k, 0] = sin_phi[inplane]
        out[inplane, k, 1:] = cos_phi[inplane, None] * img[inplane] / n[inplane, None]
        short = use & ~inplane
        out[short, k] = from_3d[short, k]
    return out


def _from_lifter(points: F64, good: Bool, scale: float, bones: tuple[Bone, ...]) -> tuple[F64, Bool] | None:
    """The learned lifter's (T, B, 3) bone directions and (T, B) where they apply (its arm bones),
    or None when ``bones`` has none of them."""
    from robodance.retarget.lifter import OUTPUT_BONES, default_lifter

    which = {(b.parent, b.child): k for k, b in enumerate(bones)}
    slots = [(j, which[pc]) for j, pc in enumerate(OUTPUT_BONES) if pc in which]
    if not slots:
        return None
    pred = default_lifter().directions(points, good, scale)
    out = np.zeros((points.shape[0], len(bones), 3))
    known = np.zeros((points.shape[0], len(bones)), dtype=bool)
    for j, k in slots:
        out[:, k] = pred[:, j]
        known[:, k] = True
    return out, known


@dataclass(frozen=True)
class LiftedPoses:
    """The 3-D evidence the IK follows.

    Attributes:
        directions: (T, B, 3) unit bone directions in the robot frame, bones as in ``bones``.
        active: (B,) bool, bones whose both keypoints were seen at least once.
        lengths: Calibrated dancer bone lengths per group, input units.
        scale: Dancer shoulder width, input units.
        bones: The bones.
        depth: Where the depth came from: ``"3d"`` (the input's 3-D points), ``"lifter"`` (the
            learned lift of the 2-D) or ``"prior"``.
        depth_share: Share of the active bones' frames whose depth came from 3-D points or the lifter.
    """

    directions: F64
    active: Bool
    lengths: dict[str, float]
    scale: float
    bones: tuple[Bone, ...]
    depth: str = "prior"
    depth_share: float = 0.0


def lift(
    poses: PoseSequence,
    *,
    confidence: float,
    max_gap: int,
    min_cutoff: float,
    beta: float,
    d_cutoff: float,
    zero_phase: bool,
    mirror: bool,
    bones: tuple[Bone, ...] = BONES,
    proportional: dict[str, float] | None = None,
    where: str = "poses",
    depth: str = "auto",
) -> LiftedPoses:
    """Gate, fill, filter, calibrate and lift ``poses`` to bone directions.

    ``proportional`` is passed to :func:`calibrate_lengths`. ``depth`` (:data:`DEPTH_SOURCES`)
    says whether the input's ``keypoints_3d`` give the bones' depth (:func:`with_3d_depth`).

    Raises:
        FormatError: when neither arm has its shoulder, elbow and wrist seen at least once, or
            ``depth="3d"`` and the input has no 3-D points.
    """
    if depth not in DEPTH_SOURCES:
        raise ValueError(f"depth must be one of {', '.join(DEPTH_SOURCES)}, got {depth!r}")
    if depth == "3d" and poses.keypoints_3d is None:
        raise FormatError(
            f"{where}: depth=3d, but the poses have no 3-D points (keypoints_3d); use depth=auto"
        )
    points, good, usable, scale = prepare_keypoints(
        poses, confidence=confidence, max_gap=max_gap, min_cutoff=min_cutoff, beta=beta,
        d_cutoff=d_cutoff, zero_phase=zero_phase, mirror=mirror,
    )  # fmt: skip
    arms = {side: all(usable[index_of(f"{side}_{k}")] for k in _ARM_KEYPOINTS) for side in ("l", "r")}
    if not any(arms.values()):
        missing = [f"{s}_{k}" for s in ("l", "r") for k in _ARM_KEYPOINTS if not usable[index_of(f"{s}_{k}")]]
        raise FormatError(
            f"{where}: no usable arm keypoints (never seen with confidence >= {confidence:g}: "
            f"{', '.join(missing)}); retargeting needs the shoulder, elbow and wrist of at least one arm"
        )
    for side, ok in arms.items():
        if not ok:
            log.warning("%s: the %s arm is never seen; it stays at its home pose", where,
                        "left" if side == "l" else "right")  # fmt: skip
    lengths = calibrate_lengths(points, good, scale, bones, proportional)
    active = np.array([bool(usable[index_of(b.parent)] and usable[index_of(b.child)]) for b in bones])
    directions = bone_directions(points, lengths, bones)
    if depth == "lifter" or (depth == "auto" and poses.keypoints_3d is None and AUTO_WITHOUT_3D == "lifter"):
        lifted = _from_lifter(points, good, scale, bones)
        if lifted is not None:
            from_lift, known = lifted
            known &= active[None, :]
            share = float(known.sum() / max(1, active.sum() * known.shape[0]))
            directions = with_3d_depth(directions, points, lengths, from_lift, known, bones)
            return LiftedPoses(directions, active, lengths, scale, bones, depth="lifter", depth_share=share)
        if depth == "lifter":
            raise FormatError(f"{where}: depth=lifter, but no arm bone can be lifted; use depth=prior")
        return LiftedPoses(directions, active, lengths, scale, bones)
    got = None if depth == "prior" else depth_from_3d(
        poses, confidence=confidence, max_gap=max_gap, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff,
        zero_phase=zero_phase, mirror=mirror, bones=bones,
    )  # fmt: skip
    if got is None:
        return LiftedPoses(directions, active, lengths, scale, bones)
    from_3d, known = got
    known &= active[None, :]
    share = float(known.sum() / max(1, active.sum() * known.shape[0]))
    directions = with_3d_depth(directions, points, lengths, from_3d, known, bones)
    return LiftedPoses(directions, active, lengths, scale, bones, depth="3d", depth_share=share)
