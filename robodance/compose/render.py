"""Adavus and named positions rendered by the corpus' motion models, on a score's beat clock.

The corpus (:mod:`robodance.pose.corpus`) keyframes each adavu family on strokes and renders the
joint-angle channels with minimum-jerk moves, then runs the dancer's forward kinematics. Here the
same families are danced *precisely* (no timing or angle jitter, no sway, no tempo drift: a
composed piece lands every stroke on its beat), with each stroke placed by a :class:`BeatClock`
(a steady tempo, or a song's tracked beats), and the body is seen from the front in the pose
contract's ``"normalized"`` frame (x to the image's right, y up, neck at the origin, one unit =
the dancer's torso length standing).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np

from robodance._types import F32, F64
from robodance.compose.score import AdavuPart
from robodance.pose.corpus.adavus import FAMILIES, REST, Family, Phrase
from robodance.pose.corpus.body import CHANNELS, Dancer, forward_kinematics, sample_dancer
from robodance.pose.corpus.motion import Key, jump_lift, render_track, stamp_dip
from robodance.pose.corpus.synth import _vmax
from robodance.pose.skeleton import MIRROR, NECK

__all__ = ["BeatClock", "mirror_keypoints", "render_adavu", "render_pose", "score_dancer"]


_FAMILY: Final[dict[str, Family]] = {f.name: f for f in FAMILIES}


@dataclass(frozen=True)
class BeatClock:
    """Score beats -> seconds, and back.

    Beat 0 is the first sam. With ``beat_times`` (a song's beats, s, the first sam at index 0)
    the clock follows them and extrapolates at ``60 / bpm`` beyond them; without, it is steady.

    Attributes:
        bpm: Mean tempo.
        beat_times: (B,) s of beats 0, 1, ... (None: steady from ``offset``).
        offset: Time of beat 0 for a steady clock, s.
    """

    bpm: float
    beat_times: F64 | None = None
    offset: float = 0.0

    @property
    def period(self) -> float:
        return 60.0 / self.bpm

    def time(self, beat: float | F64) -> F64:
        """Seconds at score beat(s) ``beat``."""
        b = np.asarray(beat, dtype=np.float64)
        bt = self.beat_times
        if bt is None or len(bt) < 2:
            t0 = self.offset if bt is None else float(bt[0])
            return np.asarray(t0 + b * self.period)
        idx = np.arange(len(bt), dtype=np.float64)
        t = np.interp(b, idx, bt)
        t = np.where(b < 0, bt[0] + b * self.period, t)
        t = np.where(b > idx[-1], bt[-1] + (b - idx[-1]) * self.period, t)
        return np.asarray(t)

    def beat(self, t: float | F64) -> F64:
        """Score beat position at time(s) ``t`` (s)."""
        tt = np.asarray(t, dtype=np.float64)
        bt = self.beat_times
        if bt is None or len(bt) < 2:
            t0 = self.offset if bt is None else float(bt[0])
            return np.asarray((tt - t0) / self.period)
        idx = np.arange(len(bt), dtype=np.float64)
        b = np.interp(tt, bt, idx)
        b = np.where(tt < bt[0], (tt - bt[0]) / self.period, b)
        b = np.where(tt > bt[-1], idx[-1] + (tt - bt[-1]) / self.period, b)
        return np.asarray(b)


def score_dancer(seed: int) -> Dancer:
    """The corpus' dancer 0 of ``seed`` (proportions and style), dancing precisely: no timing or
    angle jitter and no sway (a composed piece is danced as written)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, 0)))
    d = sample_dancer(rng, 0)
    return dataclasses.replace(d, lag=0.0, timing_jitter=0.0, angle_jitter=0.0, sway=0.0)


class _ScorePhrase(Phrase):
    """A phrase whose strokes fall on a score's beat clock, optionally danced on one side only."""

    beat0: float
    per_beat: int
    beat_time: Callable[[float], float]
    side: str

    def time(self, s: float) -> float:
        return self.beat_time(self.beat0 + s / self.per_beat)

    def halves(self) -> list[tuple[int, int, str]]:
        out = super().halves()
        if self.side == "both":
            return out
        one = "r" if self.side == "right" else "l"
        return [(a, n, one) for a, n, _ in out]


def _phrase(
    dancer: Dancer, strokes: int, index: int, variation: int, stroke_s: float, rng: np.random.Generator,
    keys: dict[str, list[Key]], beat0: float, per_beat: int, clock: BeatClock, side: str,
) -> _ScorePhrase:  # fmt: skip
    p = _ScorePhrase(strokes, index, variation, stroke_s, 0.0, dancer, rng, keys)
    p.beat0 = beat0
    p.per_beat = per_beat
    p.beat_time = lambda b: float(clock.time(b))
    p.side = side
    return p


def _normalized(body: F64, unit: float) -> F32:
    """Body-frame points (x left, y up) seen from the front -> ``"normalized"`` keypoints."""
    kp = np.ones((*body.shape[:2], 3), np.float32)
    xy = body[..., :2] - body[:, NECK : NECK + 1, :2]
    kp[..., :2] = xy / unit
    return kp


def _render(dancer: Dancer, keys: dict[str, list[Key]], times: F64, stamps: list[tuple[float, float]],
            jumps: list[tuple[float, float]], amplitude: float = 1.0) -> F64:  # fmt: skip
    sharp = dancer.sharpness
    auto = (0.85 - 0.3 * sharp, 0.12, 0.7 - 0.25 * sharp)
    q: dict[str, F64] = {}
    for ch, default in CHANNELS.items():
        ks = keys.get(ch, [])
        first = min(ks, key=lambda key: key.t).value if ks else default
        track = render_track(ks, times, first, auto, _vmax(ch))
        if amplitude != 1.0 and not ch.startswith("root_"):
            track = first + amplitude * (track - first)
        q[ch] = track
    lift = stamp_dip(times, np.array([s[0] for s in stamps]), np.array([s[1] for s in stamps]))
    lift += jump_lift(times, np.array([j[0] for j in jumps]), np.array([j[1] for j in jumps]))
    return forward_kinematics(dancer, q, amplitude * lift)


def torso_unit(dancer: Dancer) -> float:
    """The normalisation unit: the dancer's 2-D neck to mid-hip length standing in samapada."""
    body = _pose_body(dancer, REST, 1)
    mid_hip = 0.5 * (body[0, 8, :2] + body[0, 11, :2])
    return float(np.linalg.norm(body[0, NECK, :2] - mid_hip))


def _pose_channels(p: Phrase, name: str) -> dict[str, float]:
    if name == REST:
        return p.samapada()
    arms = "natyarambhe" if name == "aramandi" else name
    return {**p.aramandi(), **p.arms(arms), **p.neutral()}


def _pose_body(dancer: Dancer, name: str, frames: int) -> F64:
    keys: dict[str, list[Key]] = {}
    p = Phrase(1, 0, 0, 1.0, 0.0, dancer, np.random.default_rng(0), keys)
    p.pose(0, _pose_channels(p, name))
    body = _render(dancer, keys, np.zeros(1), [], [])
    return np.repeat(body, frames, axis=0)


def render_pose(dancer: Dancer, name: str, frames: int, unit: float) -> F32:
    """(frames, 18, 3) normalised keypoints of a named position held still."""
    return _normalized(_pose_body(dancer, name, max(frames, 1)), unit)


def render_adavu(part: AdavuPart, dancer: Dancer, clock: BeatClock, start_beat: float, beats: int,
                 times: F64, unit: float, thala_beats: int, seed: int) -> F32:  # fmt: skip
    """An adavu section: as many phrases as fill ``beats`` from ``start_beat`` (the last cut at
    the section's end), sampled at ``times`` (s, the section's frames).

    Returns:
        (len(times), 18, 3) normalised keypoints, confidence 1.
    """
    fam = _FAMILY[part.adavu]
    per_beat = part.strokes_per_beat
    strokes = thala_beats * fam.phrases
    phrase_beats = strokes / per_beat
    passes = max(1, math.ceil(beats / phrase_beats - 1e-9))
    keys: dict[str, list[Key]] = {}
    stamps: list[tuple[float, float]] = []
    jumps: list[tuple[float, float]] = []
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
    stroke_s = clock.period / per_beat
    for j in range(passes):
        ph = _phrase(dancer, strokes, j, part.variant, stroke_s, rng, keys, start_beat + j * phrase_beats,
                     per_beat, clock, part.side)  # fmt: skip
        fam.build(ph)
        stamps += ph.stamps
        jumps += ph.jumps
    end = float(clock.time(start_beat + beats))
    stamps = [s for s in stamps if s[0] < end]
    jumps = [j for j in jumps if j[0] < end]
    body = _render(dancer, keys, times, stamps, jumps, part.amplitude)
    kp = _normalized(body, unit)
    return mirror_keypoints(kp) if part.mirror else kp


def mirror_keypoints(kp: F32) -> F32:
    """Left-right mirror of normalised keypoints (x -> -x, left and right keypoints swapped)."""
    out = kp[:, MIRROR].copy()
    out[..., 0] *= -1.0
    return out
