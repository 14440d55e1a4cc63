"""Inverse kinematics that follows bone directions, on the robot's own MuJoCo kinematics.

For every retargeted bone (parent keypoint -> child keypoint) the robot's child site is pulled to

    t* = s_parent(q) + L · u

where ``s_parent(q)`` is the robot's *live* parent site (recomputed every iteration: on robots
whose shoulder moves with the pitch joint a fixed shoulder would be wrong), ``L`` the robot's own
bone length and ``u`` the dancer's unit bone direction. This is per-bone, GMR-style non-uniform
scaling: the directions are the dancer's, the lengths the robot's. Each frame solves

    min_Δq  Σ_k ‖W_k ((J_c,k − J_p,k) Δq − (t*_k − s_child,k(q)))‖² + λ_p ‖q + Δq − q_home‖² + λ_d ‖Δq‖²
    s.t.    q_min ≤ q + Δq ≤ q_max,  |Δq| ≤ v_max·h,  d(arm geoms, body geoms) ≥ d_min

with ``W_k = w_k · diag(w_depth, 1, 1)``: the image-plane components are data, depth only a weak
prior. The error is the bone *vector* (child minus live parent), so its Jacobian is the relative
``J_child − J_parent``: a bone is turned without asking its parent to move for it. :class:`BoneIK` does this with mink (a QP: limits are constraints, so a saturated joint
keeps the direction of motion); :func:`dls_solve` is a small numpy damped-least-squares oracle
used by the tests (Buss, "Introduction to inverse kinematics with Jacobian transpose,
pseudoinverse and damped least squares methods", 2004).
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.retarget.lifting import Bone
from robodance.retarget.posture import Prior, prior_task
from robodance.robot.collision import (
    COLLISION_TOLERANCE,
    IK_CLEARANCE,
    SUPPORT_CLEARANCE,
    PairSet,
    collision_pairs,
    distance_jacobian,
    moving_pairs,
    pair_distances,
    pair_names,
    support_geoms,
)
from robodance.robot.model import RobotModel

if TYPE_CHECKING:
    import mujoco

# collision_pairs is re-exported from robodance.robot.collision (its old home was here).
__all__ = ["BoneIK", "RobotBone", "collision_pairs", "dls_solve", "robot_bones"]

log = logging.getLogger(__name__)


#: Time (s) the first frame may take to move from home to the dancer's first pose.
FIRST_FRAME_TIME = 1.0
#: Longest IK step (s): at 5 rad/s a 0.25 m arm then moves ≤ 2 cm per step, under the 5 cm
#: look-ahead of the collision limit.
_MAX_STEP = 1.0 / 60.0
#: Fraction of the remaining clearance a step may close (mink's default gain).
_COLLISION_GAIN = 0.85
#: Pairs closer than this (m) are constrained in a step.
_DETECTION_DISTANCE = 0.05


@dataclass(frozen=True)
class RobotBone:
    """The robot side of a retargeted bone.

    Attributes:
        index: Index of the bone in the lifted directions (B axis).
        name: Bone name.
        parent_site: MJCF site id of the parent keypoint.
        child_site: MJCF site id of the child keypoint.
        length: Robot bone length at the home pose, m.
        weight: Task weight.
    """

    index: int
    name: str
    parent_site: int
    child_site: int
    length: float
    weight: float


def _site_moves(m: mujoco.MjModel, d: mujoco.MjData, site: int, dofs: npt.NDArray[np.int64]) -> bool:
    import mujoco

    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, site)
    return bool(np.abs(jac[:, dofs]).max(initial=0.0) > 1e-9)


def robot_bones(rm: RobotModel, bones: tuple[Bone, ...], weights: dict[str, float]) -> list[RobotBone]:
    """The bones this robot can follow: both keypoints mapped to sites, and the child site moved by
    at least one config joint (a head fixed to the torso has no head bone)."""
    import mujoco

    m = rm.model
    d = mujoco.MjData(m)
    d.qpos[:] = rm.qpos(rm.config.home)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    out = []
    for k, b in enumerate(bones):
        if b.parent not in rm.sites or b.child not in rm.sites:
            continue
        ps, cs = rm.sites[b.parent], rm.sites[b.child]
        if not _site_moves(m, d, cs, rm.dof_adr):
            log.debug(
                "robot %s: site of %s does not move; bone %s not followed", rm.config.name, b.child, b.name
            )
            continue
        vec = d.site_xpos[cs] - d.site_xpos[ps]
        length = float(np.linalg.norm(vec))
        if length < 1e-6:
            continue
        out.append(RobotBone(k, b.name, ps, cs, length, weights.get(b.group, 1.0)))
    return out


def _bone_task_class() -> type:
    """:class:`BoneVectorTask`, defined lazily so that importing this module needs no mink."""
    import mink
    import mujoco

    class BoneVectorTask(mink.Task):
        """All bones in one mink task: error ``(s_child(q) − s_parent(q)) − L·u`` per bone.

        The target moves with the live parent site, and the Jacobian is the *relative* one
        ``J_child − J_parent``, so each row asks a bone to point along the dancer's bone without
        asking its parent to move for it. Rows are weighted by ``weight · (w_depth, 1, 1)``; the
        rows of bones without evidence are weighted 0 (the posture task holds them).
        """

        def __init__(self, model: mujoco.MjModel, bones: list[RobotBone], depth_weight: float) -> None:
            self.bones = bones
            self.base_cost = np.concatenate([b.weight * np.array([depth_weight, 1.0, 1.0]) for b in bones])
            super().__init__(cost=self.base_cost.copy(), gain=1.0, lm_damping=0.0)
            self.parent = np.array([b.parent_site for b in bones], dtype=np.int64)
            self.child = np.array([b.child_site for b in bones], dtype=np.int64)
            self.length = np.array([b.length for b in bones])[:, None]
            self.direction = np.zeros((len(bones), 3))
            self._jac = np.zeros((3, model.nv))
            self._out = np.zeros((3 * len(bones), model.nv))

        def set_directions(self, directions: F64, active: npt.NDArray[np.bool_]) -> None:
            """(B_all, 3) unit directions of all lifted bones and (B_all,) evidence flags."""
            idx = [b.index for b in self.bones]
            self.direction[:] = directions[idx]
            self.cost = self.base_cost * np.repeat(active[idx].astype(np.float64), 3)

        def compute_error(self, configuration: Any) -> F64:
            x = configuration.data.site_xpos
            return np.asarray((x[self.child] - x[self.parent] - self.length * self.direction).ravel())

        def compute_jacobian(self, configuration: Any) -> F64:
            m, d, jac, out = configuration.model, configuration.data, self._jac, self._out
            for k, (p, c) in enumerate(zip(self.parent, self.child, strict=True)):
                mujoco.mj_jacSite(m, d, jac, None, int(c))
                out[3 * k : 3 * k + 3] = jac
                mujoco.mj_jacSite(m, d, jac, None, int(p))
                out[3 * k : 3 * k + 3] -= jac
            return out.copy()

    return BoneVectorTask


#: A dancer bone this long in the image (share of its length) or longer counts fully in the
#: bone angle task; a shorter one (seen end-on, its direction in the image ill-defined) less.
SEEN_LENGTH = 0.3


def _angle_task_class() -> type:
    """:class:`BoneAngleTask`, defined lazily so that importing this module needs no mink."""
    import mink
    import mujoco

    class BoneAngleTask(mink.Task):
        """All bones in one mink task: error ``L·w·s·wrap(α(q) − α*)`` per bone, where ``α`` is
        the angle of the bone (child minus live parent site) in the front view's (y, z) plane,
        ``α*`` the dancer's, and ``s`` how long the dancer's bone is in the image
        (``|u_yz| / SEEN_LENGTH``, at most 1). What the accuracy metric measures, in metres
        at the bone's tip: on a robot that cannot turn its bones along the dancer's in 3-D (a
        desk arm's bones stay in one vertical plane), the image-plane rows of
        :class:`BoneVectorTask` trade a bone's angle for its foreshortened length, and this
        task does not."""

        def __init__(self, model: mujoco.MjModel, bones: list[RobotBone]) -> None:
            self.bones = bones
            self.scale = np.array([b.length * b.weight for b in bones])
            super().__init__(cost=np.ones(len(bones)), gain=1.0, lm_damping=0.0)
            self.parent = np.array([b.parent_site for b in bones], dtype=np.int64)
            self.child = np.array([b.child_site for b in bones], dtype=np.int64)
            self.want = np.zeros(len(bones))
            self.seen = np.zeros(len(bones))
            self._jac = np.zeros((3, model.nv))

        def set_directions(self, directions: F64, active: npt.NDArray[np.bool_]) -> None:
            """(B_all, 3) unit directions of all lifted bones and (B_all,) evidence flags."""
            u = directions[[b.index for b in self.bones]]
            self.want = np.arctan2(u[:, 2], u[:, 1])
            seen = np.clip(np.hypot(u[:, 1], u[:, 2]) / SEEN_LENGTH, 0.0, 1.0)
            self.seen = seen * active[[b.index for b in self.bones]]

        def _vectors(self, configuration: Any) -> F64:
            x = configuration.data.site_xpos
            return np.asarray(x[self.child] - x[self.parent], dtype=np.float64)

        def compute_error(self, configuration: Any) -> F64:
            v = self._vectors(configuration)
            diff = np.angle(np.exp(1j * (np.arctan2(v[:, 2], v[:, 1]) - self.want)))
            return np.asarray(self.scale * self.seen * diff, dtype=np.float64)

        def compute_jacobian(self, configuration: Any) -> F64:
            m, d, jac = configuration.model, configuration.data, self._jac
            v = self._vectors(configuration)
            out = np.zeros((len(self.bones), m.nv))
            for k, (p, c) in enumerate(zip(self.parent, self.child, strict=True)):
                mujoco.mj_jacSite(m, d, jac, None, int(c))
                rel = jac.copy()
                mujoco.mj_jacSite(m, d, jac, None, int(p))
                rel -= jac
                r2 = max(v[k, 1] ** 2 + v[k, 2] ** 2, (0.05 * self.bones[k].length) ** 2)
                out[k] = self.scale[k] * self.seen[k] * (v[k, 1] * rel[2] - v[k, 2] * rel[1]) / r2
            return out

    return BoneAngleTask


def _clearance_limit_class() -> type:
    """:class:`ClearanceLimit`, defined lazily so that importing this module needs no mink."""
    import mink

    class ClearanceLimit(mink.Limit):
        """Self-collision avoidance for one IK step, in metres.

        For every pair of :func:`~robodance.robot.collision.collision_pairs` closer than
        ``detection`` the step may close at most ``gain·(d − d_min)`` of the distance, and a pair
        already inside ``d_min`` must part by half its deficit. The QP variable is the step's
        displacement ``Δq``, so the bound is a distance. (mink 1.3.0's ``CollisionAvoidanceLimit``
        writes ``gain·(d − d_min)/dt``, a speed, against the same displacement, which lets a
        1/60 s step close 51 times the remaining room; it also re-derives its own pair list. This
        limit uses robodance's one pair definition and distance function, the ones the
        feasibility checker uses.)
        """

        def __init__(self, model: mujoco.MjModel, pairs: list[tuple[int, int]], *, min_distance: float,
                     detection: float, gain: float) -> None:  # fmt: skip
            self.model = model
            self.pairs = pairs
            self.pair_set = PairSet(model, pairs)
            self.min_distance = min_distance
            self.detection = detection
            self.gain = gain
            self.all_dofs = np.arange(model.nv)
            #: Per pair, the distance to keep where it is not ``min_distance``: a pair that starts
            #: closer, at home, keeps what it had there, and a pair with the support plane keeps
            #: :data:`~robodance.robot.collision.SUPPORT_CLEARANCE`; see :meth:`BoneIK._home_clearance`.
            self.floor: dict[tuple[int, int], float] = {}
            #: Relaxed (after an infeasible QP): pairs must not close, but need not part.
            self.relaxed = False

        def minimum(self, pairs: list[tuple[int, int]]) -> F64:
            return np.array([self.floor.get(p, self.min_distance) for p in pairs])

        def compute_qp_inequalities(self, configuration: Any, dt: float) -> Any:
            m, d = self.model, configuration.data
            pairs = self.pair_set.near(d, self.detection)
            if not pairs:
                return mink.Constraint()
            fromto = np.zeros((len(pairs), 6))
            dist = pair_distances(m, d, pairs, self.detection, fromto)
            close = dist < self.detection
            if not close.any():
                return mink.Constraint()
            pairs = [p for p, c in zip(pairs, close, strict=True) if c]
            dist, fromto = dist[close], fromto[close]
            rows = distance_jacobian(m, d, pairs, dist, fromto, self.all_dofs)  # (P, nv)
            room = dist - self.minimum(pairs)
            bound = np.where(room > 0, self.gain * room, 0.0 if self.relaxed else 0.5 * room)
            return mink.Constraint(G=-rows, h=bound)

    return ClearanceLimit


class BoneIK:
    """mink IK following bone directions, warm-started frame to frame.

    Args:
        rm: The robot model (its joint ranges are replaced by the config limits in a copy).
        bones: The bones to follow.
        depth_weight: Weight of the depth (x) component of each bone target relative to the
            image-plane components (0: pure 2-D reprojection).
        posture_cost: Weight of the pull toward the neutral posture
            (:func:`~robodance.retarget.posture.neutral_posture`).
        limit_cost: Weight of the limit avoidance, as a bone-direction error (rad) at the limit
            (:class:`~robodance.retarget.posture.Prior`; 0 turns it off).
        limit_band: Width of the band inside each limit where limit avoidance acts, rad.
        held: (J,) joints that follow no seen bone: held at the config's home (see
            :meth:`~robodance.retarget.posture.Prior.of`).
        collision: Keep every self-collision pair (:func:`collision_pairs`) ``min_distance``
            apart (:class:`ClearanceLimit`).
        min_distance: Distance to keep between colliding geoms, m.
        limit_margin: Distance to keep from each position limit, rad (at most a quarter of
            the joint's range).
    """

    def __init__(self, rm: RobotModel, bones: list[RobotBone], *, depth_weight: float, posture_cost: float,
                 collision: bool, min_distance: float = IK_CLEARANCE, damping: float = 1e-6,
                 limit_margin: float = 0.0, limit_cost: float = 0.0, limit_band: float = 0.15,
                 held: npt.NDArray[np.bool_] | None = None, image_angles: bool = False) -> None:  # fmt: skip
        import mink
        import mujoco

        m = copy.copy(rm.model)
        cfg = rm.config
        margin = np.minimum(limit_margin, 0.25 * (cfg.upper - cfg.lower))
        m.jnt_range[rm.joint_ids, 0] = cfg.lower + margin
        m.jnt_range[rm.joint_ids, 1] = cfg.upper - margin
        self.model = m
        self.rm = rm
        self.bones = bones
        self.damping = damping
        self.configuration = mink.Configuration(m)
        mean_length = float(np.mean([b.length for b in bones])) if bones else 0.0
        self.prior_model = Prior.of(cfg, posture_cost=posture_cost, limit_cost=limit_cost,
                                    limit_band=limit_band, length=mean_length, held=held)  # fmt: skip
        self.posture = prior_task(m, rm, self.prior_model)
        self.bone_task: Any = _bone_task_class()(m, bones, depth_weight) if bones else None
        #: The bone angle task (``image_angles``): the image-plane rows of the bone task give way
        #: to the bones' angles in the image; the depth rows stay.
        self.angle_task: Any = _angle_task_class()(m, bones) if bones and image_angles else None
        if self.angle_task is not None and self.bone_task is not None:
            self.bone_task.base_cost = self.bone_task.base_cost * np.tile([1.0, 0.0, 0.0], len(bones))
        #: (B, 3) the bone task's row weights per bone, ``weight·(w_depth, 1, 1)``.
        self.row_weights = np.array([b.weight * np.array([depth_weight, 1.0, 1.0]) for b in bones]).reshape(
            -1, 3
        )
        self._lengths = np.array([b.length for b in bones])
        self._parents = np.array([b.parent_site for b in bones], dtype=np.int64)
        self._children = np.array([b.child_site for b in bones], dtype=np.int64)
        self._index = [b.index for b in bones]
        self._scratch = mujoco.MjData(m)
        self.tasks: list[Any] = [self.posture] if self.bone_task is None else [self.bone_task, self.posture]
        if self.angle_task is not None:
            self.tasks.append(self.angle_task)
        velocities = {
            m.joint(int(j)).name: float(v) for j, v in zip(rm.joint_ids, cfg.max_speed, strict=True)
        }
        self.config_limit = mink.ConfigurationLimit(m)
        self.velocity_limit = mink.VelocityLimit(m, velocities)
        self.limits: list[Any] = [self.config_limit, self.velocity_limit]
        self.collision_limit: Any = None
        if collision:
            pairs = moving_pairs(m, collision_pairs(m), rm.dof_adr)
            if pairs:
                self.collision_limit = _clearance_limit_class()(
                    m, pairs, min_distance=min_distance, detection=_DETECTION_DISTANCE,
                    gain=_COLLISION_GAIN,
                )  # fmt: skip
                self.limits.append(self.collision_limit)
                self._home_clearance(pairs)
        #: IK steps whose QP had no solution even relaxed: the pose was held for that step.
        self.unsolved = 0
        #: IK steps solved only with the clearance relaxed (pairs kept from closing, not parted).
        self.relaxed_steps = 0
        # Joints the config does not drive stay where the model puts them.
        frozen = sorted(set(range(m.nv)) - {int(a) for a in rm.dof_adr})
        self.constraints: list[Any] = [mink.DofFreezingTask(m, dof_indices=frozen)] if frozen else []
        self.reset(cfg.home)

    def _home_clearance(self, pairs: list[tuple[int, int]]) -> None:
        """A home pose in collision is a config error naming the pair; a pair that is closer than
        the clearance at home (arms resting close to the body) keeps its home distance instead.
        Pairs with the support plane (the floor raised by the robot's sag) keep
        :data:`~robodance.robot.collision.SUPPORT_CLEARANCE`."""
        import mujoco

        lim = self.collision_limit
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.rm.qpos(self.rm.config.home)
        mujoco.mj_kinematics(self.model, d)
        dist = pair_distances(self.model, d, pairs, max(lim.min_distance, SUPPORT_CLEARANCE))
        worst = int(np.argmin(dist)) if len(dist) else -1
        if worst >= 0 and dist[worst] < -COLLISION_TOLERANCE:
            cfg = self.rm.config
            raise ConfigError(
                f"{cfg.path or cfg.name}: the home pose is in collision: {pair_names(self.model, [pairs[worst]])[0]} "
                f"overlap by {-1000 * dist[worst]:.1f} mm; change the joints' home values"
            )
        support = support_geoms(self.model)
        for p, x in zip(pairs, dist, strict=True):
            want = SUPPORT_CLEARANCE if support & set(p) else lim.min_distance
            if x < want:
                lim.floor[p] = max(0.0, float(x))
            elif want != lim.min_distance:
                lim.floor[p] = want
        close = [p for p, x in lim.floor.items() if x < lim.min_distance]
        if close:
            log.info("%d collision pairs start closer than %.0f mm at home; each keeps its home distance: %s",
                     len(close), 1000 * lim.min_distance, ", ".join(pair_names(self.model, close)))  # fmt: skip

    def reset(self, positions: F64) -> None:
        """Set the warm start, (J,) rad."""
        self.configuration.update(self.rm.qpos(np.asarray(positions, dtype=np.float64)))

    @property
    def positions(self) -> F64:
        """(J,) current joint angles, rad, in config order."""
        return np.asarray(self.configuration.q[self.rm.qpos_adr], dtype=np.float64).copy()

    def clear(self, positions: F64) -> bool:
        """Whether every self-collision pair is at least the IK's clearance apart at ``positions``
        (J,) (always true without collision avoidance)."""
        import mujoco

        lim = self.collision_limit
        if lim is None:
            return True
        d = self._scratch
        d.qpos[:] = self.rm.qpos(np.asarray(positions, dtype=np.float64))
        mujoco.mj_kinematics(self.model, d)
        reach = max(lim.min_distance, SUPPORT_CLEARANCE)
        pairs = lim.pair_set.near(d, reach)
        return not pairs or bool(
            np.all(pair_distances(self.model, d, pairs, reach) >= lim.minimum(pairs) - 1e-9)
        )

    def chain_costs(self, positions: F64 | None, directions: F64, active: npt.NDArray[np.bool_],
                    chains: list[Any], *, depth: bool = True) -> F64:  # fmt: skip
        """(C,) the IK's objective at ``positions`` (J,; ``None``: where the IK is), split by chain
        (:class:`~robodance.retarget.branches.Chain`): each chain's bone rows
        ``Σ_k ‖W_k (v_k(q) − L_k u_k)‖²`` plus its joints' prior (posture and limit avoidance).
        ``depth=False`` leaves out the depth-prior rows (what the image shows, and the prior)."""
        import mujoco

        if positions is None:
            x = self.configuration.data.site_xpos  # kinematics current after every update
            q = self.positions
        else:
            q = np.asarray(positions, dtype=np.float64)
            d = self._scratch
            d.qpos[:] = self.rm.qpos(q)
            mujoco.mj_kinematics(self.model, d)
            x = d.site_xpos
        err = self.row_weights * (
            x[self._children] - x[self._parents] - self._lengths[:, None] * directions[self._index]
        )
        if not depth:
            err = err[:, 1:]
        per_bone = np.einsum("ij,ij->i", err, err) * active[self._index]
        r = self.prior_model.residuals(q)
        per_joint = r[: q.size] ** 2 + r[q.size :] ** 2
        return np.array([per_bone[c.bone_index].sum() + per_joint[c.joints].sum() for c in chains])

    def step(self, directions: F64, active: npt.NDArray[np.bool_], dt: float, iterations: int, *,
             first: bool = False) -> F64:  # fmt: skip
        """Advance one frame toward the bone ``directions`` (B, 3) and return the (J,) angles.

        Args:
            directions: (B, 3) unit bone directions, robot frame.
            active: (B,) which bones have evidence.
            dt: Frame period, s: the velocity limit allows ``v_max·dt`` per frame in total.
            iterations: QP iterations within the frame (each gets ``dt / iterations``).
            first: The first frame, from home: as if the robot had :data:`FIRST_FRAME_TIME` to get
                there. The speed limit still applies per iteration, so that no single iteration
                jumps further than the collision limit looks ahead (5 cm).
        """
        import mink

        if self.bone_task is not None:
            self.bone_task.set_directions(directions, active)
        if self.angle_task is not None:
            self.angle_task.set_directions(directions, active)
        span = FIRST_FRAME_TIME if first else dt
        # Small steps: no iteration may move a geom further than the collision look-ahead.
        iterations = max(iterations, math.ceil(span / _MAX_STEP - 1e-9))
        h = span / iterations
        for _ in range(iterations):
            vel = self._solve(mink, h)
            if vel is not None:
                self.configuration.integrate_inplace(vel, h)
        return self.positions

    def _solve(self, mink: Any, h: float) -> Any:
        """One QP; when it has no solution, again with the clearance relaxed (no pair may close,
        none need part), and failing that none: the pose is held for this step."""
        try:
            return mink.solve_ik(self.configuration, self.tasks, h, "daqp", damping=self.damping,
                                 limits=self.limits, constraints=self.constraints or None)  # fmt: skip
        except mink.exceptions.NoSolutionFound:
            pass
        lim = self.collision_limit
        if lim is not None:
            lim.relaxed = True
            try:
                vel = mink.solve_ik(self.configuration, self.tasks, h, "daqp", damping=self.damping,
                                    limits=self.limits, constraints=self.constraints or None)  # fmt: skip
                self.relaxed_steps += 1
                return vel
            except mink.exceptions.NoSolutionFound:
                pass
            finally:
                lim.relaxed = False
        self.unsolved += 1
        return None


def dls_solve(rm: RobotModel, bones: list[RobotBone], directions: F64, active: npt.NDArray[np.bool_],
              q0: F64, *, depth_weight: float, iterations: int = 200, damping: float = 0.02) -> F64:  # fmt: skip
    """Damped least squares on the same bone-vector error, joint limits by clipping: a test oracle.

    ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` with the weighted stacked relative site Jacobians
    ``J = W (J_child − J_parent)`` and errors ``e = W (s_parent + L·u − s_child)``, the same
    least-squares problem :class:`BoneIK` solves (without its speed and collision limits).

    Returns:
        (J,) joint angles, rad.
    """
    import mujoco

    m = rm.model
    d = mujoco.MjData(m)
    q = np.asarray(q0, dtype=np.float64).copy()
    cfg = rm.config
    jac = np.zeros((3, m.nv))
    w = np.array([depth_weight, 1.0, 1.0])
    for _ in range(iterations):
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        rows, errs = [], []
        for b in bones:
            if not active[b.index]:
                continue
            target = d.site_xpos[b.parent_site] + b.length * directions[b.index]
            mujoco.mj_jacSite(m, d, jac, None, b.child_site)
            rel = jac[:, rm.dof_adr].copy()
            mujoco.mj_jacSite(m, d, jac, None, b.parent_site)
            rel -= jac[:, rm.dof_adr]
            rows.append(b.weight * w[:, None] * rel)
            errs.append(b.weight * w * (target - d.site_xpos[b.child_site]))
        big_j, e = np.vstack(rows), np.concatenate(errs)
        dq = big_j.T @ np.linalg.solve(big_j @ big_j.T + damping**2 * np.eye(big_j.shape[0]), e)
        q = np.clip(q + dq, cfg.lower, cfg.upper)
    return q
