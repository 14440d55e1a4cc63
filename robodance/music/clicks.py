"""Synthetic music with a known beat grid: click tracks and simple drum loops.

For tests, the bench and users who want to hear a grid (``robodance music click``); robodance never
ships a recorded song. Every sound is made here from sines and seeded noise, and each generator
returns the exact beat and cycle-start times it placed, which is the ground truth the beat tracker
and the dance are measured against.

Sounds (all onsets start on the sample nearest the beat time, 1 sample = 45 µs at 22.05 kHz):

* click: a 1 kHz sine, 1.6 kHz on the sam, 1.3 kHz on other anga starts, 0.5 ms attack and a
  15 ms exponential decay, like a metronome's.
* drum loop: a kick (a sine falling from 150 to 50 Hz, 120 ms decay) on the sam and anga starts, a
  damped 220 Hz tone (a mridangam-like stroke) on the other beats, and a seeded-noise hi-hat on
  every half beat, with ±10 % seeded level variation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robodance._types import F32, F64
from robodance.music.audio import DEFAULT_RATE
from robodance.music.tap import check_bpm
from robodance.music.thala import Thala, get_thala

__all__ = ["Synth", "beat_grid", "click_track", "drum_loop", "render_clicks"]


@dataclass(frozen=True)
class Synth:
    """A synthesised track and its ground truth.

    Attributes:
        samples: (N,) float32 mono, peak <= 0.9.
        rate: Sample rate, Hz.
        bpm: Tempo, beats per minute.
        beats: (B,) float64 beat times, s.
        downbeats: (D,) float64 cycle starts (sam), s.
        beats_per_cycle: Beats in one thala cycle.
    """

    samples: F32
    rate: int
    bpm: float
    beats: F64
    downbeats: F64
    beats_per_cycle: int

    @property
    def duration(self) -> float:
        return float(self.samples.shape[0] / self.rate)


def beat_grid(bpm: float, seconds: float, offset: float = 0.0) -> F64:
    """Beat times ``offset + k·60/bpm`` (s) inside [0, seconds), (B,) float64."""
    period = 60.0 / check_bpm(bpm)
    n = int(np.floor((seconds - offset) / period - 1e-9)) + 1 if seconds > offset else 0
    return offset + period * np.arange(max(n, 0), dtype=np.float64)


def _thala(thala: Thala | str | None) -> Thala:
    if thala is None:
        return get_thala("adi")
    return get_thala(thala) if isinstance(thala, str) else thala


def _add(out: F32, start: int, sound: F32, gain: float = 1.0) -> None:
    if start >= out.shape[0] or start < 0:
        return
    end = min(out.shape[0], start + sound.shape[0])
    out[start:end] += gain * sound[: end - start]


def _tone(rate: int, freq: float, decay: float, length: float, attack: float = 0.0005) -> F32:
    t = np.arange(int(length * rate)) / rate
    env = np.exp(-t / decay) * np.minimum(1.0, t / attack if attack > 0 else 1.0)
    return np.asarray(env * np.sin(2 * np.pi * freq * t), dtype=np.float32)


def _kick(rate: int) -> F32:
    t = np.arange(int(0.35 * rate)) / rate
    # Exponential pitch fall 150 -> 50 Hz; the phase is the integral of the frequency.
    f0, f1, tau = 150.0, 50.0, 0.04
    phase = 2 * np.pi * (f1 * t + (f0 - f1) * tau * (1 - np.exp(-t / tau)))
    env = np.exp(-t / 0.12) * np.minimum(1.0, t / 0.001)
    return np.asarray(env * np.sin(phase), dtype=np.float32)


def _hat(rate: int, rng: np.random.Generator) -> F32:
    n = int(0.05 * rate)
    noise = rng.standard_normal(n + 1)
    hp = np.diff(noise)  # first difference: a crude high-pass, most energy near Nyquist
    env = np.exp(-np.arange(n) / rate / 0.01)
    return np.asarray(0.35 * env * hp / np.max(np.abs(hp)), dtype=np.float32)


def _normalise(x: F32, peak: float = 0.9) -> F32:
    m = float(np.max(np.abs(x))) if x.size else 0.0
    return np.asarray(x * (peak / m), dtype=np.float32) if m > 0 else x


def render_clicks(
    times: Sequence[float] | F64,
    seconds: float,
    *,
    rate: int = DEFAULT_RATE,
    cycle_position: Sequence[int] | None = None,
    thala: Thala | str | None = None,
    level: float = 0.5,
) -> F32:
    """Clicks at ``times`` (s) in a silent track of ``seconds``; (N,) float32.

    ``cycle_position[i]`` (beat index within the thala cycle) picks the pitch of click ``i``: the
    sam and anga starts sound higher. Without it every click is a plain beat.
    """
    th = _thala(thala)
    starts = set(th.anga_starts)
    out = np.zeros(round(seconds * rate), dtype=np.float32)
    beat, anga, sam = (_tone(rate, f, 0.015, 0.08) for f in (1000.0, 1300.0, 1600.0))
    for i, t in enumerate(times):
        pos = None if cycle_position is None else int(cycle_position[i]) % th.beats
        sound = sam if pos == 0 else anga if pos in starts else beat
        _add(out, round(float(t) * rate), sound, level * (1.0 if pos == 0 else 0.8))
    return out


def click_track(
    bpm: float,
    seconds: float,
    *,
    thala: Thala | str | None = "adi",
    rate: int = DEFAULT_RATE,
    offset: float = 0.0,
) -> Synth:
    """A metronome at ``bpm`` for ``seconds``, the sam and anga starts of ``thala`` accented."""
    th = _thala(thala)
    beats = beat_grid(bpm, seconds, offset)
    pos = np.arange(beats.shape[0]) % th.beats
    samples = render_clicks(beats, seconds, rate=rate, cycle_position=pos.tolist(), thala=th)
    return Synth(_normalise(samples), rate, float(bpm), beats, beats[:: th.beats].copy(), th.beats)


def drum_loop(
    bpm: float,
    seconds: float,
    *,
    thala: Thala | str | None = "adi",
    rate: int = DEFAULT_RATE,
    offset: float = 0.0,
    seed: int = 0,
) -> Synth:
    """A drum loop at ``bpm`` for ``seconds`` (module doc for the voices); deterministic by seed."""
    th = _thala(thala)
    rng = np.random.default_rng(seed)
    beats = beat_grid(bpm, seconds, offset)
    period = 60.0 / bpm
    out = np.zeros(round(seconds * rate), dtype=np.float32)
    kick, stroke, hat = _kick(rate), _tone(rate, 220.0, 0.06, 0.3, attack=0.001), _hat(rate, rng)
    starts = set(th.anga_starts)
    for i, t in enumerate(beats):
        pos = i % th.beats
        jitter = 1.0 + 0.1 * (2 * rng.random() - 1)
        if pos == 0:
            _add(out, round(t * rate), kick, 1.0 * jitter)
        elif pos in starts:
            _add(out, round(t * rate), kick, 0.7 * jitter)
        else:
            _add(out, round(t * rate), stroke, 0.6 * jitter)
        for half in (0.0, 0.5):
            _add(out, round((t + half * period) * rate), hat, 0.5 + 0.1 * rng.random())
    return Synth(_normalise(out), rate, float(bpm), beats, beats[:: th.beats].copy(), th.beats)
