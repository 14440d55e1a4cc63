"""Torch-free generation: an exported ONNX step graph driven by onnxruntime, sampled in numpy.

    from robodance.generate.runtime import Generator
    gen = Generator.load()                    # the model shipped inside the package
    dance = gen.generate(seconds=20, seed=1)  # PoseSequence, "normalized" frame, gen.fps

This module imports onnxruntime and numpy only (tested: it runs where importing torch fails).
Every model file is checked when loaded: a corrupt file, an ONNX model that is not a robodance
generator, an unsupported format version or another skeleton raise :class:`ModelError`.
"""

from __future__ import annotations

import base64
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64
from robodance.errors import FormatError, ModelError, UsageError
from robodance.generate import mdn
from robodance.generate.data import Codec, beat_features, resample, to_normalized
from robodance.generate.presets import Preset, preset_from_dict
from robodance.io import PathLike, check_input_file, check_version, onnx_session
from robodance.limits import DANCE_SECONDS
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES, NUM_KEYPOINTS

__all__ = [
    "DEFAULT_MODEL",
    "META_FORMAT",
    "META_VERSION",
    "FrameStream",
    "Generator",
    "ModelInfo",
    "decode_array",
    "encode_array",
]

log = logging.getLogger(__name__)

META_FORMAT: Final[str] = "robodance.generator"
#: Major.minor of the metadata layout; readers refuse other majors.
META_VERSION: Final[str] = "1.0"
#: The model that ships inside the package (built by ``make model``).
DEFAULT_MODEL: Final[Path] = Path(__file__).resolve().parent / "models" / "default.onnx"
#: Safety bound of a stateful frame model's roll-out: positions beyond this many training standard
#: deviations from the training mean are clipped (and counted in the output's metadata).
CLIP_STD: Final[float] = 5.0
#: An LSTM prime longer than this many frames is cut to its end (warming up costs time, not quality).
MAX_PRIME_FRAMES: Final[int] = 300


def encode_array(a: npt.NDArray[Any]) -> str:
    """A float32 array as a JSON string ``{"shape", "dtype", "base64"}`` (little-endian)."""
    arr = np.ascontiguousarray(a, dtype="<f4")
    return json.dumps(
        {"shape": list(arr.shape), "dtype": "float32", "base64": base64.b64encode(arr.tobytes()).decode()}
    )


def decode_array(s: str) -> F32:
    """Inverse of :func:`encode_array`."""
    d = json.loads(s)
    raw = base64.b64decode(d["base64"])
    return np.frombuffer(raw, dtype="<f4").reshape(d["shape"]).astype(np.float32)


@dataclass(frozen=True)
class ModelInfo:
    """What a model file says about itself (its ``robodance.*`` metadata).

    Attributes:
        path: The file.
        preset: Model arguments.
        codec: Representation and normalisation statistics.
        fps: Frame rate of generated sequences, Hz.
        io: Step graph ``inputs``/``outputs`` (name -> shape) and ``state`` (input -> output name).
        primes: ``(K, P, 18, 3)`` normalised keypoints to start from when no prime is given.
        prime_beats: ``(K, P)`` beat positions of the primes.
        training: Training summary (data source, epochs, seed, final loss, parameter counts).
    """

    path: Path
    preset: Preset
    codec: Codec
    fps: float
    io: dict[str, Any]
    primes: F32
    prime_beats: F32
    training: dict[str, Any]

    @property
    def name(self) -> str:
        return self.path.name


def _read_meta(path: Path, meta: dict[str, str]) -> ModelInfo:
    if meta.get("robodance.format") != META_FORMAT:
        raise ModelError(f"{path}: not a robodance generator model (no robodance metadata)")
    check_version(
        meta, META_VERSION, what="model format", where=str(path), prefix="robodance.", error=ModelError
    )
    skeleton = meta.get("robodance.skeleton", "")
    names = meta.get("robodance.keypoints", "")
    if skeleton != "coco18" or (names and json.loads(names) != list(KEYPOINT_NAMES)):
        raise ModelError(
            f"{path}: model is for skeleton {skeleton or 'unknown'!r}; robodance poses use coco18"
        )
    try:
        preset = preset_from_dict(json.loads(meta["robodance.preset"]))
        codec = Codec.from_dict(json.loads(meta["robodance.codec"]))
        fps = float(meta["robodance.fps"])
        io = json.loads(meta["robodance.io"])
        primes = decode_array(meta["robodance.primes"])
        prime_beats = decode_array(meta["robodance.prime_beats"])
        training = json.loads(meta.get("robodance.training", "{}"))
    except (KeyError, ValueError, TypeError) as e:
        raise ModelError(f"{path}: damaged robodance metadata ({type(e).__name__}: {e})") from e
    if primes.ndim != 4 or primes.shape[2:] != (NUM_KEYPOINTS, 3) or len(primes) == 0:
        raise ModelError(f"{path}: damaged robodance metadata (primes of shape {primes.shape})")
    return ModelInfo(path, preset, codec, fps, io, primes, prime_beats, training)


@dataclass(frozen=True)
class _Rollout:
    """What :meth:`Generator.generate` asks a kind's roll-out for."""

    raw_prime: F32  # (P, D) raw prime features (joint steps: (P*18, 3))
    prime_beats: F64  # (P,) beat positions of the prime
    beat_arr: F64  # (n,) beat positions of the frames to make
    n: int  # frames to make
    rng: np.random.Generator
    temperature: float
    sigma_scale: float
    held: tuple[npt.NDArray[np.intp], F64] | None = None  # feature columns held fixed, and their values


class Generator:
    """A loaded generator model. Use :meth:`load`; then :meth:`generate`."""

    def __init__(self, session: Any, info: ModelInfo) -> None:
        self._sess = session
        self.info = info
        io = info.io
        self._in_names = list(io["inputs"])
        self._out_names = list(io["outputs"])
        got_in = [i.name for i in session.get_inputs()]
        got_out = [o.name for o in session.get_outputs()]
        if sorted(got_in) != sorted(self._in_names) or sorted(got_out) != sorted(self._out_names):
            raise ModelError(
                f"{info.path}: graph inputs/outputs {got_in}/{got_out} do not match its metadata"
            )
        self._shapes = {k: tuple(v) for k, v in io["inputs"].items()}

    # -- loading --------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: PathLike | None = None, *, threads: int = 1) -> Generator:
        """Load a model file (default: the shipped :data:`DEFAULT_MODEL`).

        Args:
            path: ``.onnx`` file written by ``robodance export``.
            threads: onnxruntime intra-op threads (1 is fastest for these small graphs).
        """
        if path is None:
            if not DEFAULT_MODEL.exists():
                raise ModelError(
                    f"{DEFAULT_MODEL}: the shipped model is missing; rebuild it with `make model`"
                )
            p = DEFAULT_MODEL
        else:
            p = check_input_file(path, what="model file")
        try:
            sess = onnx_session(str(p), threads=threads)
        except Exception as e:  # onnxruntime raises its own exception classes (Fail, InvalidGraph, ...)
            raise ModelError(f"{p}: not a valid ONNX model ({type(e).__name__})") from e
        meta = dict(sess.get_modelmeta().custom_metadata_map)
        return cls(sess, _read_meta(p, meta))

    @property
    def fps(self) -> float:
        """Frame rate of generated sequences, Hz."""
        return self.info.fps

    @property
    def preset(self) -> Preset:
        return self.info.preset

    @property
    def codec(self) -> Codec:
        return self.info.codec

    # -- stepping ---------------------------------------------------------------------------------
    def _run(self, feeds: dict[str, npt.NDArray[np.float32]]) -> list[npt.NDArray[np.float32]]:
        out: list[npt.NDArray[np.float32]] = self._sess.run(self._out_names, feeds)
        return out

    def _prime_raw(self, prime: PoseSequence | None, rng: np.random.Generator) -> tuple[F32, F64, str]:
        """Raw prime features ``(P, D)`` (joint kind: ``(P*18, 3)``), beat positions ``(P,)``, description."""
        codec = self.codec
        if prime is None:
            k = int(rng.integers(len(self.info.primes)))
            kp = self.info.primes[k]
            beats = self.info.prime_beats[k].astype(np.float64)
            seq = PoseSequence(keypoints=kp, fps=self.fps, frame="normalized")
            desc = f"builtin:{k}"
        else:
            seq = resample(to_normalized(prime), self.fps)
            b = seq.labels.get("beat")
            beats = (
                b.astype(np.float64)
                if b is not None and b.dtype.kind == "f"
                else np.arange(seq.num_frames) * codec.bpm / 60.0 / self.fps
            )
            desc = str(prime.metadata.get("path", "sequence"))
        need = self.preset.lookback if self.preset.spec.frame_window else 1
        if seq.num_frames < need:
            raise UsageError(
                f"prime has {seq.num_frames} frames at {self.fps:g} fps; the {self.preset.name!r} model needs {need}"
            )
        fallback = np.stack([self.info.primes[..., j, :2].mean(axis=(0, 1)) for j in codec.joints]).astype(
            np.float32
        )
        raw = codec.positions(seq, None if codec.spec.joint_steps else fallback)
        return raw, beats, desc

    def generate(
        self,
        seconds: float,
        seed: int,
        temperature: float = 1.0,
        sigma_scale: float = 1.0,
        prime: PoseSequence | None = None,
        beats: Sequence[float] | npt.NDArray[np.floating] | None = None,
        hold: Sequence[int] = (),
    ) -> PoseSequence:
        """Generate ``seconds`` of dance.

        Args:
            seconds: Length, > 0 (``round(seconds * fps)`` frames, at least one).
            seed: Seed of every random draw: the same seed, model and arguments give the same dance.
            temperature: Mixture temperature, > 0 (lower: the most likely moves; higher: rarer ones).
                For the one-component baselines it only scales the autoencoder's latent noise.
            sigma_scale: Factor on every mixture sigma, >= 0 (0: component means only).
            prime: A real sequence to continue (any frame; it is normalised and resampled). The
                output starts after it and does not include it. Default: one of the model's built-in
                primes, chosen by ``seed``.
            beats: For a beat-conditioned model: the beat position (beats since the start, float)
                of each generated frame, ``(round(seconds * fps),)``. Default: a steady beat at the
                model's training tempo (``codec.bpm``) continuing the prime's beat.
            hold: COCO-18 indices of keypoints held fixed where the prime leaves them (e.g. the
                nose, 0, for a still head) while the rest is generated. A frame model is fed the
                held positions at every step, so the free keypoints move with them; the other
                kinds overwrite them in the output. Keypoints the model does not generate are
                ignored.
        Returns:
            ``(T, 18, 3)`` keypoints in the ``"normalized"`` frame at :attr:`fps`; keypoints the model
            does not generate have confidence 0. Metadata names the model, seed and settings; a
            beat-conditioned model's output carries its ``beat`` label.
        """
        if not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds > 0):
            raise UsageError(f"seconds must be a number > 0, got {seconds}")
        DANCE_SECONDS.check(seconds, "seconds")
        mdn.check_sampling(temperature, sigma_scale)
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise UsageError(f"seed must be a whole number >= 0, got {seed}")
        n = max(1, round(seconds * self.fps))
        rng = np.random.default_rng(seed)
        raw_prime, prime_beats, prime_desc = self._prime_raw(prime, rng)
        if beats is None:
            step = self.codec.bpm / 60.0 / self.fps
            beat_arr = prime_beats[-1] + step * np.arange(1, n + 1)
        else:
            beat_arr = np.asarray(beats, dtype=np.float64)
            if beat_arr.shape != (n,) or not np.all(np.isfinite(beat_arr)):
                raise UsageError(
                    f"beats must be {n} finite beat positions (one per frame), got shape {beat_arr.shape}"
                )
        held = self._held_dims(hold, raw_prime)
        rollout = self._ROLLOUTS[self.codec.spec.name]
        raw, clipped = rollout(
            self, _Rollout(raw_prime, prime_beats, beat_arr, n, rng, temperature, sigma_scale, held)
        )
        if held is not None and not self.codec.spec.recurrent:  # a stateful frame model was fed them
            raw = raw.copy()
            dims, values = held
            if self.codec.spec.joint_steps:
                steps = raw.reshape(n, NUM_KEYPOINTS, 3)
                steps[:, dims, :] = values.astype(np.float32)
            else:
                raw[:, dims] = values.astype(np.float32)
        kp = self.codec.to_keypoints(raw)
        labels: dict[str, npt.NDArray[Any]] = {}
        if self.codec.cond_dim:
            labels["beat"] = beat_arr.astype(np.float32)
        meta = {
            "source": "robodance.generate",
            "model": self.info.name,
            "preset": self.preset.name,
            "seed": int(seed),
            "temperature": float(temperature),
            "sigma_scale": float(sigma_scale),
            "prime": prime_desc,
            "clipped_frames": int(clipped),
        }
        if hold:
            meta["hold"] = [KEYPOINT_NAMES[j] for j in hold]
        return PoseSequence(keypoints=kp, fps=self.fps, frame="normalized", labels=labels, metadata=meta)

    def _roll_stateful(self, r: _Rollout) -> tuple[F32, int]:
        """A stateful frame model's ``r.n`` frames (the LSTM's state or the transformer's key/value
        cache warmed up on the prime): (frames, clipped frames)."""
        stream = FrameStream(self, r.raw_prime, r.prime_beats, r.rng, held=r.held)
        out = stream.step(r.beat_arr, r.temperature, r.sigma_scale)
        return out, stream.clipped

    def stream(self, seed: int, prime: PoseSequence | None = None, hold: Sequence[int] = ()) -> FrameStream:
        """A :class:`FrameStream` of a stateful frame model (LSTM or transformer), warmed up on
        ``prime`` (default: a built-in prime chosen by ``seed``): frames on demand, the state carried
        between calls. The
        same seed and the same calls give the frames :meth:`generate` makes in one go."""
        if not self.codec.spec.recurrent:
            raise UsageError(
                f"{self.info.name}: a {self.codec.spec.name!r} model cannot stream; live dancing needs a "
                "stateful frame model (frame_lstm or frame_tf: the default or transformer preset)"
            )
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise UsageError(f"seed must be a whole number >= 0, got {seed}")
        rng = np.random.default_rng(seed)
        raw_prime, prime_beats, _ = self._prime_raw(prime, rng)
        return FrameStream(self, raw_prime, prime_beats, rng, held=self._held_dims(hold, raw_prime))

    def _held_dims(self, hold: Sequence[int], raw_prime: F32) -> tuple[npt.NDArray[np.intp], F64] | None:
        """Feature columns (joint kind: keypoint rows) of the held keypoints and their values."""
        if not hold:
            return None
        for j in hold:
            if not (isinstance(j, int | np.integer) and 0 <= j < NUM_KEYPOINTS):
                raise UsageError(f"hold: {j!r} is not a COCO-18 keypoint index (0-{NUM_KEYPOINTS - 1})")
        if self.codec.spec.joint_steps:
            rows = np.array(sorted(set(hold)), dtype=np.intp)
            last = raw_prime[-NUM_KEYPOINTS:].astype(np.float64)
            return rows, last[rows]
        joints = list(self.codec.joints)
        cols = [
            c
            for j in sorted(set(hold))
            if j in joints
            for c in (2 * joints.index(j), 2 * joints.index(j) + 1)
        ]
        if not cols:
            return None
        dims = np.array(cols, dtype=np.intp)
        return dims, raw_prime[-1, dims].astype(np.float64)

    def _roll_last_window(self, r: _Rollout) -> tuple[F32, int]:
        """A window model's ``r.n`` frames (joint steps: 18 steps a frame) from the prime's last window."""
        steps = r.n * NUM_KEYPOINTS if self.codec.spec.joint_steps else r.n
        window = r.raw_prime[-self.preset.lookback :]
        return self._roll_window(window, steps, r.rng, r.temperature, r.sigma_scale), 0

    def _roll_latent(self, r: _Rollout) -> tuple[F32, int]:
        """The autoencoder's ``r.n`` frames, walking its latent space from the prime's last frame."""
        return self._roll_ae(r.raw_prime[-1], r.n, r.rng, r.temperature, r.sigma_scale), 0

    def _roll_window(
        self, window_raw: F32, n: int, rng: np.random.Generator, temperature: float, sigma_scale: float
    ) -> F32:
        """Window models (paper: joint steps, dnn: frames): shift each sample into the window."""
        codec = self.codec
        d, nmix = codec.dim, self.preset.mixtures
        w = codec.encode(window_raw)  # (L, d)
        if len(w) < self.preset.lookback:  # a one-frame prime for the paper's 18-step window is exact
            w = np.concatenate([np.repeat(w[:1], self.preset.lookback - len(w), axis=0), w])
        # The step shifts x into the window, so hand it the window one step back and x = its last row.
        window = np.concatenate([w[:1], w[:-1]])[None].astype(np.float32)
        x = w[-1:].astype(np.float32)
        out = np.empty((n, d), np.float32)
        for i in range(n):
            params, window = self._run({"x": x, "window": window})
            y = mdn.sample_one(params[0], d, nmix, rng, temperature, sigma_scale)
            out[i] = y
            x = y[None].astype(np.float32)
        return codec.decode(out)

    def _roll_ae(
        self, last_raw: F32, n: int, rng: np.random.Generator, temperature: float, sigma_scale: float
    ) -> F32:
        codec = self.codec
        d = codec.dim
        latent = self._shapes["noise"][1]
        x = codec.encode(last_raw)[None].astype(np.float32)
        out = np.empty((n, d), np.float32)
        for i in range(n):
            noise = (rng.standard_normal((1, latent)) * temperature).astype(np.float32)
            (params,) = self._run({"x": x, "noise": noise})
            y = mdn.sample_one(params[0], d, 1, rng, 1.0, sigma_scale)
            out[i] = y
            x = y[None].astype(np.float32)
        return codec.decode(out)

    #: Kind name -> how its ONNX step is run to generate ``n`` frames: ``(raw, clipped frames)``.
    _ROLLOUTS: ClassVar[dict[str, Callable[[Generator, _Rollout], tuple[F32, int]]]] = {
        "frame_lstm": _roll_stateful,
        "frame_tf": _roll_stateful,
        "joint_lstm": _roll_last_window,
        "window_mlp": _roll_last_window,
        "frame_ae": _roll_latent,
    }

    # -- teacher-forced prediction (the paper's "accuracy") -----------------------------------------
    def predict_next(self, seq: PoseSequence) -> tuple[F32, npt.NDArray[np.bool_]]:
        """One-step-ahead predictions on a real sequence, fed the true past (teacher forcing).

        Each prediction is the mean of the most probable mixture component. Returns ``(T, 18, 3)``
        predicted normalised keypoints for every frame of ``seq`` (resampled to :attr:`fps`) and a
        ``(T,)`` mask of the frames that have a prediction (a full lookback precedes them).
        """
        s = resample(to_normalized(seq), self.fps)
        codec = self.codec
        d, md, nmix = codec.dim, codec.mdn_dim, self.preset.mixtures
        t_len = s.num_frames
        valid = np.zeros(t_len, bool)
        spec = codec.spec
        if spec.joint_steps:
            steps = codec.encode(codec.positions(s))  # (T*18, 3)
            lb = self.preset.lookback
            pred = np.zeros_like(steps)
            window = np.zeros((1, lb, 3), np.float32)
            for k in range(len(steps) - 1):
                params, window = self._run({"x": steps[k : k + 1], "window": window})
                if k + 1 >= lb:
                    pred[k + 1] = mdn.top_mean(params[0], d, nmix)
            kp = codec.to_keypoints(codec.decode(pred))
            valid[1:] = True
            return kp, valid
        fallback = codec.offset.reshape(-1, 2) if spec.recurrent else None
        raw = codec.positions(s, fallback)
        pred = raw.copy()
        if spec.recurrent:
            assert codec.vel_scale is not None
            b = s.labels.get("beat")
            beats = b.astype(np.float64) if b is not None else np.arange(t_len) * codec.bpm / 60.0 / self.fps
            xs = codec.frame_inputs(raw, beat_features(beats) if codec.cond_dim else None)
            state = np.zeros(self._shapes["state"], np.float32)
            for t in range(t_len - 1):
                params, state = self._run({"x": xs[t : t + 1], "state": state})
                y = mdn.top_mean(params[0], md, nmix)
                nxt = raw[t] + y[:d] * codec.vel_scale
                if codec.anchor > 0:
                    nxt = (1.0 - codec.anchor) * nxt + codec.anchor * codec.decode(y[d:])
                pred[t + 1] = nxt
            valid[1:] = True
        elif spec.windowed:
            z = codec.encode(raw)
            lb = self.preset.lookback
            for t in range(lb, t_len):
                w = z[t - lb : t]
                window = np.concatenate([w[:1], w[:-1]])[None].astype(np.float32)
                params, _ = self._run({"x": w[-1:], "window": window})
                pred[t] = codec.decode(mdn.top_mean(params[0], d, 1))
                valid[t] = True
        else:
            z = codec.encode(raw)
            noise = np.zeros(self._shapes["noise"], np.float32)
            for t in range(t_len - 1):
                (params,) = self._run({"x": z[t : t + 1], "noise": noise})
                pred[t + 1] = codec.decode(mdn.top_mean(params[0], d, 1))
            valid[1:] = True
        return codec.to_keypoints(pred), valid


class FrameStream:
    """A stateful frame model stepped on demand: :meth:`step` makes the next frames, the state carried.

    :meth:`snapshot` and :meth:`restore` save and put back everything the next frame depends on
    (LSTM state or key/value cache, last position, the random generator), so a caller can try frames and take them
    back (the live look-ahead resamples a window that fails its check). Made by
    :meth:`Generator.stream`.
    """

    def __init__(self, gen: Generator, raw_prime: F32, prime_beats: F64, rng: np.random.Generator, *,
                 held: tuple[npt.NDArray[np.intp], F64] | None = None) -> None:  # fmt: skip
        codec = gen.codec
        assert codec.vel_scale is not None
        self.gen = gen
        self.rng = rng
        self.held = held
        self.clipped = 0
        raw_prime = raw_prime[-MAX_PRIME_FRAMES:]
        prime_beats = prime_beats[-len(raw_prime) :]
        cond_p = beat_features(prime_beats) if codec.cond_dim else None
        xs = codec.frame_inputs(raw_prime, cond_p)
        state = np.zeros(gen._shapes["state"], np.float32)
        params = np.zeros((1, 1), np.float32)
        for t in range(len(xs)):
            params, state = gen._run({"x": xs[t : t + 1], "state": state})
        self._params, self._state = params, state
        self.pos = raw_prime[-1].astype(np.float64)
        #: Beat position of the last frame made (the prime's last, at first).
        self.beat = float(prime_beats[-1]) if len(prime_beats) else 0.0

    def snapshot(self) -> tuple[Any, ...]:
        """Everything the next frame depends on (see :meth:`restore`)."""
        return (self._params.copy(), self._state.copy(), self.pos.copy(), self.rng.bit_generator.state,
                self.clipped, self.beat)  # fmt: skip

    def restore(self, snap: tuple[Any, ...]) -> None:
        """Back to where :meth:`snapshot` was taken."""
        params, state, pos, rng_state, clipped, beat = snap
        self._params, self._state, self.pos = params.copy(), state.copy(), pos.copy()
        self.rng.bit_generator.state = rng_state
        self.clipped, self.beat = clipped, beat

    def step(self, beats: npt.ArrayLike, temperature: float = 1.0, sigma_scale: float = 1.0) -> F32:
        """The next ``len(beats)`` frames as raw features ``(n, D)``, one per beat position (beats
        since the start; ignored by a model without beat conditioning)."""
        gen = self.gen
        codec = gen.codec
        assert codec.vel_scale is not None
        beats = np.asarray(beats, dtype=np.float64)
        n = len(beats)
        d, md, nmix = codec.dim, codec.mdn_dim, gen.preset.mixtures
        alpha = codec.anchor
        cond = beat_features(beats) if codec.cond_dim else None
        offset, scale, vel_scale = (
            codec.offset.astype(np.float64),
            codec.scale.astype(np.float64),
            codec.vel_scale,
        )
        held, rng = self.held, self.rng
        params, state, pos = self._params, self._state, self.pos
        out = np.empty((n, d), np.float32)
        x = np.zeros((1, codec.input_dim), np.float32)
        for i in range(n):
            y = mdn.sample_one(params[0], md, nmix, rng, temperature, sigma_scale)
            new = pos + y[:d] * vel_scale
            if alpha > 0:
                # Complementary filter: the integrated velocity, pulled toward the predicted position.
                new = (1.0 - alpha) * new + alpha * (y[d:] * scale + offset)
            z = (new - offset) / scale
            if np.abs(z).max() > CLIP_STD:
                self.clipped += 1
                z = np.clip(z, -CLIP_STD, CLIP_STD)
                new = z * scale + offset
            if held is not None:
                new[held[0]] = held[1]
                z = (new - offset) / scale
            v = (new - pos) / vel_scale
            pos = new
            out[i] = pos
            x[0, :d] = z
            x[0, d : 2 * d] = v
            if cond is not None:
                x[0, 2 * d :] = cond[i]
            params, state = gen._run({"x": x, "state": state})
        self._params, self._state, self.pos = params, state, pos
        if n:
            self.beat = float(beats[-1])
        return out


def load_prime(path: PathLike) -> PoseSequence:
    """A prime sequence from a pose file (``.npz`` or anything the pose loaders read); the first one."""
    from robodance.generate.data import load_sequences

    seqs = load_sequences(path)
    seq = seqs[0]
    if seq.num_frames < 1:
        raise FormatError(f"{path}: prime has no frames")
    return seq.with_(metadata={**seq.metadata, "path": str(path)})
