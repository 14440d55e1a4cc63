"""Training data for the generator: loading, the normalised frame, codecs (features <-> poses), windows.

Everything here is numpy only: the torch-free runtime uses the same :class:`Codec` to turn model
outputs back into poses, so training and generation cannot disagree about the representation.

Frames and units: all features start from the pose contract's ``"normalized"`` frame (origin at the
neck, x right, y up, unit = torso length; :func:`robodance.pose.clean.normalize`), resampled to the
preset's ``fps`` (:func:`robodance.pose.clean.resample`).
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64
from robodance.errors import FormatError, ModelError
from robodance.generate.presets import Kind, ModelKind, Preset, kind_of
from robodance.io import PathLike
from robodance.pose import clean
from robodance.pose.sequence import PoseSequence, load_poses
from robodance.pose.skeleton import NECK, NUM_KEYPOINTS, UPPER_BODY

__all__ = [
    "Codec",
    "TrainingSet",
    "beat_features",
    "fill_missing",
    "fit_codec",
    "load_sequences",
    "min_frames",
    "prepare",
    "resample",
    "sequences_of",
    "to_normalized",
]

log = logging.getLogger(__name__)


#: A keypoint is modelled by the frame kinds when at least this fraction of training frames has it.
PRESENT_FRACTION: Final[float] = 0.9
#: Beat-phase features: sin/cos of the beat phase and of the 4-beat bar phase.
COND_DIM_BEAT: Final[int] = 4


# -- loading and the normalised frame ------------------------------------------------------------


def _optional(module: str) -> Any:
    """Import a sibling helper's module when it exists (pose loaders / cleaning), else None."""
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


def load_sequences(path: PathLike) -> list[PoseSequence]:
    """Pose sequences from a ``.npz`` file, a folder of them, or any format ``robodance.pose.loaders`` reads.

    Raises :class:`FormatError` when nothing can be read.
    """
    loaders = _optional("robodance.pose.loaders")
    if loaders is not None and hasattr(loaders, "load_sequences"):
        seqs: list[PoseSequence] = list(loaders.load_sequences(path))
    else:
        # Until the pose loaders exist: .npz pose files and BVH, a file or a folder of them.
        from robodance.pose.bvh import read_bvh_poses

        p = Path(path)
        if not p.exists():
            raise FormatError(f"{p}: no such file or folder")
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in (".npz", ".bvh")) if p.is_dir() else [p]
        if not files:
            raise FormatError(f"{p}: folder has no .npz or .bvh pose files")
        seqs = [read_bvh_poses(f) if f.suffix.lower() == ".bvh" else load_poses(f) for f in files]
    if not seqs:
        raise FormatError(f"{path}: no pose sequences found")
    return seqs


def sequences_of(
    data: PathLike | Sequence[PoseSequence], name: str | None, *, default: str = "sequences"
) -> tuple[list[PoseSequence], str]:
    """``data`` as sequences (:func:`load_sequences` for a path; sequences as given) and its name in
    messages: ``name``, else the path, else ``default``."""
    if isinstance(data, str | os.PathLike):
        return load_sequences(data), name or str(data)
    return list(data), name or default


def to_normalized(seq: PoseSequence) -> PoseSequence:
    """The sequence in the ``"normalized"`` frame (:func:`robodance.pose.clean.normalize`)."""
    return clean.normalize(seq)


def resample(seq: PoseSequence, fps: float) -> PoseSequence:
    """The sequence at ``fps`` (:func:`robodance.pose.clean.resample`; unchanged when equal)."""
    if abs(seq.fps - fps) < 1e-9:
        return seq
    return clean.resample(seq, fps)


def fill_missing(xy: F32, conf: F32, fallback: F32) -> F32:
    """Fill missing keypoints by linear interpolation in time.

    Args:
        xy: ``(T, J, 2)`` positions.
        conf: ``(T, J)`` confidences; ``<= 0`` marks a missing point.
        fallback: ``(J, 2)`` positions for a joint missing in every frame.
    Returns:
        ``(T, J, 2)`` float32 with every point filled (edges hold the nearest valid value).
    """
    out = xy.astype(np.float32).copy()
    t = np.arange(xy.shape[0])
    for j in range(xy.shape[1]):
        ok = conf[:, j] > 0
        if ok.all():
            continue
        if not ok.any():
            out[:, j] = fallback[j]
            continue
        for d in range(2):
            out[:, j, d] = np.interp(t, t[ok], xy[ok, j, d])
    return out


def beat_features(beat: F64 | F32) -> F32:
    """Beat conditioning: ``(T,)`` beat positions (beats since start) -> ``(T, 4)`` float32.

    Columns: sin and cos of the beat phase ``2 pi beat`` and of the 4-beat bar phase ``2 pi beat / 4``.
    """
    b = np.asarray(beat, dtype=np.float64)
    a, bar = 2 * np.pi * b, 2 * np.pi * b / 4.0
    return np.stack([np.sin(a), np.cos(a), np.sin(bar), np.cos(bar)], axis=-1).astype(np.float32)


# -- codecs ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Codec:
    """The mapping between normalised poses and a model's features, with its statistics.

    Attributes:
        kind: The preset kind.
        joints: Modelled keypoints (COCO-18 indices). ``joint_lstm`` models all 18 as (x, y, c).
        offset: ``(D,)`` float32 subtracted from positions (mean, or min for min-max scaling).
        scale: ``(D,)`` float32 positions are divided by (std, or max - min).
        vel_scale: ``(D,)`` float32 std of frame-to-frame position differences (``frame_lstm``).
        condition: Conditioning inputs, e.g. ``("beat",)``.
        bpm: Tempo used to make a beat grid when none is given, beats per minute.
        anchor: ``frame_lstm``: blend factor of the predicted position (0: velocity only).
    """

    kind: Kind
    joints: tuple[int, ...]
    offset: F32
    scale: F32
    vel_scale: F32 | None = None
    condition: tuple[str, ...] = ()
    bpm: float = 90.0
    anchor: float = 0.0

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def spec(self) -> ModelKind:
        """The registry entry of :attr:`kind`."""
        return kind_of(self.kind)

    @property
    def dim(self) -> int:
        """Output dimension of the MDN: 3 for joint steps (x, y, c), else 2 per modelled joint."""
        return 3 if self.spec.joint_steps else 2 * len(self.joints)

    @property
    def mdn_dim(self) -> int:
        """Dimension of the MDN's points: :attr:`dim`, doubled (velocity, position) for an anchored model."""
        return 2 * self.dim if self.spec.recurrent and self.anchor > 0 else self.dim

    @property
    def cond_dim(self) -> int:
        return COND_DIM_BEAT if "beat" in self.condition else 0

    @property
    def input_dim(self) -> int:
        """Features per model step."""
        if self.spec.recurrent:
            return 2 * self.dim + self.cond_dim
        return self.dim

    # -- serialisation -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "joints": list(self.joints),
            "offset": [float(v) for v in self.offset],
            "scale": [float(v) for v in self.scale],
            "vel_scale": None if self.vel_scale is None else [float(v) for v in self.vel_scale],
            "condition": list(self.condition),
            "bpm": float(self.bpm),
            "anchor": float(self.anchor),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Codec:
        try:
            vs = d.get("vel_scale")
            return cls(
                kind=d["kind"],
                joints=tuple(int(j) for j in d["joints"]),
                offset=np.asarray(d["offset"], dtype=np.float32),
                scale=np.asarray(d["scale"], dtype=np.float32),
                vel_scale=None if vs is None else np.asarray(vs, dtype=np.float32),
                condition=tuple(str(c) for c in d.get("condition", ())),
                bpm=float(d.get("bpm", 90.0)),
                anchor=float(d.get("anchor", 0.0)),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ModelError(f"invalid normalisation statistics: {e}") from e

    # -- poses <-> features --------------------------------------------------------------------
    def positions(self, seq: PoseSequence, fallback: F32 | None = None) -> F32:
        """``(T, D)`` raw (unscaled) features of a normalised sequence.

        ``joint_lstm``: ``(T*18, 3)`` joint steps (x, y, c) instead. Frame kinds fill missing
        keypoints by interpolation (``fallback``: ``(J, 2)`` for a joint that is never present).
        """
        kp = seq.keypoints
        if self.spec.joint_steps:
            return kp.reshape(-1, 3).astype(np.float32)
        xy = kp[:, self.joints, :2]
        conf = kp[:, self.joints, 2]
        fb = fallback if fallback is not None else np.zeros((len(self.joints), 2), np.float32)
        return fill_missing(xy, conf, fb).reshape(seq.num_frames, -1)

    def encode(self, raw: F32) -> F32:
        """Scale raw positions ``(..., D)`` (or joint steps ``(..., 3)``) to model units."""
        out: F32 = ((raw - self.offset) / self.scale).astype(np.float32)
        return out

    def decode(self, z: npt.NDArray[np.floating]) -> F32:
        """Inverse of :meth:`encode`."""
        out: F32 = (np.asarray(z) * self.scale + self.offset).astype(np.float32)
        return out

    def frame_inputs(self, raw: F32, cond: F32 | None) -> F32:
        """``frame_lstm`` inputs ``(T, 2D + C)``: scaled positions, scaled velocities, conditioning.

        The velocity of frame 0 is taken as 0 (nothing precedes it).
        """
        if self.vel_scale is None:
            raise ModelError("codec has no velocity statistics")
        p = self.encode(raw)
        v = np.zeros_like(raw)
        v[1:] = raw[1:] - raw[:-1]
        parts = [p, (v / self.vel_scale).astype(np.float32)]
        if self.cond_dim:
            if cond is None:
                raise ModelError("model needs beat conditioning but none was given")
            parts.append(cond.astype(np.float32))
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def to_keypoints(self, raw: F32) -> F32:
        """Raw features back to ``(T, 18, 3)`` normalised keypoints.

        Frame kinds: modelled joints get confidence 1, the neck is the origin (confidence 1), all
        other keypoints are missing (confidence 0). ``joint_lstm``: ``raw`` is ``(T*18, 3)``; the
        confidence is clipped to [0, 1] and every frame is re-centred on its neck (the contract's
        origin), since the paper's model predicts the neck like any other joint.
        """
        if self.spec.joint_steps:
            kp = raw.reshape(-1, NUM_KEYPOINTS, 3).astype(np.float32).copy()
            kp[..., 2] = np.clip(kp[..., 2], 0.0, 1.0)
            kp[..., :2] -= kp[:, NECK : NECK + 1, :2]
            kp[..., :2] = np.where(kp[..., 2:3] > 0, kp[..., :2], 0.0)
            return kp
        t = raw.shape[0]
        kp = np.zeros((t, NUM_KEYPOINTS, 3), np.float32)
        kp[:, list(self.joints), :2] = raw.reshape(t, len(self.joints), 2)
        kp[:, list(self.joints), 2] = 1.0
        kp[:, NECK, 2] = 1.0
        return kp


# -- preparing a training set -----------------------------------------------------------------


def min_frames(preset: Preset) -> int:
    """The fewest frames (at the preset's fps) a sequence needs to give one training example."""
    return preset.spec.min_frames(preset)


@dataclass(frozen=True)
class TrainingSet:
    """Scaled training arrays and everything needed to describe them.

    Attributes:
        codec: The fitted codec.
        arrays: Per sequence: ``joint_lstm`` ``(T*18, 3)`` scaled joint steps; ``frame_lstm``
            ``(T, 2D+C)`` inputs (targets are derived from them); other kinds ``(T, D)`` scaled frames.
        targets: ``frame_lstm`` only: per sequence ``(T, D)`` scaled velocities, followed by the scaled
            positions ``(T, 2D)`` for an anchored model (the target of step t is row t+1).
        primes: ``(K, P, 18, 3)`` float32 normalised keypoints of short real windows, stored with the
            model to start generation from.
        prime_beats: ``(K, P)`` float32 beat positions of the primes (zeros without beat labels).
        frames: Total frames.
        fingerprint: SHA-256 of the arrays (a resumed run must train on the same data).
        fallback: ``(J, 2)`` mean positions of the modelled joints.
    """

    codec: Codec
    arrays: list[F32]
    targets: list[F32]
    primes: F32
    prime_beats: F32
    frames: int
    fingerprint: str
    fallback: F32


def _present_joints(seqs: Sequence[PoseSequence]) -> tuple[int, ...]:
    conf = np.concatenate([s.confidence for s in seqs], axis=0)
    frac = (conf > 0).mean(axis=0)
    joints = tuple(j for j in UPPER_BODY if j != NECK and frac[j] >= PRESENT_FRACTION)
    if len(joints) < 2:
        raise FormatError(
            "training data has fewer than two upper-body keypoints present in "
            f"{PRESENT_FRACTION:.0%} of frames; cannot train a frame model"
        )
    return joints


def _bpm_of(seqs: Sequence[PoseSequence]) -> float:
    rates = []
    for s in seqs:
        b = s.labels.get("beat")
        if b is not None and s.num_frames > 1:
            rates.append(float(np.median(np.diff(b.astype(np.float64)))) * s.fps * 60.0)
    rates = [r for r in rates if r > 0]
    return float(np.median(rates)) if rates else 90.0


def fit_codec(preset: Preset, seqs: Sequence[PoseSequence]) -> tuple[Codec, F32]:
    """Fit the codec's statistics on normalised, resampled sequences; returns it and the fallback pose."""
    if preset.spec.joint_steps:
        steps = np.concatenate([s.keypoints.reshape(-1, 3) for s in seqs], axis=0)
        lo, hi = steps.min(axis=0), steps.max(axis=0)
        rng = np.where(hi - lo > 1e-6, hi - lo, 1.0).astype(np.float32)
        codec = Codec(
            kind=preset.kind, joints=tuple(range(NUM_KEYPOINTS)), offset=lo.astype(np.float32), scale=rng
        )
        return codec, np.zeros((NUM_KEYPOINTS, 2), np.float32)
    joints = _present_joints(seqs)
    kp = np.concatenate([s.keypoints[:, joints] for s in seqs], axis=0)
    ok = kp[..., 2] > 0
    fallback = np.stack(
        [kp[ok[:, j], j, :2].mean(axis=0) if ok[:, j].any() else np.zeros(2) for j in range(len(joints))]
    ).astype(np.float32)
    probe = Codec(
        kind=preset.kind, joints=joints, offset=np.zeros(1, np.float32), scale=np.ones(1, np.float32)
    )
    raw = [probe.positions(s, fallback) for s in seqs]
    allp = np.concatenate(raw, axis=0)
    if preset.spec.recurrent:
        offset = allp.mean(axis=0)
        scale = np.maximum(allp.std(axis=0), 1e-3)
        vel = np.concatenate([np.diff(r, axis=0) for r in raw if len(r) > 1], axis=0)
        vel_scale = np.maximum(vel.std(axis=0), 1e-4).astype(np.float32)
        use_beat = preset.condition == "auto" and all("beat" in s.labels for s in seqs)
        codec = Codec(
            kind=preset.kind,
            joints=joints,
            offset=offset.astype(np.float32),
            scale=scale.astype(np.float32),
            vel_scale=vel_scale,
            condition=("beat",) if use_beat else (),
            bpm=_bpm_of(seqs),
            anchor=preset.anchor,
        )
    else:
        # The paper's scaling: min-max per channel (x, y) over all frames and joints, to [0, 1].
        xy = allp.reshape(-1, 2)
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        rng = np.where(hi - lo > 1e-6, hi - lo, 1.0)
        codec = Codec(
            kind=preset.kind,
            joints=joints,
            offset=np.tile(lo, len(joints)).astype(np.float32),
            scale=np.tile(rng, len(joints)).astype(np.float32),
        )
    return codec, fallback


def _pick_primes(seqs: Sequence[PoseSequence], frames: int, count: int) -> tuple[F32, F32]:
    """``count`` windows of ``frames`` frames spread evenly over the (long enough) sequences."""
    long = [s for s in seqs if s.num_frames >= frames]
    if not long:
        frames = min(s.num_frames for s in seqs)
        long = list(seqs)
    total = sum(s.num_frames - frames + 1 for s in long)
    picks, beats = [], []
    for k in range(count):
        pos = int((k + 0.5) * total / count)
        for s in long:
            n = s.num_frames - frames + 1
            if pos < n:
                picks.append(s.keypoints[pos : pos + frames])
                b = s.labels.get("beat")
                beats.append(
                    np.zeros(frames, np.float32) if b is None else b[pos : pos + frames].astype(np.float32)
                )
                break
            pos -= n
    return np.stack(picks).astype(np.float32), np.stack(beats).astype(np.float32)


def prepare(
    preset: Preset, sequences: Sequence[PoseSequence], *, source: str = "data", prime_frames: int = 60
) -> TrainingSet:
    """Normalise, resample, fit the codec and build the scaled training arrays.

    Raises :class:`FormatError` naming ``source`` when no sequence is long enough for the preset.
    """
    seqs = [resample(to_normalized(s), preset.fps) for s in sequences]
    need = min_frames(preset)
    long = [s for s in seqs if s.num_frames >= need]
    if not long:
        longest = max(s.num_frames for s in seqs)
        raise FormatError(
            f"{source}: the longest sequence has {longest} frames at {preset.fps:g} fps; "
            f"preset {preset.name!r} needs at least {need} (its lookback)"
        )
    if len(long) < len(seqs):
        log.warning("%s: %d of %d sequences are shorter than %d frames and are skipped",
                    source, len(seqs) - len(long), len(seqs), need)  # fmt: skip
    codec, fallback = fit_codec(preset, long)
    arrays: list[F32] = []
    targets: list[F32] = []
    for s in long:
        raw = codec.positions(s, fallback)
        if preset.spec.recurrent:
            cond = beat_features(s.labels["beat"]) if codec.cond_dim else None
            x = codec.frame_inputs(raw, cond)
            arrays.append(x)
            vel = x[:, codec.dim : 2 * codec.dim]
            targets.append(
                np.ascontiguousarray(
                    np.concatenate([vel, x[:, : codec.dim]], -1) if codec.anchor > 0 else vel
                )
            )
        else:
            arrays.append(codec.encode(raw))
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    # Primes must fill a window model's lookback; LSTMs warm up on ``prime_frames`` frames.
    prime_len = max(prime_frames, preset.lookback + 1 if preset.spec.frame_window else 1)
    primes, prime_beats = _pick_primes(long, prime_len, 8)
    return TrainingSet(
        codec=codec,
        arrays=arrays,
        targets=targets,
        primes=primes,
        prime_beats=prime_beats,
        frames=sum(s.num_frames for s in long),
        fingerprint=h.hexdigest(),
        fallback=fallback,
    )
