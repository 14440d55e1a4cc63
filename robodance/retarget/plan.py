"""A branch plan for a whole take: which branch of its reachable set each chain should be on, when.

The IK is local and the branch atlas (:mod:`robodance.retarget.branches`) switches a chain only
after it has been lost for a while, to whichever branch fits *that* frame best. On a robot whose
joints follow a dancer's bone directions in one way only, that is not enough: the SO-ARM100's
elbow bends one way (−10° to 180°) and its base turns ±110°, so a forearm bending the other way in
the image needs the other branch (the base turned to the other side, the shoulder past vertical),
and getting there takes a second at the servos' speed. The IK warm-started frame to frame stays on
its first branch and misses the dancer by 20-30° for most of a take, although a pose within 2°
exists at nearly every frame (:func:`~robodance.retarget.follow.best_reachable`).

So the plan looks at the whole take at once, on a coarse grid of each chain's reachable set
(:func:`chain_plan`):

* the grid spans the joints that move the chain's keypoints (a wrist pitch whose axis passes
  through the wrist keypoint moves none), within their limits, at most :data:`PLAN_SAMPLES` cells;
* each cell's cost at a frame is what the accuracy metric measures, the angle between the
  dancer's and the robot's bone in the image, squared (weighted by how long the dancer's bone is in
  the image: a bone seen end-on has no direction there), plus a weak pull toward the lifted 3-D
  direction (:data:`DEPTH_SHARE`: it only chooses among poses the image cannot tell apart);
* a cell is only usable where the robot is clear of its body and of its support plane there
  (the IK's own clearance test, :meth:`~robodance.retarget.ik.BoneIK.clear`);
* dynamic programming over keyframes (every few frames: as long as the fastest cell change takes at
  the servos' speed) finds the sequence of cells with the least total cost that moves no joint
  faster than its ``max_speed`` (times the speed margin): from one keyframe to the next a joint
  may move as many cells as its speed allows (a box minimum filter over the grid, so every
  keyframe costs one pass over it).

Clearance is checked lazily: the plan is found without it, the cells it passes through are
checked, the ones in collision are removed, and the plan is found again until it only passes
through clear cells (a few rounds; checking every cell would take seconds).

The plan is a guide, not the answer: its poses are a grid cell off. The
:class:`~robodance.retarget.branches.BranchSelector` restarts a chain's IK from the plan's pose
whenever the IK has drifted to another branch (some joint more than
:data:`~robodance.retarget.branches.DISTINCT` away), and the IK refines from there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64, I64, Bool
from robodance.retarget.ik import SEEN_LENGTH

if TYPE_CHECKING:
    from robodance.retarget.branches import Chain
    from robodance.retarget.ik import BoneIK

__all__ = ["DEPTH_SHARE", "MOVE_COST", "PLAN_SAMPLES", "PLAN_SPEED", "ChainPlan", "chain_plan", "grid_axes",
           "moving_joints"]  # fmt: skip

log = logging.getLogger(__name__)

# The plan's settings. MOVE_COST: a cell's cost is in rad² per keyframe, and moving a joint costs
# this much per rad: among plans that fit alike, the one that moves least (a swing across the
# robot's range costs like a few degrees off). PLAN_SPEED: the share of each joint's speed (after
# the speed margin) the plan may use, since the servo tracker also keeps the acceleration and
# torque limits and lags a plan that runs at full speed.
PLAN_SAMPLES: Final[int] = 8000  # most grid cells of a chain's plan
DEPTH_SHARE: Final[float] = 0.1  # weight of the 3-D angle against the image angle in a cell's cost
MOVE_COST: Final[float] = 0.01
PLAN_SPEED: Final[float] = 0.7
_CLEAR_ROUNDS: Final[int] = 40  # rounds of the lazy clearance check, at most


@dataclass(frozen=True)
class ChainPlan:
    """A chain's plan.

    Attributes:
        joints: (n,) config indices of the joints planned (those that move the chain's bones).
        poses: (T, n) the planned pose of those joints at each frame, rad.
        cost: The plan's mean image cost per frame (rad², summed over the chain's bones).
        rounds: Rounds of the lazy clearance check.
    """

    joints: I64
    poses: F64
    cost: float
    rounds: int


def moving_joints(ik: BoneIK, chain: Chain, *, trials: int = 4, seed: int = 0) -> I64:
    """The chain's joints that move one of its bones (their child keypoint relative to the parent)
    at home or at some random poses within the limits."""
    import mujoco

    rm = ik.rm
    cfg, m = rm.config, rm.model
    d = mujoco.MjData(m)
    jac = np.zeros((3, m.nv))
    moves = np.zeros(cfg.num_joints, dtype=bool)
    rng = np.random.default_rng(seed)
    for trial in range(trials):
        q = cfg.home if trial == 0 else rng.uniform(cfg.lower, cfg.upper)
        d.qpos[:] = rm.qpos(q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for k in chain.bones:
            b = ik.bones[k]
            mujoco.mj_jacSite(m, d, jac, None, b.child_site)
            rel = jac[:, rm.dof_adr].copy()
            mujoco.mj_jacSite(m, d, jac, None, b.parent_site)
            rel -= jac[:, rm.dof_adr]
            moves |= np.abs(rel).max(axis=0) > 1e-9
    return np.array([j for j in chain.joints if moves[j]], dtype=np.int64)


def grid_axes(lower: F64, upper: F64, max_samples: int) -> list[F64]:
    """Cell centres per axis of an about evenly spaced grid over the box ``[lower, upper]``, at
    most ``max_samples`` cells in all (at least 2 per axis)."""
    span = upper - lower
    step = float(np.prod(span) / max_samples) ** (1.0 / span.size)
    while True:
        counts = np.maximum(np.ceil(span / step).astype(int), 2)
        if int(np.prod(counts)) <= max_samples:
            break
        step *= 1.05
    return [lower[i] + (np.arange(c) + 0.5) * span[i] / c for i, c in enumerate(counts)]


def grid_cells(axes: list[F64]) -> F64:
    """(N, n) every cell of the grid ``axes``, in C order of their shape."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in mesh], axis=1)


def _wrap(x: F64) -> F64:
    return np.asarray(np.abs(np.angle(np.exp(1j * x))), dtype=np.float64)


def chain_plan(ik: BoneIK, chain: Chain, directions: F64, active: Bool, fps: float, *,
               speed_margin: float, max_samples: int = PLAN_SAMPLES) -> ChainPlan | None:  # fmt: skip
    """Plan ``chain`` over a take (see the module).

    Args:
        ik: The IK (its model, bones, limits and clearance test).
        chain: The chain.
        directions: (T, B_all, 3) the lifted bone directions, robot frame.
        active: (B_all,) bones with evidence.
        fps: Frame rate, Hz.
        speed_margin: Fraction of each joint's ``max_speed`` the plan may use.
        max_samples: Grid cells, at most.

    Returns:
        The plan, or None where the chain has no joint that moves its bones, no bone with
        evidence, or no clear cell.
    """
    import mujoco

    rm = ik.rm
    cfg, m = rm.config, ik.model
    joints = moving_joints(ik, chain)
    bones = [k for k in chain.bones if active[ik.bones[k].index]]
    if joints.size == 0 or not bones:
        return None
    lower = m.jnt_range[rm.joint_ids[joints], 0]
    upper = m.jnt_range[rm.joint_ids[joints], 1]
    axes = grid_axes(lower, upper, max_samples)
    shape = tuple(a.size for a in axes)
    step = np.array([a[1] - a[0] for a in axes])
    cells = grid_cells(axes)  # (N, n), C order of `shape`
    base = ik.prior_model.neutral.copy()
    d = mujoco.MjData(m)
    parents = np.array([ik.bones[k].parent_site for k in bones])
    children = np.array([ik.bones[k].child_site for k in bones])
    vec = np.empty((cells.shape[0], len(bones), 3))
    qpos = rm.qpos(base)
    adr = rm.qpos_adr[joints]
    for i, c in enumerate(cells):
        qpos[adr] = c
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        vec[i] = d.site_xpos[children] - d.site_xpos[parents]
    vec /= np.maximum(np.linalg.norm(vec, axis=-1, keepdims=True), 1e-12)
    image = np.arctan2(vec[..., 2], vec[..., 1])  # (N, K) the front view's (y, z) angle
    u = directions[:, [ik.bones[k].index for k in bones]]  # (T, K, 3)
    want = np.arctan2(u[..., 2], u[..., 1])
    seen = np.clip(np.linalg.norm(u[..., 1:], axis=-1) / SEEN_LENGTH, 0.0, 1.0)  # (T, K)
    vmax = PLAN_SPEED * speed_margin * cfg.max_speed[joints]
    stride = max(1, int(np.ceil(float(np.max(step / vmax)) * fps - 1e-9)))
    radius = np.floor(vmax * stride / fps / step + 1e-9).astype(int)
    moves = MOVE_COST * step
    t_count = directions.shape[0]
    keys = np.arange(0, t_count, stride)
    costs = np.empty((keys.size, cells.shape[0]))
    for i, t in enumerate(keys):
        ang = _wrap(image - want[t][None])  # (N, K)
        dot = np.clip(np.einsum("nkc,kc->nk", vec, u[t]), -1.0, 1.0)
        costs[i] = (seen[t][None] * ang**2 + DEPTH_SHARE * np.arccos(dot) ** 2).sum(axis=1)
    blocked = np.zeros(cells.shape[0], dtype=bool)
    known = np.zeros(cells.shape[0], dtype=bool)
    path: npt.NDArray[np.int64] = np.zeros(keys.size, dtype=np.int64)
    total = float("inf")
    rounds = 0
    while rounds < _CLEAR_ROUNDS:
        rounds += 1
        found = _solve(costs, blocked, shape, radius, moves)
        if found is None:
            log.info("branch plan: no clear cell for chain %s", chain.joints.tolist())
            return None
        path, total = found
        fresh = np.unique(path[~known[path]])
        if fresh.size == 0:
            break
        for i in fresh:
            q = base.copy()
            q[joints] = cells[i]
            blocked[i] = not ik.clear(q)
        known[fresh] = True
    poses = np.repeat(cells[path], stride, axis=0)[:t_count]
    log.debug("branch plan: chain %s on %s joints, grid %s, every %d frames, %d rounds, cost %.4f",
              chain.joints.tolist(), joints.tolist(), shape, stride, rounds, total / max(keys.size, 1))  # fmt: skip
    return ChainPlan(joints, poses, total / max(keys.size, 1), rounds)


def _reach(acc: F64, radius: I64, moves: F64) -> tuple[F64, list[npt.NDArray[np.int8]]]:
    """``min over |k_i| ≤ radius_i of acc[p + k] + Σ_i moves_i·|k_i|`` for every cell ``p`` (one
    axis after the other: the cost is a sum over axes), and per axis the offset taken."""
    out = acc
    offsets: list[npt.NDArray[np.int8]] = []
    for axis, (r, w) in enumerate(zip(radius, moves, strict=True)):
        best = out.copy()
        arg = np.zeros(out.shape, dtype=np.int8)
        n = out.shape[axis]
        for k in range(-int(r), int(r) + 1):
            if k == 0 or abs(k) >= n:
                continue
            shifted = np.full(out.shape, np.inf)
            src = [slice(None)] * out.ndim
            dst = [slice(None)] * out.ndim
            src[axis] = slice(max(k, 0), n + min(k, 0))  # the cell p + k ...
            dst[axis] = slice(max(-k, 0), n + min(-k, 0))  # ... seen from p
            shifted[tuple(dst)] = out[tuple(src)] + abs(k) * w
            better = shifted < best
            best = np.where(better, shifted, best)
            arg = np.where(better, k, arg)
        out = best
        offsets.append(arg)
    return out, offsets


def _solve(costs: F64, blocked: Bool, shape: tuple[int, ...], radius: I64,
           moves: F64) -> tuple[npt.NDArray[np.int64], float] | None:  # fmt: skip
    """The cheapest sequence of cells, one per keyframe, that moves at most ``radius`` cells per
    axis from one keyframe to the next (each cell step costing ``moves`` of its axis) and never
    enters a ``blocked`` cell; None if none."""
    acc = np.where(blocked, np.inf, costs[0]).reshape(shape)
    back: list[list[npt.NDArray[np.int8]]] = []
    for c in costs[1:]:
        reach, offsets = _reach(acc, radius, moves)
        back.append(offsets)
        acc = np.where(blocked, np.inf, c).reshape(shape) + reach
    end = int(np.argmin(acc))
    total = float(acc.flat[end])
    if not np.isfinite(total):
        return None
    out = [end]
    for offsets in reversed(back):
        # The axes were reduced one after the other: undo them in reverse order.
        at = list(np.unravel_index(out[-1], shape))
        for axis in reversed(range(len(shape))):
            at[axis] += int(offsets[axis][tuple(at)])
        out.append(int(np.ravel_multi_index(tuple(at), shape)))
    return np.array(out[::-1], dtype=np.int64), total
