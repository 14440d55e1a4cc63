"""Evaluate exported generator models against real dance: FID_k, FID_g, Div, jerk, bones, accuracy.

Models are evaluated through the ONNX runtime (:class:`~robodance.generate.runtime.Generator`), so
evaluation needs no torch. Recipe (see :mod:`robodance.generate.metrics` for each metric):

1. The real data is normalised, resampled to the model's fps and cut into non-overlapping windows
   of ``window`` seconds.
2. Each model generates ``samples`` dances of ``seconds`` seconds (seeds ``seed .. seed+samples-1``,
   built-in primes), cut into windows the same way.
3. Features are z-scored with the statistics of all real windows. FID compares a model's windows
   with all real windows; the **floor** compares two halves of the real data (sequences alternately
   assigned; one sequence is split in time), so a model can only be judged against it. With fewer
   than :data:`MIN_FLOOR_WINDOWS` windows in either half there is no floor (its figures are
   ``None``, "–" in the table) and a warning says how much real data it needs.
4. The next-frame accuracy runs each model teacher-forced on up to ``accuracy_frames`` real frames.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from robodance._types import F32, F64
from robodance.errors import FormatError, UsageError
from robodance.generate import metrics
from robodance.generate.data import resample, sequences_of, to_normalized
from robodance.generate.runtime import Generator
from robodance.io import PathLike
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES
from robodance.progress import progress

__all__ = ["MIN_FLOOR_WINDOWS", "REPORT_FORMAT", "FeatureSet", "evaluate", "to_markdown"]

log = logging.getLogger(__name__)

REPORT_FORMAT: Final[str] = "robodance.evaluation"
#: Windows each half of the real data needs for a floor. A chosen minimum, not a measured one:
#: Div averages the n(n-1)/2 pairwise distances (0 for one window, a single distance for two) and
#: FID's covariances from n windows have rank n - 1, so below a handful of windows a "floor" is
#: sampling noise; 8 windows give 28 pairs (with 4 s windows, about a minute of real data).
MIN_FLOOR_WINDOWS: Final[int] = 8
_METRICS: Final = ("fid_k", "fid_g", "div_k", "div_g", "jerk", "bone_cv", "speed")


@dataclass(frozen=True)
class FeatureSet:
    """Per-window features of a set of windows."""

    kinetic: F64  # (n, 3 J)
    geometric: F64  # (n, G)
    jerk: F64  # (n,)
    bone_cv: F64  # (n,)
    speed: F64  # (n,) mean joint speed, torso lengths / s

    @property
    def n(self) -> int:
        return len(self.kinetic)

    @classmethod
    def of(cls, wins: Sequence[F32], fps: float, joints: Sequence[int], gnames: Sequence[str]) -> FeatureSet:
        if not wins:
            raise UsageError("no complete window to evaluate; use longer data or a shorter --window")
        k = np.stack([metrics.kinetic_features(w, fps, joints) for w in wins])
        g = np.stack([metrics.geometric_features(w, fps, gnames) for w in wins])
        j = np.array([metrics.jerk(w, fps, joints) for w in wins])
        b = np.array([metrics.bone_consistency(w, joints) for w in wins])
        s = np.array(
            [np.linalg.norm(np.diff(w[:, list(joints), :2], axis=0), axis=-1).mean() * fps for w in wins]
        )
        return cls(k, g, j, b, s)


def _present(seqs: Sequence[PoseSequence]) -> set[int]:
    conf = np.concatenate([s.confidence for s in seqs], axis=0)
    return {j for j in range(conf.shape[1]) if (conf[:, j] > 0).mean() >= 0.9}


def _split_halves(seqs: list[PoseSequence]) -> tuple[list[PoseSequence], list[PoseSequence]]:
    if len(seqs) >= 2:
        return seqs[0::2], seqs[1::2]
    s = seqs[0]
    h = s.num_frames // 2
    return [s.slice(0, h)], [s.slice(h)]


def _row(name: str, fs: FeatureSet, real: FeatureSet, *, fid_to: FeatureSet | None = None) -> dict[str, Any]:
    to = fid_to or real
    return {
        "name": name,
        "windows": fs.n,
        "fid_k": metrics.frechet_distance(fs.kinetic, to.kinetic, ref=real.kinetic),
        "fid_g": metrics.frechet_distance(fs.geometric, to.geometric, ref=real.geometric),
        "div_k": metrics.diversity(fs.kinetic, ref=real.kinetic),
        "div_g": metrics.diversity(fs.geometric, ref=real.geometric),
        "jerk": float(fs.jerk.mean()),
        "bone_cv": float(fs.bone_cv.mean()),
        "speed": float(fs.speed.mean()),
    }


def evaluate(
    models: Sequence[Generator | PathLike],
    real: PathLike | Sequence[PoseSequence],
    *,
    samples: int = 16,
    seconds: float = 20.0,
    window: float = 4.0,
    seed: int = 0,
    temperature: float = 1.0,
    sigma_scale: float = 1.0,
    accuracy_frames: int = 900,
    names: Sequence[str] | None = None,
    real_name: str | None = None,
    min_floor_windows: int = MIN_FLOOR_WINDOWS,
) -> dict[str, Any]:
    """Evaluate ``models`` against ``real`` data; returns the JSON-ready report (see module doc).

    Args:
        models: Loaded generators or model files.
        real: Pose data (file/folder) or sequences, any frame.
        samples: Generated dances per model.
        seconds: Length of each generated dance, s.
        window: Window length of every metric, s.
        seed: Seed of the first generated dance.
        temperature, sigma_scale: Sampling settings for every model.
        accuracy_frames: Real frames the teacher-forced accuracy is measured on (spread over sequences).
        names: Row names (default: the model files' names).
        real_name: Name of the real data in the report (default: the path).
        min_floor_windows: Windows each half of the real data needs for a floor; with fewer the
            floor's figures are ``None`` and a warning is logged.
    """
    if samples < 1:
        raise UsageError(f"samples must be >= 1, got {samples}")
    if not (math.isfinite(seconds) and seconds > 0) or not (math.isfinite(window) and window > 0):
        raise UsageError(f"seconds and window must be > 0, got {seconds} and {window}")
    if seconds < window:
        raise UsageError(f"--seconds {seconds:g} is shorter than one --window of {window:g} s")
    gens = [m if isinstance(m, Generator) else Generator.load(m) for m in models]
    if not gens:
        raise UsageError("no model to evaluate")
    fps = gens[0].fps
    if any(abs(g.fps - fps) > 1e-9 for g in gens):
        raise UsageError("models with different frame rates cannot share one table; evaluate them apart")
    real_seqs, real_name = sequences_of(real, real_name)
    seqs = [resample(to_normalized(s), fps) for s in real_seqs]
    wlen = max(4, round(window * fps))
    if max(s.num_frames for s in seqs) < wlen:
        raise FormatError(f"{real_name}: no sequence is as long as one window ({window:g} s)")
    present = _present(seqs)
    joints = [j for j in metrics.FEATURE_JOINTS if j in present and all(j in g.codec.joints for g in gens)]
    if len(joints) < 2:
        raise FormatError(f"{real_name}: real data and models share fewer than two upper-body keypoints")
    gnames = metrics.geometric_names(joints)

    def wins_of(ss: Sequence[PoseSequence]) -> list[F32]:
        return [w for s in ss for w in metrics.windows(s.keypoints, wlen)]

    real_fs = FeatureSet.of(wins_of(seqs), fps, joints, gnames)
    half_a, half_b = _split_halves(seqs)
    wins_a, wins_b = wins_of(half_a), wins_of(half_b)
    if min(len(wins_a), len(wins_b)) >= min_floor_windows:
        fs_a = FeatureSet.of(wins_a, fps, joints, gnames)
        fs_b = FeatureSet.of(wins_b, fps, joints, gnames)
        floor = _row("real vs real (floor)", fs_a, real_fs, fid_to=fs_b)
    else:
        need = f"a floor needs {min_floor_windows} windows of {window:g} s in each half"
        floor = {"name": "real vs real (floor)", "windows": len(wins_a), **dict.fromkeys(_METRICS),
                 "note": f"real data too small: {need}"}  # fmt: skip
        log.warning("%s: real data too small for a floor (its halves have %d and %d windows; %s, about %g s "
                    "of real data): the floor is left out", real_name, len(wins_a), len(wins_b), need,
                    2 * min_floor_windows * window)  # fmt: skip
    per_seq = max(2, accuracy_frames // len(seqs))
    acc_seqs = [s.slice(0, per_seq) for s in seqs if s.num_frames >= 2]
    rows: list[dict[str, Any]] = []
    for i, g in enumerate(gens):
        name = names[i] if names else g.info.name
        gen_wins: list[F32] = []
        clipped = 0
        for k in progress(range(samples), total=samples, desc=f"generate {name}", unit="dance"):
            dance = g.generate(seconds, seed + k, temperature=temperature, sigma_scale=sigma_scale)
            clipped += int(dance.metadata.get("clipped_frames", 0))
            gen_wins += metrics.windows(dance.keypoints, wlen)
        row = _row(name, FeatureSet.of(gen_wins, fps, joints, gnames), real_fs)
        hits = copies = total = 0.0
        for s in acc_seqs:
            pred, valid = g.predict_next(s)
            acc = metrics.next_frame_accuracy(pred, s.keypoints, valid, joints)
            hits += acc.model * acc.frames
            copies += acc.copy_last * acc.frames
            total += acc.frames
        row.update(
            preset=g.preset.name,
            accuracy=hits / total if total else 0.0,
            accuracy_copy_last=copies / total if total else 0.0,
            clipped_frames=clipped,
            training=g.info.training.get("data", {}).get("source"),
        )
        rows.append(row)
        log.info("%s: FID_k %.2f FID_g %.2f", name, row["fid_k"], row["fid_g"])
    real_row = {
        "name": "real data",
        "windows": real_fs.n,
        "div_k": metrics.diversity(real_fs.kinetic, ref=real_fs.kinetic),
        "div_g": metrics.diversity(real_fs.geometric, ref=real_fs.geometric),
        "jerk": float(real_fs.jerk.mean()),
        "bone_cv": float(real_fs.bone_cv.mean()),
        "speed": float(real_fs.speed.mean()),
        "accuracy_copy_last": rows[0]["accuracy_copy_last"] if rows else None,
    }
    return {
        "format": REPORT_FORMAT,
        "version": "1.0",
        "real": {"source": real_name, "sequences": len(seqs), "frames": sum(s.num_frames for s in seqs)},
        "settings": {
            "fps": fps,
            "window_s": window,
            "samples": samples,
            "seconds": seconds,
            "seed": seed,
            "temperature": temperature,
            "sigma_scale": sigma_scale,
            "accuracy_frames": int(sum(s.num_frames for s in acc_seqs)),
            "accuracy_radius_torso": metrics.ACC_RADIUS,
        },
        "joints": [KEYPOINT_NAMES[j] for j in joints],
        "geometric_features": gnames,
        "real_data": real_row,
        "floor": floor,
        "models": rows,
    }


def _f(v: Any, nd: int = 2) -> str:
    if v is None:
        return "–"
    return f"{v:.2e}" if abs(v) >= 1e5 else f"{v:.{nd}f}"


def to_markdown(report: dict[str, Any]) -> str:
    """The report as a Markdown table (models, then the floor and the real data's own figures)."""
    head = (
        "| | FID_k ↓ | FID_g ↓ | Div_k | Div_g | jerk (torso/s³) | bone CV | speed (torso/s) | next-frame acc |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for r in report["models"]:
        lines.append(
            f"| {r['name']} | {_f(r['fid_k'])} | {_f(r['fid_g'])} | {_f(r['div_k'])} | {_f(r['div_g'])} | "
            f"{_f(r['jerk'], 0)} | {_f(r['bone_cv'], 3)} | {_f(r['speed'])} | {_f(100 * r['accuracy'], 1)} % |"
        )
    fl, rd = report["floor"], report["real_data"]
    lines.append(
        f"| *real vs real (floor)* | {_f(fl['fid_k'])} | {_f(fl['fid_g'])} | {_f(fl['div_k'])} | {_f(fl['div_g'])} "
        f"| {_f(fl['jerk'], 0)} | {_f(fl['bone_cv'], 3)} | {_f(fl['speed'])} | – |"
    )
    copy = rd.get("accuracy_copy_last")
    lines.append(
        f"| *real data* | – | – | {_f(rd['div_k'])} | {_f(rd['div_g'])} | {_f(rd['jerk'], 0)} | "
        f"{_f(rd['bone_cv'], 3)} | {_f(rd['speed'])} | {'–' if copy is None else _f(100 * copy, 1) + ' % (copy last frame)'} |"
    )
    s = report["settings"]
    if fl.get("note"):
        lines.append(f"\nFloor: – ({fl['note']}).")
    foot = (
        f"\n{report['real']['sequences']} real sequences ({report['real']['frames']} frames) from "
        f"`{report['real']['source']}`; {s['samples']} generated dances of {s['seconds']:g} s per model; "
        f"windows of {s['window_s']:g} s at {s['fps']:g} fps; temperature {s['temperature']:g}, "
        f"sigma scale {s['sigma_scale']:g}; joints: {', '.join(report['joints'])}.\n"
    )
    return head + "\n".join(lines) + "\n" + foot
