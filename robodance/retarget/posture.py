"""What the IK prefers where the image does not decide: a neutral posture, away from the limits.

A 2-D view leaves a 4-joint arm redundant in places (the humeral twist of a straight elbow) and
the depth prior is weak on purpose, so whatever else the IK minimises decides where the joints
go there. Two smooth costs, the same in the IK (:func:`prior_task`) and in the branch atlas
(:mod:`robodance.retarget.branches`), so that both rank poses alike:

* **posture**: ``posture_cost · (q − q_n)``, a weak pull toward the *neutral* posture ``q_n``:
  the config's home, pulled into the middle half of each joint's range
  (:func:`neutral_posture`), so that a home at a limit (marionette's elbows) is not a target;
* **limit avoidance**: ``limit_cost · L · p(q)/δ``, zero inside the range less a band ``δ``
  (``limit_band``, at most a quarter of the range) and growing linearly through the band to 1 at
  the hard limit (``p`` is how far the joint is inside the band, rad). ``L`` is the mean length
  of the robot's followed bones, so ``limit_cost`` reads as a bone-direction error (rad): a joint
  pressed against its limit costs as much as a bone ``limit_cost`` rad off the dancer's.
  Squared, it is a quadratic barrier with zero slope at the band's edge (Chiaverini,
  Siciliano & Egeland 1994 use a cost of this kind in the null space of a redundant arm; here it
  is one more least-squares row per joint, traded against the image like everything else).

Both are residuals: the IK's objective adds their squares to the bone task's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.robot.config import RobotConfig
from robodance.robot.model import RobotModel

if TYPE_CHECKING:
    import mujoco

__all__ = ["Prior", "neutral_posture", "prior_task"]


def neutral_posture(robot: RobotConfig) -> F64:
    """(J,) rad: each joint's home, clipped into the middle half of its range."""
    lo, hi = robot.lower, robot.upper
    quarter = 0.25 * (hi - lo)
    return np.asarray(np.clip(robot.home, lo + quarter, hi - quarter), dtype=np.float64)


@dataclass(frozen=True)
class Prior:
    """The posture and limit-avoidance residuals of a robot's config joints.

    Attributes:
        neutral: (J,) neutral posture, rad.
        posture_weight: (J,) weight of ``q − neutral`` (per rad).
        lower: (J,) lower limits, rad.
        upper: (J,) upper limits, rad.
        band: (J,) width of the limit band, rad (> 0).
        limit_weight: (J,) weight of ``p/band`` (the residual at the hard limit).
    """

    neutral: F64
    posture_weight: F64
    lower: F64
    upper: F64
    band: F64
    limit_weight: F64

    @classmethod
    def of(cls, robot: RobotConfig, *, posture_cost: float, limit_cost: float, limit_band: float,
           length: float, held: npt.NDArray[np.bool_] | None = None) -> Prior:  # fmt: skip
        """The prior of ``robot`` (``length``: mean followed bone length, m; see the module).

        ``held`` (J,) marks joints that follow no seen bone (an arm the camera never saw): their
        neutral posture is the config's home itself and they get no limit avoidance, so that
        they stay exactly where the config puts them.
        """
        span = robot.upper - robot.lower
        n = robot.num_joints
        neutral = neutral_posture(robot)
        limit_weight = np.full(n, float(limit_cost) * float(length))
        if held is not None:
            neutral = np.where(held, robot.home, neutral)
            limit_weight = np.where(held, 0.0, limit_weight)
        return cls(
            neutral=np.asarray(neutral, dtype=np.float64),
            posture_weight=np.full(n, float(posture_cost)),
            lower=robot.lower.astype(np.float64),
            upper=robot.upper.astype(np.float64),
            band=np.maximum(np.minimum(float(limit_band), 0.25 * span), 1e-6),
            limit_weight=np.asarray(limit_weight, dtype=np.float64),
        )

    def depth(self, q: F64) -> F64:
        """(..., J) how far each joint is inside its limit band, signed: > 0 near the lower limit,
        < 0 near the upper one, 0 in between (rad)."""
        q = np.asarray(q, dtype=np.float64)
        below = np.maximum(self.lower + self.band - q, 0.0)
        above = np.maximum(q - (self.upper - self.band), 0.0)
        return np.asarray(below - above, dtype=np.float64)

    def residuals(self, q: F64) -> F64:
        """(..., 2J) the weighted residuals: ``[posture (J), limit avoidance (J)]``."""
        q = np.asarray(q, dtype=np.float64)
        post = self.posture_weight * (q - self.neutral)
        lim = self.limit_weight * self.depth(q) / self.band
        return np.concatenate([post, lim], axis=-1)

    def cost(self, q: F64, joints: npt.NDArray[np.int64] | None = None) -> F64:
        """(...,) the sum of squared residuals, over ``joints`` (config indices) or all of them."""
        r = self.residuals(q)
        n = self.neutral.size
        if joints is not None:
            r = r[..., np.concatenate([joints, joints + n])]
        return np.asarray(np.sum(r * r, axis=-1), dtype=np.float64)

    def jacobian_diagonal(self, q: F64) -> F64:
        """(2J,) the derivatives of :meth:`residuals` by each joint (both parts are diagonal)."""
        q = np.asarray(q, dtype=np.float64)
        inside = (q < self.lower + self.band) | (q > self.upper - self.band)
        lim = np.where(inside, -self.limit_weight / self.band, 0.0)
        return np.concatenate([self.posture_weight, lim])


def prior_task(model: mujoco.MjModel, rm: RobotModel, prior: Prior) -> Any:
    """A mink task whose error is :meth:`Prior.residuals` on the config joints' dofs."""
    import mink

    class _PriorTask(mink.Task):
        """Posture and limit avoidance as one mink task (errors of dimension 2·nv, cost 1)."""

        def __init__(self) -> None:
            self.nv = model.nv
            super().__init__(cost=np.ones(2 * model.nv), gain=1.0, lm_damping=0.0)
            self.qpos_adr = rm.qpos_adr
            self.dof_adr = rm.dof_adr
            self.prior = prior
            self._rows = np.concatenate([rm.dof_adr, rm.dof_adr + model.nv])
            self._jac = np.zeros((2 * model.nv, model.nv))

        def compute_error(self, configuration: Any) -> F64:
            e = np.zeros(2 * self.nv)
            e[self._rows] = self.prior.residuals(configuration.q[self.qpos_adr])
            return e

        def compute_jacobian(self, configuration: Any) -> F64:
            jac = self._jac
            jac[self._rows, np.concatenate([self.dof_adr, self.dof_adr])] = self.prior.jacobian_diagonal(
                configuration.q[self.qpos_adr]
            )
            return jac.copy()

    return _PriorTask()
