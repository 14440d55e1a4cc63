"""Follow the main dancer through frames that show several people.

OpenPose detects everyone in a frame, in no stable order. :func:`track_main_person` picks one
detection per frame so that the chosen person moves continuously:

1. **Acquire**: in the first frame with anyone, take the most prominent person: the largest
   (body size, below) unless another one is much nearer the image centre (score = size / largest
   size - ``centre_weight`` * distance from the centre / half the image diagonal).
2. **Follow**: compare each detection of the next frame with the track's last pose, keypoint by
   keypoint, on the keypoints both have (points the track has not seen for ``max_age`` frames
   are not used): *distance* = the median displacement of those keypoints / track size, *scale
   change* = |median ln(bone length / track bone length)| over the bones both have. Take the
   detection of least ``distance + scale_weight * scale change`` if that is at most
   ``max_jump * sqrt(1 + frames since the last match)`` and the scale changed by less than
   ``max_scale_change``; otherwise the frame has nobody (confidence 0), so a bystander is not
   taken for the dancer who is briefly undetected. Comparing shared keypoints keeps the cost
   steady when a detector drops, say, the neck in one frame; a detection with no keypoint in
   common with the track is compared by its anchor (below) instead.
3. **Re-acquire**: after ``lost_after`` frames without a match the track is dropped and step 1
   runs again.

The *body size* (for acquiring, and the initial track size) is the torso length (neck to
mid-hip), else the shoulder width times 1.1, else a third of the bounding-box diagonal, in px;
the *anchor* (for the distance to the image centre) is the neck, else the midpoint of the
shoulders, else the mean of the present points. A detection with fewer than ``min_points``
present keypoints is ignored.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.pose.skeleton import BONES, KEYPOINT_NAMES, L_HIP, L_SHOULDER, NECK, R_HIP, R_SHOULDER

__all__ = ["TrackParams", "TrackResult", "person_features", "track_main_person"]

log = logging.getLogger(__name__)

_NAMES = KEYPOINT_NAMES


@dataclass(frozen=True)
class TrackParams:
    """Tuning of :func:`track_main_person` (see the module doc for the algorithm).

    Attributes:
        min_points: Detections with fewer present keypoints are ignored.
        max_jump: Largest cost of a match, in body sizes, for consecutive frames.
        max_scale_change: Largest |ln(size ratio)| of a match (0.5: a factor of 1.65).
        scale_weight: Weight of the size change in the cost.
        centre_weight: Weight of the distance to the image centre when acquiring.
        lost_after: Frames without a match before the track is dropped and re-acquired.
        max_age: Frames a keypoint of the track stays usable for matching after it was last seen.
    """

    min_points: int = 4
    max_jump: float = 0.75
    max_scale_change: float = 0.5
    scale_weight: float = 1.0
    centre_weight: float = 0.5
    lost_after: int = 30
    max_age: int = 15


@dataclass
class TrackResult:
    """Which detection was taken in each frame.

    Attributes:
        choice: (T,) index into each frame's detections, -1 where nobody was taken.
        crowded_frames: Frames with more than one usable detection.
        acquisitions: How many times the track was (re)acquired.
        rejected_frames: Frames with detections of which none matched the track.
    """

    choice: npt.NDArray[np.intp]
    crowded_frames: int = 0
    acquisitions: int = 0
    rejected_frames: int = 0

    def as_dict(self) -> dict[str, int]:
        """JSON-friendly summary for metadata."""
        return {
            "crowded_frames": self.crowded_frames,
            "acquisitions": self.acquisitions,
            "rejected_frames": self.rejected_frames,
        }


def person_features(people: F64) -> tuple[F64, F64, npt.NDArray[np.intp]]:
    """Anchor (P, 2) px, body size (P,) px and number of present points (P,) per detection.

    Args:
        people: (P, 18, 3) detections of one frame.
    """
    kp = np.asarray(people, dtype=np.float64)
    ok = kp[..., 2] > 0
    n = ok.sum(axis=1)
    xy = kp[..., :2]
    cnt = np.maximum(n, 1)[:, None]
    centroid = np.where(ok[..., None], xy, 0.0).sum(axis=1) / cnt
    shoulders = ok[:, R_SHOULDER] & ok[:, L_SHOULDER]
    mid_sh = (xy[:, R_SHOULDER] + xy[:, L_SHOULDER]) / 2
    anchor = np.where(ok[:, NECK, None], xy[:, NECK], np.where(shoulders[:, None], mid_sh, centroid))
    hips = ok[:, NECK] & ok[:, R_HIP] & ok[:, L_HIP]
    torso = np.linalg.norm(xy[:, NECK] - (xy[:, R_HIP] + xy[:, L_HIP]) / 2, axis=-1)
    width = np.linalg.norm(xy[:, L_SHOULDER] - xy[:, R_SHOULDER], axis=-1) * 1.1
    big, small = np.where(ok[..., None], xy, -np.inf), np.where(ok[..., None], xy, np.inf)
    with np.errstate(invalid="ignore"):
        diag = np.linalg.norm(big.max(axis=1) - small.min(axis=1), axis=-1) / 3.0
    diag = np.where(n >= 2, diag, 0.0)
    size = np.where(hips & (torso > 0), torso, np.where(shoulders & (width > 0), width, diag))
    return anchor, np.maximum(size, 1e-6), n


def _masked_median(values: F64, mask: npt.NDArray[np.bool_], *, empty: float) -> F64:
    """Row-wise median of ``values`` (U, K) over the entries where ``mask``; ``empty`` for rows
    with none (vectorised, and without numpy's all-NaN warnings)."""
    n = mask.sum(axis=1)
    srt = np.sort(np.where(mask, values, np.inf), axis=1)
    rows = np.arange(len(n))
    lo, hi = srt[rows, np.maximum((n - 1) // 2, 0)], srt[rows, n // 2 if srt.shape[1] else 0]
    out: F64 = np.where(n > 0, (lo + hi) / 2.0, empty)
    return out


def _lengths(a: F64, b: F64) -> F64:
    d = a - b
    out: F64 = np.sqrt((d * d).sum(axis=-1))
    return out


def track_main_person(
    frames: Sequence[F64],
    image_size: tuple[int, int] | None = None,
    params: TrackParams | None = None,
) -> TrackResult:
    """Choose the main dancer's detection in every frame.

    Args:
        frames: Per frame a (P_t, 18, 3) array of detections (P_t may be 0).
        image_size: (width, height) px for the centre preference; default the centre of all
            detections' anchors.
        params: Tuning.
    """
    prm = params or TrackParams()
    choice = np.full(len(frames), -1, dtype=np.intp)
    res = TrackResult(choice=choice)
    counts = np.array([len(f) for f in frames], dtype=np.intp)
    if counts.sum() == 0:
        return res
    # Everything per detection is computed once for all frames; the loop only compares.
    det = np.concatenate([np.asarray(f, dtype=np.float64) for f in frames if len(f)])  # (N, 18, 3)
    starts = np.concatenate([[0], np.cumsum(counts)])
    anchor, size_of, npts = person_features(det)
    seen_all = det[..., 2] > 0
    bone_a = np.array([a for a, _ in BONES])
    bone_b = np.array([b for _, b in BONES])
    len_all = _lengths(det[:, bone_a, :2], det[:, bone_b, :2])  # (N, bones)
    usable_all = npts >= prm.min_points
    if image_size is not None:
        centre = np.array(image_size, dtype=np.float64) / 2.0
        half_diag = math.hypot(*image_size) / 2.0
    else:
        centre = (anchor.min(axis=0) + anchor.max(axis=0)) / 2.0
        half_diag = max(float(np.linalg.norm(anchor.max(axis=0) - anchor.min(axis=0))) / 2.0, 1.0)

    never = np.iinfo(np.int64).max // 2
    ref = np.zeros((len(_NAMES), 2))  # the track's last position of each keypoint, px
    ref_len = np.zeros(len(bone_a))  # and of each bone
    age = np.full(len(_NAMES), never)  # frames since each keypoint was seen
    size = 0.0
    anchor_t = np.zeros(2)  # the track's last anchor, px
    tracking = False
    lost = 0
    usable_idx = np.flatnonzero(usable_all)
    per_frame = np.split(usable_idx, np.searchsorted(usable_idx, starts[1:-1]))  # indices into det
    for t, idx in enumerate(per_frame):
        if idx.size > 1:
            res.crowded_frames += 1
        best = -1  # into det
        if idx.size and (not tracking or lost >= prm.lost_after):
            prominence = size_of[idx] / size_of[idx].max()
            off = _lengths(anchor[idx], centre) / half_diag
            best = int(idx[np.argmax(prominence - prm.centre_weight * off)])
            if tracking:
                log.debug("frame %d: track lost for %d frames, re-acquired", t, lost)
            res.acquisitions += 1
            # A detection of one point has no size (1e-6 px): distances divided by it would make any
            # next detection look infinitely far. 1 % of the half diagonal is far below any real body.
            size, tracking = max(float(size_of[best]), 0.01 * half_diag), True
            age[:] = never
        elif idx.size:
            common = seen_all[idx] & (age <= prm.max_age)[None, :]
            disp = _lengths(det[idx, :, :2], ref[None]) / size  # (U, 18)
            dist = _masked_median(disp, common, empty=np.nan)
            # No keypoint in common with the track (rare): fall back to the anchors' distance.
            dist = np.where(np.isnan(dist), _lengths(anchor[idx], anchor_t) / size, dist)
            cand_len = len_all[idx]
            ok = common[:, bone_a] & common[:, bone_b] & (ref_len[None] > 1e-6) & (cand_len > 1e-6)
            log_ratio = np.log(np.where(ok, cand_len, 1.0) / np.where(ok, ref_len[None], 1.0))
            dlog = _masked_median(log_ratio, ok, empty=0.0)
            cost = dist + prm.scale_weight * np.abs(dlog)
            j = int(np.argmin(cost))
            if cost[j] <= prm.max_jump * math.sqrt(1 + lost) and abs(dlog[j]) <= prm.max_scale_change:
                best = int(idx[j])
                size *= math.exp(dlog[j])
            else:
                res.rejected_frames += 1
        if best >= 0:
            seen_now = seen_all[best]
            ref[seen_now] = det[best, seen_now, :2]
            ref_len = _lengths(ref[bone_a], ref[bone_b])
            age[seen_now] = 0
            age[~seen_now] += 1
            choice[t] = best - starts[t]
            anchor_t = anchor[best]
            lost = 0
        else:
            age += 1
            lost += 1
    return res
