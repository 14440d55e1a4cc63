"""Cleaning pose sequences: each step a pure function ``PoseSequence -> PoseSequence``.

The steps compose; :func:`clean` runs the usual pipeline (threshold -> outliers -> gap filling ->
smoothing -> optional normalisation -> optional resampling). A keypoint is *present* when its
confidence is > 0; every step leaves missing points with confidence 0 and finite x, y (zeroed).
``keypoints_3d``, when there, goes through the same steps with the same mask.

Lengths that must not depend on the image resolution are in **torso lengths** (see
:func:`body_scale`); times are in frames where the step works on samples (windows, gaps) and in
seconds / hertz where it models a signal (One-Euro).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64, Bool
from robodance.errors import FormatError, UsageError
from robodance.limits import check_memory
from robodance.pose.sequence import PoseSequence
from robodance.pose.signal import interpolate_short_gaps, one_euro, short_gaps
from robodance.pose.skeleton import L_HIP, L_SHOULDER, NECK, R_HIP, R_SHOULDER

__all__ = [
    "SHOULDER_TO_TORSO",
    "body_scale",
    "clean",
    "denormalize",
    "fill_gaps",
    "normalize",
    "reject_outliers",
    "resample",
    "smooth_one_euro",
    "smooth_savgol",
    "threshold",
]

log = logging.getLogger(__name__)


#: Torso (neck to mid-hip) over shoulder width of an adult, for sequences without hips: Winter,
#: *Biomechanics and Motor Control of Human Movement*, 4th ed., fig. 4.1 (Drillis & Contini):
#: shoulder height 0.818 H - hip height 0.530 H = 0.288 H; shoulder width 0.259 H.
SHOULDER_TO_TORSO: Final[float] = 0.288 / 0.259

Smoother = Literal["none", "one-euro", "savgol"]


# -- helpers ------------------------------------------------------------------------------------


def _present(poses: PoseSequence) -> Bool:
    """(T, 18) True where confidence > 0."""
    return poses.confidence > 0


def _rebuild(poses: PoseSequence, xy: F64, conf: F64, xyz: F64 | None = None, **changes: Any) -> PoseSequence:
    """A new sequence from coordinates and confidences, zeroing coordinates of missing points."""
    missing = conf <= 0
    kp = np.empty((*conf.shape, 3), dtype=np.float32)
    kp[..., :2] = np.where(missing[..., None], 0.0, xy)
    kp[..., 2] = np.where(missing, 0.0, conf)
    k3 = None
    if xyz is not None:
        k3 = np.where(missing[..., None], 0.0, xyz).astype(np.float32)
    elif poses.keypoints_3d is not None:
        k3 = np.where(missing[..., None], 0.0, poses.keypoints_3d).astype(np.float32)
    return replace(poses, keypoints=kp, keypoints_3d=k3, **changes)


def _torso_lengths(xy: F64, present: Bool) -> F64:
    """(T,) neck to mid-hip length, NaN where the neck or a hip is missing."""
    ok = present[:, NECK] & present[:, R_HIP] & present[:, L_HIP]
    mid_hip = (xy[:, R_HIP] + xy[:, L_HIP]) / 2.0
    return np.where(ok, np.linalg.norm(xy[:, NECK] - mid_hip, axis=-1), np.nan)


def _scale_of(xy: F64, present: Bool, what: str) -> tuple[float, str]:
    torso = _torso_lengths(xy, present)
    torso = torso[np.isfinite(torso) & (torso > 0)]
    if torso.size:
        return float(np.median(torso)), "torso"
    ok = present[:, R_SHOULDER] & present[:, L_SHOULDER]
    width = np.linalg.norm(xy[ok, L_SHOULDER] - xy[ok, R_SHOULDER], axis=-1)
    width = width[width > 0]
    if width.size:
        return float(np.median(width)) * SHOULDER_TO_TORSO, "shoulders"
    raise FormatError(
        f"{what}: no frame shows the neck and both hips, or both shoulders; cannot size the body"
    )


def body_scale(poses: PoseSequence) -> tuple[float, str]:
    """The sequence's body length unit, in ``poses.frame`` units.

    Returns ``(length, source)``: the median neck-to-mid-hip distance over the frames that show
    the neck and both hips (``source == "torso"``); without such frames the median shoulder width
    times :data:`SHOULDER_TO_TORSO` (``"shoulders"``). Raises :class:`FormatError` with neither.
    """
    return _scale_of(poses.xy.astype(np.float64), _present(poses), _name(poses))


def _name(poses: PoseSequence) -> str:
    return str(poses.metadata.get("source", "pose sequence"))


def _check_positive(name: str, value: float, unit: str) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be > 0 {unit}, got {value!r}")


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[(start, stop)) of the runs of True in a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


# -- steps --------------------------------------------------------------------------------------


def threshold(poses: PoseSequence, min_confidence: float = 0.1) -> PoseSequence:
    """Mark keypoints with confidence below ``min_confidence`` (in [0, 1]) as missing."""
    if not 0.0 <= min_confidence <= 1.0:
        raise UsageError(f"min_confidence must lie in [0, 1], got {min_confidence!r}")
    conf = poses.confidence.astype(np.float64)
    conf = np.where(conf < min_confidence, 0.0, conf)
    return _rebuild(poses, poses.xy.astype(np.float64), conf)


def fill_gaps(
    poses: PoseSequence, max_gap: int = 5, method: Literal["linear", "cubic"] = "linear"
) -> PoseSequence:
    """Interpolate gaps of at most ``max_gap`` frames between present samples of a keypoint.

    Longer gaps, and gaps at the start or end, stay missing. ``method``: ``"linear"`` between
    the two neighbours, or ``"cubic"`` (a cubic spline through all present samples of the
    keypoint, scipy's not-a-knot). A filled point gets the lower confidence of its two neighbours.
    """
    if not (isinstance(max_gap, int) and max_gap >= 0):
        raise UsageError(f"max_gap must be a whole number of frames >= 0, got {max_gap!r}")
    if method not in ("linear", "cubic"):
        raise UsageError(f"gap filling method must be linear or cubic, got {method!r}")
    present = _present(poses)
    xy = poses.xy.astype(np.float64)
    conf = poses.confidence.astype(np.float64)
    xyz = None if poses.keypoints_3d is None else poses.keypoints_3d.astype(np.float64)
    t = np.arange(poses.num_frames)
    filled = 0
    for k in range(present.shape[1]):
        frames = np.flatnonzero(short_gaps(present[:, k], max_gap))
        if frames.size == 0:
            continue
        p = np.flatnonzero(present[:, k])
        left = np.searchsorted(p, frames) - 1
        conf[frames, k] = np.minimum(conf[p[left], k], conf[p[left + 1], k])
        for arr in (xy, xyz):
            if arr is None:
                continue
            if method == "linear" or p.size < 3:
                arr[:, k], _ = interpolate_short_gaps(arr[:, k], present[:, k], max_gap)
            else:
                from scipy.interpolate import CubicSpline

                arr[frames, k] = CubicSpline(p, arr[p, k], axis=0)(t[frames])
        filled += frames.size
    log.debug("filled %d keypoint samples in gaps of <= %d frames", filled, max_gap)
    return _rebuild(poses, xy, conf, xyz)


def _nan_median_filter(values: F64, window: int) -> tuple[F64, npt.NDArray[np.intp]]:
    """Running median over axis 0 ignoring NaN; also the count of non-NaN samples per window."""
    half = window // 2
    pad = np.full((half, *values.shape[1:]), np.nan)
    padded = np.concatenate([pad, values, pad])
    win = np.lib.stride_tricks.sliding_window_view(padded, window, axis=0)  # (T, ..., W)
    srt = np.sort(win, axis=-1)  # NaN sorts last
    n = np.sum(~np.isnan(win), axis=-1)
    lo = np.clip((n - 1) // 2, 0, window - 1)
    hi = np.clip(n // 2, 0, window - 1)
    med = (np.take_along_axis(srt, lo[..., None], -1) + np.take_along_axis(srt, hi[..., None], -1))[
        ..., 0
    ] / 2
    return med, n


def reject_outliers(poses: PoseSequence, window: int = 5, max_deviation: float = 0.5) -> PoseSequence:
    """Mark isolated jumps as missing: points farther than ``max_deviation`` torso lengths from
    the running median of their keypoint over ``window`` frames (odd, >= 3).

    A running median follows steady motion exactly (it is the middle sample of a monotonic
    window), so only spikes that last under half a window deviate from it. Windows with fewer
    than 3 present samples judge nothing.
    """
    if not (isinstance(window, int) and window >= 3 and window % 2 == 1):
        raise UsageError(f"outlier window must be an odd number of frames >= 3, got {window!r}")
    _check_positive("max_deviation", max_deviation, "torso lengths")
    present = _present(poses)
    if poses.num_frames < 3 or not present.any():
        return poses
    xy = poses.xy.astype(np.float64)
    try:
        scale, _ = body_scale(poses)
    except FormatError:
        log.info("%s: no torso or shoulders to size the body; outliers not checked", _name(poses))
        return poses
    values = np.where(present[..., None], xy, np.nan)
    # The sorted windows (T, 18, 2, W) float64 and their NaN mask are the peak.
    check_memory(9.0 * values.size * window, f"outlier window {window} ({poses.num_frames} frames)")
    med, n = _nan_median_filter(values, window)
    dev = np.linalg.norm(xy - med, axis=-1)  # (T, 18)
    outlier = present & (n[..., 0] >= 3) & (dev > max_deviation * scale)
    log.debug("rejected %d outlier keypoint samples", int(outlier.sum()))
    conf = np.where(outlier, 0.0, poses.confidence.astype(np.float64))
    return _rebuild(poses, xy, conf)


def smooth_one_euro(
    poses: PoseSequence, min_cutoff: float = 1.0, beta: float = 1.0, d_cutoff: float = 1.0
) -> PoseSequence:
    """One-Euro filter (Casiez, Roussel & Vogel, CHI 2012) per keypoint, skipping missing points.

    Args:
        min_cutoff: Cutoff frequency at rest, Hz (lower: smoother, more lag when slow).
        beta: Cutoff increase per unit of speed, Hz per (torso length / s) (higher: less lag
            when fast). Speed is measured in torso lengths so that ``beta`` does not depend on
            the image resolution.
        d_cutoff: Cutoff of the speed estimate, Hz.

    The filter restarts at a keypoint's first sample after a gap, so a point that reappears
    elsewhere is not dragged from where it vanished.
    """
    _check_positive("min_cutoff", min_cutoff, "Hz")
    _check_positive("d_cutoff", d_cutoff, "Hz")
    if not (math.isfinite(beta) and beta >= 0):
        raise UsageError(f"beta must be >= 0 Hz per torso length/s, got {beta!r}")
    present = _present(poses)
    try:
        scale, _ = body_scale(poses)
    except FormatError:
        scale = 1.0

    def run(values: F64, unit: float) -> F64:
        return one_euro(values, poses.fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff,
                        points=True, speed_unit=unit, present=present)  # fmt: skip

    if poses.num_frames < 2:
        return poses
    xy = run(poses.xy.astype(np.float64), scale)
    xyz = None
    if poses.keypoints_3d is not None:
        k3 = poses.keypoints_3d.astype(np.float64)
        scale3, _ = _safe_scale(k3, present)
        xyz = run(k3, scale3)
    return _rebuild(poses, xy, poses.confidence.astype(np.float64), xyz)


def _safe_scale(values: F64, present: Bool) -> tuple[float, str]:
    try:
        return _scale_of(values, present, "keypoints_3d")
    except FormatError:
        return 1.0, "none"


def smooth_savgol(poses: PoseSequence, window: int = 9, order: int = 2) -> PoseSequence:
    """Savitzky-Golay smoothing (``window`` frames, odd; polynomial ``order`` < window) over each
    run of present samples of a keypoint; runs shorter than the window use the longest odd window
    that fits (if it exceeds ``order`` + 1), shorter runs stay as they are."""
    if not (isinstance(window, int) and window >= 3 and window % 2 == 1):
        raise UsageError(f"Savitzky-Golay window must be an odd number of frames >= 3, got {window!r}")
    if not (isinstance(order, int) and 0 <= order < window):
        raise UsageError(f"Savitzky-Golay order must be in [0, window), got {order!r}")
    from scipy.signal import savgol_filter

    present = _present(poses)
    arrays = [poses.xy.astype(np.float64)]
    if poses.keypoints_3d is not None:
        arrays.append(poses.keypoints_3d.astype(np.float64))
    for k in range(present.shape[1]):
        for start, stop in _runs(present[:, k]):
            n = stop - start
            w = min(window, n if n % 2 else n - 1)
            if w <= order + 1 or w < 3:
                continue
            for arr in arrays:
                arr[start:stop, k] = savgol_filter(arr[start:stop, k], w, order, axis=0, mode="interp")
    return _rebuild(
        poses, arrays[0], poses.confidence.astype(np.float64), arrays[1] if len(arrays) > 1 else None
    )


def normalize(poses: PoseSequence) -> PoseSequence:
    """Body-normalise: origin at the neck in every frame, y up, unit = :func:`body_scale`.

    Frames without a neck use the midpoint of the shoulders; frames with neither take the origin
    interpolated from the nearest frames that have one. The scale and the median neck position
    go to ``metadata["normalization"]`` so that :func:`denormalize` can invert the scaling (the
    per-frame translation is not kept). A sequence already ``"normalized"`` is returned as is.
    """
    if poses.frame == "normalized":
        return poses
    present = _present(poses)
    xy = poses.xy.astype(np.float64)
    scale, source = body_scale(poses)
    origin = np.full((poses.num_frames, 2), np.nan)
    sh = present[:, R_SHOULDER] & present[:, L_SHOULDER]
    origin[sh] = (xy[sh, R_SHOULDER] + xy[sh, L_SHOULDER]) / 2.0
    origin[present[:, NECK]] = xy[present[:, NECK], NECK]
    known = np.flatnonzero(~np.isnan(origin[:, 0]))
    if known.size == 0:
        raise FormatError(f"{_name(poses)}: no frame shows the neck or both shoulders; cannot normalise")
    t = np.arange(poses.num_frames)
    for d in range(2):
        origin[:, d] = np.interp(t, known, origin[known, d])
    out = (xy - origin[:, None, :]) / scale
    out[..., 1] *= -1.0  # y down (pixels) -> y up
    meta = dict(poses.metadata)
    meta["normalization"] = {
        "scale_px": scale,
        "scale_source": source,
        "origin": "neck",
        "origin_median_px": np.median(origin, axis=0).tolist(),
        "image_size": list(poses.image_size) if poses.image_size else None,
    }
    return _rebuild(
        poses, out, poses.confidence.astype(np.float64), frame="normalized", image_size=None, metadata=meta
    )


def denormalize(
    poses: PoseSequence,
    *,
    image_size: tuple[int, int] | None = None,
    scale: float | None = None,
    origin: tuple[float, float] | F64 | None = None,
) -> PoseSequence:
    """Back from ``"normalized"`` to ``"pixels"`` (the inverse of :func:`normalize` up to the
    per-frame translation).

    Args:
        image_size: (width, height) px; default the one :func:`normalize` recorded, else 640x480.
        scale: px per torso length; default the recorded one, else a fifth of the image height.
        origin: Where the neck goes, px: (2,) for every frame or (T, 2); default the recorded
            median neck position, else (width / 2, height / 3).
    """
    if poses.frame == "pixels":
        return poses
    rec = poses.metadata.get("normalization") or {}
    size = image_size or (tuple(rec["image_size"]) if rec.get("image_size") else (640, 480))
    w, h = int(size[0]), int(size[1])
    s = scale if scale is not None else float(rec.get("scale_px", h / 5.0))
    _check_positive("scale", s, "px per torso length")
    o = np.asarray(origin if origin is not None else rec.get("origin_median_px", (w / 2.0, h / 3.0)), float)
    if o.shape not in ((2,), (poses.num_frames, 2)):
        raise UsageError(f"origin must have shape (2,) or ({poses.num_frames}, 2), got {o.shape}")
    xy = poses.xy.astype(np.float64).copy()
    xy[..., 1] *= -1.0
    out = xy * s + (o[:, None, :] if o.ndim == 2 else o)
    meta = {k: v for k, v in poses.metadata.items() if k != "normalization"}
    return _rebuild(
        poses, out, poses.confidence.astype(np.float64), frame="pixels", image_size=(w, h), metadata=meta
    )


def resample(poses: PoseSequence, fps: float) -> PoseSequence:
    """Resample to ``fps`` (> 0) keeping the duration: ``round(T * fps / poses.fps)`` frames.

    A keypoint is interpolated linearly between the two nearest input frames when both have it,
    else taken from the nearer one (present or not). Float labels are interpolated linearly,
    other labels (integer codes, booleans, strings) take the nearest frame's value.
    """
    _check_positive("fps", fps, "frames per second")
    if abs(fps - poses.fps) < 1e-9 or poses.num_frames == 0:
        return replace(poses, fps=float(fps))
    t_in = poses.num_frames
    t_out = max(1, round(t_in * fps / poses.fps))
    # About ten float64 copies of (T', 18, 3) (xy, confidence, 3-D points and interpolation
    # temporaries) are alive at the peak.
    dims = 3 + (3 if poses.keypoints_3d is not None else 0)
    check_memory(
        10.0 * t_out * poses.xy.shape[1] * dims * 8,
        f"fps {fps:g} ({t_out} frames from {t_in} at {poses.fps:g} fps)",
    )
    pos = np.minimum(np.arange(t_out) * (poses.fps / fps), t_in - 1)  # input frame units
    i0 = np.floor(pos).astype(np.intp)
    i1 = np.minimum(i0 + 1, t_in - 1)
    frac = pos - i0
    near = np.where(frac < 0.5, i0, i1)
    present = _present(poses)
    both = present[i0] & present[i1]  # (T', 18)
    w = frac[:, None]

    def interp(arr: F64) -> F64:  # (T, 18, D) -> (T', 18, D)
        lerp = arr[i0] * (1 - w[..., None]) + arr[i1] * w[..., None]
        out: F64 = np.where(both[..., None], lerp, arr[near])
        return out

    xy = interp(poses.xy.astype(np.float64))
    c = poses.confidence.astype(np.float64)
    conf = np.where(both, c[i0] * (1 - w) + c[i1] * w, c[near])
    xyz = None if poses.keypoints_3d is None else interp(poses.keypoints_3d.astype(np.float64))
    labels: dict[str, npt.NDArray[Any]] = {}
    for name, arr in poses.labels.items():
        if arr.dtype.kind == "f":
            a = arr.astype(np.float64)
            labels[name] = (a[i0] * (1 - frac) + a[i1] * frac).astype(arr.dtype)
        else:
            labels[name] = arr[near]
    return _rebuild(poses, xy, conf, xyz, fps=float(fps), labels=labels)


def clean(
    poses: PoseSequence,
    *,
    min_confidence: float = 0.1,
    outliers: bool = True,
    outlier_window: int = 5,
    outlier_deviation: float = 0.5,
    max_gap: int = 5,
    interpolation: Literal["linear", "cubic"] = "linear",
    smoother: Smoother = "one-euro",
    min_cutoff: float = 1.0,
    beta: float = 1.0,
    savgol_window: int = 9,
    savgol_order: int = 2,
    normalize_body: bool = False,
    fps: float | None = None,
) -> PoseSequence:
    """The usual pipeline, in this order (each step documented at its function):

    :func:`threshold` (``min_confidence``; 0 skips it) -> :func:`reject_outliers` (when
    ``outliers``) -> :func:`fill_gaps` (``max_gap`` frames; 0 skips it) -> smoothing
    (``smoother``: :func:`smooth_one_euro`, :func:`smooth_savgol` or none) -> :func:`normalize`
    (when ``normalize_body``) -> :func:`resample` (when ``fps`` is given).
    """
    if smoother not in ("none", "one-euro", "savgol"):
        raise UsageError(f"smoother must be none, one-euro or savgol, got {smoother!r}")
    out = poses
    if min_confidence > 0:
        out = threshold(out, min_confidence)
    if outliers:
        out = reject_outliers(out, outlier_window, outlier_deviation)
    if max_gap > 0:
        out = fill_gaps(out, max_gap, interpolation)
    if smoother == "one-euro":
        out = smooth_one_euro(out, min_cutoff, beta)
    elif smoother == "savgol":
        out = smooth_savgol(out, savgol_window, savgol_order)
    if normalize_body:
        out = normalize(out)
    if fps is not None:
        out = resample(out, fps)
    return out
