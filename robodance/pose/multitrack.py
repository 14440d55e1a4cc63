"""Follow every person through frames that show several: crossings, occlusions, entries, exits.

:func:`track_people` turns per-frame detections (OpenPose's, in no stable order) into tracks,
one per person, so that a group of dancers can be imported as one pose sequence each.
:func:`robodance.pose.tracking.track_main_person` keeps the single main dancer; this module keeps
everybody. Per frame:

1. **Predict.** Each live track moves its last seen keypoints by its velocity (an exponentially
   smoothed displacement of its *anchor*, px/frame) times the frames since it was last matched:
   two dancers crossing keep going the way they went, so they are told apart by where they are
   going, not only by where they were.
2. **Associate.** Cost of track *i* and detection *j* = the median distance between the predicted
   and the detected keypoint over the keypoints both have (keypoints the track has not seen for
   ``max_age`` frames are not used), in track body sizes, + ``scale_weight`` × |ln(size ratio)| +
   ``shape_weight`` × the distance of their body proportions (below). A pair is *allowed* when
   the cost is at most ``max_jump`` × sqrt(1 + frames missed) and the size changed by less than
   ``max_scale_change``. The assignment minimising the total cost over allowed pairs is solved
   exactly (Hungarian method, :func:`scipy.optimize.linear_sum_assignment`), so a detection is
   never given to one track because that track came first.
3. **Re-identify.** A detection left over is compared with the tracks *lost* (unmatched for more
   than ``lost_after`` frames, up to ``forget_after``): the body proportions must agree within
   ``reid_shape`` and the detection must lie within ``reid_radius`` body sizes (growing with the
   square root of the time away, capped at ``reid_max_radius``) of where the person was last seen.
   Best pairs first (again Hungarian). A dancer who leaves the stage and comes back through the
   same wing keeps their identity.
4. **Birth and death.** Any other detection starts a *tentative* track; it becomes *confirmed*
   after ``confirm_hits`` matches and is dropped if it misses ``tentative_misses`` frames in a row
   before that (a spurious detection does not become a person). A confirmed track that has been
   lost for ``forget_after`` frames is closed for good.

*Body proportions* are lengths that do not change as a person moves their arms: shoulder width,
hip width and head height (nose to neck), each divided by the torso length (neck to mid-hip),
median over the frames of the track (robust to a bad frame); two people's proportions differ by
the median relative difference of those both have (a tilted head changes one, a build changes
two). A detection with fewer than ``min_points`` present
keypoints is ignored. The *anchor* and *body size* are those of :func:`person_features`.

The result lists the tracks with the detection each took in each frame; :func:`rank_people`
orders them by how much they danced (frames tracked × median body size), which is how ``poses
import --people N`` tells the dancers from a bystander.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from robodance._types import F64
from robodance.pose.skeleton import (
    BONES,
    L_ELBOW,
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    NECK,
    NOSE,
    R_ELBOW,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
)
from robodance.pose.tracking import person_features

__all__ = [
    "MultiTrackParams",
    "Track",
    "TrackSet",
    "body_proportions",
    "join_split_people",
    "rank_people",
    "track_people",
]

log = logging.getLogger(__name__)

_K = 18
_BIG = 1e9


@dataclass(frozen=True)
class MultiTrackParams:
    """Tuning of :func:`track_people` (the module doc says what each one does).

    Attributes:
        min_points: Detections with fewer present keypoints are ignored.
        max_jump: Largest cost of a match, in body sizes, for consecutive frames.
        max_scale_change: Largest |ln(size ratio)| of a match.
        scale_weight: Weight of the size change in the cost.
        shape_weight: Weight of the body-proportion distance in the cost.
        pose_weight: Weight of the whole-pose distance (mean keypoint distance, each capped at one
            body size) against the median distance of the body's steady keypoints.
        velocity_smoothing: Weight of the newest displacement in the smoothed velocity (0-1].
        max_age: Frames a keypoint of a track stays usable for matching after it was last seen.
        lost_after: Frames without a match after which a track is only re-identified, not matched.
        forget_after: Frames without a match after which a track is closed for good.
        confirm_hits: Matches that make a tentative track a person.
        tentative_misses: Misses in a row that drop a tentative track.
        reid_shape: Largest body-proportion distance for re-identification.
        reid_radius: Re-identification radius, body sizes, for a track lost one frame ago.
        reid_max_radius: Cap of the growing re-identification radius, body sizes.
    """

    min_points: int = 4
    max_jump: float = 0.8
    max_scale_change: float = 0.5
    scale_weight: float = 1.0
    shape_weight: float = 0.5
    pose_weight: float = 0.5
    velocity_smoothing: float = 0.5
    max_age: int = 15
    lost_after: int = 12
    forget_after: int = 600
    confirm_hits: int = 3
    tentative_misses: int = 2
    reid_shape: float = 0.15
    reid_radius: float = 1.0
    reid_max_radius: float = 4.0


@dataclass
class Track:
    """One person followed through the frames.

    Attributes:
        track_id: 1, 2, ... in order of birth.
        choice: {frame: index into that frame's detections}.
        confirmed: Became a person (``confirm_hits`` matches).
        reidentified: How many times it was found again after being lost.
    """

    track_id: int
    choice: dict[int, int] = field(default_factory=dict)
    confirmed: bool = False
    reidentified: int = 0
    # State (not part of the result).
    kp: F64 = field(default_factory=lambda: np.zeros((_K, 2)), repr=False)
    age: npt.NDArray[np.int64] = field(default_factory=lambda: np.full(_K, 1 << 30), repr=False)
    vel: F64 = field(default_factory=lambda: np.zeros(2), repr=False)
    anchor: F64 = field(default_factory=lambda: np.zeros(2), repr=False)
    size: float = 1.0
    last: int = -1
    hits: int = 0
    misses: int = 0
    shapes: list[F64] = field(default_factory=list, repr=False)

    @property
    def frames(self) -> int:
        return len(self.choice)

    @property
    def first(self) -> int:
        return min(self.choice) if self.choice else -1

    def shape(self) -> F64 | None:
        """Median body proportions over the frames so far (None: never measurable)."""
        if not self.shapes:
            return None
        s = np.stack(self.shapes[-200:])
        ok = np.isfinite(s)
        out = np.full(s.shape[1], np.nan)
        for k in range(s.shape[1]):
            if ok[:, k].any():
                out[k] = float(np.median(s[ok[:, k], k]))
        return out


@dataclass
class TrackSet:
    """The tracks of :func:`track_people` (confirmed ones only), plus counters.

    Attributes:
        tracks: In order of birth.
        num_frames: Frames tracked.
        sizes: {track_id: median body size, px}.
        crowded_frames: Frames with more than one usable detection.
        births, reidentifications: Counters for the log and metadata.
    """

    tracks: list[Track]
    num_frames: int
    sizes: dict[int, float]
    crowded_frames: int = 0
    births: int = 0
    reidentifications: int = 0

    def labels(self) -> npt.NDArray[np.intp]:
        """Per frame and detection: which track took it. A list per frame is awkward, so this
        is (T, P_max) with -1 where no track (or no detection)."""
        pmax = max([max(t.choice.values(), default=-1) + 1 for t in self.tracks] + [0])
        out = np.full((self.num_frames, pmax), -1, dtype=np.intp)
        for tr in self.tracks:
            for f, j in tr.choice.items():
                out[f, j] = tr.track_id
        return out

    def as_dict(self) -> dict[str, int]:
        return {
            "people": len(self.tracks),
            "crowded_frames": self.crowded_frames,
            "births": self.births,
            "reidentifications": self.reidentifications,
        }


def body_proportions(people: F64) -> F64:
    """(P, 3) shoulder width, hip width, head height over torso length; NaN where not measurable.

    Args:
        people: (P, 18, 3) detections.
    """
    kp = np.asarray(people, dtype=np.float64)
    ok = kp[..., 2] > 0
    xy = kp[..., :2]
    torso_ok = ok[:, NECK] & ok[:, R_HIP] & ok[:, L_HIP]
    torso = np.linalg.norm(xy[:, NECK] - (xy[:, R_HIP] + xy[:, L_HIP]) / 2, axis=-1)
    torso_ok &= torso > 1e-6
    torso = np.where(torso_ok, torso, 1.0)

    def ratio(a: int, b: int) -> F64:
        length = np.linalg.norm(xy[:, a] - xy[:, b], axis=-1)
        good = torso_ok & ok[:, a] & ok[:, b]
        r: F64 = np.where(good, length / torso, np.nan)
        return r

    return np.stack([ratio(R_SHOULDER, L_SHOULDER), ratio(R_HIP, L_HIP), ratio(NOSE, NECK)], axis=-1)


def _rowwise_median(values: F64, mask: npt.NDArray[np.bool_]) -> tuple[F64, npt.NDArray[np.intp]]:
    n = mask.sum(axis=1)
    srt = np.sort(np.where(mask, values, np.inf), axis=1)
    rows = np.arange(len(values))
    width = values.shape[1]
    lo = srt[rows, np.clip((n - 1) // 2, 0, width - 1)]
    hi = srt[rows, np.clip(n // 2, 0, width - 1)]
    med: F64 = np.where(n > 0, (lo + hi) / 2, np.nan)
    return med, n


def _shape_distance(a: F64 | None, b: F64) -> F64:
    """Median relative difference of the proportions both have; (P,) for one track shape ``a``
    and (P, 3) detection shapes ``b``; 0 where nothing is comparable. The median, not the largest:
    the head height changes as a dancer tilts their head, the build does not."""
    if a is None:
        return np.zeros(len(b))
    with np.errstate(invalid="ignore"):
        rel = np.abs(b - a[None]) / np.maximum((np.abs(b) + np.abs(a[None])) / 2, 1e-6)
    ok = np.isfinite(rel)
    med, n = _rowwise_median(np.where(ok, rel, 0.0), ok)
    out: F64 = np.where(n > 0, med, 0.0)
    return out


_BONE_A = np.array([a for a, _ in BONES])
_BONE_B = np.array([b for _, b in BONES])
#: Keypoints that move with the body (not the hands): the distance is measured on these when a
#: detection shares at least 3 of them with the track, so fast arm work does not look like travel.
_STEADY = np.array([k for k in range(_K) if k not in (R_ELBOW, R_WRIST, L_ELBOW, L_WRIST)])


def _scale_change(tr: Track, det: F64, fresh: npt.NDArray[np.bool_]) -> F64:
    """(P,) median ln(bone length / the track's) over the bones both have (0 where none): a
    size change that a partly hidden body does not fake, unlike its body size."""
    seen = (det[..., 2] > 0) & fresh[None]
    ok = seen[:, _BONE_A] & seen[:, _BONE_B]
    ref = np.linalg.norm(tr.kp[_BONE_A] - tr.kp[_BONE_B], axis=-1)
    cand = np.linalg.norm(det[:, _BONE_A, :2] - det[:, _BONE_B, :2], axis=-1)
    ok &= (ref[None] > 1e-6) & (cand > 1e-6)
    ratio = np.log(np.where(ok, cand, 1.0) / np.where(ok, ref[None], 1.0))
    med, _ = _rowwise_median(ratio, ok)
    out: F64 = np.where(np.isfinite(med), med, 0.0)
    return out


def _match_cost(
    tr: Track, t: int, det: F64, shapes: F64, anchors: F64, prm: MultiTrackParams
) -> tuple[F64, F64]:
    """(P,) cost of track ``tr`` against every detection of frame ``t`` (inf where not allowed),
    and the (P,) ln scale change."""
    gap = t - tr.last
    pred = tr.kp + tr.vel[None] * gap
    fresh = tr.age + gap <= prm.max_age
    common = (det[..., 2] > 0) & fresh[None]
    d = np.linalg.norm(det[..., :2] - pred[None], axis=-1) / tr.size  # (P, 18)
    steady, n_steady = _rowwise_median(d[:, _STEADY], common[:, _STEADY])
    every, n_every = _rowwise_median(d, common)
    far = np.linalg.norm(anchors - (tr.anchor + tr.vel * gap), axis=-1) / tr.size
    # Where two bodies overlap, the steady keypoints of both lie close to either prediction; the
    # whole pose (arms included: two dancers rarely hold the same one) then tells them apart.
    pose = np.where(common, np.minimum(d, 1.0), 0.0).sum(axis=1) / np.maximum(n_every, 1)
    dist = np.where(n_steady >= 3, steady, np.where(n_every > 0, every, far))
    dist = np.where(n_every > 0, (1 - prm.pose_weight) * dist + prm.pose_weight * pose, dist)
    dlog = _scale_change(tr, det, fresh)
    cost = dist + prm.scale_weight * np.abs(dlog) + prm.shape_weight * _shape_distance(tr.shape(), shapes)
    allowed = (cost <= prm.max_jump * math.sqrt(gap)) & (np.abs(dlog) <= prm.max_scale_change)
    out: F64 = np.where(allowed, cost, np.inf)
    return out, dlog


def _reid_cost(
    tr: Track,
    t: int,
    shapes: F64 | None,
    anchors: F64,
    sizes: F64,
    prm: MultiTrackParams,
    *,
    needs_shape: bool = True,
) -> F64:
    """(P,) cost of finding lost track ``tr`` again in detections at frame ``t``; inf where not
    allowed (proportions differ, too far from where it was last seen, another size)."""
    away = max(t - tr.last, 1)
    radius = min(prm.reid_radius * math.sqrt(away), prm.reid_max_radius)
    dist = np.linalg.norm(anchors - tr.anchor, axis=-1) / tr.size
    dlog = np.abs(np.log(sizes / tr.size))
    ok = (dist <= radius) & (dlog <= prm.max_scale_change)
    shp = tr.shape()
    sd = np.zeros(len(anchors))
    if shapes is not None and shp is not None:
        sd = _shape_distance(shp, shapes)
        comparable = (np.isfinite(shapes) & np.isfinite(shp)[None]).sum(axis=1) >= 2
        ok &= (sd <= prm.reid_shape) & comparable
    elif needs_shape:
        ok &= False
    out: F64 = np.where(ok, sd / prm.reid_shape + dist / max(radius, 1e-6), np.inf)
    return out


def _revive(tr: Track) -> None:
    tr.vel = np.zeros(2)
    tr.age = np.full(_K, 1 << 30)
    tr.reidentified += 1


def _update(
    tr: Track,
    t: int,
    j: int,
    det: F64,
    size: float,
    shape: F64,
    anchor: F64,
    prm: MultiTrackParams,
    dlog: float | None = None,
) -> None:
    """Give detection ``j`` to ``tr``; ``size`` is its body size, used as the track size on
    birth and re-identification; on a match the size follows the bones' ``dlog`` instead."""
    seen = det[j, :, 2] > 0
    if tr.last >= 0:
        gap = t - tr.last
        both = seen & (tr.age == 0)
        both[[R_ELBOW, R_WRIST, L_ELBOW, L_WRIST]] = False
        if both.sum() >= 3:  # the body's own displacement, not the anchor's (a hidden neck moves it)
            step = np.median(det[j, both, :2] - tr.kp[both], axis=0) / gap
        else:
            step = (anchor - tr.anchor) / gap
        a = prm.velocity_smoothing if tr.hits > 1 else 1.0
        tr.vel = (1 - a) * tr.vel + a * step
    tr.kp = np.where(seen[:, None], det[j, :, :2], tr.kp + tr.vel[None] * max(t - tr.last, 0))
    tr.age = np.where(seen, 0, tr.age + max(t - tr.last, 1))
    tr.anchor = anchor.copy()
    tr.size = size if dlog is None else tr.size * math.exp(dlog)
    tr.last = t
    tr.hits += 1
    tr.misses = 0
    tr.choice[t] = j
    if np.isfinite(shape).any():
        tr.shapes.append(shape)
    if tr.hits >= prm.confirm_hits:
        tr.confirmed = True


#: COCO-18 hips, knees and ankles: the part OpenPose now and then parses as a person of its own.
_LEGS = np.array([8, 9, 10, 11, 12, 13])
_UPPER = np.array([k for k in range(_K) if k not in _LEGS])
_NECK, _R_SHOULDER, _L_SHOULDER, _R_HIP, _L_HIP = 1, 2, 5, 8, 11


def join_split_people(people: F64) -> tuple[F64, int]:
    """One frame's (P, 18, 3) detections with OpenPose's split bodies joined: a person with only
    an upper body (neck and shoulders seen, no leg point) and one with only legs (a hip seen, no
    upper point) whose hips lie where that upper body's would (below the neck by 0.6-2.5
    shoulder widths, within 0.8 to the side) are one person, parsed in two. Returns the frame
    (the joined person in the upper one's place, the legs removed) and how many were joined."""
    kp = np.asarray(people, dtype=np.float64)
    if len(kp) < 2:
        return kp, 0
    seen = kp[..., 2] > 0
    upper_only = seen[:, _UPPER].any(axis=1) & ~seen[:, _LEGS].any(axis=1)
    upper_only &= seen[:, _NECK] & seen[:, _R_SHOULDER] & seen[:, _L_SHOULDER]
    legs_only = (
        seen[:, _LEGS].any(axis=1) & ~seen[:, _UPPER].any(axis=1) & (seen[:, _R_HIP] | seen[:, _L_HIP])
    )
    pairs = []
    for i in np.flatnonzero(upper_only):
        width = float(np.linalg.norm(kp[i, _R_SHOULDER, :2] - kp[i, _L_SHOULDER, :2]))
        if width <= 0:
            continue
        for j in np.flatnonzero(legs_only):
            hips = [h for h in (_R_HIP, _L_HIP) if seen[j, h]]
            centre = kp[j, hips, :2].mean(axis=0)
            down = (centre[1] - kp[i, _NECK, 1]) / width
            side = abs(centre[0] - kp[i, _NECK, 0]) / width
            if 0.6 <= down <= 2.5 and side <= 0.8:
                pairs.append((abs(down - 1.25) + side, int(i), int(j)))
    out = kp.copy()
    used: set[int] = set()
    drop: list[int] = []
    for _, up, legs in sorted(pairs):
        if up in used or legs in used:
            continue
        used |= {up, legs}
        out[up, _LEGS] = kp[legs, _LEGS]
        drop.append(legs)
    if not drop:
        return kp, 0
    return np.delete(out, drop, axis=0), len(drop)


def track_people(frames: Sequence[F64], params: MultiTrackParams | None = None) -> TrackSet:
    """Follow every person (see the module doc).

    Args:
        frames: Per frame a (P_t, 18, 3) array of detections (P_t may be 0), px.
        params: Tuning.

    Returns:
        The confirmed tracks.
    """
    prm = params or MultiTrackParams()
    live: list[Track] = []  # matched within lost_after frames
    lost: list[Track] = []  # confirmed, waiting for re-identification
    done: list[Track] = []
    next_id = 1
    crowded = births = reids = 0
    for t, raw in enumerate(frames):
        det_all = np.asarray(raw, dtype=np.float64).reshape(-1, _K, 3)
        anchors_all, size_all, npts = person_features(det_all) if len(det_all) else (
            np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.intp))  # fmt: skip
        idx = np.flatnonzero(npts >= prm.min_points)
        if idx.size > 1:
            crowded += 1
        det, anchors, size = det_all[idx], anchors_all[idx], size_all[idx]
        shapes = body_proportions(det) if len(det) else np.zeros((0, 3))
        free = np.ones(len(det), dtype=bool)
        # 2. associate: confirmed tracks first, then tentative ones with what is left.
        for group in ([tr for tr in live if tr.confirmed], [tr for tr in live if not tr.confirmed]):
            cand = np.flatnonzero(free)
            if not group or cand.size == 0:
                continue
            pairs = [_match_cost(tr, t, det[cand], shapes[cand], anchors[cand], prm) for tr in group]
            cost = np.stack([c for c, _ in pairs])
            dlogs = np.stack([d for _, d in pairs])
            finite = np.isfinite(cost)
            if not finite.any():
                continue
            rows, cols = linear_sum_assignment(np.where(finite, cost, _BIG))
            for r, c in zip(rows, cols, strict=True):
                if finite[r, c]:
                    j = int(cand[c])
                    _update(
                        group[r], t, j, det, float(size[j]), shapes[j], anchors[j], prm, float(dlogs[r, c])
                    )
                    free[j] = False
        # 3. re-identify lost tracks with what is left.
        cand = np.flatnonzero(free)
        if lost and cand.size:
            cost = np.stack([_reid_cost(tr, t, shapes[cand], anchors[cand], size[cand], prm) for tr in lost])
            finite = np.isfinite(cost)
            if finite.any():
                rows, cols = linear_sum_assignment(np.where(finite, cost, _BIG))
                revived = []
                for r, c in zip(rows, cols, strict=True):
                    if finite[r, c]:
                        tr, j = lost[r], int(cand[c])
                        log.debug(
                            "frame %d: track %d re-identified after %d frames", t, tr.track_id, t - tr.last
                        )
                        _revive(tr)
                        _update(tr, t, j, det, float(size[j]), shapes[j], anchors[j], prm)
                        reids += 1
                        free[j] = False
                        revived.append(tr)
                for tr in revived:
                    lost.remove(tr)
                    live.append(tr)
        # 3b. a person who came back partly hidden (entering from a wing) started a new track:
        # when it is confirmed, it is merged into the lost track it re-identifies.
        for tr in [tr for tr in live if tr.confirmed and tr.hits == prm.confirm_hits and tr.last == t]:
            if not lost or tr.reidentified:
                continue
            first = min(tr.choice)
            shp = tr.shape()
            here = np.array([tr.anchor])
            costs = [
                float(_reid_cost(old, first, None if shp is None else shp[None], here, np.array([tr.size]), prm,
                                 needs_shape=False)[0])
                for old in lost
            ]  # fmt: skip
            k = int(np.argmin(costs))
            # Without proportions to compare, only a lost track that is the one candidate.
            if np.isfinite(costs[k]) and (shp is not None or int(np.isfinite(costs).sum()) == 1):
                old = lost.pop(k)
                log.debug("frame %d: track %d is track %d back", t, tr.track_id, old.track_id)
                old.choice.update(tr.choice)  # this frame's index is mapped below, with the others
                tr.choice = {}
                old.kp, old.age, old.vel, old.anchor = tr.kp, tr.age, tr.vel, tr.anchor
                old.size, old.last, old.hits, old.misses = tr.size, tr.last, tr.hits, tr.misses
                old.shapes += tr.shapes
                old.reidentified += 1
                reids += 1
                live[live.index(tr)] = old
        # 4. birth.
        for jj in np.flatnonzero(free):
            j = int(jj)
            tr = Track(track_id=next_id)
            next_id += 1
            _update(tr, t, j, det, float(size[j]), shapes[j], anchors[j], prm)
            live.append(tr)
        # death: misses, lost, forgotten.
        keep: list[Track] = []
        for tr in live:
            if tr.last != t:
                tr.misses += 1
            if not tr.confirmed and tr.misses >= prm.tentative_misses:
                continue  # a spurious detection
            if tr.confirmed and t - tr.last > prm.lost_after:
                lost.append(tr)
                continue
            keep.append(tr)
        live = keep
        still: list[Track] = []
        for tr in lost:
            (done if t - tr.last > prm.forget_after else still).append(tr)
        lost = still
        # The detection indices were into the usable ones; map them back to the frame's.
        for tr in live:
            if tr.last == t:
                tr.choice[t] = int(idx[tr.choice[t]])
    everyone = sorted([tr for tr in done + lost + live if tr.confirmed], key=lambda tr: tr.track_id)
    births = sum(1 for _ in everyone)
    sizes = {}
    for tr in everyone:
        s = [
            person_features(np.asarray(frames[f], dtype=np.float64)[j : j + 1])[1][0]
            for f, j in list(tr.choice.items())[::10]
        ]
        sizes[tr.track_id] = float(np.median(s)) if s else 0.0
    return TrackSet(everyone, len(frames), sizes, crowded, births, reids)


def rank_people(result: TrackSet) -> list[Track]:
    """Tracks by how much they danced: frames tracked × median body size, largest first."""
    return sorted(
        result.tracks, key=lambda tr: (-tr.frames * result.sizes.get(tr.track_id, 0.0), tr.track_id)
    )
