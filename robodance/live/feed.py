"""Pose feeds for a live dance: the generator's stream (:class:`GeneratorFeed`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from robodance._types import F64
from robodance.generate.runtime import FrameStream, Generator
from robodance.live.control import Settings
from robodance.pose.sequence import PoseSequence

__all__ = ["GeneratorFeed"]


class GeneratorFeed:
    """The frame LSTM, stepped as the dance needs frames (:meth:`Generator.stream`).

    Args:
        generator: A loaded frame-LSTM generator.
        seed: Seed of every draw (the same seed and the same steering give the same dance).
        sigma_scale: Factor on the mixture sigmas.
    """

    def __init__(self, generator: Generator, seed: int, *, sigma_scale: float = 1.0,
                 prime: PoseSequence | None = None) -> None:  # fmt: skip
        self.gen = generator
        self.seed = int(seed)
        self.sigma_scale = float(sigma_scale)
        self.fps = generator.fps
        self.stream: FrameStream = generator.stream(self.seed, prime)

    def calibration(self) -> PoseSequence:
        """Frames known before the dance (the model's built-in primes) for the retargeter's
        bone-length calibration, in the generator's normalized frame."""
        primes = self.gen.info.primes
        kp = primes.reshape(-1, *primes.shape[2:])
        return PoseSequence(keypoints=kp, fps=self.fps, frame="normalized")

    def next(self, beats: F64, settings: Settings) -> F64:
        raw = self.stream.step(beats, settings.sampling_temperature, self.sigma_scale)
        return np.asarray(self.gen.codec.to_keypoints(raw), dtype=np.float64)

    def snapshot(self) -> Any:
        return self.stream.snapshot()

    def restore(self, snap: Any) -> None:
        self.stream.restore(snap)

    def reseed(self, key: tuple[int, ...]) -> None:
        self.stream.rng = np.random.default_rng([self.seed, *key])
