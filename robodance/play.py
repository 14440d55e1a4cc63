"""The play loop: one choreography, one robot config, one backend, at the control rate.

``play`` is the same for simulation and hardware:

1. Map the choreography's joints onto the robot's (wrong robot or joint set: error, nothing moves).
2. Read where the robot is, with torque off, and refuse if a joint is far outside its limits.
3. Arm: torque on holding the present (clamped) pose, never a stale goal.
4. Ramp to the first pose with a minimum-jerk move at the config's ``ramp_speed``.
5. Stream the dance at ``robot.control_rate``, interpolated from the choreography's frames,
   sampled ``servo_lag`` s early to cancel the servo's lag, each command clamped to the limits
   and rate-limited (:class:`~robodance.robot.safety.CommandLimiter`).
6. Optionally ramp back home, then stop by the config's stop policy (hold or relax).

Ctrl-C (SIGINT) or SIGTERM requests a stop that is served at the next tick: the robot stops by
its stop policy and the telemetry so far is kept. A backend fault (:class:`BusError`) does the
same and is re-raised. The servos' own Bus Watchdog (hardware backend) covers a host that dies.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Protocol

import numpy as np

from robodance._types import F64
from robodance.backends.base import Backend, JointState
from robodance.clock import wait_until
from robodance.errors import BusError, ChoreographyError, RobodanceError
from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig
from robodance.robot.safety import CommandLimiter, check_start, clamp, plan_ramp
from robodance.telemetry import Telemetry

__all__ = [
    "Clock",
    "DanceSource",
    "NullClock",
    "PlayReport",
    "WallClock",
    "exit_status",
    "play",
    "session_signals",
    "shielded",
    "summarize_errors",
]

log = logging.getLogger(__name__)

#: The RD-PWM12 board's first move after power-up (DXL_START_VELOCITY, 5 rev/min), rad/s, and
#: how close its estimate must come to the first pose before the dance starts, rad.
_BLIND_START_SPEED = 0.5
_BLIND_SETTLED = 0.01


class DanceSource(Protocol):
    """What the loop plays: a :class:`~robodance.robot.choreo.Choreography`, or a stream whose
    frames are made while it plays (``robodance live``). ``duration`` is read at every tick (a
    stream's grows, or is infinite until it knows its end); ``sample`` is called with
    nondecreasing times and never beyond ``duration``."""

    @property
    def robot(self) -> str: ...
    @property
    def duration(self) -> float: ...
    def sample(self, t: float) -> F64: ...
    def reorder(self, joint_names: tuple[str, ...]) -> DanceSource: ...


class Clock(Protocol):
    """Where the loop gets its time from. ``now()`` is s since :meth:`start`."""

    def start(self) -> None: ...
    def now(self) -> float: ...
    def wait_until(self, t: float) -> None: ...


class WallClock:
    """Real time: sleeps to about 1 ms before the deadline, then spins (jitter well under 1 ms)."""

    def __init__(self, spin: float = 0.001) -> None:
        self._t0 = time.perf_counter()
        self._spin = spin

    def start(self) -> None:
        self._t0 = time.perf_counter()

    def now(self) -> float:
        return time.perf_counter() - self._t0

    def wait_until(self, t: float) -> None:
        wait_until(self.now, t, self._spin)


class NullClock:
    """Simulated time: ``wait_until`` returns at once and ``now`` is the last deadline."""

    def __init__(self) -> None:
        self._t = 0.0

    def start(self) -> None:
        self._t = 0.0

    def now(self) -> float:
        return self._t

    def wait_until(self, t: float) -> None:
        self._t = max(self._t, t)


@dataclass(frozen=True)
class PlayReport:
    """How a play ended."""

    ticks: int
    dance_time: float  # s of choreography played
    completed: bool
    stop_reason: str  # "completed", "interrupted" or the fault message
    tracking_rms: F64  # (J,) rad


_SERVO_ERROR = re.compile(r"servo (\d+) \(([^)]*)\): (.+)")


def summarize_errors(errors: Sequence[str]) -> str:
    """One short clause for the hardware errors of one state read.

    ``"servo N (name): what"`` lines that share ``what`` on three or more servos become
    ``"what on servos 1, 2, 3, ..."`` (a low supply latches the same error on every servo;
    naming each with its joint would bury the one fact). Fewer, or other texts, are kept.
    """
    groups: dict[str, list[int]] = {}
    others: list[str] = []
    order: list[str] = []
    for e in errors:
        m = _SERVO_ERROR.fullmatch(e)
        if m is None:
            others.append(e)
            continue
        if m[3] not in groups:
            order.append(m[3])
        groups.setdefault(m[3], []).append(int(m[1]))
    parts: list[str] = []
    for what in order:
        ids = groups[what]
        if len(ids) >= 3:
            parts.append(f"{what} on servos {', '.join(map(str, sorted(ids)))}")
        else:
            parts += [e for e in errors if (m := _SERVO_ERROR.fullmatch(e)) and m[3] == what]
    return "; ".join(parts + others)


def exit_status(report: PlayReport) -> int:
    """The process exit status for a play that ended normally: 0 completed, 143 (128 + 15)
    stopped by SIGTERM, 130 (128 + 2) by Ctrl-C, as a shell reports a process killed by them."""
    if report.completed:
        return 0
    return 128 + (signal.SIGTERM if report.stop_reason == "terminated" else signal.SIGINT)


@contextlib.contextmanager
def shielded(what: str) -> Iterator[None]:
    """Ignore Ctrl-C and SIGTERM (with a log line) while ``what`` finishes: stopping the robot
    and saving what was recorded must not be cut short by a second Ctrl-C a moment after the
    first. A no-op off the main thread (signals only reach that one)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def note(signum: int, frame: FrameType | None) -> None:
        log.warning("%s first, one moment", what)

    old_int = signal.signal(signal.SIGINT, note)
    old_term = signal.signal(signal.SIGTERM, note)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


#: Set from the first stop request of a play until its session ends (see :func:`session_signals`).
_stopping = threading.Event()


@contextlib.contextmanager
def session_signals() -> Iterator[None]:
    """Signal handling for a whole play session: connect, :func:`play`, stop, save.

    Before the play loop is asked to stop, Ctrl-C interrupts at once (``KeyboardInterrupt``) and
    SIGTERM ends the process as usual. From the first stop request on (the loop's own handler
    serves it), later ones are only noted until the session ends, so that closing the bus and
    writing the telemetry and plot finish: a second Ctrl-C a moment after the first must not
    lose what was recorded. A no-op off the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        if _stopping.is_set():
            log.warning("the robot is stopped; saving what was recorded, one moment")
            return
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)

    old_int = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    _stopping.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        _stopping.clear()


class _StopRequest:
    """SIGINT/SIGTERM set a flag served at the next tick; a second Ctrl-C raises at once."""

    def __init__(self) -> None:
        self.requested = False
        self.reason = ""

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        _stopping.set()
        self.reason = "interrupted" if signum == signal.SIGINT else "terminated"
        log.warning("stop requested: stopping the robot (press Ctrl-C again to force)")

    @contextlib.contextmanager
    def installed(self) -> Iterator[_StopRequest]:
        if threading.current_thread() is not threading.main_thread():
            yield self  # signals only reach the main thread; nothing to install
            return
        old_int = signal.signal(signal.SIGINT, self._handler)
        old_term = signal.signal(signal.SIGTERM, self._handler)
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)


def _extra(state: JointState) -> dict[str, F64 | None]:
    return {
        "velocities": state.velocities,
        "efforts": state.efforts,
        "currents": state.currents,
        "voltages": state.voltages,
        "temperatures": state.temperatures,
    }


def play(
    chor: Choreography | DanceSource,
    robot: RobotConfig,
    backend: Backend,
    *,
    speed: float = 1.0,
    clock: Clock | None = None,
    telemetry: Telemetry | None = None,
    go_home: bool = False,
    lag_compensation: bool = True,
    on_tick: Callable[[float, F64, JointState], None] | None = None,
    start_time: float = 0.0,
) -> PlayReport:
    """Play ``chor`` on ``backend`` (already connected). See the module docstring.

    Args:
        chor: The choreography (or a :class:`DanceSource`); its joints must be exactly the robot's.
        robot: Limits, control rate, lag, ramp speed and stop policy.
        backend: A connected backend.
        speed: Tempo factor: 2.0 dances twice as fast (limits still apply).
        clock: Defaults to :class:`WallClock` for a realtime backend, :class:`NullClock` otherwise.
        telemetry: Recorder appended to per tick (created if None; returned data via report).
        go_home: Ramp back to the home pose after the dance, before stopping.
        lag_compensation: Sample the dance ``robot.servo_lag`` s ahead.
        on_tick: Called with (t, command, state) after each tick (e.g. a renderer).
        start_time: Choreography time (s) to start from.
    """
    if not speed > 0:
        raise ChoreographyError(f"speed must be > 0, got {speed}")
    if chor.robot != robot.name:
        log.info("choreography was made for robot %r, playing on %r", chor.robot, robot.name)
    chor = chor.reorder(robot.joint_names)
    if tuple(backend.joint_names) != robot.joint_names:
        raise RobodanceError(f"backend {backend.name} joints do not match robot {robot.name!r}")
    dt = 1.0 / robot.control_rate
    clock = clock or (WallClock() if backend.realtime else NullClock())
    telemetry = telemetry if telemetry is not None else Telemetry(robot.joint_names)
    limiter = CommandLimiter(robot, dt)
    lag = robot.servo_lag if lag_compensation else 0.0

    state = backend.read_state()
    q_present = np.asarray(state.positions, dtype=np.float64)
    check_start(q_present, robot)
    hold = clamp(q_present, robot)
    first = clamp(chor.sample(start_time + lag * speed), robot)
    known = bool(getattr(backend, "start_pose_known", True))
    settle_ticks = 0
    if not known:
        # Servos without position feedback: what they report is the board's guess. A ramp from it
        # would first send them to the guess; instead the first pose goes out at once and the board
        # moves them there slowly itself (firmware/README.md, power-up), while this waits.
        log.warning(
            "%s: the servos report no position, so the start pose is unknown; the board moves them slowly "
            "into the first pose (a joint moved by hand jumps back at the servo's own speed)",
            backend.name,
        )
        settle_ticks = int(
            np.ceil((float(np.max(np.abs(first - hold), initial=0.0)) / _BLIND_START_SPEED + 2.0) / dt)
        )
        hold = first

    stopper = _StopRequest()
    ticks = 0
    t_dance = start_time
    reason = "completed"
    completed = False

    last_wall = 0.0

    def tick(phase: str, target: F64) -> None:
        nonlocal ticks, state, last_wall
        cmd = limiter(target)
        backend.send(cmd)
        backend.advance(dt)
        deadline = (ticks + 1) * dt
        clock.wait_until(deadline)
        state = backend.read_state()
        if state.errors:
            raise _Fault(f"hardware error: {summarize_errors(state.errors)}")
        now = clock.now()
        telemetry.append(ticks * dt, phase, cmd, state.positions, _extra(state))
        if backend.realtime:
            telemetry.periods.append(now - last_wall)
            last_wall = now
        if on_tick is not None:
            on_tick(ticks * dt, cmd, state)
        ticks += 1

    with stopper.installed():
        try:
            backend.arm(hold)
            limiter.reset(hold)
            clock.start()
            last_wall = clock.now()
            if known:
                log.info("easing into the first pose at %.2f rad/s", robot.ramp_speed)
                for q in plan_ramp(hold, first, robot.ramp_speed, dt):
                    if stopper.requested:
                        break
                    tick("ramp", q)
            else:
                # the board's first move: hold the first pose until it reports the servos there
                for _ in range(settle_ticks):
                    if stopper.requested:
                        break
                    tick("ramp", first)
                    if (
                        float(np.max(np.abs(np.asarray(state.positions) - first), initial=0.0))
                        < _BLIND_SETTLED
                    ):
                        break
            k = 0
            while not stopper.requested:
                end = chor.duration  # a stream's end moves while it plays
                t_dance = start_time + k * dt * speed
                if t_dance > end + 1e-9:
                    break
                tick("dance", chor.sample(min(t_dance + lag * speed, end)))
                k += 1
            if go_home and not stopper.requested:
                for q in plan_ramp(
                    limiter.last if limiter.last is not None else hold,
                    clamp(robot.home, robot),
                    robot.ramp_speed,
                    dt,
                ):
                    if stopper.requested:
                        break
                    tick("home", q)
            if stopper.requested:
                reason = stopper.reason
                telemetry.event(ticks * dt, reason)
            else:
                completed = True
        except (_Fault, RobodanceError) as e:
            reason = str(e)
            telemetry.event(ticks * dt, reason)
            log.error("stopping the robot (%s): %s", robot.stop_policy, reason)
            _safe_stop(backend, robot)
            if isinstance(e, _Fault):
                raise BusError(reason) from None
            raise
        except BaseException:
            telemetry.event(ticks * dt, "aborted")
            _safe_stop(backend, robot)
            raise
        _safe_stop(backend, robot)
    log.info("play %s after %d ticks (%.2f s of dance)", reason, ticks, t_dance - start_time)
    return PlayReport(ticks, max(0.0, t_dance - start_time), completed, reason, telemetry.tracking_error())


class _Fault(Exception):
    """A hardware error reported in a state read; becomes a BusError once the robot is stopped."""


def _safe_stop(backend: Backend, robot: RobotConfig) -> None:
    try:
        with shielded("stopping the robot"):
            backend.stop(robot.stop_policy)
    except Exception as e:  # the robot may be unreachable; close() tries again
        log.error("stop (%s) failed: %s", robot.stop_policy, e)
