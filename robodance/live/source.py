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
  out; the rate and the margin of every tick are in the telemetry series.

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
    "WindowChecker",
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
MIN_RATE: Final[float] = 0.1
#: Slowest the playhead's rate may fall when the margin shrinks, 1/s (from 1 to MIN_RATE in
#: under SLOW_MARGIN s of play).
_MIN_SLEW: Final[float] = 1.2
#: Failed checks of a chunk before it is replaced by a recovery motion home.
RETRIES: Final[int] = 2
#: Temperature factor of each retry.
_RETRY_TEMPERATURE: Final[tuple[float, ...]] = (0.7, 0.5)
#: Wall time, s, one sample() may spend making frames once the margin is above SLOW_MARGIN.
_BUDGET: Final[float] = 0.004
#: Committed frames kept behind the playhead when nothing is recorded.
_KEEP_BEHIND: Final[int] = 8
#: Frames of context before a chunk in its check (the accelerations and torques at the join).
_CONTEXT: Final[int] = 3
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


class WindowChecker:
    """The feasibility checks of :func:`~robodance.robot.feasibility.check_feasibility` on a window
    of frames, the robot's MuJoCo model loaded once (a window is a few frames)."""

    def __init__(self, robot: RobotConfig) -> None:
        from robodance.robot.feasibility import CHECKS, _load_dynamics

        self.robot = robot
        self.checks = CHECKS
        self.dyn, self.skipped = _load_dynamics(robot, CHECKS)

    def violations(self, t: F64, q: F64, first: int) -> list[Any]:
        """Violations at frames ``>= first`` of the window ``q`` (N, J) at times ``t`` (N,).

        The same limits and tolerances as the checker; a window with nothing near a limit is
        passed on vectorised tests, and only a window that fails one is described by the
        checker's own functions (which also decide)."""
        from robodance.robot.feasibility import _dynamic, _kinematic

        r = self.robot
        kin = bool(np.any(q < r.lower - 2e-6) or np.any(q > r.upper + 2e-6))
        if not kin and len(t) > 1:
            dt = np.diff(t)[:, None]
            v = np.diff(q, axis=0) / dt
            kin = bool(np.any(np.abs(v) > r.max_speed * (1 + 1e-4)))
            if not kin and len(v) > 1:
                a = np.diff(v, axis=0) / ((dt[1:] + dt[:-1]) / 2.0)
                kin = bool(np.any(np.abs(a) > r.max_accel * (1 + 1e-4)))
        found = _kinematic(t, q, r, self.checks) if kin else []
        if self.dyn is not None and len(t) > 1:
            found += _dynamic(self.dyn, t, q, r, self.checks)
        return [v for v in found if v.frame >= first]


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
        self.stats = LiveStats()
        self.home = np.clip(robot.home, robot.lower, robot.upper)
        self.tracker = StreamTracker(retargeter.rm, self.fps, retargeter.opts, self.home)
        self._frames: list[F64] = [self.tracker.state.q.copy()]  # frame 0: home, at rest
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
        self._rate = 1.0
        self._warp: list[tuple[float, float, float]] = [(0.0, 0.0, 1.0)]  # (play t, dance tau, rate)
        self._fin_t: float | None = None
        self._fin_duration = math.inf
        self._load = 0.0
        self._lock = threading.RLock()
        self._wake = threading.Event()
        self._stop_worker = threading.Event()
        self._worker: threading.Thread | None = None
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
        self._t_prev = max(self._t_prev, float(t))
        tau = self._tau + self._rate * step
        self._tau = tau
        if self._worker is None:
            if self.controls.version != self._version:
                self._replan()
            self._fill(tau + self.lookahead, budget=_BUDGET, playhead=tau)
        end = self.checked_until
        if tau > end + 1e-9:
            self.stats.unchecked_samples += 1  # cannot happen while the margin rule holds; counted
            tau = self._tau = end
        self._tau_max = max(self._tau_max, tau)
        margin = end - tau
        self.stats.min_margin = (
            min(self.stats.min_margin, margin) if self._end is None else self.stats.min_margin
        )
        wish = 1.0 if self._end is not None else min(1.0, max(MIN_RATE, margin / SLOW_MARGIN))
        rate = self._slew(tau, wish, step)
        if rate != self._rate:
            self._warp.append((self._t_prev, tau, rate))
            self._rate = rate
        if rate < 1.0:
            self.stats.slowed_ticks += 1
        if self._end is not None and self._fin_t is None:
            # From here on at real time: the end is reached (end - tau) s of play later.
            self._fin_t = self._t_prev
            self._fin_duration = self._t_prev + (self._end * self.dt - tau)
        self._series(t, tau, margin, rate)
        if self._worker is None:
            self._trim(tau)
        return self._at(tau)

    def _slew(self, tau: float, wish: float, step: float) -> float:
        """The playhead's rate moved toward ``wish`` no faster than the dance allows: a rate r
        changing at r' plays accelerations ``r²·a + r'·v``, so r' is bounded by what the joints'
        acceleration limits leave at the playhead's speed and acceleration. Falling short of
        frames entirely (the margin at 0) holds the last checked frame instead (counted)."""
        if wish == self._rate or step <= 0:
            return self._rate
        k = int(tau / self.dt) - self._base
        if 1 <= k < len(self._frames) - 1:
            q0, q1, q2 = self._frames[k - 1], self._frames[k], self._frames[k + 1]
            v = np.abs(q2 - q0) / (2 * self.dt)
            a = np.abs(q2 - 2 * q1 + q0) / self.dt**2
            room = 0.97 * self.robot_config.max_accel - self._rate**2 * a
            fast = v > 1e-6
            dr = float(np.min(np.maximum(room[fast], 0.0) / v[fast], initial=np.inf))
        else:
            dr = np.inf
        dr = min(dr, 10.0)  # 1/s: from full speed to a stop in no less than 0.1 s even when still
        if wish < self._rate:
            # Never so slow to slow down that the checked frames run out: running out holds the
            # last frame, a far harder stop than the r'·v this adds to the planned accelerations.
            dr = max(dr, _MIN_SLEW)
        return float(np.clip(wish, self._rate - dr * step, self._rate + dr * step))

    # -- making frames in a thread of its own (real time) ----------------------------------------
    @contextlib.contextmanager
    def running(self) -> Iterator[LiveSource]:
        """Make frames in a worker thread while the dance plays (for a real-time backend): the
        play loop's :meth:`sample` then only reads committed frames, so a slow chunk (a branch
        change refines a few IK candidates) never delays a control tick; the worker keeps the
        look-ahead full and the playhead slows down if it cannot."""
        self._stop_worker.clear()
        old = sys.getswitchinterval()
        sys.setswitchinterval(0.001)  # the play loop gets the interpreter back within 1 ms
        self._worker = threading.Thread(target=self._work, name="live-frames", daemon=True)
        self._worker.start()
        try:
            yield self
        finally:
            self._stop_worker.set()
            self._wake.set()
            self._worker.join(timeout=10.0)
            self._worker = None
            sys.setswitchinterval(old)

    def _work(self) -> None:
        try:
            while not self._stop_worker.is_set():
                with self._lock:
                    if self.controls.version != self._version:
                        self._replan()
                    self._trim(self._tau)
                    need = self._end is None and self.checked_until < self._tau + self.lookahead
                if not need:
                    self._wake.wait(0.01)
                    self._wake.clear()
                    continue
                self._chunk()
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

    def _window(self, start: int, q: F64) -> tuple[F64, F64, int]:
        ctx = min(_CONTEXT, start - self._base + 1)
        prev = np.array(self._frames[len(self._frames) - ctx :])
        w = np.asarray(np.vstack([prev, q]), dtype=np.float64)
        t = np.asarray((start - ctx + 1 + np.arange(len(w))) * self.dt, dtype=np.float64)
        return t, w, ctx

    def _check(self, start: int, q: F64, *, final: bool = False) -> list[Any]:
        """The chunk's violations, with :data:`_CONTEXT` committed frames before it. The torque
        of the window's last segment uses the acceleration held at its end (the next chunk is
        not made yet): it is checked again, for real, as the next chunk's context, and until then
        that frame does not count as checked (:attr:`checked_until`). A ``final`` chunk ends at
        rest, so its end is exact."""
        t, w, ctx = self._window(start, q)
        bad = self.checker.violations(t, w, 1 if ctx >= 2 else 0)
        if not final:
            edge = len(w) - 2
            bad = [v for v in bad if not (v.kind == "torque" and v.frame >= edge)]
        self._note_load(t, w)
        return bad

    def _note_load(self, t: F64, w: F64) -> None:
        dyn = self.checker.dyn
        if dyn is None or len(t) < 3:
            return
        _, qs, vs, as_ = dyn.samples(t, w, self.robot_config.control_rate)
        tau = dyn.torques(qs[-4:], vs[-4:], as_[-4:])
        load = float(np.max(np.abs(tau) / self.robot_config.max_torque, initial=0.0))
        self._load = load
        self.stats.worst_load = max(self.stats.worst_load, load)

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
        last = min(len(self._frames) - 1, math.ceil(self._tau_max / self.dt - 1e-9))
        last = max(last, 1)
        q = np.array(self._frames[: last + 1])
        times: F64 | None = None
        if any(r < 1.0 for _, _, r in self._warp):
            times = self._play_times(np.asarray(np.arange(last + 1) * self.dt, dtype=np.float64))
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

    def _play_times(self, taus: F64) -> F64:
        """Play time at which the playhead reached each dance time (inverse of the warp)."""
        out = np.empty_like(taus)
        segs = self._warp
        for i, tau in enumerate(taus):
            k = max(j for j, s in enumerate(segs) if s[1] <= tau + 1e-12)
            t0, tau0, r = segs[k]
            out[i] = t0 + (tau - tau0) / r
        fixed = np.maximum.accumulate(out)
        return np.asarray(fixed + 1e-6 * (np.diff(fixed, prepend=-1.0) <= 0))
