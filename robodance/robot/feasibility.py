"""Feasibility before motion: can this robot perform this choreography within its limits?

Five checks, each reported per joint (or geom pair) with the time it happens:

* ``limits``: positions outside ``[min, max]`` (rad);
* ``speed``: frame-to-frame speed ``Δq/Δt`` above ``max_speed`` (rad/s). This is exactly the speed
  the play loop commands, since it interpolates linearly between frames;
* ``accel``: the second difference ``(v_k - v_{k-1}) / ((t_{k+1} - t_{k-1})/2)`` at interior
  frames above ``max_accel`` (rad/s²);
* ``torque``: MuJoCo inverse dynamics (``mj_inverse``) of the trajectory against ``max_torque``
  (N·m). q is sampled at the control rate (linear interpolation, as played), v and a are the
  finite differences above at the choreography's frames, interpolated to the same instants. The
  servo's own physics from its datasheet (:mod:`robodance.robot.servos`: back-EMF damping
  ``τ_stall/ω_no-load``, reflected rotor inertia, gear friction against the motion) are part of
  the load, not the generic values of the MJCF, so this is the servo's torque-speed curve: near
  no-load speed there is little torque left for gravity and acceleration. Contacts are disabled
  here (collisions are their own check);
* ``collision``: self-collisions of the MJCF's collision geoms along the same samples (arm against
  torso or head, arm against arm), penetrating more than :data:`COLLISION_TOLERANCE`. Which geom
  pairs count and how their distance is measured is :mod:`robodance.robot.collision`, the
  definition the retargeter keeps its clearance with (pairs of one body, of welded bodies, of a
  parent and its child, and ``<contact><exclude>`` pairs do not count).

The kinematic checks need numpy only. The torque and collision checks need MuJoCo and the robot's
MJCF; without either they are skipped with a logged warning and the report says so (the hardware
path, ``play --port``, must work on a machine without MuJoCo).

:func:`fix_choreography` clamps positions into the limits and retimes (slows down segments, by
writing explicit ``times``) until speed, acceleration and dynamic torque hold; what retiming cannot
fix (a collision, gravity alone above the torque limit) is left and said.
"""

from __future__ import annotations

import copy
import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64, Bool
from robodance.errors import UsageError
from robodance.limits import SPEED, check_memory
from robodance.robot.choreo import Choreography
from robodance.robot.collision import COLLISION_TOLERANCE
from robodance.robot.config import RobotConfig

if TYPE_CHECKING:
    import mujoco

    from robodance.robot.model import RobotModel

__all__ = [
    "CHECKS",
    "COLLISION_TOLERANCE",
    "CONTEXT",
    "FeasibilityReport",
    "Violation",
    "WindowChecker",
    "check_feasibility",
    "fix_choreography",
]

log = logging.getLogger(__name__)


CHECKS: Final[tuple[str, ...]] = ("limits", "speed", "accel", "torque", "collision")
UNITS: Final[dict[str, str]] = {
    "limits": "rad", "speed": "rad/s", "accel": "rad/s²", "torque": "N·m", "collision": "mm",
}  # fmt: skip
#: Position slack (rad): the file format rounds angles to 1e-6 rad.
_POS_TOL: Final[float] = 2e-6
#: Relative slack for speed, acceleration and torque (rounding of times and angles in the file).
_REL_TOL: Final[float] = 1e-4
#: rad/s: a joint slower than this is at rest (its gear friction holds, it does not load the motor).
_MOVING: Final[float] = 1e-6
#: Fraction of each limit that :func:`fix_choreography` aims for, so the fixed file keeps passing
#: after the 1e-6 rounding of the file format.
_FIX_MARGIN: Final[float] = 0.97


@dataclass(frozen=True)
class Violation:
    """One violation episode: a run of consecutive samples over one limit of one joint (or pair).

    Attributes:
        kind: One of :data:`CHECKS`.
        where: Joint name, or ``"geom_a / geom_b"`` for a collision.
        time: Start of the episode, s (choreography time).
        frame: Choreography frame at (or just before) ``time``.
        value: Worst value in the episode (position, or magnitude of speed, acceleration, torque,
            or penetration depth), in ``unit``.
        limit: The limit it exceeds, in ``unit`` (a collision's limit is 0 mm of penetration).
        unit: ``rad``, ``rad/s``, ``rad/s²``, ``N·m`` or ``mm``.
        end: End of the episode, s.
        peak_time: When ``value`` happens, s.
        samples: Number of samples (frames, or control-rate samples for torque and collision).
    """

    kind: str
    where: str
    time: float
    frame: int
    value: float
    limit: float
    unit: str
    end: float
    peak_time: float
    samples: int = 1

    @property
    def joint(self) -> str | None:
        """The joint, or None for a collision."""
        return None if self.kind == "collision" else self.where

    def describe(self) -> str:
        span = f"{self.time:.2f} s" if self.end - self.time < 5e-3 else f"{self.time:.2f}-{self.end:.2f} s"
        what = "penetration" if self.kind == "collision" else self.kind
        return (
            f"{self.kind} {self.where} at {span} (frame {self.frame}): "
            f"{what} {self.value:.3g} {self.unit}, limit {self.limit:.3g} {self.unit}"
        )


@dataclass(frozen=True)
class FeasibilityReport:
    """What :func:`check_feasibility` found.

    Attributes:
        robot: Robot name.
        frames: Number of choreography frames.
        duration: Choreography duration, s (at the checked speed).
        checked: The checks that ran.
        skipped: Check name -> why it did not run.
        violations: Every episode found, by kind then time.
    """

    robot: str
    frames: int
    duration: float
    checked: tuple[str, ...]
    skipped: dict[str, str] = field(default_factory=dict)
    violations: tuple[Violation, ...] = ()

    @property
    def ok(self) -> bool:
        """No violations in the checks that ran."""
        return not self.violations

    def counts(self) -> dict[str, int]:
        """Violation episodes per checked kind (0 included)."""
        return {k: sum(v.kind == k for v in self.violations) for k in self.checked}

    def summary(self) -> str:
        """One line: counts per kind, and what was not checked."""
        counts = self.counts()
        if self.ok:
            text = f"feasible: no violations of {', '.join(self.checked)}"
        else:
            n = len(self.violations)
            parts = ", ".join(f"{k} {c}" for k, c in counts.items() if c)
            text = f"{n} violation{'s' if n != 1 else ''}: {parts}"
        if self.skipped:
            reasons = sorted(set(self.skipped.values()))
            text += f"; not checked: {', '.join(self.skipped)} ({'; '.join(reasons)})"
        return text

    def table(self) -> str:
        """Human-readable table of every violation (for the CLI), ending with the summary."""
        head = ("kind", "joint / geoms", "time [s]", "frame", "worst", "limit", "unit")
        rows = []
        for v in self.violations:
            span = f"{v.time:.3f}" if v.end - v.time < 5e-4 else f"{v.time:.3f}-{v.end:.3f}"
            rows.append((v.kind, v.where, span, str(v.frame), f"{v.value:.4g}", f"{v.limit:.4g}", v.unit))
        lines = []
        if rows:
            widths = [max(len(r[i]) for r in (head, *rows)) for i in range(len(head))]
            fmt = "  ".join(f"{{:{'>' if i in (3, 4, 5) else '<'}{w}}}" for i, w in enumerate(widths))
            lines.append(fmt.format(*head).rstrip())
            lines.extend(fmt.format(*r).rstrip() for r in rows)
        lines.append(f"{self.robot}, {self.frames} frames, {self.duration:.2f} s: {self.summary()}")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "robodance.feasibility",
            "version": "1.0",
            "robot": self.robot,
            "frames": self.frames,
            "duration": self.duration,
            "ok": self.ok,
            "summary": self.summary(),
            "checked": list(self.checked),
            "skipped": dict(self.skipped),
            "counts": self.counts(),
            "violations": [asdict(v) for v in self.violations],
        }


# --- episodes -----------------------------------------------------------------------------


def _runs(mask: Bool) -> list[tuple[int, int]]:
    """[start, stop) index ranges of the True runs of a 1-D mask."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _episodes(kind: str, where: str, mask: Bool, value: F64, limit: F64 | float, t: F64,
              frame: npt.NDArray[np.int64]) -> list[Violation]:  # fmt: skip
    """One :class:`Violation` per run of ``mask``; ``value``/``limit``/``t``/``frame`` per sample."""
    lim = np.broadcast_to(np.asarray(limit, dtype=np.float64), mask.shape)
    out = []
    for a, b in _runs(mask):
        seg = np.abs(value[a:b]) if kind != "limits" else np.abs(value[a:b] - lim[a:b])
        k = a + int(np.argmax(seg))
        out.append(Violation(kind, where, float(t[a]), int(frame[a]), float(value[k]), float(lim[k]),
                             UNITS[kind], float(t[b - 1]), float(t[k]), b - a))  # fmt: skip
    return out


# --- kinematics (numpy only) --------------------------------------------------------------


def _derivatives(t: F64, q: F64) -> tuple[F64, F64]:
    """Segment speeds (N-1, J) rad/s and interior-frame accelerations (N-2, J) rad/s²."""
    dt = np.diff(t)[:, None]
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / ((dt[1:] + dt[:-1]) / 2.0) if len(v) > 1 else np.zeros((0, q.shape[1]))
    return v, a


def _kinematic(t: F64, q: F64, robot: RobotConfig, checks: Sequence[str]) -> list[Violation]:
    out: list[Violation] = []
    v, a = _derivatives(t, q)
    # Most windows are nowhere near a limit: one vectorised test each, then only a window that
    # fails one is described joint by joint.
    over = "limits" in checks and bool(
        np.any(q < robot.lower - _POS_TOL) or np.any(q > robot.upper + _POS_TOL)
    )
    over = over or ("speed" in checks and bool(np.any(np.abs(v) > robot.max_speed * (1 + _REL_TOL))))
    over = over or ("accel" in checks and bool(np.any(np.abs(a) > robot.max_accel * (1 + _REL_TOL))))
    if not over:
        return out
    frames = np.arange(len(t), dtype=np.int64)
    for i, j in enumerate(robot.joints):
        if "limits" in checks:
            lo, hi = q[:, i] < j.min - _POS_TOL, q[:, i] > j.max + _POS_TOL
            out += _episodes("limits", j.name, lo, q[:, i], j.min, t, frames)
            out += _episodes("limits", j.name, hi, q[:, i], j.max, t, frames)
        if "speed" in checks and len(v):
            mask = np.abs(v[:, i]) > j.max_speed * (1 + _REL_TOL)
            out += _episodes("speed", j.name, mask, np.abs(v[:, i]), j.max_speed, t[:-1], frames[:-1])
        if "accel" in checks and len(a):
            mask = np.abs(a[:, i]) > j.max_accel * (1 + _REL_TOL)
            out += _episodes("accel", j.name, mask, np.abs(a[:, i]), j.max_accel, t[1:-1], frames[1:-1])
    return out


# --- dynamics (MuJoCo) --------------------------------------------------------------------


@dataclass
class _Dynamics:
    """A robot's MJCF loaded for inverse dynamics and collision queries."""

    rm: RobotModel
    model: mujoco.MjModel
    data: mujoco.MjData
    #: (J,) gear friction loss of each config joint, N·m (against the motion).
    friction: F64 = field(default_factory=lambda: np.zeros(0))
    #: The model as the MJCF has it, for the collision queries: a link's distance to the support
    #: plane is taken as the MJCF's servos hold it (what the simulation and the retargeter see).
    plain: mujoco.MjModel | None = None
    _pairs: tuple[list[tuple[int, int]], list[str]] | None = None

    @classmethod
    def load(cls, robot: RobotConfig) -> _Dynamics:
        import mujoco

        from robodance.robot.model import load_model
        from robodance.robot.servos import apply_servo_physics

        # The robot-only MJCF: no floor, so only self-contacts (and the stand) count. Its config
        # joints carry the servos' datasheet physics, not the MJCF's generic values.
        rm = load_model(robot, scene=False)
        plain = copy.copy(rm.model)
        phys = apply_servo_physics(rm.model, rm)
        return cls(rm, rm.model, mujoco.MjData(rm.model), phys.friction, plain)

    def _collide(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        import mujoco

        m = self.plain if self.plain is not None else self.model
        return m, mujoco.MjData(m)

    def samples(self, t: F64, q: F64, rate: float) -> tuple[F64, F64, F64, F64]:
        """Samples of the trajectory as played: times (K,), q, v, a (K, J). Each segment between
        two frames is sampled at ``ceil(Δt·rate)`` equal steps from its first frame (at least the
        control rate), and the last frame ends the samples; q is linear between frames, v and a
        are the per-frame finite differences (below) interpolated to the same instants.

        A segment's samples depend only on its own duration and the frames around it, not on
        where the dance started: a window of frames checked alone (:class:`WindowChecker`) is
        sampled exactly as the whole dance is."""
        v_seg, a_int = _derivatives(t, q)
        # Per-frame speed: the mean of the two segments around the frame (one-sided at the ends);
        # per-frame acceleration: the second difference, held at the end frames.
        v_fr = np.zeros_like(q)
        if len(v_seg):
            v_fr = np.vstack([v_seg[:1], (v_seg[1:] + v_seg[:-1]) / 2.0, v_seg[-1:]])
        a_fr = np.vstack([a_int[:1], a_int, a_int[-1:]]) if len(a_int) else np.zeros_like(q)
        if len(t) < 2:
            return np.asarray(t, dtype=np.float64), q.copy(), v_fr, a_fr
        dt = np.diff(t)
        n = np.maximum(1, np.ceil(dt * rate - 1e-9)).astype(np.int64)
        seg = np.append(np.repeat(np.arange(len(dt)), n), len(dt) - 1)
        frac = np.append((np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n), 1.0)
        ts = t[seg] + frac * dt[seg]
        f = frac[:, None]

        def interp(x: F64) -> F64:
            return np.asarray(x[seg] + f * (x[seg + 1] - x[seg]))

        return np.asarray(ts, dtype=np.float64), interp(q), interp(v_fr), interp(a_fr)

    def torques(self, qs: F64, vs: F64, as_: F64) -> F64:
        """(K, J) joint torques, N·m, that realise (q, v, a): ``mj_inverse`` with contacts and
        friction loss off, plus each joint's gear friction against its motion."""
        import mujoco

        m, d, rm = self.model, self.data, self.rm
        saved = m.opt.disableflags
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
        out = np.empty_like(qs)
        try:
            mujoco.mj_resetData(m, d)
            for k in range(len(qs)):
                d.qpos[:] = rm.qpos(qs[k])
                d.qvel[rm.dof_adr] = vs[k]
                d.qacc[rm.dof_adr] = as_[k]
                mujoco.mj_inverse(m, d)
                out[k] = d.qfrc_inverse[rm.dof_adr]
        finally:
            m.opt.disableflags = saved
        if self.friction.size:
            out += self.friction * np.sign(np.where(np.abs(vs) > _MOVING, vs, 0.0))
        return out

    def collision_pairs(self) -> tuple[list[tuple[int, int]], list[str]]:
        """The self-collision pairs and their ``"a / b"`` names: the retargeter's own definition
        (:func:`robodance.robot.collision.collision_pairs`)."""
        if self._pairs is None:
            from robodance.robot.collision import collision_pairs, moving_pairs, pair_names

            # Pairs whose distance no config joint changes are the model's business, not the dance's.
            pairs = moving_pairs(self.model, collision_pairs(self.model), self.rm.dof_adr)
            self._pairs = (pairs, pair_names(self.model, pairs))
        return self._pairs

    def clearance(self, qs: F64) -> F64:
        """(K,) the smallest signed distance (m) of any counted pair at each pose, capped at 1 cm
        (``inf`` when the robot has no pairs)."""
        import mujoco

        from robodance.robot.collision import PairSet, pair_distances

        (m, d), rm = self._collide(), self.rm
        pairs, _ = self.collision_pairs()
        out = np.full(len(qs), np.inf)
        if not pairs:
            return out
        pair_set = PairSet(m, pairs)
        mujoco.mj_resetData(m, d)
        for k in range(len(qs)):
            d.qpos[:] = rm.qpos(qs[k])
            mujoco.mj_kinematics(m, d)
            near = pair_set.near(d, 0.01)
            out[k] = float(pair_distances(m, d, near, 0.01).min()) if near else 0.01
        return out

    def penetrations(self, qs: F64) -> dict[str, F64]:
        """Geom pair -> (K,) penetration depth in m (0 where apart or within the tolerance), for
        the pairs that penetrate more than :data:`COLLISION_TOLERANCE` somewhere."""
        import mujoco

        from robodance.robot.collision import PairSet, pair_distances

        (m, d), rm = self._collide(), self.rm
        pairs, names = self.collision_pairs()
        index = {p: i for i, p in enumerate(pairs)}
        pair_set = PairSet(m, pairs)
        mujoco.mj_resetData(m, d)
        depth = np.zeros((len(qs), len(pairs)))
        if pairs:
            for k in range(len(qs)):
                d.qpos[:] = rm.qpos(qs[k])
                mujoco.mj_kinematics(m, d)
                near = pair_set.near(d, 0.0)  # pairs whose bounding spheres overlap
                if near:
                    depth[k, [index[p] for p in near]] = -pair_distances(m, d, near, 0.0)
        hit = depth > COLLISION_TOLERANCE
        return {names[p]: np.where(hit[:, p], depth[:, p], 0.0) for p in np.flatnonzero(hit.any(axis=0))}


def _load_dynamics(robot: RobotConfig, wanted: Iterable[str]) -> tuple[_Dynamics | None, dict[str, str]]:
    """The model for the MuJoCo checks, or None and why each wanted check is skipped."""
    wanted = [c for c in wanted if c in ("torque", "collision")]
    if not wanted:
        return None, {}
    reason = ""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        reason = "mujoco is not installed: pip install 'robodance[sim]'"
    if not reason and robot.mjcf is None:
        reason = f"robot {robot.name!r} has no MJCF model"
    if reason:
        log.warning(
            "skipping the %s check%s: %s", " and ".join(wanted), "s" if len(wanted) > 1 else "", reason
        )
        return None, dict.fromkeys(wanted, reason)
    return _Dynamics.load(robot), {}


def _frame_of(ts: F64, t: F64) -> npt.NDArray[np.int64]:
    return np.clip(np.searchsorted(t, ts + 1e-9, side="right") - 1, 0, len(t) - 1).astype(np.int64)


def _dynamic(dyn: _Dynamics, t: F64, q: F64, robot: RobotConfig, checks: Sequence[str]) -> list[Violation]:
    ts, qs, vs, as_ = dyn.samples(t, q, robot.control_rate)
    frames = _frame_of(ts, t)
    out: list[Violation] = []
    if "torque" in checks:
        tau = dyn.torques(qs, vs, as_)
        for i, j in enumerate(robot.joints):
            mask = np.abs(tau[:, i]) > j.max_torque * (1 + _REL_TOL)
            out += _episodes("torque", j.name, mask, np.abs(tau[:, i]), j.max_torque, ts, frames)
    if "collision" in checks:
        for pair, depth in sorted(dyn.penetrations(qs).items()):
            out += _episodes("collision", pair, depth > 0, depth * 1000.0, 0.0, ts, frames)
    return out


# --- public API ---------------------------------------------------------------------------


#: Frames of the dance before a window that its check needs (the speed, acceleration and torque at
#: the join depend on them).
CONTEXT: Final[int] = 3


class WindowChecker:
    """The checks of :func:`check_feasibility`, a window of frames at a time, for a dance that is
    made (or timed) as it plays: the robot's MuJoCo model is loaded once.

    :meth:`check` takes the window's frames and the last :data:`CONTEXT` frames of the dance
    before it (already checked), and returns exactly the violations :func:`check_feasibility`
    finds on the whole dance at the window's frames and at the joins they change: the speed of
    the segment into the window, the acceleration of the frames before it, the torque and
    clearance of the segments around the join. ``check_feasibility`` is this check of the whole
    dance as one window.

    Args:
        robot: Limits and MJCF.
        checks: Which of :data:`CHECKS` to run.
    """

    def __init__(self, robot: RobotConfig, checks: Sequence[str] = CHECKS) -> None:
        self.robot = robot
        self.checks = _validate_checks(checks)
        self.dyn, self.skipped = _load_dynamics(robot, self.checks)

    @property
    def ran(self) -> tuple[str, ...]:
        """The checks that run (the wanted ones that are not skipped)."""
        return tuple(c for c in self.checks if c not in self.skipped)

    def check(self, t: F64, q: F64, before: tuple[F64, F64] | None = None, *,
              open_end: bool = False) -> list[Violation]:  # fmt: skip
        """Violations of the window ``q`` (N, J) at times ``t`` (N,), given the dance before it.

        Args:
            t: Times of the window's frames, s (increasing, after ``before``'s).
            q: Positions, rad.
            before: Times (C,) and positions (C, J) of the frames just before the window (its
                last :data:`CONTEXT` are used), or None: the window starts the dance.
            open_end: The dance goes on after the window: the torque of its last segment needs
                the next frame's acceleration, so it is not reported here (checking the next
                window, with this one as its context, reports it). False: the dance ends at the
                window's last frame (the checker holds the acceleration there, as for a file).

        Returns:
            The violations, each ``frame`` counted from the window's first frame (the frames of
            ``before`` are negative: a join's speed, acceleration and torque are reported at the
            context frame they start at).
        """
        c = 0
        if before is not None and len(before[0]):
            bt, bq = before
            c = min(CONTEXT, len(bt))
            t = np.concatenate([np.asarray(bt[-c:], dtype=np.float64), t])
            q = np.vstack([np.asarray(bq[-c:], dtype=np.float64), q])
        found = _kinematic(t, q, self.robot, self.checks)
        if self.dyn is not None and len(t) > 1:
            found += _dynamic(self.dyn, t, q, self.robot, self.checks)
        # The window changes the context's last two frames' accelerations, so the torques from
        # the frame before them on; a frame with fewer before it than CONTEXT starts the dance.
        first = c - 2 if c >= CONTEXT else 0
        edge = len(t) - 2
        out = []
        for v in found:
            if v.frame < first or (open_end and v.kind == "torque" and v.frame >= edge):
                continue
            out.append(replace(v, frame=v.frame - c))
        return out

    def load(self, t: F64, q: F64, last: int = 4) -> float:
        """The largest ``|torque| / max_torque`` over the last ``last`` samples of the trajectory
        (0 without the torque check)."""
        if self.dyn is None or "torque" not in self.checks or len(t) < 3:
            return 0.0
        _, qs, vs, as_ = self.dyn.samples(t, q, self.robot.control_rate)
        tau = self.dyn.torques(qs[-last:], vs[-last:], as_[-last:])
        return float(np.max(np.abs(tau) / self.robot.max_torque, initial=0.0))


def _validate_checks(checks: Sequence[str]) -> tuple[str, ...]:
    for c in checks:
        if c not in CHECKS:
            raise UsageError(f"unknown feasibility check {c!r}; valid: {', '.join(CHECKS)}")
    return tuple(c for c in CHECKS if c in checks)


def check_feasibility(
    chor: Choreography,
    robot: RobotConfig,
    *,
    checks: Sequence[str] = CHECKS,
    speed: float = 1.0,
) -> FeasibilityReport:
    """Check ``chor`` against ``robot``'s limits; see the module docstring for each check.

    Args:
        chor: The choreography; its joints must be exactly the robot's (any order).
        robot: Limits (rad, rad/s, rad/s², N·m), control rate (Hz) and MJCF.
        checks: Which of :data:`CHECKS` to run.
        speed: Tempo factor the dance will be played at (2.0: twice as fast).

    Raises:
        ChoreographyError: The joints do not match the robot's.
        ConfigError: The MJCF does not load or lacks a config joint.
    """
    wanted = _validate_checks(checks)
    if not speed > 0:
        raise UsageError(f"speed must be > 0, got {speed}")
    SPEED.check(speed, "speed")
    chor = chor.reorder(robot.joint_names)
    t = chor.frame_times / speed
    if dyn_checks := [c for c in wanted if c in ("torque", "collision")]:
        # The dynamic checks sample the dance at the control rate: times, q, v, a and torques,
        # (K, J) float64 each, and their temporaries; about 12 such arrays at the peak.
        played = float(t[-1] - t[0]) if len(t) else 0.0
        k = played * robot.control_rate + chor.num_frames
        check_memory(
            12.0 * k * (robot.num_joints + 1) * 8,
            f"speed {speed:g} ({played:.0f} s of play to check for {' and '.join(dyn_checks)}, "
            f"{k:.3g} samples at {robot.control_rate:g} Hz)",
        )
    checker = WindowChecker(robot, wanted)
    violations = checker.check(t, chor.positions)
    violations.sort(key=lambda v: (CHECKS.index(v.kind), v.time, v.where))
    return FeasibilityReport(
        robot=robot.name,
        frames=chor.num_frames,
        duration=float(t[-1] - t[0]) if len(t) else 0.0,
        checked=checker.ran,
        skipped=checker.skipped,
        violations=tuple(violations),
    )


def _retime_kinematic(dt: F64, q: F64, robot: RobotConfig, margin: float) -> tuple[F64, F64, F64]:
    """Stretch segment durations ``dt`` (N-1,) until speed and acceleration hold at ``margin`` of
    their limits. Returns the new durations and the per-segment factors for speed and for
    acceleration (products over the iterations)."""
    vmax = robot.max_speed * margin
    amax = robot.max_accel * margin
    dq = np.diff(q, axis=0)
    f_speed = np.ones_like(dt)
    f_accel = np.ones_like(dt)
    # Speed: a segment's speed only depends on its own duration, so one pass is exact.
    need = np.max(np.abs(dq) / vmax, axis=1, initial=0.0)
    f = np.maximum(1.0, need / dt)
    dt = dt * f
    f_speed *= f
    # Acceleration at frame k depends on the two segments around it; stretching both by s
    # divides it by s². Neighbours change too, so iterate; stretching never raises a speed.
    for _ in range(400):
        v = dq / dt[:, None]
        a = np.diff(v, axis=0) / ((dt[1:] + dt[:-1]) / 2.0)[:, None]
        ratio = np.max(np.abs(a) / amax, axis=1, initial=0.0)
        bad = ratio > 1.0
        if not np.any(bad):
            break
        s = np.ones_like(dt)
        s_k = np.sqrt(ratio[bad]) * 1.02
        idx = np.flatnonzero(bad)
        np.maximum.at(s, idx, s_k)
        np.maximum.at(s, idx + 1, s_k)
        dt = dt * s
        f_accel *= s
    else:
        # Did not settle: slow the whole dance uniformly, which divides every speed by s and
        # every acceleration by s², so this always holds.
        v = dq / dt[:, None]
        a = np.diff(v, axis=0) / ((dt[1:] + dt[:-1]) / 2.0)[:, None]
        s_all = math.sqrt(max(1.0, float(np.max(np.abs(a) / amax, initial=0.0)))) * 1.01
        dt = dt * s_all
        f_accel *= s_all
    return dt, f_speed, f_accel


def fix_choreography(chor: Choreography, robot: RobotConfig) -> tuple[Choreography, list[str]]:
    """Change ``chor`` until it passes :func:`check_feasibility`: its output always does.

    1. positions are clamped into the limits;
    2. where MuJoCo and the MJCF are available, poses that no timing can make feasible (a
       self-collision, or gravity and gear friction alone above the torque limit, at a frame or
       on the straight path to the next) are pulled toward ``home`` just as far as needed
       (bisection on the blend), and the frames around what is still left are pulled further;
    3. retiming stretches the segments (frame to frame) that are too fast for speed,
       acceleration or the torque budget, leaving the poses and their order unchanged (the
       result has explicit ``times``); a dynamic excess the local stretching does not remove
       slows the whole dance until it is gone (as it slows, the torque tends to the static one,
       which step 2 kept under the limit);
    4. the result, rounded as the file format writes it, is checked; what is still left (it
       has not happened on any robot or dance tried, `tests/robot/test_fix.py`) pulls the
       frames around it toward home and goes round again, ending at ``home`` at worst.

    Raises:
        ConfigError: ``home`` itself is not feasible (a collision, or gravity above the torque
            limit there): nothing can be pulled toward it.

    Returns:
        The fixed choreography (joints in robot order) and a human-readable list of the changes.
    """
    chor = chor.reorder(robot.joint_names)
    changes: list[str] = []
    q = chor.positions.copy()
    for i, j in enumerate(robot.joints):
        lo, hi = q[:, i] < j.min, q[:, i] > j.max
        n = int(np.count_nonzero(lo | hi))
        if n:
            worst = float(max(np.max(j.min - q[lo, i], initial=0.0), np.max(q[hi, i] - j.max, initial=0.0)))
            q[:, i] = np.clip(q[:, i], j.min, j.max)
            changes.append(f"clamped {j.name} into [{j.min:g}, {j.max:g}] rad at {n} frame{'s' * (n > 1)} "
                           f"(by up to {worst:.3f} rad)")  # fmt: skip
    t = chor.frame_times
    if len(t) < 2:
        return _with(chor, q, None, changes), changes
    dyn = _fix_dynamics(robot, changes)
    if dyn is not None:
        q = _repair_poses(dyn, q, robot, changes)
    # 4. what the file format's rounding or the samples between frames still let through
    for round_ in range(_FIX_ROUNDS + 1):
        final = list(changes)  # each retiming reports afresh
        fixed = _retime(chor, t, q, robot, final, dyn)
        report = check_feasibility(Choreography.from_json(fixed.to_json()), robot)
        if report.ok:
            return fixed, final
        if round_ == _FIX_ROUNDS:
            break
        q = _pull_around(fixed, report, q, robot)
        changes.append(f"pulled the frames around {len(report.violations)} remaining violations toward home")
    changes.append("could not fix the dance otherwise: every frame at home")
    final = list(changes)
    return _retime(chor, t, np.tile(robot.home, (len(t), 1)), robot, final, dyn), final


#: Rounds of step 4 of :func:`fix_choreography` before it ends at home.
_FIX_ROUNDS: Final[int] = 8
#: Gravity and gear friction may take this share of ``max_torque`` at rest (the rest is for motion).
_STATIC_SHARE: Final[float] = 0.9 * _FIX_MARGIN
#: rad: the straight path between two frames is checked at least this finely for collisions.
_PATH_STEP: Final[float] = 0.02


def _fix_dynamics(robot: RobotConfig, changes: list[str]) -> _Dynamics | None:
    try:
        dyn, skipped = _load_dynamics(robot, ("torque", "collision"))
    except Exception as e:  # the check itself will report a broken model
        log.debug("pose repair skipped: %s", e)
        return None
    if dyn is None:
        changes.append(f"torque and collisions not fixed ({skipped['torque']})")
    return dyn


def _static_ok(dyn: _Dynamics, qs: F64, robot: RobotConfig) -> Bool:
    """(K,) poses clear of self-collision whose gravity plus gear friction stays within
    :data:`_STATIC_SHARE` of each joint's ``max_torque``."""
    zero = np.zeros_like(qs)
    tau = np.abs(dyn.torques(qs, zero, zero)) + dyn.friction
    ok: Bool = np.all(tau <= _STATIC_SHARE * robot.max_torque, axis=1) & (dyn.clearance(qs) >= 0.0)
    return ok


def _path(q: F64) -> tuple[F64, npt.NDArray[np.int64]]:
    """Poses along the straight segments between frames, at most :data:`_PATH_STEP` apart, and
    the segment of each."""
    pts, seg = [], []
    for k in range(len(q) - 1):
        n = max(1, math.ceil(float(np.max(np.abs(q[k + 1] - q[k]))) / _PATH_STEP))
        s = np.arange(1, n)[:, None] / n
        pts.append(q[k] + s * (q[k + 1] - q[k]))
        seg.extend([k] * (n - 1))
    if not pts:
        return np.zeros((0, q.shape[1])), np.zeros(0, dtype=np.int64)
    return np.vstack(pts), np.asarray(seg, dtype=np.int64)


def _repair_poses(dyn: _Dynamics, q: F64, robot: RobotConfig, changes: list[str]) -> F64:
    """Step 2 of :func:`fix_choreography`: blend the poses no timing can fix toward ``home``."""
    from robodance.errors import ConfigError

    home = robot.home
    if not _static_ok(dyn, home[None, :], robot)[0]:
        raise ConfigError(
            f"{robot.path or robot.name}: the home pose is not feasible (a self-collision, or gravity above "
            f"{_STATIC_SHARE:.0%} of max_torque there), so --fix cannot pull a dance toward it; fix home"
        )
    q = q.copy()
    blend = np.ones(len(q))
    bad = np.flatnonzero(~_static_ok(dyn, q, robot))
    for k in bad:  # largest blend s in [0, 1] with home + s·(q − home) feasible, by bisection
        lo, hi = 0.0, 1.0
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            if _static_ok(dyn, (home + mid * (q[k] - home))[None, :], robot)[0]:
                lo = mid
            else:
                hi = mid
        blend[k] = lo
        q[k] = home + lo * (q[k] - home)
    # The path between two good frames can still pass through the body or a heavy pose.
    for _ in range(30):
        pts, seg = _path(q)
        if not len(pts):
            break
        off = np.unique(seg[~_static_ok(dyn, pts, robot)])
        if not off.size:
            break
        for k in np.unique(np.concatenate([off, off + 1])):
            blend[k] *= 0.5
            q[k] = home + 0.5 * (q[k] - home)
    n = int(np.count_nonzero(blend < 1.0))
    if n:
        changes.append(
            f"pulled {n} of {len(q)} frames toward home (a self-collision, or gravity above the torque "
            f"limit, at the frame or on its way; by up to {1.0 - float(blend.min()):.0%})"
        )
    return q


def _pull_around(rounded: Choreography, report: FeasibilityReport, q: F64, robot: RobotConfig) -> F64:
    """Step 4 of :func:`fix_choreography`: halve the frames around each violation toward home."""
    q = q.copy()
    t = rounded.frame_times
    for v in report.violations:
        a = int(np.clip(np.searchsorted(t, v.time, side="right") - 1, 0, len(t) - 1))
        b = int(np.clip(np.searchsorted(t, v.end, side="left") + 1, 0, len(t) - 1))
        q[a : b + 1] = robot.home + 0.5 * (q[a : b + 1] - robot.home)
    return q


def _retime(chor: Choreography, t: F64, q: F64, robot: RobotConfig, changes: list[str],
            dyn: _Dynamics | None) -> Choreography:  # fmt: skip
    """Step 3 of :func:`fix_choreography`: stretch segments until speed, acceleration and torque hold."""
    dt0 = np.diff(t)
    dt, f_speed, f_accel = _retime_kinematic(dt0.copy(), q, robot, _FIX_MARGIN)
    for name, f in (("speed", f_speed), ("acceleration", f_accel)):
        n = int(np.count_nonzero(f > 1.0 + 1e-9))
        if n:
            changes.append(
                f"slowed {n} of {len(dt)} segments for {name} (up to {float(f.max()):.2f}× longer)"
            )
    f_torque = _retime_torque(float(t[0]), dt, q, robot, changes, dyn)
    if f_torque is not None:
        dt = f_torque
    new_t = np.concatenate([[t[0]], t[0] + np.cumsum(dt)])
    if np.allclose(new_t, t, rtol=0, atol=1e-9):
        return _with(chor, q, chor.times, changes)  # not retimed: keep the timing as it was
    changes.append(f"duration {t[-1] - t[0]:.2f} s -> {new_t[-1] - new_t[0]:.2f} s")
    return _with(chor, q, new_t, changes)


def _retime_torque(t0: float, dt: F64, q: F64, robot: RobotConfig, changes: list[str],
                   dyn: _Dynamics | None) -> F64 | None:  # fmt: skip
    """Stretch the segments where the torque limit is exceeded by dynamics (not gravity alone).
    Returns the new durations, or None when nothing was done (no MuJoCo, no MJCF, no excess)."""
    if dyn is None:
        return None
    tmax = robot.max_torque * _FIX_MARGIN
    total = np.ones_like(dt)
    static_bad = 0
    for _ in range(30):
        t = np.concatenate([[t0], t0 + np.cumsum(dt)])
        ts, qs, vs, as_ = dyn.samples(t, q, robot.control_rate)
        tau = dyn.torques(qs, vs, as_)
        ratio = np.max(np.abs(tau) / tmax, axis=1)
        if not np.any(ratio > 1.0):
            break
        static = dyn.torques(qs, np.zeros_like(vs), np.zeros_like(as_))
        fixable = (ratio > 1.0) & (np.max(np.abs(static) / tmax, axis=1) < 1.0)
        static_bad = int(np.count_nonzero((ratio > 1.0) & ~fixable))
        if not np.any(fixable):
            break
        seg = np.clip(np.searchsorted(t, ts[fixable], side="right") - 1, 0, len(dt) - 1)
        s = np.ones_like(dt)
        np.maximum.at(s, seg, np.minimum(1.3, np.sqrt(ratio[fixable])) * 1.02)
        # Stretch the neighbours as well: a lone slow segment makes an acceleration spike.
        s = np.maximum(s, np.maximum(np.r_[s[1:], 1.0], np.r_[1.0, s[:-1]]))
        dt = dt * s
        total *= s
        dt, _, _ = _retime_kinematic(dt, q, robot, _FIX_MARGIN)
    else:
        # The local stretching did not settle: slow the whole dance (dynamic torque falls toward
        # the static one, which the pose repair kept under the limit).
        for _ in range(40):
            t = np.concatenate([[t0], t0 + np.cumsum(dt)])
            ts, qs, vs, as_ = dyn.samples(t, q, robot.control_rate)
            if not np.any(np.abs(dyn.torques(qs, vs, as_)) > tmax):
                break
            dt = dt * 1.25
            total *= 1.25
    n = int(np.count_nonzero(total > 1.0 + 1e-9))
    if n:
        changes.append(
            f"slowed {n} of {len(dt)} segments for torque (up to {float(total.max()):.2f}× longer)"
        )
    if static_bad:
        changes.append(f"torque still above the limit at {static_bad} samples where gravity alone exceeds it "
                       "(retiming cannot fix that; change the poses)")  # fmt: skip
    return dt if n else None


def _with(chor: Choreography, q: F64, times: F64 | None, changes: list[str]) -> Choreography:
    meta = dict(chor.metadata)
    if changes:
        meta["feasibility_fix"] = list(changes)
    return Choreography(chor.robot, chor.joints, q, chor.fps, times, dict(chor.source), meta)
