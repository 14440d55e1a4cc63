"""Ensembles: several robots dancing together (``*.ensemble.toml``), on one clock.

An ensemble file says which robot dances which part, where it stands and which way it faces, and
how the parts relate (the formation)::

    [ensemble]
    name = "trio"
    bpm = 90                 # the beat that canon offsets and call-and-response phrases count in
    phrase_beats = 8         # call and response: the length of one phrase
    audience = [0.0, -3.5, 1.2]   # where the audience camera stands (m), looking at the centre

    [[members]]
    name = "centre"
    robot = "robodancer"                 # a built-in robot or a config path (relative to this file)
    choreography = "sway.chor.json"      # made for that robot (relative to this file)
    position = [0.0, 0.0]                # m on the floor: x to the audience's right, y away from it
    facing = 0.0                         # degrees about the vertical; 0 faces the audience
    offset_beats = 0.0                   # canon: start this many beats after the others
    mirror = false                       # mirror: dance the part left-right mirrored
    role = "all"                         # "all", or call and response: "call" dances the odd
                                         # phrases and holds in the even ones, "response" the reverse
    port = "/dev/ttyUSB0"                # hardware: this robot's adapter (a U2D2 per robot)

*Unison* is the plain case (every member dances its part from the start). The formations are
per member, so they mix: a canon of two unison pairs, a mirrored response. :meth:`Ensemble.timeline`
turns a member's part into joint targets on the ensemble's clock: before its canon offset, and in
the phrases its role rests, a member holds the pose it is at; after its part ends it holds the last
pose. :attr:`Ensemble.duration` is when the last member finishes.

Mirroring needs the robot's kinematics (:func:`robodance.retarget.symmetry.mirror_map`, MuJoCo):
it is done once, when the ensemble is loaded with ``mirror=True`` parts, never in the loop.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.io import PathLike
from robodance.robot.choreo import Choreography, load_choreography
from robodance.robot.config import RobotConfig, load_robot

__all__ = ["SUFFIX", "Ensemble", "Member", "load_ensemble"]

log = logging.getLogger(__name__)

SUFFIX: Final[str] = ".ensemble.toml"
_ENSEMBLE_KEYS: Final = {"name", "bpm", "phrase_beats", "audience", "description"}
_MEMBER_KEYS: Final = {
    "name",
    "robot",
    "choreography",
    "position",
    "facing",
    "offset_beats",
    "mirror",
    "role",
    "port",
}
_ROLES: Final = ("all", "call", "response")


@dataclass(frozen=True)
class Member:
    """One robot of an ensemble and its part.

    Attributes:
        name: Unique within the ensemble.
        robot: Its config.
        part: Its choreography (already mirrored when ``mirror``), joints in the robot's order.
        position: (x, y) m on the floor (x to the audience's right, y away from the audience).
        facing: rad about the vertical; 0 faces the audience.
        offset: s after the ensemble's start that the part begins (canon).
        mirror: The part is danced mirrored.
        role: ``"all"``, ``"call"`` or ``"response"``.
        port: Serial port on hardware, if the file names one.
    """

    name: str
    robot: RobotConfig
    part: Choreography
    position: tuple[float, float]
    facing: float
    offset: float = 0.0
    mirror: bool = False
    role: str = "all"
    port: str | None = None


@dataclass(frozen=True)
class Ensemble:
    """A loaded ensemble (see the module doc)."""

    name: str
    members: tuple[Member, ...]
    bpm: float
    phrase_beats: float
    audience: tuple[float, float, float]
    path: Path | None = None

    @property
    def beat(self) -> float:
        return 60.0 / self.bpm

    @property
    def phrase(self) -> float:
        """s of one call-and-response phrase."""
        return self.phrase_beats * self.beat

    def part_time(self, m: Member, t: F64) -> F64:
        """Where in its part member ``m`` is at ensemble times ``t`` (s): the part's own clock,
        which stops before the offset, in the phrases the role rests, and at the part's end."""
        t = np.asarray(t, dtype=np.float64) - m.offset
        t = np.maximum(t, 0.0)
        if m.role != "all":
            p = self.phrase
            k = np.floor(t / p)
            mine = (k % 2 == 0) if m.role == "call" else (k % 2 == 1)
            # Time danced so far: whole own phrases before this one, plus this one if it is its own.
            own_before = np.where(m.role == "call", np.ceil(k / 2), np.floor(k / 2)) * p
            t = own_before + np.where(mine, t - k * p, 0.0)
        out: F64 = np.minimum(t, m.part.duration)
        return out

    def end_of(self, m: Member) -> float:
        """Ensemble time (s) when member ``m`` has danced its whole part."""
        d = m.part.duration
        if m.role == "all":
            return m.offset + d
        p = self.phrase
        full, rest = divmod(d, p)
        k = 2 * full + (0 if m.role == "call" else 1)  # index of the phrase it finishes in
        if rest == 0 and full > 0:
            k -= 2
            rest = p
        return m.offset + k * p + rest

    @property
    def duration(self) -> float:
        return max(self.end_of(m) for m in self.members)

    def timeline(self, m: Member, t: F64) -> F64:
        """(N, J) joint targets of member ``m`` at ensemble times ``t`` (N,)."""
        return np.stack([m.part.sample(float(x)) for x in self.part_time(m, t)])

    def member(self, name: str) -> Member:
        for m in self.members:
            if m.name == name:
                return m
        raise KeyError(name)


def _typed(table: dict[str, Any], key: str, kind: type | tuple[type, ...], src: str) -> Any:
    v = table[key]
    if kind is float or kind == (int, float):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{src}: {key} must be a number, got {v!r}")
        return float(v)
    if not isinstance(v, kind):
        raise ConfigError(f"{src}: {key} must be a {getattr(kind, '__name__', kind)}, got {v!r}")
    return v


def _mirrored(chor: Choreography, robot: RobotConfig, src: str) -> Choreography:
    from robodance.retarget.symmetry import mirror_map
    from robodance.robot.model import load_model

    mm = mirror_map(load_model(robot))
    if mm is None:
        raise ConfigError(f"{src}: mirror = true, but robot {robot.name!r} is not left-right symmetric")
    q = np.asarray(chor.positions, dtype=np.float64)
    out = np.empty_like(q)
    out[:, mm.partner] = q * mm.sign[None]
    return dataclasses.replace(chor, positions=out)


def load_ensemble(path: PathLike, *, mirror: bool = True) -> Ensemble:
    """Read ``*.ensemble.toml``; every robot and choreography it names is loaded and checked (a
    part made for another robot, two members on one spot, an unknown key: :class:`ConfigError`).

    Args:
        path: The ensemble file.
        mirror: Mirror the ``mirror = true`` parts (needs MuJoCo); False leaves them as they are
            (for a quick look at the file).
    """
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise ConfigError(f"{p}: no such ensemble file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML ({e})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text file") from None
    unknown = set(data) - {"ensemble", "members"}
    if unknown:
        raise ConfigError(f"{src}: unknown tables {sorted(unknown)} (expected [ensemble] and [[members]])")
    head = data.get("ensemble")
    if not isinstance(head, dict):
        raise ConfigError(f"{src}: missing [ensemble] table")
    bad = set(head) - _ENSEMBLE_KEYS
    if bad:
        raise ConfigError(f"{src}: [ensemble]: unknown keys {sorted(bad)}")
    name = str(head.get("name", p.name.removesuffix(SUFFIX)))
    bpm = _typed(head, "bpm", float, f"{src}: [ensemble]") if "bpm" in head else 60.0
    phrase = _typed(head, "phrase_beats", float, f"{src}: [ensemble]") if "phrase_beats" in head else 8.0
    if not bpm > 0 or not phrase > 0:
        raise ConfigError(f"{src}: [ensemble]: bpm and phrase_beats must be > 0")
    aud = head.get("audience", [0.0, -3.5, 1.2])
    if not (isinstance(aud, list) and len(aud) == 3 and all(isinstance(v, (int, float)) for v in aud)):
        raise ConfigError(f"{src}: [ensemble]: audience must be [x, y, z] in m, got {aud!r}")
    rows = data.get("members")
    if not isinstance(rows, list) or not rows:
        raise ConfigError(f"{src}: no [[members]]: an ensemble needs at least one robot")
    members = []
    names: set[str] = set()
    for i, row in enumerate(rows):
        where = f"{src}: members[{i}]"
        if not isinstance(row, dict):
            raise ConfigError(f"{where}: not a table")
        bad = set(row) - _MEMBER_KEYS
        if bad:
            raise ConfigError(f"{where}: unknown keys {sorted(bad)}")
        for key in ("robot", "choreography", "position"):
            if key not in row:
                raise ConfigError(f"{where}: missing required key {key!r}")
        mname = str(row.get("name", f"member{i + 1}"))
        if mname in names:
            raise ConfigError(f"{where}: name {mname!r} is used twice")
        names.add(mname)
        where = f"{src}: member {mname!r}"
        rtext = _typed(row, "robot", str, where)
        rpath = p.parent / rtext
        robot = load_robot(rpath if rtext.endswith(".toml") else rtext)
        cpath = p.parent / _typed(row, "choreography", str, where)
        chor = load_choreography(cpath)
        if chor.robot != robot.name:
            raise ConfigError(
                f"{where}: {cpath.name} is a choreography for robot {chor.robot!r}, but this member is a "
                f"{robot.name!r}; retarget the poses for it"
            )
        chor = chor.reorder(robot.joint_names)
        pos = row["position"]
        if not (isinstance(pos, list) and len(pos) == 2 and all(isinstance(v, (int, float)) for v in pos)):
            raise ConfigError(f"{where}: position must be [x, y] in m, got {pos!r}")
        facing = math.radians(_typed(row, "facing", float, where)) if "facing" in row else 0.0
        offset_beats = _typed(row, "offset_beats", float, where) if "offset_beats" in row else 0.0
        if offset_beats < 0:
            raise ConfigError(f"{where}: offset_beats must be >= 0, got {offset_beats}")
        role = str(row.get("role", "all"))
        if role not in _ROLES:
            raise ConfigError(f"{where}: role must be one of {', '.join(_ROLES)}, got {role!r}")
        mir = bool(_typed(row, "mirror", bool, where)) if "mirror" in row else False
        if mir and mirror:
            chor = _mirrored(chor, robot, where)
        port = _typed(row, "port", str, where) if "port" in row else None
        members.append(
            Member(
                mname,
                robot,
                chor,
                (float(pos[0]), float(pos[1])),
                facing,
                offset_beats * 60.0 / bpm,
                mir,
                role,
                port,
            )
        )
    for a in range(len(members)):
        for b in range(a):
            d = math.dist(members[a].position, members[b].position)
            if d < 0.05:
                raise ConfigError(
                    f"{src}: members {members[b].name!r} and {members[a].name!r} stand on the same spot "
                    f"({d * 100:.0f} cm apart)"
                )
    ports = [m.port for m in members if m.port]
    if len(ports) != len(set(ports)):
        log.info("%s: several members share a port: one bus, the IDs must not overlap", src)
    return Ensemble(name, tuple(members), bpm, phrase, (float(aud[0]), float(aud[1]), float(aud[2])), p)


# --- playing: one clock for every robot --------------------------------------------------------


@dataclass(frozen=True)
class EnsembleReport:
    """How an ensemble play ended.

    Attributes:
        ticks: Control ticks played (ramp included).
        completed: Every member danced its whole part.
        stop_reason: ``"completed"``, ``"interrupted"`` or the fault (naming the member).
        spread: (ticks,) s between the first and the last member's goal command in each tick.
        tracking_rms: {member: (J,) rad}.
        telemetry: {member: its Telemetry}.
    """

    ticks: int
    completed: bool
    stop_reason: str
    spread: F64
    tracking_rms: dict[str, F64]
    telemetry: dict[str, Any]


def control_period(ens: Ensemble) -> float:
    """The ensemble's tick, s: the slowest member's control period, so no robot is asked for
    more than its own rate (a faster robot's limits are applied at this tick)."""
    return 1.0 / min(m.robot.control_rate for m in ens.members)


def play_ensemble(
    ens: Ensemble,
    backends: list[Any],
    *,
    clock: Any | None = None,
    go_home: bool = False,
    lag_compensation: bool = True,
    step: Any | None = None,
) -> EnsembleReport:
    """Play ``ens`` on ``backends`` (one per member, connected, in member order) on one clock.

    The same safety as :func:`robodance.play.play` for every robot (start check, arm holding the
    present pose, ramp, clamp and rate limit every command, stop policy), and in step:

    * **Synchronised start.** Every member's ramp into its first pose is planned at its own
      ``ramp_speed``; the shorter ones wait at their present pose first, so that all ramps end on
      the same tick and the dance starts together.
    * **Same tick.** Each tick builds every member's goal packet first (clamped, in ticks, framed:
      :func:`~robodance.backends.base.prepared_send`), then writes them back to back before
      anything is read (:attr:`EnsembleReport.spread` measures it), then lets time pass once,
      then reads every member.
    * **One fault stops all.** A fault of any member (a bus error, a hardware error in a state
      read) stops every member by its own stop policy, then is re-raised naming the member.

    Args:
        step: Called with ``dt`` once per tick instead of each backend's ``advance`` (a shared
            simulation steps once for all); default: every backend's ``advance``.
    """
    import sys
    import time

    from robodance.backends.base import prepared_send
    from robodance.errors import BusError, RobodanceError
    from robodance.play import NullClock, WallClock, _StopRequest
    from robodance.robot.safety import CommandLimiter, check_start, clamp, plan_ramp
    from robodance.telemetry import Telemetry

    if len(backends) != len(ens.members):
        raise ConfigError(f"{len(ens.members)} members but {len(backends)} backends")
    for m, be in zip(ens.members, backends, strict=True):
        if tuple(be.joint_names) != m.robot.joint_names:
            raise ConfigError(
                f"member {m.name!r}: backend {be.name} joints do not match robot {m.robot.name!r}"
            )
    dt = control_period(ens)
    realtime = any(be.realtime for be in backends)
    clk = clock or (WallClock() if realtime else NullClock())
    tels = {m.name: Telemetry(m.robot.joint_names) for m in ens.members}
    limiters = [CommandLimiter(m.robot, dt) for m in ens.members]
    lags = [m.robot.servo_lag if lag_compensation else 0.0 for m in ens.members]

    states = [be.read_state() for be in backends]
    holds = []
    for m, st in zip(ens.members, states, strict=True):
        q = np.asarray(st.positions, dtype=np.float64)
        try:
            check_start(q, m.robot)
        except RobodanceError as e:
            raise type(e)(f"member {m.name!r}: {e}") from None
        holds.append(clamp(q, m.robot))
    firsts = [
        clamp(ens.timeline(m, np.array([lag]))[0], m.robot) for m, lag in zip(ens.members, lags, strict=True)
    ]
    ramps = [
        plan_ramp(h, f, m.robot.ramp_speed, dt) for m, h, f in zip(ens.members, holds, firsts, strict=True)
    ]
    n_ramp = max(len(r) for r in ramps)
    ramps = [np.concatenate([np.repeat(h[None], n_ramp - len(r), axis=0), r]) if len(r) < n_ramp else r
             for h, r in zip(holds, ramps, strict=True)]  # fmt: skip

    stopper = _StopRequest()
    ticks = 0
    spread: list[float] = []
    armed: list[int] = []
    reason = "completed"
    completed = False

    def stop_all() -> None:
        for k in armed:
            m, be = ens.members[k], backends[k]
            try:
                be.stop(m.robot.stop_policy)
            except Exception as e:  # the robot may be unreachable; close() tries again
                log.error("member %s: stop (%s) failed: %s", m.name, m.robot.stop_policy, e)

    def tick(phase: str, targets: list[F64]) -> None:
        nonlocal ticks
        cmds = [lim(tg) for lim, tg in zip(limiters, targets, strict=True)]
        sends = []
        for k, (be, c) in enumerate(zip(backends, cmds, strict=True)):
            try:
                sends.append(prepared_send(be, c))  # every packet built before the first goes out
            except RobodanceError as e:
                raise _MemberFault(k, str(e)) from None
        sent = []
        for k, go in enumerate(sends):
            try:
                go()
            except RobodanceError as e:
                raise _MemberFault(k, str(e)) from None
            sent.append(time.perf_counter())
        spread.append(max(sent) - min(sent))
        if step is not None:
            step(dt)
        else:
            for k, be in enumerate(backends):
                try:
                    be.advance(dt)
                except RobodanceError as e:
                    raise _MemberFault(k, str(e)) from None
        clk.wait_until((ticks + 1) * dt)
        for k, (m, be, c) in enumerate(zip(ens.members, backends, cmds, strict=True)):
            try:
                st = be.read_state()
            except RobodanceError as e:
                raise _MemberFault(k, str(e)) from None
            if st.errors:
                raise _MemberFault(k, f"hardware error: {'; '.join(st.errors)}")
            tels[m.name].append(ticks * dt, phase, c, st.positions)
        ticks += 1

    old_switch = sys.getswitchinterval()
    if realtime:  # another thread holding the interpreter (a bus, audio) delays a tick by 1 ms at most
        sys.setswitchinterval(0.001)
    with stopper.installed():
        try:
            for k, (be, h) in enumerate(zip(backends, holds, strict=True)):
                try:
                    be.arm(h)
                except RobodanceError as e:
                    raise _MemberFault(k, str(e)) from None
                armed.append(k)
                limiters[k].reset(h)
                # The robots armed before keep hearing from the host (their Bus Watchdog runs).
                for j in armed[:-1]:
                    try:
                        backends[j].send(holds[j])
                    except RobodanceError as e:
                        raise _MemberFault(j, str(e)) from None
            clk.start()
            log.info(
                "ensemble %s: %d robots, ramps of %.2f s end together", ens.name, len(backends), n_ramp * dt
            )
            for i in range(n_ramp):
                if stopper.requested:
                    break
                tick("ramp", [r[i] for r in ramps])
            end = ens.duration
            k = 0
            while not stopper.requested:
                t = k * dt
                if t > end + 1e-9:
                    break
                targets = [ens.timeline(m, np.array([min(t + lag, end)]))[0]
                           for m, lag in zip(ens.members, lags, strict=True)]  # fmt: skip
                tick("dance", targets)
                k += 1
            if go_home and not stopper.requested:
                homes = [plan_ramp(lim.last if lim.last is not None else h, clamp(m.robot.home, m.robot),
                                   m.robot.ramp_speed, dt)
                         for lim, h, m in zip(limiters, holds, ens.members, strict=True)]  # fmt: skip
                n = max(len(r) for r in homes)
                homes = [np.concatenate([r, np.repeat(r[-1:], n - len(r), axis=0)]) for r in homes]
                for i in range(n):
                    if stopper.requested:
                        break
                    tick("home", [r[i] for r in homes])
            if stopper.requested:
                reason = stopper.reason
            else:
                completed = True
        except _MemberFault as f:
            name = ens.members[f.member].name
            reason = f"member {name!r}: {f.message}"
            for tel in tels.values():
                tel.event(ticks * dt, reason)
            log.error("stopping every robot (each by its stop policy): %s", reason)
            stop_all()
            raise BusError(reason) from None
        except BaseException:
            for tel in tels.values():
                tel.event(ticks * dt, "aborted")
            stop_all()
            raise
        finally:
            sys.setswitchinterval(old_switch)
        stop_all()
    return EnsembleReport(
        ticks, completed, reason, np.asarray(spread), {n: t.tracking_error() for n, t in tels.items()}, tels
    )


class _MemberFault(Exception):
    def __init__(self, member: int, message: str) -> None:
        super().__init__(message)
        self.member = member
        self.message = message
