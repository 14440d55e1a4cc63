"""Beats heard live (``robodance live --mic``): a causal onset, tempo and phase tracker.

:class:`OnlineBeatTracker` sees the audio once, in order, a hop (512 samples, 23 ms at 22.05 kHz)
at a time, and never looks ahead:

1. **Onset strength**: the half-wave rectified rise of the log-magnitude spectrum (spectral
   flux, 1024-sample Hann window) per hop, kept for the last :data:`HISTORY` s.
2. **Tempo**: every :data:`UPDATE` s, the autocorrelation of that envelope over the lags of 40-240
   BPM, weighted by a broad log-normal prior around 110 BPM (an octave either side costs about a
   third); the peak is refined by a parabola.
3. **Phase**: a comb of the chosen period slid over the last few seconds of onsets; the best
   offset is the latest beat. The beat clock (:meth:`beat_at`) follows it like a phase-locked
   loop: tempo and phase move a fraction of the way to each new estimate, the beat position stays
   continuous (no jumps in the dance's beat conditioning).

:class:`MicBeat` is the live source's beat clock on top of it: before answering, it feeds the
tracker the audio up to the playhead (the dance's "now"), nothing later. The audio comes from
:class:`FileInput` (a recorded click track or drum loop standing in for the sound card, the
tests' input) or :class:`SoundCardInput` (``sounddevice``, where installed).
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from collections.abc import Callable
from typing import Any, Final, Protocol

import numpy as np

from robodance._types import F32, F64
from robodance.errors import UsageError

__all__ = ["HISTORY", "AudioInput", "FileInput", "MicBeat", "OnlineBeatTracker", "SoundCardInput"]

log = logging.getLogger(__name__)

#: Onset history the tempo is estimated from, s.
HISTORY: Final[float] = 8.0
#: Seconds between tempo and phase estimates.
UPDATE: Final[float] = 0.5
#: Tempo range, BPM.
BPM_RANGE: Final[tuple[float, float]] = (40.0, 240.0)
#: Centre and width (octaves) of the tempo prior.
_PRIOR_BPM, _PRIOR_OCTAVES = 110.0, 1.0
#: Spectral flux bins are weighted by 1 / (1 + f / this), Hz.
_WEIGHT_HZ: Final[float] = 500.0
#: Share of each new estimate the clock moves by (tempo, phase).
_GAIN_TEMPO, _GAIN_PHASE = 0.5, 0.5


class OnlineBeatTracker:
    """Causal beat tracking on a mono stream (see the module docstring).

    Args:
        rate: Sample rate, Hz.
        hop: Samples per onset frame.
        window: FFT window, samples.
    """

    def __init__(self, rate: int, *, hop: int = 512, window: int = 1024) -> None:
        self.rate, self.hop, self.window = int(rate), int(hop), int(window)
        self.frame_rate = self.rate / self.hop
        self._win = np.hanning(self.window).astype(np.float32)
        # weight of each FFT bin in the flux: the low strokes (kick, mridangam, claps' body)
        # mark the beat; broadband hi-hats, often on every half beat, count less
        freqs = np.fft.rfftfreq(self.window, 1.0 / self.rate)
        self._weight = 1.0 / (1.0 + freqs / _WEIGHT_HZ)
        self._buf = np.zeros(0, dtype=np.float32)
        self._prev: F64 | None = None
        self._env: deque[float] = deque(maxlen=round(HISTORY * self.frame_rate))
        self.frames = 0  # onset frames processed
        self._since = 0
        #: The clock: beat position ``anchor_beat`` at ``anchor_t`` s, tempo ``bpm``; None before
        #: the first estimate.
        self.bpm: float | None = None
        self.anchor_t = 0.0
        self.anchor_beat = 0.0

    @property
    def time(self) -> float:
        """Stream time, s, of the audio processed so far."""
        return self.frames * self.hop / self.rate

    def feed(self, samples: F32) -> None:
        """Process the next samples of the stream."""
        self._buf = np.concatenate([self._buf, np.asarray(samples, dtype=np.float32).reshape(-1)])
        while len(self._buf) >= self.window:
            x = self._buf[: self.window] * self._win
            self._buf = self._buf[self.hop :]
            mag = np.log1p(100.0 * np.abs(np.fft.rfft(x)))
            flux = (
                0.0 if self._prev is None else float((np.maximum(mag - self._prev, 0.0) * self._weight).sum())
            )
            self._prev = mag
            self._env.append(flux)
            self.frames += 1
            self._since += 1
            if self._since >= UPDATE * self.frame_rate and len(self._env) >= 3 * self.frame_rate:
                self._since = 0
                self._estimate()

    def _estimate(self) -> None:
        # a click is one frame wide and a beat period is rarely a whole number of frames: smooth
        # the envelope so that a lag near the period sees the whole peak, not half of it
        env = np.convolve(np.array(self._env), np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0, mode="same")
        env = env - env.mean()
        fr = self.frame_rate
        lo, hi = int(fr * 60.0 / BPM_RANGE[1]), math.ceil(fr * 60.0 / BPM_RANGE[0])
        hi = min(hi, len(env) // 3)
        if hi <= lo + 2 or not np.any(env):
            return
        acf = np.array([float(np.dot(env[:-lag], env[lag:])) for lag in range(1, 3 * hi + 2)])

        def at(lag: F64) -> F64:
            return np.asarray(np.interp(lag, np.arange(1, len(acf) + 1), acf))

        lags = np.arange(lo, hi + 1, dtype=np.float64)
        bpm_of_lag = 60.0 * fr / lags
        prior = np.exp(-0.5 * (np.log2(bpm_of_lag / _PRIOR_BPM) / _PRIOR_OCTAVES) ** 2)
        # the beat's period explains the peaks at its multiples too; a slower sub-period does not
        # explain the peaks in between (a comb over the autocorrelation)
        score = np.maximum(at(lags) + 0.5 * at(2 * lags) + 0.25 * at(3 * lags), 0.0) * prior
        i = int(np.argmax(score))
        if score[i] <= 0:
            return
        lag = lags[i]
        if 0 < i < len(score) - 1:  # parabolic refinement
            a, b, c = score[i - 1], score[i], score[i + 1]
            den = a - 2 * b + c
            if den < 0:
                lag += 0.5 * (a - c) / den
        period = lag / fr  # s
        bpm = 60.0 / period
        # phase: the comb over the last 4 s of onsets; the best offset back from now is the last beat
        recent = np.array(self._env)[-round(4.0 * fr) :]
        n = len(recent)
        offsets = np.arange(0, max(1, round(lag)))
        comb = np.zeros(len(offsets))
        for m in range(int(n // lag) + 1):
            idx = n - 1 - (offsets + m * lag).round().astype(int)
            ok = idx >= 0
            comb[ok] += recent[idx[ok]]
        # onset frame j (the latest is offset 0) is centred on the window: its time is
        # (j * hop + window / 2) / rate, and the latest frame's j is frames - 1
        best = float(offsets[int(np.argmax(comb))])
        last_beat = ((self.frames - 1 - best) * self.hop + self.window / 2) / self.rate
        if self.bpm is None:
            self.bpm, self.anchor_t, self.anchor_beat = bpm, last_beat, 0.0
            log.info("mic: %.1f BPM", bpm)
            return
        # move the clock part of the way: tempo, then phase (to the nearest whole beat)
        now = self.time
        here = self.beat_at(now)
        self.bpm = self.bpm + _GAIN_TEMPO * (bpm - self.bpm)
        heard = (now - last_beat) * self.bpm / 60.0  # beats since the beat heard last
        target_frac = heard % 1.0
        err = (target_frac - here % 1.0 + 0.5) % 1.0 - 0.5
        self.anchor_t, self.anchor_beat = now, here + _GAIN_PHASE * err

    def beat_at(self, t: float | F64) -> F64:
        """Beat position at stream time(s) ``t`` by the current estimate (0 before any)."""
        tt = np.asarray(t, dtype=np.float64)
        if self.bpm is None:
            return np.zeros_like(tt)
        return np.asarray(self.anchor_beat + (tt - self.anchor_t) * self.bpm / 60.0)


class AudioInput(Protocol):
    """Mono audio as it arrives: :meth:`read` returns what came since the last call, up to ``until`` s."""

    rate: int

    def read(self, until: float) -> F32: ...


class FileInput:
    """A recording standing in for the sound card: its samples become available as dance time
    passes (the tests' and the bench's input; also ``--mic FILE``)."""

    def __init__(self, samples: F32, rate: int) -> None:
        self.samples = np.asarray(samples, dtype=np.float32).reshape(-1)
        self.rate = int(rate)
        self._pos = 0

    def read(self, until: float) -> F32:
        end = min(len(self.samples), max(self._pos, round(until * self.rate)))
        out = self.samples[self._pos : end]
        self._pos = end
        return out


class SoundCardInput:
    """The default input device through ``sounddevice`` (PortAudio), mono, captured in a thread;
    stream time 0 is when :meth:`start` ran."""

    def __init__(self, rate: int = 22050, device: Any = None) -> None:
        import importlib

        try:  # optional, so not a declared dependency: imported by name (as music.playback does)
            sounddevice = importlib.import_module("sounddevice")
        except (ImportError, OSError) as e:
            raise UsageError(
                "--mic needs a sound input: pip install sounddevice (and PortAudio), or give a recording: "
                f"--mic FILE.wav ({type(e).__name__})"
            ) from None
        self.rate = int(rate)
        self._chunks: list[F32] = []
        self._lock = threading.Lock()

        def callback(indata: Any, frames: int, when: Any, status: Any) -> None:
            with self._lock:
                self._chunks.append(np.asarray(indata[:, 0], dtype=np.float32).copy())

        self._stream = sounddevice.InputStream(samplerate=self.rate, channels=1, device=device,
                                               callback=callback)  # fmt: skip

    def start(self) -> None:
        self._stream.start()

    def close(self) -> None:
        self._stream.stop()
        self._stream.close()

    def read(self, until: float) -> F32:
        with self._lock:
            chunks, self._chunks = self._chunks, []
        return np.concatenate(chunks) if chunks else np.zeros(0, np.float32)


class MicBeat:
    """The live beat clock from heard audio: :meth:`beat_at` first feeds the tracker everything up
    to ``now()`` (the playhead), then answers from its estimate. Before the first estimate it runs
    a steady ``bpm`` (the model's tempo) so the dance can start at once."""

    def __init__(
        self, audio: AudioInput, now: Callable[[], float], *, bpm: float, shift: float = 0.0
    ) -> None:
        self.audio = audio
        self.now = now
        #: Stream time minus dance time (a sound card started before the dance: how much earlier).
        self.shift = float(shift)
        self.tracker = OnlineBeatTracker(audio.rate)
        self.default_bpm = float(bpm)
        self._offset: float | None = None  # beat position added at the switch to the tracker

    def _update(self) -> None:
        self.tracker.feed(self.audio.read(self.now() + self.shift))

    def beat_at(self, t: F64) -> F64:
        self._update()
        tt = np.asarray(t, dtype=np.float64)
        if self.tracker.bpm is None:
            return np.asarray(tt * self.default_bpm / 60.0)
        if self._offset is None:  # continue the steady beat's count from where it was
            here = self.now() * self.default_bpm / 60.0
            self._offset = float(np.round(here - float(self.tracker.beat_at(self.now() + self.shift))))
        return np.asarray(self.tracker.beat_at(tt + self.shift) + self._offset)

    def tempo_at(self, t: float) -> float:
        return float(self.tracker.bpm) if self.tracker.bpm is not None else self.default_bpm
