"""Which IK branch: a global atlas of each limb's poses, to seed the IK and to notice a wrong branch.

The IK is local: warm-started from the previous frame, it follows whichever branch it is in.
A 4-joint arm reaches most pairs of bone directions in several ways (for robodancer, humeral
twist ``y`` with elbow ``e`` or ``y ± π`` with ``−e``; with a one-way elbow, through the other
shoulder branch), and a 2-D view with a weak depth prior adds the depth-sign twins
(``docs/retargeting.md``). Started from home, the first frame of the shipped demo fell into a
branch with robodancer's right humeral twist pressed on its limit, and the IK stayed there for 70 %
of 20 s of the dance (``bench/bench_retarget.py``).

So each **chain** (a set of config joints that move a set of bones and nothing else: an arm, a
neck; found from the kinematic tree, not from names) gets an **atlas**: a grid of its joint
space (cell centres, at most :data:`MAX_SAMPLES` cells) with each cell's bone vectors by forward
kinematics and its :class:`~robodance.retarget.posture.Prior` cost. For a frame's bone
directions, every cell's cost (the IK's own objective, ``Σ_k ‖W_k (v_k − L_k u_k)‖²`` plus the
prior) is one small matrix product, so the atlas knows the best pose of every branch at once.

:class:`BranchSelector` uses it in two ways:

* **seeding**: at the first frame, the few best cells of distinct branches (more than
  :data:`DISTINCT` rad apart in some joint) are each refined by the IK, and the lowest cost wins
  (per chain: the costs of different chains are independent);
* **tracking loss**: after every frame it compares the IK's cost with the atlas's best; when the
  IK has been worse than ``ratio ×`` the atlas plus a margin for ``hold`` s on end, the best
  distinct cells are refined and the IK switches to the best of them if that beats where it is by
  the same margin (hysteresis both ways: a branch is left only for a clearly better one, and not
  again within ``hold`` s). The switch is a jump in the IK's trajectory; the servo tracker that
  follows turns it into a motion within speed, acceleration, torque and clearance. That motion
  takes the servos 0.4-2 s, during which the arm points nowhere near the dancer's; offline, the
  switch is moved back, up to :data:`LOOKBACK`, to where the new branch (followed backwards by
  the IK) is nearest the old one and the travel costs least (:meth:`BranchSelector.where_to_switch`).

Mirror consistency: when the robot is mirror-symmetric (:func:`~robodance.retarget.symmetry.mirror_map`),
a chain's partner gets the mirror image of its grid, cell for cell, so that a mirrored dancer
meets the same costs in the same order and the same choices.
"""

from __future__ import annotations

import functools
import logging
import math
import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64, I64, Bool
from robodance.retarget.plan import ChainPlan, chain_plan, grid_axes, grid_cells
from robodance.retarget.posture import Prior
from robodance.retarget.symmetry import MirrorMap, mirror_map
from robodance.robot.model import RobotModel

if TYPE_CHECKING:
    from robodance.retarget.ik import BoneIK, RobotBone

__all__ = [
    "DISTINCT",
    "LOOKBACK",
    "MAX_SAMPLES",
    "TRANSIT_COST",
    "Atlas",
    "BranchSelector",
    "Chain",
    "SelectorStats",
    "find_chains",
    "travel_time",
]

log = logging.getLogger(__name__)


#: Most grid cells per chain (4 joints: about 0.45 rad apart on robodancer's arms).
MAX_SAMPLES: Final[int] = 8192
#: Two poses are of distinct branches when some joint differs by more than this (rad).
DISTINCT: Final[float] = 0.8
#: Distinct candidates refined per decision.
CANDIDATES: Final[int] = 3
#: Whether loss detection counts the depth-prior rows.
LOSS_DEPTH = False
#: Frames per chunk of the batched atlas costs.
_CHUNK: Final[int] = 64
#: How much longer than speed and acceleration alone allow a change of branch takes the servos
#: (the torque budget slows them: measured on the Kinect takes, 1.0-2.1 times, median 1.3).
TRANSIT_SLOWDOWN: Final[float] = 1.3
#: How far back from a tracking loss a change of branch may be moved, s. (3 s gained a little
#: more on the Kinect takes, but moved a change on the WX250s 2.9 s back into a pose where the
#: servo tracker's torque budget falls short, 3 frames over the shoulder's limit.)
LOOKBACK: Final[float] = 1.5
#: The cost of one frame of a change of branch, per bone, in units of the cost of that bone 1 rad
#: off the dancer's: while the servos carry an arm from one branch to the other it points nowhere
#: near the dancer's (measured on the Kinect takes: 50-180° off), about ``|u_a − u_b|² = 2``.
TRANSIT_COST: Final[float] = 2.0


@dataclass(frozen=True)
class Chain:
    """Config joints that move some bones and nothing else.

    Attributes:
        joints: (n,) config indices of the joints, ascending.
        bones: Positions in the IK's bone list of the bones they move.
    """

    joints: I64
    bones: tuple[int, ...]

    @functools.cached_property
    def bone_index(self) -> I64:
        """(K,) ``bones`` as an index array."""
        return np.array(self.bones, dtype=np.int64)


def _ancestors(m: object, body: int, dof_to_joint: dict[int, int]) -> set[int]:
    """Config joint indices on the path from ``body`` to the world."""
    out: set[int] = set()
    b = body
    while b > 0:
        start, num = int(m.body_dofadr[b]), int(m.body_dofnum[b])  # type: ignore[attr-defined]
        for dof in range(start, start + num) if start >= 0 else ():
            if dof in dof_to_joint:
                out.add(dof_to_joint[dof])
        b = int(m.body_parentid[b])  # type: ignore[attr-defined]
    return out


def find_chains(rm: RobotModel, bones: list[RobotBone]) -> list[Chain]:
    """The chains of ``bones``: connected components of "joint moves bone" (the bone's parent
    or child site lies below the joint in the kinematic tree), in order of their first joint."""
    m = rm.model
    dof_to_joint = {int(d): j for j, d in enumerate(rm.dof_adr)}
    moves = []
    for b in bones:
        js = _ancestors(m, int(m.site_bodyid[b.child_site]), dof_to_joint)
        js |= _ancestors(m, int(m.site_bodyid[b.parent_site]), dof_to_joint)
        moves.append(js)
    groups: list[tuple[set[int], set[int]]] = []  # (joints, bone positions)
    for k, js in enumerate(moves):
        if not js:
            continue
        merged = [g for g in groups if g[0] & js]
        joints, members = set(js), {k}
        for g in merged:
            joints |= g[0]
            members |= g[1]
            groups.remove(g)
        groups.append((joints, members))
    chains = [Chain(np.array(sorted(j), dtype=np.int64), tuple(sorted(b))) for j, b in groups]
    return sorted(chains, key=lambda c: int(c.joints[0]))


@dataclass(frozen=True)
class Atlas:
    """A chain's grid of poses.

    Attributes:
        chain: The chain.
        samples: (N, n) joint angles of the cells, rad.
        weighted: (N, K, 3) each cell's bone vectors times the bone task's row weights, m.
        norms: (N, K) squared norms of ``weighted``.
        prior: (N,) the prior cost of each cell.
    """

    chain: Chain
    samples: F64
    weighted: F64
    norms: F64
    prior: F64

    @functools.cached_property
    def flat32(self) -> npt.NDArray[np.float32]:
        """(N, 3K) float32 ``weighted``, flattened (for :func:`atlas_costs`)."""
        return np.ascontiguousarray(self.weighted.reshape(self.weighted.shape[0], -1), dtype=np.float32)

    @functools.cached_property
    def image32(self) -> npt.NDArray[np.float32]:
        """(N, 3K) float32 ``weighted`` with the depth rows zeroed, flattened."""
        w = self.weighted.copy()
        w[..., 0] = 0.0
        return np.ascontiguousarray(w.reshape(w.shape[0], -1), dtype=np.float32)

    @functools.cached_property
    def image_norms(self) -> F64:
        """(N, K) squared norms of ``weighted`` without the depth rows."""
        return np.asarray(np.sum(self.weighted[..., 1:] ** 2, axis=-1), dtype=np.float64)

    @functools.cached_property
    def radius(self) -> tuple[float, float]:
        """The largest norm of a cell's flattened ``weighted`` (with, and without the depth
        rows), m: bounds the rounding of :func:`atlas_costs`."""
        return (float(np.sqrt(np.max(self.norms.sum(axis=1), initial=0.0))),
                float(np.sqrt(np.max(self.image_norms.sum(axis=1), initial=0.0))))  # fmt: skip


def _grid(lower: F64, upper: F64, max_samples: int) -> F64:
    """(N, n) cell centres of a grid over the box, about evenly spaced, at most ``max_samples``."""
    return grid_cells(grid_axes(lower, upper, max_samples))


def _build(rm: RobotModel, bones: list[RobotBone], chain: Chain, samples: F64, row_weights: F64,
           prior: Prior, base: F64) -> Atlas:  # fmt: skip
    import mujoco

    m = rm.model
    d = mujoco.MjData(m)
    qpos = rm.qpos(base)
    adr = rm.qpos_adr[chain.joints]
    parents = np.array([bones[k].parent_site for k in chain.bones])
    children = np.array([bones[k].child_site for k in chain.bones])
    vec = np.empty((samples.shape[0], len(chain.bones), 3))
    for i, s in enumerate(samples):
        qpos[adr] = s
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        vec[i] = d.site_xpos[children] - d.site_xpos[parents]
    weighted = vec * row_weights[list(chain.bones)][None]
    full = np.tile(base, (samples.shape[0], 1))
    full[:, chain.joints] = samples
    return Atlas(chain, samples, weighted, np.sum(weighted * weighted, axis=-1),
                 prior.cost(full, chain.joints))  # fmt: skip


#: Atlases per model (compiling the grid's forward kinematics takes a few tenths of a second).
_CACHE: weakref.WeakKeyDictionary[RobotModel, dict[tuple[object, ...], list[Atlas]]] = (
    weakref.WeakKeyDictionary()
)


def build_atlases(rm: RobotModel, bones: list[RobotBone], chains: list[Chain], row_weights: F64,
                  prior: Prior, *, max_samples: int = MAX_SAMPLES) -> list[Atlas]:  # fmt: skip
    """One :class:`Atlas` per chain; a chain whose mirror partner came first gets its mirror image.

    Args:
        rm: The robot model.
        bones: The IK's bones.
        chains: From :func:`find_chains`.
        row_weights: (B, 3) the bone task's row weights per bone (``weight·(w_depth, 1, 1)``).
        prior: The IK's prior.
        max_samples: Cells per chain, at most.
    """
    key = (tuple((b.index, b.parent_site, b.child_site, b.length) for b in bones), row_weights.tobytes(),
           prior.neutral.tobytes(), prior.posture_weight.tobytes(), prior.band.tobytes(),
           prior.limit_weight.tobytes(), max_samples)  # fmt: skip
    per_model = _CACHE.setdefault(rm, {})
    if key in per_model:
        return per_model[key]
    mm: MirrorMap | None = mirror_map(rm)
    lower, upper = rm.config.lower, rm.config.upper
    out: list[Atlas] = []
    made: dict[tuple[int, ...], F64] = {}
    for c in chains:
        samples = None
        if mm is not None:
            image = tuple(sorted(int(mm.partner[j]) for j in c.joints))
            if image in made and image != tuple(int(j) for j in c.joints):
                src = np.array(image)
                theirs = made[image]  # (N, n) over src joints, ascending
                samples = np.empty_like(theirs)
                for col, j in enumerate(src):
                    samples[:, list(c.joints).index(int(mm.partner[j]))] = mm.sign[j] * theirs[:, col]
        if samples is None:
            samples = _grid(lower[c.joints], upper[c.joints], max_samples)
        made[tuple(int(j) for j in c.joints)] = samples
        out.append(_build(rm, bones, c, samples, row_weights, prior, prior.neutral))
    per_model[key] = out
    return out


def atlas_costs(atlas: Atlas, targets: F64, active: Bool, *, depth: bool = True) -> npt.NDArray[np.float32]:
    """(T, N) float32: every cell's cost for each frame's bone targets.

    Computed as ``‖v‖² − 2 v·t + ‖t‖²`` in float32 (a few µs per frame for 8,192 cells; the
    costs that matter are ~1e-5 m² against terms ~1e-2 m², well inside float32's 7 digits).

    Args:
        atlas: The chain's atlas.
        targets: (T, K, 3) the weighted targets ``W_k L_k u_k`` of the chain's bones, m.
        active: (K,) which of the chain's bones have evidence.
        depth: Include the depth-prior rows (``False``: what the image shows, and the prior).
    """
    a = active.astype(np.float64)
    tgt = targets * a[None, :, None]
    if not depth:
        tgt = tgt.copy()
        tgt[..., 0] = 0.0
    tgt = tgt.reshape(targets.shape[0], -1)  # (T, 3K)
    const = np.sum(tgt * tgt, axis=-1).astype(np.float32)  # (T,)
    norms = atlas.norms if depth else atlas.image_norms
    base = (norms @ a + atlas.prior).astype(np.float32)  # (N,)
    cross = tgt.astype(np.float32) @ (atlas.flat32 if depth else atlas.image32).T  # (T, N)
    return np.asarray(base[None, :] - 2.0 * cross + const[:, None], dtype=np.float32)


#: Relative rounding of :func:`atlas_costs` (float32, 64 ulps: sums of a few products each).
_COST_ROUNDING: Final[float] = 64 * float(np.finfo(np.float32).eps)


def atlas_cost_floor(atlas: Atlas, targets: F64, active: Bool, *, depth: bool = True) -> float:
    """A lower bound of every cell's :func:`atlas_costs` for one frame's ``targets`` (K, 3), from
    its rounding alone (the exact costs are squared distances, never below 0): a caller that
    only needs to know whether the best cell is below some cost can skip the atlas when even
    this bound is not."""
    tgt = targets * active[:, None]
    if not depth:
        tgt = tgt[:, 1:]
    reach = float(np.sqrt(np.sum(tgt * tgt))) + atlas.radius[0 if depth else 1]
    return -_COST_ROUNDING * reach * reach


def distinct_best(costs: F64, samples: F64, count: int, *, exclude: F64 | None = None) -> list[int]:
    """Indices of the ``count`` cheapest cells that are pairwise (and from ``exclude``, (n,))
    more than :data:`DISTINCT` rad apart in some joint, cheapest first."""
    order = np.argsort(costs, kind="stable")
    picked: list[int] = []
    for i in order:
        s = samples[i]
        if exclude is not None and np.max(np.abs(s - exclude)) <= DISTINCT:
            continue
        if all(np.max(np.abs(s - samples[p])) > DISTINCT for p in picked):
            picked.append(int(i))
            if len(picked) == count:
                break
    return picked


def travel_time(delta: F64, speed: F64, accel: F64) -> F64:
    """(n,) s: the shortest time to move each joint by ``delta`` (rad) from rest to rest with
    speed and acceleration limits ``speed`` (rad/s) and ``accel`` (rad/s²): accelerate, cruise,
    brake (``d/v + v/a``), or, when the speed limit is never reached (``d < v²/a``),
    accelerate and brake (``2·sqrt(d/a)``)."""
    d = np.abs(np.asarray(delta, dtype=np.float64))
    v, a = np.asarray(speed, dtype=np.float64), np.asarray(accel, dtype=np.float64)
    return np.asarray(np.where(d > v * v / a, d / v + v / a, 2.0 * np.sqrt(d / a)), dtype=np.float64)


@dataclass
class SelectorStats:
    """What :class:`BranchSelector` did (for logs and the bench).

    Attributes:
        seeds: Chains whose first-frame pose came from an atlas seed rather than from home.
        checks: Decisions taken after a tracking loss (each refines up to :data:`CANDIDATES`).
        switches: Decisions that moved a chain to another branch.
        switch_frames: The frames of the switches (where the servos start to change branch).
        moved_back: Switches moved before the tracking loss (:meth:`BranchSelector.where_to_switch`).
    """

    seeds: int = 0
    checks: int = 0
    switches: int = 0
    switch_frames: list[int] = field(default_factory=list)
    moved_back: int = 0


class BranchSelector:
    """Seeds the IK and moves it to a better branch after a tracking loss (see the module).

    Args:
        ik: The IK it steers (its bones, row weights and prior define the costs).
        directions: (T, B_all, 3) the take's lifted bone directions.
        active: (B_all,) bones with evidence.
        fps: Frame rate, Hz.
        ratio: The IK is lost when its chain cost exceeds ``ratio ×`` the atlas's best plus
            ``margin`` ...
        margin: ... the cost of every bone of the chain ``margin`` rad off the dancer's ...
        hold: ... for this long, s. It is also the time between two decisions for a chain.
        chains: :func:`find_chains` of the IK's bones, when the caller has them already.
        plan: Plan every chain's branches over the whole take
            (:func:`~robodance.retarget.plan.chain_plan`) and keep its IK on the plan's branch,
            instead of switching after a tracking loss.
        speed_margin: Fraction of each joint's ``max_speed`` the plan may use.
        travel: Offline only: a change of branch after a tracking loss starts where the servos'
            travel to the new branch costs least, up to :data:`LOOKBACK` before the loss
            (:meth:`where_to_switch`); the IK takes ``iterations`` steps per frame there, and the
            servos have ``speed`` and ``accel`` (J,) (rad/s, rad/s²; default the config's limits).
    """

    def __init__(self, ik: BoneIK, directions: F64, active: Bool, fps: float, *, ratio: float,
                 margin: float, hold: float, chains: list[Chain] | None = None, plan: bool = False,
                 speed_margin: float = 1.0, travel: bool = False, iterations: int = 2,
                 speed: F64 | None = None, accel: F64 | None = None) -> None:  # fmt: skip
        self.ik = ik
        self.travel = travel
        self.fps = fps
        self.iterations = iterations
        cfg = ik.rm.config
        self.speed = np.asarray(cfg.max_speed if speed is None else speed, dtype=np.float64)
        self.accel = np.asarray(cfg.max_accel if accel is None else accel, dtype=np.float64)
        self.ratio = ratio
        self.hold_frames = max(1, round(hold * fps))
        self.stats = SelectorStats()
        bones = ik.bones
        self.chains = find_chains(ik.rm, bones) if chains is None else chains
        # per chain, the cost of each of its bones `margin` rad off in the image: (w_k L_k margin)²
        self.margins = [sum((bones[k].weight * bones[k].length * margin) ** 2 for k in c.bones)
                        for c in self.chains]  # fmt: skip
        self.atlases = build_atlases(ik.rm, bones, self.chains, ik.row_weights, ik.prior_model)
        lengths = np.array([b.length for b in bones])
        idx = [b.index for b in bones]
        # (T, B, 3) weighted targets W_k L_k u_k of the IK's bones
        self.targets = directions[:, idx] * lengths[None, :, None] * ik.row_weights[None]
        self.active = active[idx]
        self.best = []
        self.best_cost = []
        for a in self.atlases:
            k = list(a.chain.bones)
            best = np.empty(directions.shape[0], dtype=np.int64)
            cost = np.empty(directions.shape[0])
            for t0 in range(0, directions.shape[0], _CHUNK):
                c = atlas_costs(a, self.targets[t0 : t0 + _CHUNK, k], self.active[k], depth=LOSS_DEPTH)
                i = np.argmin(c, axis=1)
                best[t0 : t0 + c.shape[0]] = i
                cost[t0 : t0 + c.shape[0]] = c[np.arange(c.shape[0]), i]
            self.best.append(best)
            self.best_cost.append(cost)
        self.directions = directions
        self.active_all = active
        #: (T, C) the IK's image cost per chain at each frame solved
        self.cost_history = np.zeros((directions.shape[0], len(self.chains)))
        self._lost = [0] * len(self.chains)
        self._quiet_until = [0] * len(self.chains)
        #: Per chain, its branch plan (None: unplanned, switched after a tracking loss).
        self.plans: list[ChainPlan | None] = [
            chain_plan(ik, c, directions, active, fps, speed_margin=speed_margin) if plan else None
            for c in self.chains
        ]

    def _candidates(self, a: Atlas, t: int, exclude: F64 | None, *, depth: bool) -> list[int]:
        k = list(a.chain.bones)
        c = atlas_costs(a, self.targets[t : t + 1, k], self.active[k], depth=depth)[0]
        return distinct_best(c, a.samples, CANDIDATES, exclude=exclude)

    def _refine(self, start: F64, directions: F64, active: Bool, dt: float, iterations: int) -> F64 | None:
        """The IK's pose for the frame from ``start`` (as for a first frame), or ``None`` when
        ``start`` is not clear of the robot's body (a seed inside it need not come out)."""
        import mink

        if not self.ik.clear(start):
            return None
        self.ik.reset(start)
        try:
            return self.ik.step(directions, active, dt, iterations, first=True)
        except mink.NoSolutionFound:
            return None

    def first_frame(self, directions: F64, active: Bool, dt: float, iterations: int) -> F64:
        """Solve frame 0: from home and from the atlas's distinct best cells; per chain the
        cheapest. Returns the (J,) pose the IK is left at."""
        home = self.ik.positions
        self.ik.reset(home)
        tries = [self.ik.step(directions, active, dt, iterations, first=True)]
        cands = [self._candidates(a, 0, None, depth=True) for a in self.atlases]
        for r in range(max((len(c) for c in cands), default=0)):
            start = home.copy()
            for a, c in zip(self.atlases, cands, strict=True):
                if r < len(c):
                    start[a.chain.joints] = a.samples[c[r]]
            ref = self._refine(start, directions, active, dt, iterations)
            if ref is not None:
                tries.append(ref)
        costs = np.array([self.ik.chain_costs(q, directions, active, self.chains) for q in tries])  # (R, C)
        out = tries[0].copy()
        for ci, a in enumerate(self.atlases):
            r = int(np.argmin(costs[:, ci]))
            self.stats.seeds += r > 0
            out[a.chain.joints] = tries[r][a.chain.joints]
        planned = [
            (a.chain.joints, p) for a, p in zip(self.atlases, self.plans, strict=True) if p is not None
        ]
        if planned:  # planned chains start on their plan's branch
            start = out.copy()
            for _, p in planned:
                start[p.joints] = p.poses[0]
            ref = self._refine(start, directions, active, dt, iterations)
            if ref is not None:
                for joints, _ in planned:
                    out[joints] = ref[joints]
        self.ik.reset(out)
        return out

    def _follow_plan(self, t: int, history: F64, dt: float, iterations: int) -> bool:
        """Restart the IK of every planned chain that has left its plan's branch at frame ``t``
        from the plan's pose (refined with the speed limit: it stays on that branch); whether
        ``history[t]`` changed."""
        start = history[t].copy()
        off = False
        for p in self.plans:
            if p is not None and float(np.max(np.abs(start[p.joints] - p.poses[t]))) > DISTINCT:
                start[p.joints] = p.poses[t]
                off = True
        if not off or not self.ik.clear(start):
            return False
        self.ik.reset(start)
        history[t] = self.ik.step(self.directions[t], self.active_all, dt, iterations)
        self.stats.switches += 1
        self.stats.switch_frames.append(t)
        return True

    def after_step(self, t: int, history: F64, dt: float, iterations: int) -> int | None:
        """After the IK solved frame ``t`` (``history[t]``, where the IK is): decide whether a chain
        is lost, and if so switch it to a better branch *from the frame its loss began*.

        Args:
            t: The frame just solved.
            history: (T, J) the IK's poses so far (rows up to ``t``); a switch rewrites one row.
            dt: Frame period, s.
            iterations: IK iterations for refining a candidate (as for a first frame).

        Returns:
            ``None``, or the frame ``t0`` the IK now restarts from: ``history[t0]`` holds the new
            branch's pose and the IK is there; the caller solves ``t0 + 1`` onward again.
            Offline, the robot can start the change of branch when the old one stopped fitting,
            not ``hold`` s later.
        """
        u, active = self.directions, self.active_all
        moved = self._follow_plan(t, history, dt, iterations)
        cur = self.ik.chain_costs(None, u[t], active, self.chains, depth=LOSS_DEPTH)
        self.cost_history[t] = cur
        resume: int | None = t if moved else None
        refined = False  # whether a candidate moved the IK away from history[t]
        for ci, a in enumerate(self.atlases):
            if t < self._quiet_until[ci] or self.plans[ci] is not None:
                continue
            lost = cur[ci] > self.ratio * self.best_cost[ci][t] + self.margins[ci]
            self._lost[ci] = self._lost[ci] + 1 if lost else 0
            if self._lost[ci] < self.hold_frames:
                continue
            self._lost[ci] = 0
            self._quiet_until[ci] = t + self.hold_frames
            self.stats.checks += 1
            t0 = max(t - self.hold_frames + 1, 1)
            q0 = history[t0]
            joints = a.chain.joints
            found: tuple[float, F64] | None = None
            for i in self._candidates(a, t0, q0[joints], depth=True):
                start = q0.copy()
                start[joints] = a.samples[i]
                refined = True
                ref = self._refine(start, u[t0], active, dt, iterations)
                if ref is None:
                    continue
                image = self.ik.chain_costs(ref, u[t0], active, [a.chain], depth=LOSS_DEPTH)[0]
                if self.ratio * image + self.margins[ci] >= self.cost_history[t0, ci]:
                    continue  # not clearly better than the branch it would leave
                full = self.ik.chain_costs(ref, u[t0], active, [a.chain], depth=True)[0]
                if found is None or full < found[0]:
                    found = (full, ref)
            if found is None:
                continue
            history[t0, joints] = found[1][joints]
            at = self.where_to_switch(a.chain, t0, history, dt) if self.travel else t0
            resume = t0 if resume is None else min(resume, t0)
            self.stats.switches += 1
            self.stats.moved_back += at < t0
            self.stats.switch_frames.append(at)
            log.debug("frame %d: chain %s changes branch (image cost %.3g before)", t0, joints.tolist(),
                      self.cost_history[t0, ci])  # fmt: skip
        if resume is None:
            if refined:
                self.ik.reset(history[t])
            return None
        self._lost = [0] * len(self.chains)
        self.ik.reset(history[resume])
        return resume

    def transit_frames(self, joints: I64, delta: F64) -> int:
        """Frames the servos need to move ``joints`` by ``delta`` (rad): the slowest joint's
        :func:`travel_time`, times :data:`TRANSIT_SLOWDOWN`, at least one frame."""
        seconds = travel_time(delta, self.speed[joints], self.accel[joints])
        return max(1, math.ceil(TRANSIT_SLOWDOWN * float(seconds.max(initial=0.0)) * self.fps))

    def where_to_switch(self, chain: Chain, t0: int, history: F64, dt: float) -> int:
        """Move the change of ``chain``'s branch from ``t0`` to an earlier frame where the new
        branch is nearer the old one, when that is cheaper; rewrites ``history`` (the new branch
        from there to ``t0``) and returns the frame of the change.

        The servos cannot jump: while they carry the arm from one branch to the other it points
        nowhere near the dancer, for as long as the travel takes (:meth:`transit_frames`).
        Offline, the change can happen anywhere before the loss: the new branch is followed
        backwards from ``t0`` by the IK, and the change goes to the frame ``s`` that minimises
        the travel's cost (``TRANSIT_COST`` bones-1-rad-off per frame of travel) plus what the
        new branch costs more than the old one over ``s..t0``. Where the branches meet (a
        straight arm, where the humeral twist is free) that is a change of branch the dancer
        does not see.
        """
        u, active, joints = self.directions, self.active_all, chain.joints
        first = max(1, t0 - round(LOOKBACK * self.fps))
        if first >= t0:
            return t0
        unit = sum((self.ik.bones[k].weight * self.ik.bones[k].length) ** 2 for k in chain.bones)
        travel = TRANSIT_COST * unit
        best = t0
        best_cost = travel * self.transit_frames(joints, history[t0, joints] - history[t0 - 1, joints])
        back = {t0: history[t0].copy()}
        self.ik.reset(history[t0])
        extra = 0.0  # what the new branch costs more than the old one over f..t0
        for f in range(t0 - 1, first - 1, -1):
            q = history[f].copy()
            q[joints] = self.ik.step(u[f], active, dt, self.iterations)[joints]
            back[f] = q
            extra += max(0.0, float(self.ik.chain_costs(q, u[f], active, [chain])[0]
                                    - self.ik.chain_costs(history[f], u[f], active, [chain])[0]))  # fmt: skip
            if extra >= best_cost:
                break  # further back only costs more
            c = extra + travel * self.transit_frames(joints, q[joints] - history[f - 1, joints])
            if c < best_cost:
                best, best_cost = f, c
        for f in range(best, t0):
            history[f, joints] = back[f][joints]
        return best
