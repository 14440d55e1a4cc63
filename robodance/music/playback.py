"""Playing the song with the dance: a clock for the play loop that follows the music.

The play loop (:func:`robodance.play.play`) asks a :class:`~robodance.play.Clock` when each tick
is due. :class:`AudioClock` is that clock on hardware with music:

* Before the song starts (the ease-in to the first pose) it is the wall clock.
* The song starts on the first dance tick (:meth:`AudioClock.begin_song`, called from the play
  loop's ``on_tick`` through :func:`song_starter`), so that song time 0 is dance time 0.
* From then on, where a sound device plays the song, ``now()`` is the song's position *as heard*:
  PortAudio's DAC time of the buffer being played, so output latency is accounted for and the
  loop follows the sound card's clock instead of drifting from it. The servo lag is compensated
  by the play loop itself (it samples the dance ``robot.servo_lag`` s ahead), so motion seen and
  music heard meet.
* Where no sound can be played (the optional ``sounddevice`` library with its PortAudio is not
  installed, or no output device exists, as on this CI machine) it falls back to the wall clock
  following the song's timeline, and says so once: start the song yourself when the dance
  begins, or play the MP4 from ``play --sim --music`` beside the robot.

Install sound output with ``pip install sounddevice`` (and ``apt install libportaudio2`` on Linux).
"""

from __future__ import annotations

import importlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from robodance._types import F64
from robodance.clock import wait_until
from robodance.music.audio import Audio

__all__ = ["AudioClock", "song_starter"]

log = logging.getLogger(__name__)


def _open_sounddevice() -> Any:
    """The ``sounddevice`` module with a default output device, or None (reason logged)."""
    try:  # optional, so not a declared dependency: imported by name
        sounddevice = importlib.import_module("sounddevice")
    except (ImportError, OSError) as e:  # OSError: the wheel is there but PortAudio is not
        log.debug("no sounddevice: %s", e)
        return None
    try:
        sounddevice.query_devices(kind="output")
    except Exception as e:  # PortAudioError and ValueError when there is no output device
        log.debug("no audio output device: %s", e)
        return None
    return sounddevice


class AudioClock:
    """A :class:`robodance.play.Clock` that follows the song (module doc).

    Args:
        audio: The song.
        output: ``"auto"`` (a sound device when there is one, else the wall clock), ``"none"``
            (never play sound: the wall clock following the song), or a ``sounddevice``-like
            module (tests pass a fake one).
        spin: Like :class:`robodance.play.WallClock`: sleep until this close to a deadline (s),
            then spin.
    """

    def __init__(self, audio: Audio, *, output: Any = "auto", spin: float = 0.001) -> None:
        self.audio = audio
        self._spin = spin
        self._t0 = time.perf_counter()
        self._song_at: float | None = None  # loop time of song position 0
        self._sd = _open_sounddevice() if output == "auto" else None if output == "none" else output
        self._stream: Any = None
        self._lock = threading.Lock()
        self._cursor = 0  # next song sample the callback will hand out
        self._dac: tuple[int, float] | None = None  # (sample index, DAC time) of the last buffer
        self.playing = False

    @property
    def has_sound(self) -> bool:
        """True when a sound device will play the song."""
        return self._sd is not None

    # -- Clock protocol --------------------------------------------------------------------------
    def start(self) -> None:
        self._t0 = time.perf_counter()

    def _wall(self) -> float:
        return time.perf_counter() - self._t0

    def now(self) -> float:
        """Loop time, s: the wall clock, or song start + the position heard once sound plays."""
        if self._song_at is None or self._stream is None:
            return self._wall()
        with self._lock:
            dac = self._dac
        if dac is None:  # the first buffer is not out yet: the song has not been heard
            return self._wall()
        index, dac_time = dac
        heard = index / self.audio.rate + (float(self._stream.time) - dac_time)
        return self._song_at + heard

    def wait_until(self, t: float) -> None:
        wait_until(self.now, t, self._spin, longest=0.05)  # now() jumps when the first buffer is out

    # -- the song --------------------------------------------------------------------------------
    def song_time(self) -> float:
        """Position in the song, s (negative before it starts)."""
        return self.now() - (self._song_at if self._song_at is not None else float("inf"))

    def begin_song(self, at: float) -> None:
        """Song position 0 is loop time ``at`` s; start the sound (from where it should be now)."""
        if self._song_at is not None:
            return
        self._song_at = float(at)
        if self._sd is None:  # the caller said so before anything moved (cli.music.music_clock)
            log.info("the dance is at song time 0 of %s now (wall clock, no sound)", self.audio.name)
            return
        stream = self._sd.OutputStream(
            samplerate=self.audio.rate, channels=1, dtype="float32", callback=self._callback
        )
        # Skip what should already have been heard: the time since ``at`` (a tick, as the hook is
        # called after it) plus the output latency, so that the first sample reaches the speaker
        # when the wall clock says it is due and the loop's time does not jump back.
        skip = max(0.0, self._wall() - self._song_at) + float(getattr(stream, "latency", 0.0))
        self._cursor = min(self.audio.samples.shape[0], round(skip * self.audio.rate))
        self._stream = stream
        stream.start()
        self.playing = True
        log.info("playing %s (output latency %.0f ms)", self.audio.name,
                 1000 * float(getattr(self._stream, "latency", 0.0)))  # fmt: skip

    def _callback(self, outdata: Any, frames: int, time_info: Any, status: Any) -> None:
        """PortAudio's callback (its thread): hand out the next ``frames`` samples."""
        if status:
            log.debug("audio status: %s", status)
        samples = self.audio.samples
        start = self._cursor
        chunk = samples[start : start + frames]
        outdata[: chunk.shape[0], 0] = chunk
        outdata[chunk.shape[0] :, 0] = 0.0
        self._cursor = start + frames
        with self._lock:
            self._dac = (start, float(time_info.outputBufferDacTime))

    def close(self) -> None:
        """Stop the sound (idempotent)."""
        stream, self._stream = self._stream, None
        self.playing = False
        if stream is not None:
            try:
                stream.stop()
            finally:
                stream.close()

    def __enter__(self) -> AudioClock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def song_starter(clock: AudioClock, phases: list[int], dance_phase: int) -> Callable[[float, F64, Any], None]:
    """An ``on_tick`` for :func:`robodance.play.play` that starts the song on the first dance tick.

    Args:
        clock: The clock the play runs on.
        phases: The play's telemetry phase list (``Telemetry.phase``), read at each tick.
        dance_phase: The code of the dance phase in it (``PHASES.index("dance")``).
    """

    def on_tick(t: float, command: F64, state: Any) -> None:
        if phases and phases[-1] == dance_phase:
            clock.begin_song(t)

    return on_tick
