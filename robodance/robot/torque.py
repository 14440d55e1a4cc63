"""The servo's torque budget as a bound on the next segment's joint speed.

The feasibility checker computes each joint's torque with MuJoCo inverse dynamics of the played
trajectory (``mj_inverse``, contacts off): ``τ = M(q)·a + b·v + c(q, v) + g(q) + friction``, where
the joint damping ``b`` is the servo's back-EMF from its datasheet (:mod:`robodance.robot.servos`:
damping = stall torque / no-load speed), as are the armature in ``M`` and the friction loss. At the config's top speed the damping alone takes most of the
stall torque (robodancer: 0.235 N·m·s/rad · 4.75 rad/s = 1.12 of 1.4 N·m), so speed, acceleration
and gravity share what is left, and the separate speed and acceleration limits are not enough.

At frame ``k`` the checker uses ``v = (v_in + v_out)/2`` and ``a = (v_out − v_in)/Δt``, with ``v_in``
the incoming and ``v_out`` the outgoing segment speed. Holding the other joints' acceleration at
its last value, joint ``j``'s torque is affine in its own ``v_out``:

    τ_j(v_out) = τ_j(v_in, a_prev) − M_jj·a_prev,j + (M_jj/Δt + b_j/2)·(v_out − v_in)

so ``|τ_j| ≤ margin·τ_max,j − f_j`` (``f_j``: the joint's friction loss, taken at its worst) is an
interval of ``v_out`` (:meth:`TorqueBudget.interval`). One Newton step with the checker's own torque at each end
(:meth:`TorqueBudget._refine`) takes in the Coriolis change. The coupling through the other
joints' *new* accelerations (:meth:`TorqueBudget.coupled`: the full mass matrix) is a set of
linear bounds on all the speeds at once, which the servo tracker adds to its QP where the speeds
it chose would take a joint over its budget; the retargeter verifies its output with the checker
itself.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np

from robodance._types import F64
from robodance.robot.model import RobotModel

if TYPE_CHECKING:
    import mujoco

__all__ = ["TorqueBudget"]


class TorqueBudget:
    """Per-joint bounds on the next segment speed that keep the servo torque within its limit.

    Args:
        rm: The robot model (a copy with contacts and friction loss disabled is used).
        margin: Fraction of each joint's ``max_torque`` to use.
    """

    def __init__(self, rm: RobotModel, margin: float) -> None:
        import mujoco

        from robodance.robot.servos import apply_servo_physics

        m: mujoco.MjModel = copy.copy(rm.model)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
        # The servos' datasheet physics (damping, armature, friction), as the checker uses them.
        phys = apply_servo_physics(m, rm)
        self.model = m
        self.data = mujoco.MjData(m)
        self.rm = rm
        self.friction = phys.friction
        self.damping = phys.damping
        #: (J,) torque available to inertia, damping, gravity and Coriolis, N·m (≥ 5 % of the limit).
        self.available = np.maximum(
            margin * rm.config.max_torque - self.friction, 0.05 * rm.config.max_torque
        )
        self._full_m = np.zeros((m.nv, m.nv))

    def torque(self, q: F64, v: F64, a: F64) -> F64:
        """(J,) joint torques, N·m, without friction loss, at (q, v, a) (J,) each."""
        import mujoco

        m, d, rm = self.model, self.data, self.rm
        d.qpos[:] = rm.qpos(q)
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        d.qvel[rm.dof_adr] = v
        d.qacc[rm.dof_adr] = a
        mujoco.mj_inverse(m, d)
        return np.asarray(d.qfrc_inverse[rm.dof_adr], dtype=np.float64).copy()

    def coupled(self, q: F64, v_in: F64, v_out: F64, dt: float) -> tuple[F64, F64]:
        """The torque at frame ``q`` (J,) when every joint leaves it at ``v_out`` (J,) rad/s
        after arriving at ``v_in``, as the checker computes it (mean speed, acceleration
        ``(v_out − v_in)/Δt``; without friction loss), and its (J, J) Jacobian in ``v_out``,
        ``M/Δt + B/2`` with the full mass matrix ``M``: what :meth:`interval` leaves out, the
        joints' coupling (a shoulder's torque when the elbow and waist start at once)."""
        import mujoco

        tau = self.torque(q, 0.5 * (v_in + v_out), (v_out - v_in) / dt)
        mujoco.mj_fullM(self.model, self.data, self._full_m)
        dof = self.rm.dof_adr
        jac = self._full_m[np.ix_(dof, dof)] / dt + np.diag(0.5 * self.damping)
        return tau, jac

    def interval(self, q: F64, v_in: F64, a_prev: F64, dt: float) -> tuple[F64, F64]:
        """``(lo, hi)`` (J,) rad/s: outgoing segment speeds at frame ``q`` within the budget.

        Args:
            q: (J,) the frame's joint angles, rad.
            v_in: (J,) the incoming segment speed, rad/s.
            a_prev: (J,) the last frame's acceleration, rad/s² (the other joints' coupling).
            dt: Frame period, s.
        """
        import mujoco

        tau = self.torque(q, v_in, a_prev)
        mujoco.mj_fullM(self.model, self.data, self._full_m)
        m_jj = np.diag(self._full_m)[self.rm.dof_adr]
        base = tau - m_jj * a_prev
        gain = m_jj / dt + 0.5 * self.damping
        lo = v_in + (-self.available - base) / gain
        hi = v_in + (self.available - base) / gain
        return self._refine(q, v_in, a_prev, dt, lo, -self.available, gain), self._refine(
            q, v_in, a_prev, dt, hi, self.available, gain
        )

    def _refine(self, q: F64, v_in: F64, a_prev: F64, dt: float, edge: F64, target: F64, gain: F64) -> F64:
        """One Newton step on each joint's edge, with the checker's own torque there (its
        Coriolis and centrifugal terms at the segment's mean speed, which the affine model leaves
        out; they matter for heavy, fast arms)."""
        import mujoco

        m, d, rm = self.model, self.data, self.rm
        out = edge.copy()
        d.qpos[:] = rm.qpos(q)  # the pose is the same for every edge: set once
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        dof = rm.dof_adr
        for j in range(edge.size):
            if not np.isfinite(edge[j]):
                continue
            v = v_in.copy()
            v[j] = 0.5 * (v_in[j] + edge[j])
            a = a_prev.copy()
            a[j] = (edge[j] - v_in[j]) / dt
            d.qvel[dof] = v
            d.qacc[dof] = a
            mujoco.mj_inverse(m, d)
            out[j] = edge[j] - (float(d.qfrc_inverse[dof[j]]) - target[j]) / gain[j]
        return out

    def end_interval(self, q: F64, v_in: F64, dt: float) -> tuple[F64, F64]:
        """``(lo, hi)`` (J,) rad/s: speeds of a trajectory's *last* segment, from frame ``q``, that
        keep the torque of the last frame within the budget.

        The checker has no outgoing segment there: it takes the last segment's speed ``v_out``
        and holds the last acceleration ``(v_out − v_in)/Δt``, so that frame's torque is
        ``τ(q, v_in, 0) + (M_jj/Δt + b_j)·(v_out − v_in)`` (the pose moves by ``v_out·Δt``; the
        margin covers that, as it covers the coupling).
        """
        import mujoco

        tau = self.torque(q, v_in, np.zeros_like(v_in))
        mujoco.mj_fullM(self.model, self.data, self._full_m)
        m_jj = np.diag(self._full_m)[self.rm.dof_adr]
        gain = m_jj / dt + self.damping
        return v_in + (-self.available - tau) / gain, v_in + (self.available - tau) / gain
