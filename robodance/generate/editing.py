"""Editable generation with the torch-free runtime: continuation, in-betweening, held keypoints.

* :func:`continue_from`: more dance after any clip (the clip primes the model's state).
* :func:`inbetween`: dance from a clip to a target pose over N frames: ``candidates`` roll-outs
  of the model from the clip (seeds ``seed, seed + 1, ...``), each then given a *correction
  blend* that carries its remaining landing error in along a minimum-jerk ramp over the whole
  in-between (zero velocity and acceleration at both ends of the ramp, so the start stays
  continuous with the clip and the correction adds the least jerk a smooth ramp can). The
  roll-outs are the model's free dance from this clip, so their mean jerk is the free dance's:
  the kept candidate is the one landing nearest the target among those whose corrected jerk is
  at most that mean (the least jerky one if none is). The result lands on the target exactly;
  :class:`InBetween` reports the kept roll-out's own landing error too (what the model did
  unaided) and the free dance's jerk.
* ``hold``: keypoints held fixed (e.g. the head) while the rest is generated: passed through to
  :meth:`~robodance.generate.runtime.Generator.generate`, which feeds them to the model at every
  step.

Errors are measured as in the benches: median over the modelled keypoints of the 2-D distance,
in torso lengths (the ``"normalized"`` frame's unit). numpy and onnxruntime only.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robodance._types import F32, F64
from robodance.errors import UsageError
from robodance.generate.runtime import Generator
from robodance.pose.sequence import PoseSequence

__all__ = ["InBetween", "continue_from", "inbetween", "landing_error", "min_jerk"]

log = logging.getLogger(__name__)


def min_jerk(s: F64) -> F64:
    """The minimum-jerk profile ``10 s³ - 15 s⁴ + 6 s⁵`` on [0, 1] (clipped outside)."""
    s = np.clip(s, 0.0, 1.0)
    out: F64 = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    return out


def landing_error(frame: F32, target: F32, joints: Sequence[int]) -> float:
    """Median 2-D distance (torso lengths) of ``joints`` between a frame and the target (18, 3),
    over the joints present (confidence > 0) in both."""
    j = [k for k in joints if frame[k, 2] > 0 and target[k, 2] > 0]
    if not j:
        raise UsageError("the target pose shares no keypoint with the model's")
    d = np.linalg.norm(frame[j, :2].astype(np.float64) - target[j, :2].astype(np.float64), axis=-1)
    return float(np.median(d))


def continue_from(gen: Generator, clip: PoseSequence, frames: int, *, seed: int, temperature: float = 1.0,
                  beats: F64 | None = None, hold: Sequence[int] = ()) -> PoseSequence:  # fmt: skip
    """``frames`` frames of dance continuing ``clip`` (not included), at the model's fps."""
    if frames < 1:
        raise UsageError(f"frames must be >= 1, got {frames}")
    return gen.generate(frames / gen.fps, seed, temperature, prime=clip, beats=beats, hold=hold)


@dataclass(frozen=True)
class InBetween:
    """An in-between and how it was chosen.

    Attributes:
        poses: The in-between (``frames`` frames, ``"normalized"``, the model's fps); its last
            frame is the target (for the keypoints both have).
        raw_error: Landing error of the chosen roll-out before the correction, torso lengths.
        error: Landing error after it (0 up to float rounding).
        errors: Every candidate's landing error, in seed order.
        seed: The chosen candidate's seed.
        jerk: Jerk of the in-between (:func:`~robodance.generate.metrics.jerk`, torso/s³).
        free_jerk: Mean jerk of the candidates before correction (the model's free dance).
    """

    poses: PoseSequence
    raw_error: float
    error: float
    errors: tuple[float, ...]
    seed: int
    jerk: float
    free_jerk: float


def inbetween(gen: Generator, clip: PoseSequence, target: F32, frames: int, *, seed: int,
              candidates: int = 8, temperature: float = 1.0, beats: F64 | None = None,
              hold: Sequence[int] = ()) -> InBetween:  # fmt: skip
    """Dance from the end of ``clip`` to the ``target`` pose ((18, 3) normalised) in ``frames``.

    Raises:
        UsageError: frames < 2, candidates < 1, or a target with no keypoint the model makes.
    """
    if frames < 2:
        raise UsageError(f"an in-between needs at least 2 frames, got {frames}")
    if candidates < 1:
        raise UsageError(f"candidates must be >= 1, got {candidates}")
    target = np.asarray(target, dtype=np.float32)
    if target.shape != (18, 3):
        raise UsageError(f"target must be one (18, 3) pose, got shape {target.shape}")
    from robodance.generate.metrics import jerk

    joints = [j for j in gen.codec.joints if j not in hold] or list(gen.codec.joints)
    ramp = min_jerk(np.arange(1, frames + 1) / frames)
    free: list[float] = []
    corrected: list[tuple[float, float, PoseSequence, F32]] = []  # (error, jerk, roll-out, corrected kp)
    for k in range(candidates):
        cand = continue_from(
            gen, clip, frames, seed=seed + k, temperature=temperature, beats=beats, hold=hold
        )
        kp = cand.keypoints.copy()
        both = (kp[-1, :, 2] > 0) & (target[:, 2] > 0)
        both[list(hold)] = False
        residual = np.where(both[:, None], target[:, :2] - kp[-1, :, :2], 0.0)
        kp[..., :2] += (ramp[:, None, None] * residual[None]).astype(np.float32)
        free.append(jerk(cand.keypoints, gen.fps))
        corrected.append((landing_error(cand.keypoints[-1], target, joints), jerk(kp, gen.fps), cand, kp))
    free_jerk = float(np.mean(free))
    smooth = [i for i, c in enumerate(corrected) if c[1] <= free_jerk]
    pick = (
        min(smooth, key=lambda i: corrected[i][0])
        if smooth
        else min(range(candidates), key=lambda i: corrected[i][1])
    )
    raw_error, jerk_kept, best, kp = corrected[pick]
    errors = [c[0] for c in corrected]
    best_seed = seed + pick
    out = best.with_(keypoints=kp, metadata={**best.metadata, "inbetween": {
        "frames": frames, "candidates": candidates, "seed": best_seed,
        "raw_error": round(raw_error, 5), "jerk": round(jerk_kept, 4), "free_jerk": round(free_jerk, 4)}})  # fmt: skip
    return InBetween(
        out, raw_error, landing_error(kp[-1], target, joints), tuple(errors), best_seed, jerk_kept, free_jerk
    )
