"""Pose feeds for a live dance: the generator's stream (:class:`GeneratorFeed`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from robodance._types import F64
from robodance.generate.runtime import FrameStream, Generator
from robodance.live.control import Settings
from robodance.pose.sequence import PoseSequence

__all__ = ["GeneratorFeed", "WarpedFeed"]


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


class WarpedFeed:
    """The generator's stream time-warped onto the beats a bar at a time: strokes on beats, live.

    Offline, :func:`~robodance.music.align.align_to_grid` warps a whole dance onto a song. Here
    the same warp runs on one bar (:data:`BAR_BEATS` beats) at a time, ahead of the retargeter:
    the stream makes enough source frames for the bar, the bar's beats (from the beat clock) are
    the grid, and the warped frames are queued. The next bar continues the source where the last
    one's warp ended, so no source frame is used twice or skipped. Steering that acts on the
    generator (the energy's temperature) therefore takes effect from the next bar; mirror, hold,
    home and the amplitude act at once (they act after the feed).

    Args:
        feed: The generator feed.
        beats: The beat clock (dance time -> beat position).
    """

    #: Beats per warped block.
    BAR_BEATS = 4

    def __init__(self, feed: GeneratorFeed, beats: Any) -> None:
        self.feed = feed
        self.beats = beats
        self.fps = feed.fps
        self._source: list[F64] = []  # generated source frames not yet used up
        self._src_pos = 0.0  # s into self._source where the next bar starts
        self._queue: list[F64] = []  # warped frames not yet handed out
        self._out = 0  # dance-time index of the next frame to hand out (frame 1 is the first)
        self._out_made = 0  # index after the last frame queued

    def calibration(self) -> PoseSequence:
        return self.feed.calibration()

    def _bar(self, settings: Settings) -> None:
        from robodance.errors import RobodanceError
        from robodance.music.align import align_to_grid
        from robodance.music.beats import BeatGrid
        from robodance.music.dance import SOURCE_FACTOR

        fps = self.fps
        t0 = (self._out_made + 1) / fps  # dance time of the bar's first frame
        tempo = max(30.0, float(self.beats.tempo_at(t0)))
        span = self.BAR_BEATS * 60.0 / tempo
        n = max(2, round(span * fps))
        fine = t0 + np.arange(0, n * 8 + 1) / (8 * fps)
        pos = self.beats.beat_at(fine)
        crossing = np.flatnonzero(np.floor(pos[1:]) > np.floor(pos[:-1])) + 1
        beat_times = fine[crossing] - t0
        need = (SOURCE_FACTOR * span + 1.0) * fps
        have = len(self._source) - self._src_pos * fps
        if have < need:
            k = round(need - have) + 1
            start = len(self._source)
            src_beats = self.beats.beat_at(t0 + (np.arange(start, start + k) / fps) - self._src_pos)
            self._source += list(self.feed.next(src_beats, settings))
        first = int(self._src_pos * fps)
        src = np.array(self._source[first:], dtype=np.float32)
        seq = PoseSequence(keypoints=src, fps=fps, frame="normalized")
        offset = self._src_pos - first / fps
        frames: F64
        if len(beat_times) >= 2:
            grid = BeatGrid(tempo=tempo, beats=beat_times + offset, cycle_start=0, thala="adi",
                            beats_per_cycle=8, duration=span + offset, source="bpm")  # fmt: skip
            try:
                out, report = align_to_grid(seq, grid, duration=span + offset)
                frames = out.keypoints[round(offset * fps) :][:n].astype(np.float64)
                used = float(report.source_span[1])
            except RobodanceError:
                frames, used = src[:n].astype(np.float64), n / fps + offset
        else:
            frames, used = src[:n].astype(np.float64), n / fps + offset
        if len(frames) < n:
            frames = np.concatenate([frames, np.repeat(frames[-1:], n - len(frames), axis=0)])
        self._queue += list(frames)
        self._out_made += n
        self._src_pos = first / fps + max(used, 1.0 / fps)
        drop = int(self._src_pos * fps) - 2
        if drop > 0:
            del self._source[:drop]
            self._src_pos -= drop / fps

    def next(self, beats: F64, settings: Settings) -> F64:
        n = len(beats)
        while len(self._queue) < n:
            self._bar(settings)
        out = np.array(self._queue[:n])
        del self._queue[:n]
        self._out += n
        return out

    def snapshot(self) -> Any:
        return (self.feed.snapshot(), list(self._source), self._src_pos, list(self._queue), self._out,
                self._out_made)  # fmt: skip

    def restore(self, snap: Any) -> None:
        feed, source, src_pos, queue, out, made = snap
        self.feed.restore(feed)
        self._source, self._src_pos, self._queue = list(source), src_pos, list(queue)
        self._out, self._out_made = out, made

    def reseed(self, key: tuple[int, ...]) -> None:
        """Draw differently from here on: the queued bar and the unused source are dropped, and
        the next bar is warped from fresh frames."""
        self.feed.reseed(key)
        self._queue.clear()
        self._out_made = self._out
        del self._source[int(self._src_pos * self.fps) + 1 :]
