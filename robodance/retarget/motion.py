"""The last stage of retargeting: a joint trajectory the robot's servos can actually perform.

:class:`ServoTracker` follows the IK's joint trajectory frame by frame with the second-order
tracker of :func:`~robodance.retarget.filters.motion_bounds` (speed and acceleration limits,
braking before each position limit, no overshoot of the target), and adds, at every frame,

* the servo's **torque budget** (:class:`~robodance.robot.torque.TorqueBudget`): the torque the
  checker will compute by inverse dynamics stays under ``torque_margin·max_torque``;
* **clearance**: every self-collision pair (:func:`~robodance.robot.collision.collision_pairs`,
  the checker's own definition) stays :data:`~robodance.robot.collision.IK_CLEARANCE` apart,
  now and along the path the robot would take if it braked now. Two kinds of bound, both linear
  in the frame's joint speeds, solved together as a small QP (daqp) for the speeds nearest to the
  tracker's wish:

  - *early braking*: each pair within :data:`DETECTION_DISTANCE` may close no faster than the
    speed from which it can still stop at the clearance, ``u ≤ stop_speed(d − d_min, A)`` with
    ``A = κ·Σ_j |∂d/∂q_j|·a_max,j`` (:data:`BRAKING_SHARE` ``κ`` of the deceleration the joints
    can give that pair): the braking rule of the position limits, in the pair's distance;
  - *the path, measured*: from the frame through the next one to where every joint would stop
    (:meth:`ServoTracker._path_bounds`). The distance between a capsule and a box is not smooth
    in the joint angles, and a linear prediction misses a hand swinging round the torso's
    corner; so the poses are measured and each one that comes too close adds its bound.

Why a stage of its own: the IK keeps 1 cm of clearance, but the acceleration limiter that used to
run after it left the IK's path when it caught up, unchecked: in 5 minutes of corpus that gave 50
collisions up to 53 mm deep on robodancer, 38 up to 69 mm on marionette, and the torque checks
failed on every robodancer take (``docs/retargeting.md``). Here every change to the trajectory is
made with all the constraints in place.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.retarget.filters import motion_bounds, stop_speed
from robodance.robot.collision import (
    IK_CLEARANCE,
    PairSet,
    collision_pairs,
    distance_jacobian,
    moving_pairs,
    pair_distances,
)
from robodance.robot.model import RobotModel
from robodance.robot.torque import TorqueBudget

__all__ = ["BRAKING_SHARE", "DETECTION_DISTANCE", "ServoTracker", "TrackerStats"]

log = logging.getLogger(__name__)


#: Pairs closer than this (m) get an early-braking bound (braking from 1.5 m/s at 10 m/s² takes
#: 11 cm; measured: 8 cm let a marionette hand reach the torso on the corpus).
DETECTION_DISTANCE: Final[float] = 0.15
#: Share of a pair's available deceleration that its early-braking bound may count on.
BRAKING_SHARE: Final[float] = 0.5
#: Share of the acceleration limits the measured braking path decelerates with.
_PATH_DECEL: Final[float] = 0.9
#: The path is measured every this many rad of the fastest joint (2.4 cm at a 0.3 m lever) ...
_PATH_STEP: Final[float] = 0.08
#: ... at most this many times per frame.
_PATH_MAX_SAMPLES: Final[int] = 8
#: Path distances are measured up to this far (m) beyond the clearance needed.
_PATH_SLACK: Final[float] = 0.02
#: The path up to the next frame keeps this fraction of the clearance ...
_END_FRACTION: Final[float] = 0.9
#: ... and the braking what-if beyond it this fraction.
_PATH_FRACTION: Final[float] = 0.5
#: Weights of the bounds when they cannot all hold (per m/s of an early-braking bound, per m of
#: a path bound): the next frame first, then braking.
_W_NEXT: Final[float] = 1e8
_W_PATH: Final[float] = 1e6
_W_BRAKE: Final[float] = 1e6
#: Weight of a torque bound when the bounds cannot all hold (per N·m).
_W_TORQUE: Final[float] = 1e6
#: Rounds of the coupled torque bounds per frame.
_TORQUE_ROUNDS: Final[int] = 3
#: QP rounds per frame while the measured path comes too close.
_SQP_ITERATIONS: Final[int] = 4


@dataclass
class TrackerStats:
    """What :meth:`ServoTracker.run` had to do (for logs and the bench).

    Attributes:
        frames: Frames made.
        torque_bound: Frames where the torque budget narrowed some joint's speeds.
        clearance_qp: Frames where the clearance bounds changed the speeds (a QP was solved).
        infeasible: QP rounds whose clearance bounds could not all hold within the speed
            interval; the weighted least-squares compromise was taken (next frame first).
    """

    frames: int = 0
    torque_bound: int = 0
    clearance_qp: int = 0
    infeasible: int = 0


class ServoTracker:
    """Follow a joint trajectory within the servos' speed, acceleration, torque and the robot's
    clearance, frame by frame.

    Args:
        rm: The robot model.
        fps: Frame rate of the trajectories it will run, Hz.
        speed_margin: Fraction of each joint's ``max_speed`` and ``max_accel`` to use.
        torque_margin: Fraction of each joint's ``max_torque`` to use (0 turns the budget off).
        limit_margin: Distance to keep from each position limit, rad.
        collision: Keep the clearance.
        clearance: Distance to keep between collision pairs, m.
    """

    def __init__(self, rm: RobotModel, fps: float, *, speed_margin: float, torque_margin: float,
                 limit_margin: float, collision: bool, clearance: float = IK_CLEARANCE) -> None:  # fmt: skip
        import mujoco

        cfg = rm.config
        self.rm = rm
        self.dt = 1.0 / fps
        self.vmax = speed_margin * cfg.max_speed
        self.amax = speed_margin * cfg.max_accel
        span = cfg.upper - cfg.lower
        margin = np.minimum(limit_margin, 0.25 * span)
        self.lower = cfg.lower + margin
        self.upper = cfg.upper - margin
        self.budget = TorqueBudget(rm, torque_margin) if torque_margin > 0 else None
        self.clearance = clearance
        self.pairs: list[tuple[int, int]] = []
        if collision:
            self.pairs = moving_pairs(rm.model, collision_pairs(rm.model), rm.dof_adr)
        self.pair_set = PairSet(rm.model, self.pairs)
        self.data = mujoco.MjData(rm.model)

    def run(self, target: F64) -> tuple[F64, TrackerStats]:
        """Follow ``target`` (T, J) rad; returns the (T, J) trajectory and what was done.

        The first frame is the target's, clipped into the position limits (less the margin);
        the speed before it is 0.
        """
        target = np.asarray(target, dtype=np.float64)
        stats = TrackerStats(frames=len(target))
        out = np.empty_like(target)
        if len(target) == 0:
            return out, stats
        out[0] = np.clip(target[0], self.lower, self.upper)
        v = np.zeros(target.shape[1])
        a = np.zeros(target.shape[1])
        for t in range(1, len(target)):
            out[t], v, a = self.step(out[t - 1], v, a, target[t], target[t - 1], stats,
                                     last=t == len(target) - 1)  # fmt: skip
        return out, stats

    def step(self, cur: F64, v: F64, a: F64, target: F64, target_prev: F64, stats: TrackerStats, *,
             last: bool = False) -> tuple[F64, F64, F64]:  # fmt: skip
        """One frame of :meth:`run`: from ``cur`` (J,) rad moving at ``v`` rad/s after an
        acceleration ``a`` rad/s², toward ``target`` (the target at the last frame was
        ``target_prev``). Returns the next frame's ``(q, v, a)``; ``last`` adds the end-of-dance
        torque bound. A streaming caller (``robodance live``) carries the state from call to call."""
        dt = self.dt
        want, lo, hi = motion_bounds(cur, v, target, target_prev, dt, self.vmax, self.amax,
                                     self.lower, self.upper)  # fmt: skip
        if self.budget is not None:
            lo, hi, narrowed = self._with_torque(cur, v, a, lo, hi, last=last)
            stats.torque_bound += narrowed
        v_new = np.clip(want, lo, hi)
        # The torque with every joint's new acceleration (the coupling the per-joint budget leaves
        # out) and the clearance, solved together: each round adds the torque bounds of the joints
        # the last solution took over their budget.
        rows: list[tuple[F64, float]] = []
        for k in range(_TORQUE_ROUNDS + 1):
            new = self._torque_rows(cur, v, v_new) if self.budget is not None else []
            if k > 0 and not new:
                break
            rows += new
            if self.pairs:
                v_new = self._clear(cur, np.clip(want, lo, hi), want, lo, hi, stats, rows)
            elif rows:
                v_new = self._solve(want, lo, hi, [g for g, _ in rows],
                                    list(_feasible(np.array([g for g, _ in rows]),
                                                   np.array([h for _, h in rows]), lo, hi)),
                                    [_W_TORQUE] * len(rows), stats)  # fmt: skip
            stats.torque_bound += bool(new)
        return cur + v_new * dt, v_new, (v_new - v) / dt

    def _torque_rows(self, cur: F64, v: F64, v_new: F64) -> list[tuple[F64, float]]:
        """Bounds ``g·v' ≤ h`` for the joints that leaving ``cur`` at ``v_new`` (arriving at
        ``v``) takes over their torque budget, all joints accelerating together
        (:meth:`~robodance.robot.torque.TorqueBudget.coupled`): joint ``j``'s torque is linear in
        all the speeds, ``s_j·(τ_j + K_j·(v' − v_new)) ≤ available_j``. The per-joint intervals
        of :meth:`_with_torque` leave out the coupling through the other joints' new
        accelerations (the WX250s shoulder, its elbow and waist starting at once)."""
        assert self.budget is not None
        avail = self.budget.available
        tau, jac = self.budget.coupled(cur, v, v_new, self.dt)
        out = []
        for j in np.flatnonzero(np.abs(tau) > avail * (1.0 + 1e-6)):
            sgn = float(np.sign(tau[j]))
            out.append((sgn * jac[j], float(avail[j] - sgn * tau[j] + sgn * jac[j] @ v_new)))
        return out

    def _with_torque(self, cur: F64, v: F64, a: F64, lo: F64, hi: F64, *,
                     last: bool = False) -> tuple[F64, F64, bool]:  # fmt: skip
        assert self.budget is not None
        t_lo, t_hi = self.budget.interval(cur, v, a, self.dt)
        if last:  # the checker holds the last acceleration at the final frame: bound that torque too
            e_lo, e_hi = self.budget.end_interval(cur, v, self.dt)
            t_lo, t_hi = np.maximum(t_lo, e_lo), np.minimum(t_hi, e_hi)
            mid = 0.5 * (t_lo + t_hi)  # where both cannot hold, the speed between them
            t_lo, t_hi = np.where(t_lo > t_hi, mid, t_lo), np.where(t_lo > t_hi, mid, t_hi)
        new_lo, new_hi = np.maximum(lo, t_lo), np.minimum(hi, t_hi)
        # Where the budget and the kinematic interval do not meet (gravity alone over the budget,
        # or a sudden change of pose), take the kinematic speed nearest to the budget.
        empty = new_lo > new_hi
        if np.any(empty):
            point = np.clip(np.where(t_hi < lo, lo, hi), lo, hi)
            new_lo = np.where(empty, point, new_lo)
            new_hi = np.where(empty, point, new_hi)
        narrowed = bool(np.any(new_lo > lo + 1e-12) or np.any(new_hi < hi - 1e-12))
        return new_lo, new_hi, narrowed

    def _near(self, q: F64, distmax: float) -> list[tuple[int, int]]:
        """The pairs whose bounding spheres at pose ``q`` are within ``distmax`` (m)."""
        import mujoco

        m, d = self.rm.model, self.data
        d.qpos[:] = self.rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        return self.pair_set.near(d, distmax)

    def _distances(self, pairs: list[tuple[int, int]], distmax: float) -> tuple[F64, F64]:
        """Distances (P,) m, capped at ``distmax``, and nearest points (P, 6) of ``pairs`` at the
        pose :meth:`_near` loaded last."""
        fromto = np.zeros((len(pairs), 6))
        return pair_distances(self.rm.model, self.data, pairs, distmax, fromto), fromto

    def _jacobian(
        self, pairs: list[tuple[int, int]], dist: F64, fromto: F64, idx: npt.NDArray[np.int64]
    ) -> F64:
        """(len(idx), J) distance Jacobians, m/rad, of ``pairs[idx]`` at the pose last measured."""
        import mujoco

        mujoco.mj_comPos(self.rm.model, self.data)
        return distance_jacobian(self.rm.model, self.data, [pairs[i] for i in idx], dist[idx], fromto[idx],
                                 self.rm.dof_adr)  # fmt: skip

    def _clear(self, cur: F64, v_new: F64, want: F64, lo: F64, hi: F64, stats: TrackerStats,
               torque_rows: list[tuple[F64, float]] | None = None) -> F64:  # fmt: skip
        """The speeds nearest to ``want`` within ``[lo, hi]`` that keep the clearance, now and
        while braking; ``v_new`` when it already does.

        Two kinds of bound, all linear in the frame's speeds ``v'``, solved as one small QP:

        * early braking, from the distances and their Jacobians at ``cur``: each pair within
          :data:`DETECTION_DISTANCE` may close no faster than it can stop at the clearance;
        * the path, measured: from ``cur`` through the next frame ``cur + v·Δt`` to where every
          joint would stop, each braking at :data:`_PATH_DECEL` of its own limit (joint ``j``
          stops ``T_j = |v_j| / a_j`` after the next frame), sampled every :data:`_PATH_STEP` rad.
          Each sample closer than the clearance (up to the next frame) or half of it (the braking
          what-if) adds ``d + Σ_j ∂d/∂q_j·λ_j·(v'_j − v_j) ≥ need`` (``λ_j = Δt + min(s, T_j)``
          at ``s`` into the braking: how far the sample moves per unit of the joint's speed). A
          slow joint (a wrist with a low acceleration limit) no longer stretches the what-if of
          the others: braking together, every joint ran on for the slowest one's time, and a
          shoulder next to the floor chattered between full acceleration and full braking. Measured because the distance between a capsule and a box is not smooth in the
          joint angles, and prediction misses a hand swinging around a corner; up to
          :data:`_SQP_ITERATIONS` rounds.

        The torque bounds of :meth:`_torque_rows` (``torque_rows``) are part of the QP.
        """
        dt = self.dt
        g_rows: list[F64] = [g for g, _ in torque_rows or []]
        h_rows: list[float] = [h for _, h in torque_rows or []]
        w_rows: list[float] = [_W_TORQUE] * len(g_rows)
        v = v_new
        changed = False
        if g_rows:
            h_rows = list(_feasible(np.array(g_rows), np.array(h_rows), lo, hi))
            v = self._solve(want, lo, hi, g_rows, h_rows, w_rows, stats)
            changed = True
        pairs = self._near(cur, DETECTION_DISTANCE)
        if pairs:
            dist, fromto = self._distances(pairs, DETECTION_DISTANCE)
            seen = np.flatnonzero(dist < DETECTION_DISTANCE)
            if seen.size:
                rows = self._jacobian(pairs, dist, fromto, seen)
                room = dist[seen] - self.clearance
                decel = BRAKING_SHARE * (np.abs(rows) @ self.amax)
                allowed = np.where(
                    room > 0,
                    stop_speed(np.maximum(room, 0.0), np.maximum(decel, 1e-6), dt),
                    0.5 * room / dt,  # inside the clearance: part at half the deficit per frame
                )
                g_rows += list(-rows)
                h_rows += list(_feasible(-rows, allowed, lo, hi))
                w_rows += [_W_BRAKE] * len(seen)
                if np.any(-(rows @ v) > allowed + 1e-12):
                    v = self._solve(want, lo, hi, g_rows, h_rows, w_rows, stats)
                    changed = True
        for _ in range(_SQP_ITERATIONS):
            new = self._path_bounds(cur, v)
            if not new:
                break
            g_rows += [g for g, _, _ in new]
            h_rows += list(
                _feasible(np.array([g for g, _, _ in new]), np.array([h for _, h, _ in new]), lo, hi)
            )
            w_rows += [w for _, _, w in new]
            v = self._solve(want, lo, hi, g_rows, h_rows, w_rows, stats)
            changed = True
        stats.clearance_qp += changed
        return v

    @staticmethod
    def _solve(want: F64, lo: F64, hi: F64, g: list[F64], h: list[float], w: list[float],
               stats: TrackerStats) -> F64:  # fmt: skip
        """The speeds nearest to ``want`` within the box and every bound; when the bounds cannot
        all hold, the least-squares compromise weighted by ``w`` (:func:`_nearest_soft`)."""
        g_arr, h_arr = np.array(g), np.array(h)
        sol = _nearest(want, lo, hi, g_arr, h_arr)
        if sol is None:
            stats.infeasible += 1
            sol = _nearest_soft(want, lo, hi, g_arr, h_arr, np.array(w))
        return sol

    def _path_bounds(self, cur: F64, v: F64) -> list[tuple[F64, float, float]]:
        """The bounds ``(g, h, weight)``, ``g·v' ≤ h``, of the samples of the path from ``cur`` at
        speeds ``v`` that come too close (see :meth:`_clear`)."""
        dt = self.dt
        decel = _PATH_DECEL * self.amax
        stop = np.abs(v) / decel  # (J,) each joint's own braking time
        total = dt + float(stop.max(initial=0.0))
        span = float(np.max(np.abs(v) * (dt + 0.5 * stop), initial=0.0))  # the farthest joint's travel
        n = int(min(max(math.ceil(span / _PATH_STEP), 1), _PATH_MAX_SAMPLES))
        taus = np.union1d(total * np.arange(1, n + 1) / n, [dt])
        out: list[tuple[F64, float, float]] = []
        for tau in taus:
            ahead = tau > dt + 1e-12
            need = self.clearance * (_PATH_FRACTION if ahead else _END_FRACTION)
            weight = _W_PATH if ahead else _W_NEXT
            # Up to the next frame at v, then each joint braking at its own limit until it stops;
            # lever: how far joint j's place at tau moves per unit of its speed v'_j.
            s = np.minimum(max(tau - dt, 0.0), stop)
            lever = min(tau, dt) + s
            q = cur + v * lever - 0.5 * np.sign(v) * decel * s * s
            pairs = self._near(q, need)
            if not pairs:
                continue
            dist, fromto = self._distances(pairs, need + _PATH_SLACK)
            low = np.flatnonzero(dist < need)
            if low.size:
                rows = self._jacobian(pairs, dist, fromto, low)
                out += [(-r * lever, float(dist[i] - need + (r * lever) @ v), weight)
                        for r, i in zip(rows, low, strict=True)]  # fmt: skip
        return out


def _feasible(g: F64, h: F64, lo: F64, hi: F64) -> F64:
    """``h`` raised where a single bound ``g·v ≤ h`` could not hold anywhere in the box."""
    least = np.minimum(g * lo, g * hi).sum(axis=1)  # smallest g·v in the box
    return np.asarray(np.maximum(h, least + 1e-9), dtype=np.float64)


def _nearest_soft(want: F64, lo: F64, hi: F64, g: F64, h: F64, w: F64) -> F64:
    """argmin ‖v − want‖² + Σ_k w_k·s_k² s.t. lo ≤ v ≤ hi, g·v ≤ h + s, s ≥ 0: always solvable."""
    import qpsolvers

    n, k = want.size, h.size
    p = np.diag(np.concatenate([np.ones(n), w]))
    c = np.concatenate([-want, np.zeros(k)])
    big_g = np.hstack([g, -np.eye(k)])
    lb = np.concatenate([lo, np.zeros(k)])
    ub = np.concatenate([hi, np.full(k, np.inf)])
    x = qpsolvers.solve_qp(p, c, big_g, h, lb=lb, ub=ub, solver="daqp")
    if x is None:  # numerically stuck: the box projection of the wish
        return np.clip(want, lo, hi)
    return np.clip(np.asarray(x[:n], dtype=np.float64), lo, hi)


def _nearest(want: F64, lo: F64, hi: F64, g: F64, h: F64) -> F64 | None:
    """argmin ‖v − want‖² s.t. lo ≤ v ≤ hi, g·v ≤ h; None when infeasible."""
    import qpsolvers

    n = want.size
    x = qpsolvers.solve_qp(np.eye(n), -want, g, h, lb=lo, ub=hi, solver="daqp")
    return None if x is None else np.clip(np.asarray(x, dtype=np.float64), lo, hi)
