"""The live dance as a :class:`~robodance.play.DanceSource`: frames made, retargeted and checked
ahead of the playhead, handed to the one play loop.

Each call of :meth:`LiveSource.sample` (once per control tick) first makes sure that at least
``lookahead`` s of dance beyond the playhead are *committed*: generated (pose frames from a
:class:`PoseFeed`), retargeted causally (:class:`~robodance.live.retarget.CausalRetargeter`),
tracked within the servos' limits (:class:`~robodance.live.retarget.StreamTracker`) and checked
(:class:`WindowChecker`: limits, speed, acceleration, torque, clearance). Only committed frames
are ever sampled. The work is done in chunks of a few frames, each starting from a saved state:

* a chunk that fails its check is made again from its start with another sample at a lower
  temperature, and after :data:`RETRIES` failures replaced by a recovery motion to the home pose
  (the tracker brakes and moves home within every limit; it is checked too);
* a steering command (:class:`~robodance.live.control.Controls`) drops the chunks that start more
  than :data:`KEEP` s past the playhead and plans them again with the new settings, so that a key
  changes the robot's commands a fraction of a second later while nothing unchecked plays;
* if making frames falls behind (a slow host), the playhead slows down as the checked margin
  shrinks below :data:`SLOW_MARGIN` (down to :data:`MIN_RATE` of real time) instead of running
  out. It slows down frame by frame: each segment between two frames gets its play duration
  before the playhead reaches it, and a duration other than the dance's own is taken only once
  the timeline it makes (the frames at their play times, as the loop plays them and as the
  recording writes them) passes the same checks (:meth:`LiveSource._plan_next`); the rate and
  the margin of every tick are in the telemetry series.

When the dance should end (``seconds`` reached, or :meth:`finish`), a last recovery chunk brings
the robot home to rest and :attr:`duration` becomes finite, so the play loop ends there and its
stop policy acts.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

import numpy as np

from robodance._types import F64
from robodance.live.control import Controls, Settings
from robodance.live.retarget import CausalRetargeter, StreamTracker, TrackerState
from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import CONTEXT, WindowChecker
from robodance.telemetry import Telemetry

__all__ = [
    "CHUNK",
    "KEEP",
    "LOOKAHEAD",
    "BeatClock",
    "LiveSource",
    "LiveStats",
    "PoseFeed",
    "SteadyBeat",
]

log = logging.getLogger(__name__)


#: Checked dance the playhead keeps ahead of it, s (the issue asks for at least 0.5 s).
LOOKAHEAD: Final[float] = 1.0
#: Frames per chunk (the unit of checking and of re-planning).
CHUNK: Final[int] = 3
#: A steering command re-plans the chunks that start more than this far past the playhead, s.
KEEP: Final[float] = 0.1
#: Below this checked margin, s, the playhead slows down ...
SLOW_MARGIN: Final[float] = 0.8
#: ... to at most this fraction of real time at no margin.
MIN_RATE: Final[float] = 0.05
#: Rate changes tried for a segment, as fractions of the step from the last rate to the wished one
#: (the first whose timeline passes the checks is taken; 0: the last rate kept).
_RATE_STEPS: Final[tuple[float, ...]] = (1.0, 0.5, 0.25, 0.125, 0.0)
#: Failed checks of a chunk before it is replaced by a recovery motion home.
RETRIES: Final[int] = 2
#: Temperature factor of each retry.
_RETRY_TEMPERATURE: Final[tuple[float, ...]] = (0.7, 0.5)
#: Wall time, s, one sample() may spend making frames once the margin is above SLOW_MARGIN.
_BUDGET: Final[float] = 0.004
#: Committed frames kept behind the playhead when nothing is recorded.
_KEEP_BEHIND: Final[int] = 8
#: Longest recovery motion, s (a robot that is not home and at rest by then stops where it is).
_RECOVERY_SECONDS: Final[float] = 6.0


class PoseFeed(Protocol):
    """Where pose frames come from (the generator's stream, an adavu, ...)."""

    fps: float

    def next(self, beats: F64, settings: Settings) -> F64:
        """(len(beats), 18, 3) pose frames, one per beat position."""
        ...

    def snapshot(self) -> Any: ...
    def restore(self, snap: Any) -> None: ...
    def reseed(self, key: tuple[int, ...]) -> None:
        """Draw differently from here on (a retry of a failed chunk)."""
        ...


class BeatClock(Protocol):
    """Beat position (beats since the start) at dance time ``t`` s, and the tempo there."""

    def beat_at(self, t: F64) -> F64: ...
    def tempo_at(self, t: float) -> float: ...


@dataclass
class SteadyBeat:
    """A steady tempo (``--bpm``; a tap tempo or a tracker sets :attr:`bpm` while it plays).

    Changes of tempo keep the beat position continuous: the phase is re-anchored at the time of
    the change.
    """

    bpm: float
    _t0: float = 0.0
    _b0: float = 0.0

    def set_bpm(self, bpm: float, at: float, phase: float | None = None) -> None:
        """New tempo from dance time ``at`` (the beat position there kept, or ``phase`` beats)."""
        b = float(self.beat_at(np.array([at]))[0]) if phase is None else phase
        self._t0, self._b0, self.bpm = at, b, float(bpm)

    def beat_at(self, t: F64) -> F64:
        return np.asarray(self._b0 + (np.asarray(t, dtype=np.float64) - self._t0) * self.bpm / 60.0)

    def tempo_at(self, t: float) -> float:
        return self.bpm


@dataclass
class LiveStats:
    """What the live source did, for telemetry, the panel and the bench."""

    frames: int = 0  # committed frames
    chunks: int = 0
    rejected: int = 0  # chunk checks that failed (each was made again)
    recoveries: int = 0  # chunks replaced by a recovery motion
    replans: int = 0  # steering commands that re-planned the look-ahead
    slowed_ticks: int = 0  # ticks played below real time (generation behind)
    unchecked_samples: int = 0  # samples beyond the checked frames (must stay 0)
    unchecked_timing: int = 0  # segments timed without a passing check (must stay 0)
    timing_checks: int = 0  # slowed timelines checked (a segment's play duration not the dance's)
    min_margin: float = math.inf
    worst_load: float = 0.0  # largest |torque| / max_torque seen in a check
    violations: list[str] = field(default_factory=list)  # first few rejected-window reasons


@dataclass
class _Chunk:
    """Where a chunk starts: its first frame and every state needed to make it again."""

    start: int
    feed: Any
    retarget: Any
    tracker: TrackerState
    beat: float  # dance time, s, of the chunk's first frame


class LiveSource:
    """A live dance for :func:`robodance.play.play` (see the module docstring).

    Args:
        robot: The robot.
        feed: The pose frames.
        retargeter: The causal retargeter (fps equal to the feed's).
        beats: The beat clock.
        controls: Steering; read at every chunk.
        seconds: Dance this long (then home and rest), or None: until :meth:`finish`.
        telemetry: Where to add the per-tick series (margin, rate, tempo, beat phase, checked).
        record: Keep every committed frame and pose for :meth:`recording`.
        clock: Wall time source for the work budget (``time.perf_counter``).
    """

    def __init__(self, robot: RobotConfig, feed: PoseFeed, retargeter: CausalRetargeter, beats: BeatClock,
                 controls: Controls, *, seconds: float | None = None, telemetry: Telemetry | None = None,
                 record: bool = False, clock: Callable[[], float] = time.perf_counter,
                 lookahead: float = LOOKAHEAD) -> None:  # fmt: skip
        self.robot_config = robot
        self.feed = feed
        self.rt = retargeter
        self.beats = beats
        self.controls = controls
        self.seconds = seconds
        self.telemetry = telemetry
        self.record = record
        self.clock = clock
        self.lookahead = float(lookahead)
        self.fps = float(feed.fps)
        self.dt = 1.0 / self.fps
        self.checker = WindowChecker(robot)
        # The timeline is planned in the play loop's thread, the frames in the worker's: each
        # its own MuJoCo data.
        self.timing = WindowChecker(robot)
        self.stats = LiveStats()
        self.home = np.clip(robot.home, robot.lower, robot.upper)
        self.tracker = StreamTracker(retargeter.rm, self.fps, retargeter.opts, self.home)
        self._frames: list[F64] = [self.tracker.state.q.copy()]  # frame 0: home, at rest
        # Play time of each frame from self._base on, as far as the timeline is planned (frame
        # k + 1 is reached self._times[k + 1] - self._times[k] s after frame k).
        self._times: list[float] = [0.0]
        self._durs: list[float] = []  # the planned segments' play durations, s (self.dt: the dance's)
        self._poses: list[F64] = []
        self._base = 0  # absolute index of self._frames[0]
        self._chunks: list[_Chunk] = []
        self._version = controls.version
        self._settings = controls.settings()
        self._end: int | None = None  # absolute index of the last frame once the end is planned
        self._ending = False
        self._recovering = 0  # frames left of a recovery motion in progress
        self._t_prev = 0.0
        self._tau = 0.0  # dance time at the playhead
        self._tau_max = 0.0
        self._rate = 1.0  # the playhead's rate in the segment it is in
        self._slowed = False  # some segment was timed slower than the dance
        self._fin_duration = math.inf
        self._load = 0.0
        self._lock = threading.RLock()
        self._wake = threading.Event()
        self._stop_worker = threading.Event()
        self._worker: threading.Thread | None = None  # who makes frames, when not sample() itself
        self._fill(self.lookahead, budget=math.inf)

    # -- DanceSource -----------------------------------------------------------------------------
    @property
    def robot(self) -> str:
        return self.robot_config.name

    def reorder(self, joint_names: tuple[str, ...]) -> LiveSource:
        if tuple(joint_names) != self.robot_config.joint_names:
            raise ValueError("a live dance is made in the robot's own joint order")
        return self

    @property
    def duration(self) -> float:
        """Play time of the end: infinite until the end is planned."""
        return self._fin_duration

    @property
    def checked_until(self) -> float:
        """Dance time, s, up to which every check is final: the last committed frame once the end
        is planned, else the one before it (see :meth:`_check`)."""
        last = self._base + len(self._frames) - 1
        return (last if self._end is not None else max(0, last - 1)) * self.dt

    def sample(self, t: float) -> F64:
        """The committed dance at play time ``t`` (s; the loop's time plus the servo lag)."""
        if self._worker is not None:
            with self._lock:
                out = self._sample(t)
            self._wake.set()
            return out
        return self._sample(t)

    def _sample(self, t: float) -> F64:
        step = max(0.0, float(t) - self._t_prev)
        self._t_prev = t = max(self._t_prev, float(t))
        if self._worker is None:
            if self.controls.version != self._version:
                self._replan()
            self._fill(self._tau + step + self.lookahead, budget=_BUDGET, playhead=self._tau)
        self._plan(t)
        tau = self._tau_at(t)
        self._tau = tau
        end = self.checked_until
        if tau > end + 1e-9:
            self.stats.unchecked_samples += 1  # cannot happen while the plan holds; counted
            tau = self._tau = end
        self._tau_max = max(self._tau_max, tau)
        margin = end - tau
        self.stats.min_margin = (
            min(self.stats.min_margin, margin) if self._end is None else self.stats.min_margin
        )
        if self._rate < 1.0:
            self.stats.slowed_ticks += 1
        self._series(t, tau, margin, self._rate)
        if self._worker is None:
            self._trim(tau)
        return self._at(tau)

    # -- the timeline: when each frame is played ---------------------------------------------------
    def _planned_until(self) -> float:
        """Play time up to which the timeline is planned and checked: the segments before the
        last planned frame's predecessor (the torque of the last planned segment needs the next
        one's duration), or the end of the dance once it is planned to its last frame."""
        last = self._base + len(self._times) - 1
        if self._end is not None and last >= self._end:
            return self._times[-1]
        return self._times[-2] if len(self._times) >= 2 else self._times[0]

    def _plan(self, t: float) -> None:
        """Plan the timeline until it covers the segment after the one ``t`` falls in (to the
        end, once the end is planned: then :attr:`duration` is known). If the
        checked frames ran out (they cannot while the rate follows the margin), the playhead
        holds at the last planned frame: counted, and the frames after it move later."""
        while True:
            n = len(self._times)
            if self._end is not None:  # the end is known: time every frame to it (its duration)
                if self._base + n - 1 >= self._end:
                    break
            elif int(np.searchsorted(self._times, t, side="right")) + 1 < n:
                break
            if not self._plan_next():
                break
        if t > self._planned_until() + 1e-9:
            self.stats.unchecked_samples += 1
            # Held: the playhead waits at the last safe frame until the timeline goes on.
            k = len(self._times) - 2 if len(self._times) >= 2 else 0
            shift = t - self._times[k]
            for i in range(k, len(self._times)):
                self._times[i] += shift
            if k >= 1:
                self._durs[k - 1] += shift
            self._slowed = True

    def _tau_at(self, t: float) -> float:
        """Dance time at play time ``t`` on the planned timeline (held at its safe end)."""
        times = self._times
        t = min(t, self._planned_until())
        j = int(np.searchsorted(times, t, side="right")) - 1
        if j >= len(times) - 1:
            self._rate = self.dt / self._durs[-1] if self._durs else 1.0
            return (self._base + len(times) - 1) * self.dt
        d = self._durs[j]
        self._rate = self.dt / d
        return (self._base + j + (t - times[j]) / d) * self.dt

    def _plan_next(self) -> bool:
        """Time the next segment (from the last planned frame to the next committed one): the
        rate the margin wishes for, moved toward from the last one in :data:`_RATE_STEPS` until
        the timeline passes the checks. A timeline made of the dance's own durations around the
        new segment is the one the frames were checked on; any other is checked here, as played
        (the frames at their play times): limits, speed, acceleration, torque, clearance. False
        when there is no committed frame to time yet."""
        times, frames = self._times, self._frames
        p = len(times) - 1  # index of the last planned frame
        if p + 1 >= len(frames):
            return False
        final = self._end is not None and self._base + p + 1 >= self._end
        prev = self._durs[max(0, p - 2) : p]
        r_prev = self.dt / prev[-1] if prev else 1.0
        if self._end is not None:
            wish = 1.0
        else:
            # the margin the playhead can use: a frame is timed once the one after it is checked
            usable = self.checked_until - self.dt - self._tau
            wish = min(1.0, max(MIN_RATE, usable / SLOW_MARGIN))
        tried: list[float] = []
        for f in _RATE_STEPS if wish != r_prev else (0.0,):
            r = r_prev + f * (wish - r_prev)
            r = 1.0 if abs(r - 1.0) < 1e-9 else r
            if r in tried:
                continue
            tried.append(r)
            d = self.dt if r == 1.0 else self.dt / r
            if all(x == self.dt for x in prev) and d == self.dt:
                break  # the dance's own timing around the segment: checked with the frames
            self.stats.timing_checks += 1
            c0 = max(0, p - CONTEXT)
            before = (np.array(times[c0:p]), np.array(frames[c0:p]))
            tw = np.array([times[p], times[p] + d])
            bad = self.timing.check(tw, np.array(frames[p : p + 2]), before, open_end=not final)
            if not bad:
                break
            log.debug("live: rate %.3f at %.2f s refused: %s", r, times[p], bad[0].describe())
        else:
            # Not even the last rate kept passes (a torque between two rates): counted, and said.
            self.stats.unchecked_timing += 1
            log.warning("live: no checked timing for the segment at %.2f s; the last rate is kept", times[p])
            r = r_prev
            d = self.dt if r == 1.0 else self.dt / r
        if d != self.dt:
            self._slowed = True
        self._durs.append(d)
        times.append(times[p] + d)
        if final:
            self._fin_duration = times[-1]
        return True

    # -- making frames beside the play loop (real time) -------------------------------------------
    @contextlib.contextmanager
    def running(self) -> Iterator[LiveSource]:
        """Make frames in a worker thread while the dance plays (for a real-time backend): the
        play loop's :meth:`sample` then only reads committed frames, so a slow chunk (a branch
        change refines a few IK candidates) never delays a control tick; the worker keeps the
        look-ahead full and the playhead slows down if it cannot."""
        old = sys.getswitchinterval()
        sys.setswitchinterval(0.001)  # the play loop gets the interpreter back within 1 ms
        with self.detached():
            self._stop_worker.clear()
            worker = threading.Thread(target=self._work, name="live-frames", daemon=True)
            worker.start()
            try:
                yield self
            finally:
                self._stop_worker.set()
                self._wake.set()
                worker.join(timeout=10.0)
                sys.setswitchinterval(old)

    @contextlib.contextmanager
    def detached(self) -> Iterator[LiveSource]:
        """:meth:`sample` only reads committed frames (and plans the timeline over them) while
        someone else makes them by calling :meth:`work`: the worker thread of :meth:`running`,
        or a test standing in for a slow one."""
        self._worker = threading.current_thread()
        try:
            yield self
        finally:
            self._worker = None

    def work(self) -> bool:
        """One step of making frames beside the play loop: follow steering, forget what is far
        behind, and make one chunk if the look-ahead is short. False when nothing was needed."""
        with self._lock:
            if self.controls.version != self._version:
                self._replan()
            self._trim(self._tau)
            need = self._end is None and self.checked_until < self._tau + self.lookahead
        if need:
            self._chunk()
        return need

    def _work(self) -> None:
        try:
            while not self._stop_worker.is_set():
                if not self.work():
                    self._wake.wait(0.01)
                    self._wake.clear()
        except Exception as e:  # the play loop runs out of frames and ends: say why
            log.error("live: making frames failed (%s: %s); the dance ends after the checked frames",
                      type(e).__name__, e)  # fmt: skip
            with self._lock:
                self._end = self._last_index()

    # -- steering and the end --------------------------------------------------------------------
    def finish(self) -> None:
        """End the dance: home and at rest after the frames already committed."""
        self._ending = True

    def _settings_now(self) -> Settings:
        return self._settings

    def _replan(self) -> None:
        """New settings: drop the chunks that start more than KEEP s past the playhead."""
        self._version = self.controls.version
        self._settings = self.controls.settings()
        if self._end is not None:
            return
        if self._settings.finish:
            self._ending = True
        keep_until = self._tau + KEEP
        drop = [c for c in self._chunks if c.start * self.dt > keep_until]
        if not drop:
            return
        first = drop[0]
        self._chunks = self._chunks[: self._chunks.index(first)]
        self._restore(first)
        del self._frames[first.start - self._base + 1 :]
        del self._times[len(self._frames) :]  # (none: the timeline is planned less than KEEP ahead)
        del self._durs[len(self._frames) - 1 :]
        if self.record:
            del self._poses[first.start :]
        self._recovering = 0
        self.stats.replans += 1
        if self.telemetry is not None:
            self.telemetry.event(self._t_prev, f"steer: {self._settings.describe()}")
        log.info("steering: %s (re-planned from %.2f s)", self._settings.describe(), first.start * self.dt)

    # -- making frames -----------------------------------------------------------------------------
    def _fill(self, until: float, *, budget: float, playhead: float = 0.0) -> None:
        t0 = self.clock()
        while self._end is None and self.checked_until < until:
            self._chunk()
            if self.checked_until - playhead >= SLOW_MARGIN and self.clock() - t0 > budget:
                break

    def _last_index(self) -> int:
        return self._base + len(self._frames) - 1

    def _save(self, start: int) -> _Chunk:
        return _Chunk(start, self.feed.snapshot(), self.rt.snapshot(), self.tracker.state,
                      self.checked_until)  # fmt: skip

    def _restore(self, c: _Chunk) -> None:
        self.feed.restore(c.feed)
        self.rt.restore(c.retarget)
        self.tracker.state = c.tracker

    def _chunk(self) -> None:
        """Make, check and commit the next chunk (or its replacement)."""
        start = self._last_index()  # the last committed frame; the chunk's frames follow it
        snap = self._save(start)
        s = self._settings
        dancing_over = self.seconds is not None and start * self.dt >= self.seconds
        if self._ending or dancing_over or s.finish:
            self._commit_end(snap)
            return
        for attempt in range(RETRIES + 1):
            if attempt:
                self._restore(snap)
                self.feed.reseed((start, attempt))
            factor = _RETRY_TEMPERATURE[attempt - 1] if attempt else 1.0
            q, poses = self._make(start, s, factor)
            bad = self._check(start, q)
            if not bad:
                self._commit(snap, q, poses)
                return
            self.stats.rejected += 1
            if len(self.stats.violations) < 10:
                self.stats.violations.append(f"{start * self.dt:.2f} s: {bad[0].describe()}")
            log.debug("live chunk at %.2f s rejected: %s", start * self.dt, bad[0].describe())
        self._restore(snap)
        self._recover(snap)

    def _targets(self, start: int, n: int) -> tuple[F64, F64]:
        """(n,) dance times and beat positions of the n frames after ``start``."""
        t = np.asarray((start + 1 + np.arange(n)) * self.dt, dtype=np.float64)
        return t, self.beats.beat_at(t)

    def _make(self, start: int, s: Settings, factor: float) -> tuple[F64, F64 | None]:
        """The chunk's (CHUNK, J) tracked frames and its (CHUNK, 18, 3) poses (None when the robot holds)."""
        _, beats = self._targets(start, CHUNK)
        q = np.empty((CHUNK, self.robot_config.num_joints))
        if s.mode in ("hold", "home"):
            hold = self.home if s.mode == "home" else self.tracker.state.q
            for i in range(CHUNK):
                q[i] = self.tracker.step(hold)
            return q, None
        self.rt.mirror = s.mirror
        poses = self.feed.next(beats, s.with_temperature(factor))
        for i in range(CHUNK):
            target = self.rt.step(poses[i])
            target = self.home + s.amplitude * (target - self.home)
            q[i] = self.tracker.step(target)
        return q, poses

    def _check(self, start: int, q: F64, *, final: bool = False) -> list[Any]:
        """The chunk's violations on the dance's own timing, given the committed frames before it
        (:meth:`WindowChecker.check`). The torque of the chunk's last segment needs the next
        frame's acceleration: it is checked as the next chunk's context, and until then the last
        committed frame does not count as checked (:attr:`checked_until`). A ``final`` chunk
        ends at rest, so its end is exact."""
        ctx = min(CONTEXT, start - self._base + 1)
        before_q = np.array(self._frames[len(self._frames) - ctx :])
        before_t = np.asarray((start - ctx + 1 + np.arange(ctx)) * self.dt, dtype=np.float64)
        t = np.asarray((start + 1 + np.arange(len(q))) * self.dt, dtype=np.float64)
        bad = self.checker.check(t, q, (before_t, before_q), open_end=not final)
        self._load = self.checker.load(np.concatenate([before_t, t]), np.vstack([before_q, q]))
        self.stats.worst_load = max(self.stats.worst_load, self._load)
        return bad

    def _commit(self, snap: _Chunk, q: F64, poses: F64 | None) -> None:
        with self._lock:
            self._commit_locked(snap, q, poses)

    def _commit_locked(self, snap: _Chunk, q: F64, poses: F64 | None) -> None:
        self._chunks.append(snap)
        self._frames.extend(np.array(row) for row in q)
        if self.record:
            blank = np.zeros((len(q), 18, 3))
            self._poses.extend(poses if poses is not None else blank)
        self.stats.frames += len(q)
        self.stats.chunks += 1

    def _recover(self, snap: _Chunk) -> None:
        """Replace the chunk by a motion home (checked; the dance goes on after it)."""
        self.stats.recoveries += 1
        if self.telemetry is not None:
            self.telemetry.event(self._t_prev, "recovery: a window failed its check; moving home")
        log.warning("live: a window at %.2f s failed its check %d times; a recovery motion home replaces it",
                    snap.start * self.dt, RETRIES + 1)  # fmt: skip
        q = np.array([self.tracker.step(self.home) for _ in range(CHUNK)])
        bad = self._check(snap.start, q)
        if bad:
            log.error("live: even the recovery motion fails its check (%s); the dance ends here",
                      bad[0].describe())  # fmt: skip
            self.tracker.state = snap.tracker
            with self._lock:
                self._end = self._last_index()
            return
        self._commit(snap, q, None)

    def _commit_end(self, snap: _Chunk) -> None:
        """The last motion: home, to rest; then the end is known."""
        n = 0
        limit = round(_RECOVERY_SECONDS * self.fps)
        rows: list[F64] = []
        while n < limit:
            rows.append(self.tracker.step(self.home))
            n += 1
            if n >= 2 and self.tracker.at_rest() and np.max(np.abs(rows[-1] - self.home)) < 1e-4:
                break
        # two still frames at the end: speed and acceleration end at zero
        rows += [rows[-1].copy(), rows[-1].copy()]
        q = np.array(rows)
        bad = self._check(snap.start, q, final=True)
        if bad:
            log.error("live: the motion home at the end fails its check (%s); the robot stops where it is",
                      bad[0].describe())  # fmt: skip
            self.tracker.state = snap.tracker
        else:
            self._commit(snap, q, None)
        with self._lock:
            self._end = self._last_index()
        if self.telemetry is not None:
            self.telemetry.event(self._t_prev, "live: end planned (home, at rest)")

    # -- reading -----------------------------------------------------------------------------------
    def _at(self, tau: float) -> F64:
        x = tau / self.dt - self._base
        k = math.floor(x)
        n = len(self._frames)
        if k >= n - 1:
            return self._frames[-1].copy()
        if k < 0:
            return self._frames[0].copy()
        f = x - k
        return np.asarray((1.0 - f) * self._frames[k] + f * self._frames[k + 1])

    def _trim(self, tau: float) -> None:
        if self.record:
            return
        behind = int(tau / self.dt) - self._base - _KEEP_BEHIND
        if behind > 64:
            del self._frames[:behind]
            del self._times[:behind]
            del self._durs[:behind]
            self._base += behind
            self._chunks = [c for c in self._chunks if c.start >= self._base]

    def _series(self, t: float, tau: float, margin: float, rate: float) -> None:
        tel = self.telemetry
        if tel is None:
            return
        beat = float(self.beats.beat_at(np.array([tau]))[0])
        for name, value in (("t", float(t)), ("dance_t", tau), ("checked_until", self.checked_until),
                            ("margin", margin), ("rate", rate), ("tempo", self.beats.tempo_at(tau)),
                            ("beat_phase", beat % 1.0), ("load", self._load)):  # fmt: skip
            tel.series.setdefault(name, []).append(value)

    # -- the recording -----------------------------------------------------------------------------
    def recording(self, *, source: dict[str, Any] | None = None) -> Choreography:
        """What was danced, up to the playhead's furthest point, as a normal choreography.

        Frames at the dance's frame rate; where the playhead slowed down, explicit ``times`` (the
        play time each frame was reached), so that ``play`` replays it as it was danced.
        """
        if not self.record:
            raise ValueError("this live source was not asked to record")
        last = min(len(self._times) - 1, math.ceil(self._tau_max / self.dt - 1e-9))
        last = max(last, 1)
        q = np.array(self._frames[: last + 1])
        times: F64 | None = None
        if self._slowed:  # the frames at the play times they were danced at (the checked timeline)
            times = np.asarray(self._times[: last + 1], dtype=np.float64)
        meta = {"live": {"chunks": self.stats.chunks, "rejected": self.stats.rejected,
                         "recoveries": self.stats.recoveries, "replans": self.stats.replans,
                         "slowed_ticks": self.stats.slowed_ticks}}  # fmt: skip
        return Choreography(self.robot_config.name, self.robot_config.joint_names, q, self.fps, times,
                            source=source or {"kind": "live"}, metadata=meta)  # fmt: skip

    def recorded_poses(self) -> F64:
        """(N, 18, 3) the pose frames of the recording (zeros where the robot held or recovered);
        frame k + 1 of the recording follows pose k (frame 0 is the start pose)."""
        n = max(1, min(len(self._frames) - 1, math.ceil(self._tau_max / self.dt - 1e-9)))
        return np.array(self._poses[:n]) if self._poses else np.zeros((0, 18, 3))
