"""A test set of music with exact truth: synthetic Carnatic percussion, tempo changes, drones,
melody, produced-style mixes and noise (issue 14).

    python -m robodance.music.testset OUT_DIR [--fast]    # WAVs + truth.json, deterministic

Every song is made here from sines and seeded noise, so its beats, sams, sections and stroke
onsets are known to the sample. Nothing is recorded; nothing is downloaded. The same name and
seed give the same samples, bit for bit (``tests/music/test_testset.py``).

**Percussion** (mridangam-like, :func:`stroke`): the *thoppi* (left, bass) head gives ``thom``
(a damped 105 Hz tone that swells over 25 ms under the palm) and ``dheem`` (a bass glide up,
gumki); the *valanthalai* (right, treble) head gives the ringing harmonic strokes ``nam``,
``din`` and ``chapu`` (modes at 1, 2, 3, 4, 5 x Sa, weighted per stroke) and the dry ``ta`` and
``ki``; ``tham`` is ``thom`` + ``nam`` together, the stroke that usually marks the sam. Its
loudness peaks 20-40 ms after the stroke starts, which is what made the old tracker's beats late.
The truth onset is the first sample of the stroke.

**Patterns** (:func:`cycle_pattern`): a cycle of the thala at a laya (1, 2 or 4 pulses per beat)
is filled with kanakku phrases (``ta ka``, ``ta ki ta``, ``ta ka dhi mi``, ``ta dhi gi na thom``),
each phrase's first syllable accented. Phrases of 3 and 5 pulses put accents between the beats
(syncopation); some syllables are rests, so not every beat is struck; at laya 1 some strokes fall
on the half beat. The sam is struck with ``tham`` (95 % of cycles), anga starts lean to the bass.
A song repeats two patterns (A A B A ...) with fresh rests and levels, as a jathi is repeated.
Timing is human: each stroke is moved by a uniform ±6 ms; levels vary ±15 %.

**Drone** (:func:`tanpura`): four strings (Pa, Sa', Sa', Sa) plucked in the tanpura's own cycle of
about 4.4 s, which is not the beat; soft 30 ms attacks, long decays, a slow shimmer of harmonics.

**Tempo** follows a piecewise-linear curve (:class:`Section`); beat ``k`` is where the integrated
tempo crosses ``k``, so an accelerando and a step change have exact beats too.

**Categories** (:func:`catalogue`): ``carnatic`` (syncopated percussion + drone, four thalas,
three layas), ``tempo_change`` (accelerando, step change after 2 s of silence, an unmetred
alapana intro), ``melody`` (melody and drone only, no percussion), ``produced`` (kick, snare,
hats, bass and chords at 68-150 BPM, calm and busy), ``noise`` (white noise: no beat at all).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64
from robodance.music.audio import DEFAULT_RATE
from robodance.music.thala import Thala, get_thala

__all__ = [
    "CATEGORIES",
    "Section",
    "TestSong",
    "catalogue",
    "cycle_pattern",
    "make_song",
    "stroke",
    "tanpura",
]


#: Categories of the set, in report order.
CATEGORIES: Final[tuple[str, ...]] = ("carnatic", "tempo_change", "melody", "produced", "noise")
#: Sa of the drone and the treble head, Hz (C#3; a common tuning for a male voice).
SA: Final[float] = 138.6
#: Human timing: each stroke moves by a uniform offset in ±this, s.
JITTER: Final[float] = 0.006


@dataclass(frozen=True)
class Section:
    """A stretch of a song with its own tempo: ``bpm_start`` at ``start`` going linearly to
    ``bpm_end`` at ``end`` (s). ``bpm_start == 0`` marks a stretch without a beat (silence, an
    unmetred alapana)."""

    start: float
    end: float
    bpm_start: float
    bpm_end: float

    @property
    def metred(self) -> bool:
        return self.bpm_start > 0

    def to_dict(self) -> dict[str, float]:
        return {"start": self.start, "end": self.end, "bpm_start": self.bpm_start, "bpm_end": self.bpm_end}


@dataclass(frozen=True)
class TestSong:
    """A synthetic song and its truth.

    Attributes:
        name: Unique name (``carnatic-adi-l2-84-s3``).
        category: One of :data:`CATEGORIES`.
        samples: (N,) float32 mono, peak 0.9 (or as asked).
        rate: Sample rate, Hz.
        thala: Thala name the cycles follow.
        beats_per_cycle: Beats per cycle.
        beats: (B,) true beat times, s (the grid, before human timing).
        downbeats: (D,) true sam times, s.
        sections: The tempo sections.
        onsets: (S,) start times of the strokes that fall on a beat (human timing included), s:
            the truth for onset bias. ``onset_beats[i]`` is the index of the beat stroke ``i`` is on.
        onset_beats: (S,) int64 beat index of each such stroke.
    """

    __test__ = False  # not a pytest class, despite the name

    name: str
    category: str
    samples: F32
    rate: int
    thala: str
    beats_per_cycle: int
    beats: F64
    downbeats: F64
    sections: tuple[Section, ...]
    onsets: F64 = field(default_factory=lambda: np.zeros(0))
    onset_beats: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def duration(self) -> float:
        return float(self.samples.shape[0] / self.rate)

    @property
    def has_beat(self) -> bool:
        return self.beats.size > 0

    @property
    def tempo(self) -> float:
        """Median true tempo, BPM (0 without a beat)."""
        return 60.0 / float(np.median(np.diff(self.beats))) if self.beats.size > 1 else 0.0

    def truth(self) -> dict[str, Any]:
        """JSON-ready truth (everything but the samples)."""
        return {
            "name": self.name,
            "category": self.category,
            "rate": self.rate,
            "duration": round(self.duration, 6),
            "thala": self.thala,
            "beats_per_cycle": self.beats_per_cycle,
            "tempo": round(self.tempo, 4),
            "sections": [s.to_dict() for s in self.sections],
            "beats": [round(float(b), 6) for b in self.beats],
            "downbeats": [round(float(b), 6) for b in self.downbeats],
            "onsets": [round(float(b), 6) for b in self.onsets],
            "onset_beats": [int(i) for i in self.onset_beats],
        }


# -- sounds ------------------------------------------------------------------------------------


def _env(n: int, rate: int, attack: float, decay: float) -> F64:
    """A linear attack of ``attack`` s, then an exponential decay of ``decay`` s; (n,)."""
    t = np.arange(n) / rate
    rise = np.minimum(1.0, t / attack) if attack > 0 else np.ones(n)
    return np.asarray(rise * np.exp(-np.maximum(0.0, t - attack) / decay))


def _modes(rate: int, f0: float, weights: Sequence[float], decay: float, length: float,
           attack: float = 0.001) -> F64:  # fmt: skip
    """Harmonic modes ``k * f0`` (k = 1..) with ``weights``; higher modes decay faster."""
    n = int(length * rate)
    t = np.arange(n) / rate
    out = np.zeros(n)
    for k, w in enumerate(weights, start=1):
        if w:
            out += w * np.sin(2 * np.pi * k * f0 * t) * _env(n, rate, attack, decay / (1 + 0.3 * (k - 1)))
    return out


def _noise_burst(rate: int, rng: np.random.Generator, length: float, decay: float, hp: bool = True) -> F64:
    n = int(length * rate)
    x = rng.standard_normal(n + 1)
    x = np.diff(x) if hp else x[:n]
    return np.asarray(x / (np.abs(x).max() or 1.0) * _env(n, rate, 0.0005, decay))


def stroke(name: str, rate: int = DEFAULT_RATE, *, seed: int = 0, sa: float = SA) -> F32:
    """One mridangam-like stroke (module doc), starting at sample 0; (N,) float32, peak about 1."""
    rng = np.random.default_rng(seed)
    treble = 2 * sa  # the right head is tuned to Sa an octave up
    if name == "thom":
        n = int(0.45 * rate)
        t = np.arange(n) / rate
        f = 105.0 - 15.0 * (1 - np.exp(-t / 0.08))  # the palm lets the pitch sag
        phase = 2 * np.pi * np.cumsum(f) / rate
        x = np.sin(phase) * _env(n, rate, 0.025, 0.15)
        x += 0.15 * _noise_burst(rate, rng, 0.45, 0.01, hp=False)
    elif name == "dheem":
        n = int(0.5 * rate)
        t = np.arange(n) / rate
        f = 90.0 + 55.0 * (1 - np.exp(-t / 0.12))  # gumki: the pitch glides up
        phase = 2 * np.pi * np.cumsum(f) / rate
        x = np.sin(phase) * _env(n, rate, 0.015, 0.22)
        x += 0.1 * _noise_burst(rate, rng, 0.5, 0.008, hp=False)
    elif name == "nam":
        x = _modes(rate, treble, (1.0, 0.6, 0.45, 0.3, 0.15), 0.22, 0.6)
        x += 0.3 * _noise_burst(rate, rng, 0.6, 0.004)
    elif name == "din":
        x = _modes(rate, treble, (1.0, 0.8, 0.2, 0.1, 0.05), 0.3, 0.7)
        x += 0.2 * _noise_burst(rate, rng, 0.7, 0.004)
    elif name == "chapu":
        x = _modes(rate, treble, (0.3, 0.5, 1.0, 0.8, 0.4), 0.35, 0.7)
        x += 0.25 * _noise_burst(rate, rng, 0.7, 0.003)
    elif name in ("ta", "ki"):
        f = treble * (1.0 if name == "ta" else 1.5)
        x = 0.6 * _modes(rate, f, (1.0, 0.4, 0.3), 0.025, 0.12)
        x += 0.6 * _noise_burst(rate, rng, 0.12, 0.012)
    elif name == "tham":
        a, b = stroke("thom", rate, seed=seed, sa=sa), stroke("nam", rate, seed=seed + 1, sa=sa)
        x = np.zeros(max(a.size, b.size))
        x[: a.size] += 1.1 * a
        x[: b.size] += 0.7 * b
    else:
        raise ValueError(f"unknown stroke {name!r}")
    return np.asarray(x / (np.abs(x).max() or 1.0), dtype=np.float32)


def _add(out: F64, t: float, sound: F32 | F64, gain: float, rate: int) -> None:
    start = round(t * rate)
    if start >= out.shape[0] or start + sound.shape[0] <= 0:
        return
    a, b = max(0, start), min(out.shape[0], start + sound.shape[0])
    out[a:b] += gain * sound[a - start : b - start]


def tanpura(seconds: float, rate: int = DEFAULT_RATE, *, seed: int = 0, sa: float = SA,
            start: float = 0.0) -> F64:  # fmt: skip
    """A tanpura-like drone (module doc) from ``start`` to ``seconds``; (N,) float64, peak about 1."""
    rng = np.random.default_rng(seed)
    n = round(seconds * rate)
    out = np.zeros(n)
    strings = (1.5 * sa / 2, sa, sa, sa / 2)  # Pa (low), Sa, Sa, Sa (low)
    ln = 3.2
    m = int(ln * rate)
    tt = np.arange(m) / rate
    voices = []
    for f in strings:
        x = np.zeros(m)
        for k in range(1, 13):
            # jawari: every harmonic swells and fades at its own slow rate (the buzz of the bridge)
            shimmer = 0.6 + 0.4 * np.sin(2 * np.pi * (0.3 + 0.17 * k) * tt + rng.uniform(0, 2 * np.pi))
            x += (1.0 / k**0.7) * shimmer * np.sin(2 * np.pi * k * f * tt + rng.uniform(0, 2 * np.pi))
        voices.append(x * _env(m, rate, 0.03, 1.6))
    t = start + rng.uniform(0, 0.5)
    i = 0
    while t < seconds:
        _add(out, t, voices[i % 4], 0.8 + 0.2 * rng.random(), rate)
        t += (1.3 if i % 4 == 3 else 1.0) * rng.uniform(0.95, 1.05)  # Pa Sa Sa Sa, a pause, again
        i += 1
    return np.asarray(out / (np.abs(out).max() or 1.0))


# -- tempo -------------------------------------------------------------------------------------


def _phase_curve(sections: Sequence[Section], seconds: float, res: float = 0.0005) -> tuple[F64, F64]:
    """``(t, phase)``: beats elapsed since the first metred section started, at ``res`` s steps
    (NaN before it; constant through an unmetred stretch after it)."""
    t = np.arange(0.0, seconds + res, res)
    bpm = np.zeros_like(t)
    for s in sections:
        m = (t >= s.start) & (t < s.end)
        if s.metred:
            bpm[m] = s.bpm_start + (s.bpm_end - s.bpm_start) * (t[m] - s.start) / (s.end - s.start)
    phase = np.concatenate([[0.0], np.cumsum((bpm[1:] + bpm[:-1]) / 2 / 60.0 * res)])
    first = min((s.start for s in sections if s.metred), default=seconds)
    k0 = min(int(np.searchsorted(t, first - 1e-9)), t.shape[0] - 1)
    phase = phase - phase[k0]  # beat 0 exactly where the music starts
    phase[t < first - 1e-9] = np.nan
    return t, phase


def _beat_times(t: F64, phase: F64, positions: F64) -> F64:
    """Times at which the phase reaches ``positions`` (beats); monotone interpolation."""
    ok = np.isfinite(phase)
    tp, pp = t[ok], phase[ok]
    keep = np.concatenate([[True], np.diff(pp) > 0])
    tp, pp = tp[keep], pp[keep]
    inside = (positions >= pp[0]) & (positions <= pp[-1])
    return np.asarray(np.interp(positions[inside], pp, tp))


# -- patterns ----------------------------------------------------------------------------------

#: Kanakku phrases by length in pulses: the syllables and the stroke each is played with.
_PHRASES: Final[dict[int, tuple[tuple[str, ...], ...]]] = {
    1: (("tham",), ("ta",)),
    2: (("ta", "ka"), ("dhi", "mi")),
    3: (("ta", "ki", "ta"), ("dhi", "gi", "na")),
    4: (("ta", "ka", "dhi", "mi"), ("ta", "ka", "jhu", "nu")),
    5: (("ta", "dhi", "gi", "na", "thom"), ("ta", "ka", "ta", "ki", "ta")),
}
_SYLLABLE_STROKE: Final[dict[str, str]] = {
    "ta": "ta", "ka": "ki", "ki": "ki", "gi": "ki", "dhi": "din", "mi": "nam", "na": "nam",
    "nu": "nam", "jhu": "chapu", "thom": "thom", "tham": "tham",
}  # fmt: skip


def cycle_pattern(thala: Thala, laya: int, rng: np.random.Generator, *, syncopation: float = 0.5
                  ) -> list[tuple[float, str, float]]:  # fmt: skip
    """One cycle of strokes: ``(position in beats, stroke, gain)``, positions in [0, beats).

    ``laya`` pulses per beat (1, 2 or 4). ``syncopation`` (0..1) is the share of 3- and 5-pulse
    phrases (accents off the beat), the rest 2 and 4; rests take out about 20 % of the syllables
    (never the sam); at laya 1 a quarter of the beats get a stroke on the half beat as well.
    """
    pulses = thala.beats * laya
    starts = set(thala.anga_starts)
    out: list[tuple[float, str, float]] = []
    pos = 0
    while pos < pulses:
        room = pulses - pos
        odd = rng.random() < syncopation
        lengths = [n for n in ((3, 5) if odd else (2, 4)) if n <= room] or [min(room, 2 if room > 1 else 1)]
        n = int(rng.choice(lengths))
        words = _PHRASES[n][int(rng.integers(len(_PHRASES[n])))]
        for k, w in enumerate(words):
            p = pos + k
            beat = p / laya
            on_beat = p % laya == 0
            if p == 0:
                out.append((0.0, "tham", 1.0))
                continue
            if rng.random() < 0.2:
                continue  # a rest
            name = _SYLLABLE_STROKE[w]
            gain = 0.85 if k == 0 else 0.55
            if on_beat and int(beat) in starts and rng.random() < 0.7:
                name, gain = ("thom" if rng.random() < 0.6 else "dheem"), 0.8
            out.append((beat, name, gain))
        pos += n
    if laya == 1:
        for b in range(thala.beats):
            if rng.random() < 0.25:
                out.append((b + 0.5, "ki" if rng.random() < 0.5 else "ta", 0.6))
    return sorted(out)


# -- songs -------------------------------------------------------------------------------------


def _normalise(x: F64, peak: float = 0.9) -> F32:
    m = float(np.max(np.abs(x))) if x.size else 0.0
    return np.asarray(x * (peak / m) if m > 0 else x, dtype=np.float32)


def _percussion(out: F64, t: F64, phase: F64, thala: Thala, laya: int, rng: np.random.Generator, rate: int,
                *, syncopation: float, sam_prob: float = 0.95, gain: float = 1.0
                ) -> tuple[F64, npt.NDArray[np.int64]]:  # fmt: skip
    """Strokes along the phase curve; returns (onsets on beats, their beat index)."""
    n_beats = int(np.nanmax(phase)) + 1 if np.any(np.isfinite(phase)) else 0
    patterns = [cycle_pattern(thala, laya, rng, syncopation=syncopation) for _ in range(2)]
    sounds = {name: [stroke(name, rate, seed=int(rng.integers(1 << 30))) for _ in range(3)]
              for name in ("thom", "dheem", "nam", "din", "chapu", "ta", "ki", "tham")}  # fmt: skip
    onsets, onset_beats = [], []
    cycles = n_beats // thala.beats + 1
    for c in range(cycles):
        pat = patterns[1 if c % 4 == 2 else 0]
        for pos, name, g in pat:
            if pos == 0.0 and rng.random() > sam_prob:
                continue
            if pos != 0.0 and rng.random() < 0.08:
                continue  # this time, a rest
            beat_pos = c * thala.beats + pos
            times = _beat_times(t, phase, np.array([beat_pos]))
            if times.size == 0:
                continue
            when = float(times[0]) + rng.uniform(-JITTER, JITTER)
            sound = sounds[name][int(rng.integers(3))]
            _add(out, when, sound, gain * g * rng.uniform(0.85, 1.15), rate)
            if pos == int(pos):
                onsets.append(when)
                onset_beats.append(int(beat_pos))
    return np.asarray(onsets), np.asarray(onset_beats, dtype=np.int64)


def _truth_grid(t: F64, phase: F64, seconds: float, bpc: int) -> tuple[F64, F64]:
    top = float(np.nanmax(phase)) if np.any(np.isfinite(phase)) else -1.0
    idx = np.arange(0, math.floor(top) + 1, dtype=np.float64)
    beats = _beat_times(t, phase, idx)
    beats = beats[beats < seconds]
    return beats, beats[::bpc].copy()


def _melody(out: F64, t: F64, phase: F64, rng: np.random.Generator, rate: int, gain: float) -> None:
    """A violin-like line: notes on beats and half beats, held one or two beats, with a slide
    (gamaka) into each note and a 40 ms bowed attack; pitches from a Carnatic scale on Sa."""
    scale = (0, 2, 4, 5, 7, 9, 11, 12)  # shankarabharanam
    top = float(np.nanmax(phase))
    pos = 0.0
    note = 4
    while pos < top:
        length = float(rng.choice((0.5, 1.0, 1.0, 2.0)))
        when = _beat_times(t, phase, np.array([pos, pos + length]))
        if when.size < 2:
            break
        note = int(np.clip(note + rng.integers(-2, 3), 0, len(scale) - 1))
        f1 = 2 * SA * 2 ** (scale[note] / 12)
        f0 = f1 * 2 ** (rng.choice((-2, 0, 1)) / 12)
        dur = float(when[1] - when[0]) * 0.95
        n = int(dur * rate)
        tt = np.arange(n) / rate
        f = f1 + (f0 - f1) * np.exp(-tt / 0.06) + 0.006 * f1 * np.sin(2 * np.pi * 5.5 * tt)
        ph = 2 * np.pi * np.cumsum(f) / rate
        x = sum((0.6**k) * np.sin((k + 1) * ph) for k in range(5))
        env = np.minimum(1.0, tt / 0.04) * np.minimum(1.0, (dur - tt) / 0.05)
        _add(out, float(when[0]) + rng.uniform(-JITTER, JITTER), np.asarray(x * env), gain, rate)
        pos += length


def _produced(out: F64, t: F64, phase: F64, rng: np.random.Generator, rate: int, calm: bool) -> None:
    """Kick, snare, hats, bass and chords in 4/4 (two bars to the adi cycle)."""
    from robodance.music.clicks import _hat, _kick

    kick = _kick(rate)
    snare_n = int(0.2 * rate)
    snare = 0.6 * _noise_burst(rate, rng, 0.2, 0.06, hp=False) + 0.5 * _modes(
        rate, 190.0, (1.0, 0.3), 0.05, 0.2
    )
    snare = snare[:snare_n]
    hat = _hat(rate, rng)
    top = int(np.nanmax(phase))
    sub = 4 if calm else 2  # hats per beat: calm songs tick in sixteenths
    roots = (0, 9, 5, 7)  # I vi IV V
    for b in range(top + 1):
        bar_pos = b % 4
        when = _beat_times(t, phase, np.array([float(b)]))
        if when.size == 0:
            continue
        w = float(when[0])
        if bar_pos in (0, 2) and not (calm and bar_pos == 2):
            _add(out, w, kick, (0.5 if calm else 1.0) * rng.uniform(0.9, 1.1), rate)
        if bar_pos in (1, 3):
            _add(out, w, snare, (0.25 if calm else 0.8) * rng.uniform(0.9, 1.1), rate)
        hats = _beat_times(t, phase, b + np.arange(sub) / sub)
        for h in hats:
            _add(out, float(h) + rng.uniform(-0.003, 0.003), hat, (0.5 if calm else 0.6) * rng.uniform(0.7, 1.0),
                 rate)  # fmt: skip
        if bar_pos == 0:
            bar_end = _beat_times(t, phase, np.array([b + 4.0]))
            dur = float(bar_end[0] - w) if bar_end.size else 2.0
            root = SA * 2 ** (roots[(b // 4) % 4] / 12)
            n = int(dur * rate)
            tt = np.arange(n) / rate
            pad_env = np.minimum(1.0, tt / (0.3 if calm else 0.05)) * np.minimum(1.0, (dur - tt) / 0.1)
            chord = sum(np.sin(2 * np.pi * root * 2 ** (iv / 12) * 2 * tt) for iv in (0, 4, 7))
            _add(out, w, np.asarray(chord * pad_env), 0.12, rate)
            bass = np.sin(2 * np.pi * root / 2 * tt) * _env(n, rate, 0.005, 0.4)
            _add(out, w, np.asarray(bass), 0.0 if calm else 0.5, rate)


def make_song(category: str, *, thala: str = "adi", laya: int = 2, bpm: float = 84.0, seconds: float = 40.0,
              seed: int = 0, sections: Sequence[Section] | None = None, drone: bool = True,
              calm: bool = False, syncopation: float = 0.5, rate: int = DEFAULT_RATE,
              name: str | None = None) -> TestSong:  # fmt: skip
    """One song of a category (module doc); deterministic in its arguments.

    ``sections`` overrides the steady ``bpm`` (tempo changes, silence, an unmetred intro).
    """
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    th = get_thala(thala)
    rng = np.random.default_rng([seed, CATEGORIES.index(category), th.beats, laya, round(bpm * 100)])
    n = round(seconds * rate)
    secs = tuple(sections) if sections else (Section(0.5, seconds, bpm, bpm),)
    label = name or f"{category}-{th.name}-l{laya}-{bpm:g}-s{seed}"
    if category == "noise":
        x = rng.standard_normal(n)
        return TestSong(label, category, _normalise(x, 0.5), rate, th.name, th.beats, np.zeros(0), np.zeros(0),
                        (Section(0.0, seconds, 0.0, 0.0),))  # fmt: skip
    t, phase = _phase_curve(secs, seconds)
    beats, downs = _truth_grid(t, phase, seconds, th.beats)
    out = np.zeros(n)
    onsets: F64 = np.zeros(0)
    onset_beats: npt.NDArray[np.int64] = np.zeros(0, np.int64)
    metred_start = min(s.start for s in secs if s.metred)
    if category in ("carnatic", "tempo_change"):
        onsets, onset_beats = _percussion(out, t, phase, th, laya, rng, rate, syncopation=syncopation)
        if category == "tempo_change" and unmetred_intro(secs):
            # an alapana: melody in free time (a wandering note rate) before the percussion
            free_t = np.arange(0.0, metred_start, 0.0005)
            rate_t = (
                1.0
                + 0.45 * np.sin(2 * np.pi * free_t / 5.3 + rng.uniform(0, 6))
                + 0.2 * np.sin(2 * np.pi * free_t / 1.7)
            )
            free_phase = np.cumsum(np.maximum(0.2, rate_t)) * 0.0005
            _melody(out, free_t, np.asarray(free_phase), rng, rate, 0.25)
    elif category == "melody":
        _melody(out, t, phase, rng, rate, 0.5)
        onsets, onset_beats = np.zeros(0), np.zeros(0, np.int64)
    elif category == "produced":
        _produced(out, t, phase, rng, rate, calm)
    if drone and category != "produced":
        # The drone starts with the music: after leading silence, with an alapana.
        first = secs[0]
        lead = first.end if (not first.metred and first.bpm_end == 0) else 0.0
        out += (0.18 if category != "melody" else 0.3) * tanpura(seconds, rate, seed=seed + 17, start=lead)
    return TestSong(label, category, _normalise(out), rate, th.name, th.beats, beats, downs, secs, onsets,
                    onset_beats)  # fmt: skip


def unmetred_intro(sections: Sequence[Section]) -> bool:
    """True when the song opens with an unmetred stretch that is music (an alapana), which the
    catalogue marks by a first section with ``bpm_end < 0``; silence has ``bpm_end == 0``."""
    return bool(sections) and not sections[0].metred and sections[0].bpm_end < 0


def catalogue(*, fast: bool = False) -> list[Callable[[], TestSong]]:
    """The set, as makers (each call builds one song): ``fast`` gives the small subset the tests
    run; the full set is what ``bench/bench_music.py`` measures (seeds disjoint from the tests')."""
    makers: list[Callable[[], TestSong]] = []

    def add(**kw: Any) -> None:
        makers.append(functools.partial(make_song, **kw))

    if fast:
        add(category="carnatic", thala="adi", laya=2, bpm=80.0, seconds=24.0, seed=1)
        add(category="carnatic", thala="misra_chapu", laya=1, bpm=100.0, seconds=20.0, seed=1)
        add(category="tempo_change", seconds=30.0, seed=1, name="step-90-120-s1",
            sections=(Section(0.0, 2.0, 0.0, 0.0), Section(2.0, 16.0, 90.0, 90.0),
                      Section(16.0, 30.0, 120.0, 120.0)))  # fmt: skip
        add(category="melody", bpm=72.0, seconds=20.0, seed=1)
        add(category="produced", bpm=72.0, seconds=20.0, seed=1, calm=True)
        add(category="noise", seconds=15.0, seed=1)
        return makers
    seed = 100  # the tests use seeds < 100: the bench measures songs the code was not tuned on
    for th, tempi in (("adi", (64, 80, 96)), ("rupaka", (72, 88, 108)), ("misra_chapu", (70, 90, 112)),
                      ("khanda_chapu", (66, 84, 104))):  # fmt: skip
        for laya, bpm in zip((1, 2, 3), tempi, strict=True):
            add(
                category="carnatic",
                thala=th,
                laya=(1, 2, 4)[laya - 1],
                bpm=float(bpm),
                seconds=45.0,
                seed=seed,
            )
            seed += 1
    add(category="tempo_change", seconds=60.0, seed=seed, name=f"accelerando-70-93-s{seed}",
        sections=(Section(0.5, 60.0, 70.0, 93.0),))  # fmt: skip
    add(category="tempo_change", seconds=60.0, seed=seed + 1, name=f"step-90-120-s{seed + 1}",
        sections=(Section(0.0, 2.0, 0.0, 0.0), Section(2.0, 30.0, 90.0, 90.0), Section(30.0, 60.0, 120.0, 120.0)))  # fmt: skip
    add(category="tempo_change", seconds=60.0, seed=seed + 2, laya=1, name=f"step-120-80-s{seed + 2}",
        sections=(Section(0.5, 28.0, 120.0, 120.0), Section(28.0, 60.0, 80.0, 80.0)))  # fmt: skip
    add(category="tempo_change", seconds=50.0, seed=seed + 3, name=f"alapana-then-88-s{seed + 3}",
        sections=(Section(0.0, 10.0, 0.0, -1.0), Section(10.0, 50.0, 88.0, 88.0)))  # fmt: skip
    for i, m_bpm in enumerate((66.0, 84.0, 100.0)):
        add(category="melody", bpm=m_bpm, seconds=40.0, seed=seed + 10 + i)
    for i, p_bpm in enumerate((68, 74, 80, 92, 104, 116, 128, 150)):
        add(category="produced", bpm=float(p_bpm), seconds=40.0, seed=seed + 20 + i, calm=p_bpm < 100)
        add(category="produced", bpm=float(p_bpm), seconds=40.0, seed=seed + 40 + i, calm=p_bpm >= 100)
    add(category="noise", seconds=30.0, seed=seed + 60)
    add(category="noise", seconds=30.0, seed=seed + 61)
    return makers


def main(argv: list[str] | None = None) -> int:
    from robodance.io import write_json
    from robodance.music.audio import save_audio

    ap = argparse.ArgumentParser(description="Write the synthetic music test set: WAVs and truth.json.")
    ap.add_argument("out", type=Path, help="output folder (created)")
    ap.add_argument("--fast", action="store_true", help="only the small subset the tests use")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    truth = []
    for make in catalogue(fast=args.fast):
        song = make()
        save_audio(args.out / f"{song.name}.wav", song.samples, song.rate)
        truth.append(song.truth())
        print(f"{song.name}: {song.duration:.1f} s, {song.beats.size} beats")
    write_json(args.out / "truth.json", {"format": "robodance.music-testset", "songs": truth})
    print(json.dumps({"songs": len(truth), "out": str(args.out)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
