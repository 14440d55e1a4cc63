"""Time-warp a pose sequence onto a beat grid: strokes on beats, phrases on the sam, laya from tempo.

A generated dance has its own rhythm: its strokes (movement accents) come at a natural rate, not
on any music's beats. This module bends its time axis, monotonically and smoothly, so that its
strokes land on the beats of a track. No frame is reordered or dropped out of order: output frame
``k`` shows the source at time ``warp(k / fps)``, and ``warp`` is strictly increasing.

1. **Accents.** A stroke lands where the mean joint speed has a local minimum (the pose is hit,
   the movement turns): exactly Bailando's *motion beat* (:mod:`robodance.music.metrics`), so the
   score we are measured by counts what we align. Each accent's strength is its depth (how far the
   speed falls from the neighbouring peaks), normalised to 0..1; minima shallower than 10 % of the
   median depth are wiggles, not strokes, and are not aligned. ``accent="peak"`` aligns the speed
   maxima instead (the middle of a stroke), for robots or styles where the swing should be on the
   beat.
2. **Laya.** The speed of the dance follows the tempo: the grid is subdivided into 1, 2 or 4
   strokes per beat (the first, second and third speeds of an adavu), whichever needs the least
   uniform stretch ``g`` of the source's natural stroke rate. Half time (1 stroke every 2 beats)
   only when even one per beat would speed the dance up more than twice: every beat without a
   stroke costs beat alignment, and a dance slower than the music reads as off the beat. A fast
   song therefore makes a fast dance; ``robodance check`` says if the robot cannot follow, and
   ``laya=0.5`` asks for half time.
3. **Matching.** Dynamic programming picks a monotone set of (accent, grid point) pairs that
   maximises: matched on-beat points (weight 1) and off-beat subdivisions (0.5), plus a bonus for
   strong accents (phrase ends, long stills) on the sam, minus a penalty ``(log slope)²`` on each
   segment's stretch and a small cost per skipped accent. Every segment's stretch relative to
   ``g`` is bounded by ``max_stretch``.
4. **Warp.** A smooth (C¹), strictly increasing map through every matched pair, so each matched
   accent lands on its beat, extended at the ends with the uniform stretch. Within 80 ms of every
   pair its slope is symmetric about the pair and dips to half at it (:class:`Warp`): the output's
   speed is the source's times the slope, so the dance slows into each beat and out of it, and
   the stroke's stop lands on the beat even where the generated speed minimum was shallow; the
   rest of the stretching happens mid-stroke.
5. **Resampling.** Keypoints are interpolated linearly at the warped source times; a keypoint is
   missing (confidence 0) if it is missing in either neighbouring source frame. The ``beat`` label
   becomes the music's beat position (:meth:`~robodance.music.beats.BeatGrid.beat_position`);
   other labels take the nearest source frame's value.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import UsageError
from robodance.music.beats import BeatGrid
from robodance.music.metrics import SPEED_SIGMA, beat_alignment_score, motion_beats, smoothed_speed
from robodance.pose.sequence import PoseSequence

__all__ = [
    "Accents",
    "AlignReport",
    "Warp",
    "align_to_grid",
    "choose_laya",
    "find_accents",
    "fit_warp",
    "parse_laya",
    "warp_poses",
]

log = logging.getLogger(__name__)

#: Strokes per beat that ``laya="auto"`` may choose, and the Carnatic names of 1, 2 and 4.
LAYA_STROKES: dict[str, float] = {"half": 0.5, "first": 1.0, "second": 2.0, "third": 4.0}

_SKIP_COST = 0.3  # per source accent left unmatched between two matched ones (an off-grid stroke)
_SLOPE_WEIGHT = 4.0  # per segment, times (log stretch)²: a 20 % stretch costs 0.13 of a matched beat
_SAM_BONUS = 1.0  # times the accent strength, for an accent matched to a sam
_MAX_SKIP = 3  # accents or grid points one segment may skip
#: How much the dance slows into a matched beat: the warp's slope halves there (:class:`Warp`).
#: Generated dances have shallow speed minima that a plain warp does not keep on their beats
#: (resampling moves them); with the dip their BAS rose from about 0.57 to 0.77 on a default-preset
#: model (4 tempi, 2 seeds); bench/bench_music.py reports the shipped model with and without it.
DWELL = 0.5
#: Below this uniform stretch (the dance sped up more than 2x) ``auto`` dances in half time.
_HALF_TIME_BELOW = 0.5


@dataclass(frozen=True)
class Accents:
    """Movement accents of a pose sequence.

    Attributes:
        times: (A,) float64 s, increasing.
        strength: (A,) float64 in [0, 1]; 1 = the deepest stop of the sequence.
    """

    times: F64
    strength: F64

    @property
    def period(self) -> float:
        """Median interval between accents, s (NaN with fewer than two)."""
        return float(np.median(np.diff(self.times))) if self.times.shape[0] > 1 else float("nan")


def find_accents(poses: PoseSequence, *, accent: Literal["stop", "peak"] = "stop") -> Accents:
    """Accents of ``poses`` (module doc, step 1)."""
    from scipy.signal import argrelextrema

    speed = smoothed_speed(poses.xy, poses.fps, poses.confidence, sigma=SPEED_SIGMA)
    if speed.shape[0] < 3:
        return Accents(np.zeros(0), np.zeros(0))
    if accent == "stop":
        (idx,) = argrelextrema(speed, np.less)
        (peaks,) = argrelextrema(speed, np.greater)
    elif accent == "peak":
        (idx,) = argrelextrema(speed, np.greater)
        (peaks,) = argrelextrema(speed, np.less)
    else:
        raise UsageError(f"accent must be 'stop' or 'peak', got {accent!r}")
    if idx.size == 0:
        return Accents(np.zeros(0), np.zeros(0))
    sign = 1.0 if accent == "stop" else -1.0
    # Depth: from the mean of the neighbouring opposite extrema (or the edges) to the accent.
    ext = np.concatenate([[0], peaks, [speed.shape[0] - 1]])
    pos = np.searchsorted(ext, idx)
    left = speed[ext[np.clip(pos - 1, 0, ext.size - 1)]]
    right = speed[ext[np.clip(pos, 0, ext.size - 1)]]
    depth = sign * (0.5 * (left + right) - speed[idx])
    depth = np.maximum(depth, 0.0)
    keep = depth > 0.1 * float(np.median(depth)) if np.any(depth > 0) else depth > 0
    idx, depth = idx[keep], depth[keep]
    if idx.size == 0:
        return Accents(np.zeros(0), np.zeros(0))
    return Accents(idx.astype(np.float64) / poses.fps, depth / float(depth.max()))


@dataclass(frozen=True)
class Warp:
    """A strictly increasing map from output (music) time to source (dance) time.

    The output's speed is the source's times ``warp'``, so the slope near a knot decides where the
    output's speed minimum lands. Within ``plateau`` s of each knot the slope is symmetric about it:
    the knot's slope, dipped by the factor ``1 - dwell`` at the knot itself (a ``cos²`` dip, flat
    at its edges). Without a dip (``dwell=0``) a minimum on a knot stays there; with it, the dance
    also *lands* on the knot (it slows into the beat and out of it), which makes the stroke's stop
    fall on the beat even where the source's speed minimum was shallow. Between the plateaus the
    slope moves smoothly (smoothstep) from one knot's to the next's, plus a ``sin²`` bump that makes
    the segment end exactly on the next knot. The knot slopes are the geometric means of the
    neighbouring segments' mean slopes (the uniform one, ``1 / stretch``, at the two ends, which is
    also the slope outside the knots).

    Attributes:
        knots_out: (K,) float64 output times of the knots, s, strictly increasing.
        knots_src: (K,) float64 source times of the knots, s, strictly increasing.
        stretch: The uniform stretch ``g`` (output s per source s) used outside the knots.
        plateau: Half-width of the symmetric stretch around each knot, s (at most a sixth of the
            segment beside it).
        dwell: Depth of the slope's dip at each knot, 0 (none) to < 1.
    """

    knots_out: F64
    knots_src: F64
    stretch: float
    plateau: float = 0.08
    dwell: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.dwell < 1.0:
            raise UsageError(f"dwell must be in [0, 1), got {self.dwell}")
        out, src = np.asarray(self.knots_out, np.float64), np.asarray(self.knots_src, np.float64)
        object.__setattr__(self, "knots_out", out)
        object.__setattr__(self, "knots_src", src)
        table = _warp_table(out, src, 1.0 / self.stretch, self.plateau, self.dwell)
        object.__setattr__(self, "_table", table)

    def __call__(self, t: F64 | float) -> F64:
        """Source time (s) for output times ``t`` (s)."""
        tt = np.asarray(t, dtype=np.float64)
        slope = 1.0 / self.stretch
        if self.knots_out.shape[0] < 2:
            base = self.knots_src[0] - self.knots_out[0] * slope if self.knots_out.size else 0.0
            return np.asarray(base + tt * slope)
        grid_out, grid_src = self._table  # type: ignore[attr-defined]
        inside = np.interp(tt, grid_out, grid_src)
        before = self.knots_src[0] + (tt - self.knots_out[0]) * slope
        after = self.knots_src[-1] + (tt - self.knots_out[-1]) * slope
        return np.asarray(
            np.where(tt < self.knots_out[0], before, np.where(tt > self.knots_out[-1], after, inside))
        )


def _warp_table(out: F64, src: F64, end_slope: float, plateau: float, dwell: float) -> tuple[F64, F64]:
    """The warp between its first and last knot as a 1 ms table ``(output times, source times)``."""
    if out.shape[0] < 2:
        return out, src
    secant = np.diff(src) / np.diff(out)
    c = np.empty(out.shape[0])
    c[0] = c[-1] = end_slope
    c[1:-1] = np.sqrt(secant[:-1] * secant[1:])
    grids_out, grids_src = [out[:1]], [src[:1]]
    for k in range(out.shape[0] - 1):
        length, rise = out[k + 1] - out[k], src[k + 1] - src[k]
        n = max(8, int(np.ceil(length / 0.001)))
        u = np.linspace(0.0, 1.0, n + 1)
        half = min(plateau, length / 6)
        for _ in range(6):  # shrink the plateaus until the slope stays clearly positive
            slope = _segment_slope(u * length, length, half, c[k], c[k + 1], rise, dwell)
            if slope.min() > 0.2 * (1 - dwell) * min(c[k], c[k + 1], rise / length):
                break
            half /= 2
        # Integrate (trapezoid) and scale to land exactly on the next knot.
        inc = 0.5 * (slope[1:] + slope[:-1]) * np.diff(u * length)
        inc *= rise / inc.sum()
        grids_out.append(out[k] + u[1:] * length)
        grids_src.append(src[k] + np.cumsum(inc))
        grids_src[-1][-1] = src[k + 1]
    return np.concatenate(grids_out), np.concatenate(grids_src)


def _segment_slope(
    x: F64, length: float, half: float, c0: float, c1: float, rise: float, dwell: float
) -> F64:
    """``warp'`` over one segment at ``x`` (s from its start): dwell dips, smoothstep, bump."""
    mid = length - 2 * half
    u = np.clip((x - half) / mid, 0.0, 1.0)
    step = u * u * (3 - 2 * u)
    bump = np.sin(np.pi * u) ** 2
    # The dips: cos² from (1 - dwell) at the knot up to 1 at ``half`` from it, flat there.
    near0 = np.where(x < half, np.cos(0.5 * np.pi * np.clip(x / half, 0, 1)) ** 2, 0.0)
    near1 = np.where(x > length - half, np.cos(0.5 * np.pi * np.clip((length - x) / half, 0, 1)) ** 2, 0.0)
    slope = np.where(x < half, c0 * (1 - dwell * near0), np.where(x > length - half, c1 * (1 - dwell * near1),
                     c0 + (c1 - c0) * step))  # fmt: skip
    # The bump's height makes the integral over the segment equal to its rise: each dip stretch
    # integrates to c * half * (1 - dwell / 2), the smoothstep and the bump to 1/2 over the middle.
    beta = 2.0 / mid * (rise - (c0 + c1) * (half * (1 - dwell / 2) + mid / 2))
    return np.asarray(slope + beta * bump)


@dataclass(frozen=True)
class AlignReport:
    """What :func:`align_to_grid` did.

    Attributes:
        strokes_per_beat: Laya chosen (0.5, 1, 2 or 4).
        stretch: Uniform stretch g (output s per source s; > 1 slows the dance down).
        accents: Source accents found.
        matched: Accents placed on grid points.
        beats: Music beats inside the dance.
        beats_hit: Music beats with an accent matched onto them.
        sams_hit: Sams with an accent matched onto them.
        source_span: (start, end) of the source used, s.
        bas_before: BAS of the source played at uniform stretch g, against the beats.
        bas_after: BAS of the warped dance against the beats.
    """

    strokes_per_beat: float
    stretch: float
    accents: int
    matched: int
    beats: int
    beats_hit: int
    sams_hit: int
    source_span: tuple[float, float]
    bas_before: float
    bas_after: float

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["source_span"] = [round(x, 4) for x in self.source_span]
        # NaN (a BAS with no beat inside the dance) becomes null: metadata must be strict JSON.
        return {k: (None if v != v else round(v, 4)) if isinstance(v, float) else v for k, v in d.items()}


def _grid_points(grid: BeatGrid, strokes_per_beat: float) -> tuple[F64, F64, npt.NDArray[np.bool_]]:
    """Target points (s), their weight (1 on a beat, 0.5 between) and whether each is a sam."""
    beats, sam = grid.beats, grid.is_downbeat
    if strokes_per_beat < 1:  # one stroke per 2 beats, on the sam's parity
        even = (grid.cycle_position % 2) == 0
        return beats[even], np.ones(int(even.sum())), sam[even]
    sub = round(strokes_per_beat)
    if sub == 1 or beats.shape[0] < 2:
        return beats, np.ones(beats.shape[0]), sam
    frac = np.arange(sub) / sub
    pts = (beats[:-1, None] + np.diff(beats)[:, None] * frac[None, :]).ravel()
    pts = np.concatenate([pts, beats[-1:]])
    weight = np.where(np.arange(pts.shape[0]) % sub == 0, 1.0, 0.5)
    is_sam = np.zeros(pts.shape[0], dtype=bool)
    is_sam[::sub] = sam
    return pts, weight, is_sam


def choose_laya(accent_period: float, beat_period: float) -> float:
    """Strokes per beat (module doc, step 2) for a source stroke period and a beat period (s)."""
    if not math.isfinite(accent_period) or accent_period <= 0:
        return 1.0
    best = min((1.0, 2.0, 4.0), key=lambda k: abs(math.log((beat_period / k) / accent_period)))
    if best == 1.0 and beat_period / accent_period < _HALF_TIME_BELOW:
        return 0.5
    return best


def fit_warp(
    accents: Accents,
    grid: BeatGrid,
    *,
    source_duration: float,
    duration: float | None = None,
    strokes_per_beat: float | None = None,
    max_stretch: float = 1.35,
    dwell: float = DWELL,
) -> tuple[Warp, float, list[tuple[int, int]], tuple[F64, F64, npt.NDArray[np.bool_]]]:
    """Fit the warp (module doc, steps 2-4).

    Args:
        accents: Source accents (:func:`find_accents`).
        grid: The music's beats.
        source_duration: Length of the source, s; the warp never reads past it if it can help it.
        duration: Output length, s (default: the track's).
        strokes_per_beat: Force the laya (0.5, 1, 2, 4); None chooses it.
        max_stretch: Bound on each segment's stretch relative to the uniform one (> 1).
        dwell: How much the dance slows into each matched beat (:class:`Warp`).

    Returns:
        ``(warp, strokes_per_beat, pairs, (points, weights, is_sam))``; ``pairs`` are (accent
        index, grid point index) of the matched accents.
    """
    if max_stretch <= 1:
        raise UsageError(f"max_stretch must be > 1, got {max_stretch}")
    out_dur = grid.duration if duration is None else duration
    spb = strokes_per_beat or choose_laya(accents.period, grid.period)
    pts, weight, is_sam = _grid_points(grid, spb)
    target_period = grid.period / spb
    g = target_period / accents.period if math.isfinite(accents.period) and accents.period > 0 else 1.0
    a = accents.times * g  # source accents on the output time scale
    n, m = a.shape[0], pts.shape[0]
    src_len = source_duration * g  # stretched source length
    if n < 2 or m < 2:
        return Warp(np.array([0.0]), np.array([0.0]), g), spb, [], (pts, weight, is_sam)

    neg = -np.inf
    # Back-pointers as int8 steps (1.._MAX_SKIP) and only the last _MAX_SKIP + 1 score rows: a
    # 20-minute song's table stays within tens of MB.
    back_di = np.zeros((n, m), dtype=np.int8)
    back_dj = np.zeros((n, m), dtype=np.int8)
    rows: list[F64] = []
    gain_sam = _SAM_BONUS * is_sam
    # End: the source must last until the output ends (a_i + (D - p_j) <= stretched length).
    end_room = src_len + 1e-9 - (out_dur - pts)
    best, best_at = neg, (-1, -1)
    log_max = math.log(max_stretch)
    for i in range(n):
        gain = weight + gain_sam * accents.strength[i]
        # Start: the source must hold enough motion before the first matched accent (a_i >= p_j).
        row = np.where(a[i] >= pts - 1e-9, gain, neg)
        for di in range(1, min(_MAX_SKIP, i) + 1):
            da = a[i] - a[i - di]
            if da <= 0:
                continue
            prev_row = rows[-di]
            for dj in range(1, min(_MAX_SKIP, m - 1) + 1):
                log_slope = np.log((pts[dj:] - pts[:-dj]) / da)
                cand = prev_row[:-dj] + gain[dj:] - _SLOPE_WEIGHT * log_slope**2 - _SKIP_COST * (di - 1)
                cand = np.where(np.abs(log_slope) <= log_max, cand, neg)
                better = cand > row[dj:]
                if better.any():
                    js = np.flatnonzero(better) + dj
                    row[js] = cand[better]
                    back_di[i, js], back_dj[i, js] = di, dj
        final = np.where(a[i] <= end_room, row, neg)
        j = int(np.argmax(final))
        if final[j] > best:
            best, best_at = float(final[j]), (i, j)
        rows.append(row)
        if len(rows) > _MAX_SKIP:
            rows.pop(0)
    if not math.isfinite(best):
        log.warning("no beat alignment fits the source (%.1f s for %.1f s of music); uniform stretch only",
                    source_duration, out_dur)  # fmt: skip
        return Warp(np.array([0.0]), np.array([0.0]), g), spb, [], (pts, weight, is_sam)
    i, j = best_at
    pairs: list[tuple[int, int]] = []
    while True:
        pairs.append((i, j))
        di, dj = int(back_di[i, j]), int(back_dj[i, j])
        if di == 0:
            break
        i, j = i - di, j - dj
    pairs.reverse()
    ai = np.array([p[0] for p in pairs])
    pj = np.array([p[1] for p in pairs])
    knots_out, knots_src = pts[pj], accents.times[ai]
    return Warp(knots_out, knots_src, g, dwell=dwell), spb, pairs, (pts, weight, is_sam)


def warp_poses(poses: PoseSequence, warp: Warp, duration: float, *, fps: float | None = None) -> PoseSequence:
    """Resample ``poses`` at ``warp(k / fps)`` for ``k < round(duration * fps)`` (module doc, step 5).

    Source times outside the sequence are clamped to its ends (the pose holds).
    """
    out_fps = float(fps or poses.fps)
    n = max(1, round(duration * out_fps))
    t = np.arange(n) / out_fps
    s = np.clip(warp(t) * poses.fps, 0.0, poses.num_frames - 1)  # fractional source frames
    lo = np.floor(s).astype(np.int64)
    hi = np.minimum(lo + 1, poses.num_frames - 1)
    w = (s - lo)[:, None, None]
    kp = poses.keypoints
    out = (1 - w) * kp[lo] + w * kp[hi]
    # A keypoint seen on one side only is not interpolated from a meaningless x, y: it takes the
    # side it is seen on when the time falls on that frame, and is missing (confidence 0) between.
    c_lo, c_hi, wl = kp[lo, :, 2], kp[hi, :, 2], w[..., 0]
    both = (c_lo > 0) & (c_hi > 0)
    on_lo, on_hi = wl < 1e-6, wl > 1 - 1e-6
    out[..., :2] = np.where((~both & on_lo)[..., None], kp[lo, :, :2], out[..., :2])
    out[..., :2] = np.where((~both & on_hi)[..., None], kp[hi, :, :2], out[..., :2])
    out[..., 2] = np.where(both, out[..., 2], np.where(on_lo, c_lo, np.where(on_hi, c_hi, 0.0)))
    k3 = None
    if poses.keypoints_3d is not None:
        k3 = ((1 - w) * poses.keypoints_3d[lo] + w * poses.keypoints_3d[hi]).astype(np.float32)
    nearest = np.rint(s).astype(np.int64)
    labels = {name: arr[nearest] for name, arr in poses.labels.items()}
    return poses.with_(keypoints=out.astype(np.float32), fps=out_fps, keypoints_3d=k3, labels=labels)


def parse_laya(laya: str | float) -> float | None:
    """Strokes per beat for a ``--laya`` value (None for ``auto``); UsageError when unknown."""
    if isinstance(laya, str):
        if laya == "auto":
            return None
        if laya in LAYA_STROKES:
            return LAYA_STROKES[laya]
        try:
            laya = float(laya)
        except ValueError:
            raise UsageError(
                f"unknown laya {laya!r}; valid: auto, {', '.join(LAYA_STROKES)} or 0.5, 1, 2, 4"
            ) from None
    spb = float(laya)
    if spb not in (0.5, 1.0, 2.0, 4.0):
        raise UsageError(f"strokes per beat must be 0.5, 1, 2 or 4, got {laya:g}")
    return spb


def align_to_grid(
    poses: PoseSequence,
    grid: BeatGrid,
    *,
    duration: float | None = None,
    laya: str | float = "auto",
    accent: Literal["stop", "peak"] = "stop",
    max_stretch: float = 1.35,
    dwell: float = DWELL,
) -> tuple[PoseSequence, AlignReport]:
    """Warp ``poses`` onto ``grid`` (the whole module); returns the dance and a report.

    Args:
        poses: The source dance; it should be longer than the music (about 1.5x covers any laya).
        grid: The music's beats.
        duration: Output length, s (default: the track's).
        laya: ``auto``, ``half``, ``first``/``second``/``third`` (0.5, 1, 2, 4 strokes per beat) or
            one of those numbers.
        accent: What to put on the beat: ``stop`` (speed minima) or ``peak`` (speed maxima).
        max_stretch: Bound on local stretch relative to the uniform one.
        dwell: How much the dance slows into each matched beat, 0 to < 1 (:class:`Warp`).
    """
    out_dur = grid.duration if duration is None else float(duration)
    spb = parse_laya(laya)
    acc = find_accents(poses, accent=accent)
    warp, spb_used, pairs, (_pts, weight, is_sam) = fit_warp(
        acc, grid, source_duration=poses.duration, duration=out_dur, strokes_per_beat=spb,
        max_stretch=max_stretch, dwell=dwell,
    )  # fmt: skip
    out = warp_poses(poses, warp, out_dur)
    out = out.with_(
        labels={
            **out.labels,
            "beat": grid.beat_position(np.arange(out.num_frames) / out.fps).astype(np.float32),
        }
    )
    # Report.
    beats_in = grid.beats[(grid.beats >= 0) & (grid.beats <= out_dur)]
    matched_pts = {p[1] for p in pairs}
    on_beat = [j for j in matched_pts if weight[j] == 1.0]
    uniform = Warp(np.array([0.0]), np.array([float(warp(0.0)[()])]), warp.stretch)
    before = warp_poses(poses, uniform, out_dur)
    bas_before = beat_alignment_score(
        motion_beats(before.xy, before.fps, before.confidence), grid.beats, span=(0.0, out_dur)
    )
    bas_after = beat_alignment_score(
        motion_beats(out.xy, out.fps, out.confidence), grid.beats, span=(0.0, out_dur)
    )
    src = warp(np.array([0.0, out_dur]))
    report = AlignReport(
        strokes_per_beat=spb_used,
        stretch=warp.stretch,
        accents=int(acc.times.shape[0]),
        matched=len(pairs),
        beats=int(beats_in.shape[0]),
        beats_hit=len(on_beat),
        sams_hit=int(sum(1 for j in matched_pts if is_sam[j])),
        source_span=(float(src[0]), float(src[1])),
        bas_before=bas_before,
        bas_after=bas_after,
    )
    log.debug("aligned %d of %d accents onto %d beats (%g strokes/beat, stretch %.2f): BAS %.3f -> %.3f",
             report.matched, report.accents, report.beats, spb_used, warp.stretch, bas_before, bas_after)  # fmt: skip
    return out, report
