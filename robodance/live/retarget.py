"""Causal retargeting: the offline retargeter's stages, one frame at a time, nothing from the future.

:class:`CausalRetargeter` turns each new pose frame into the IK's joint target with the same
pieces as :func:`robodance.retarget.retarget_poses` (:mod:`robodance.retarget.lifting`,
:class:`~robodance.retarget.ik.BoneIK`, the branch atlases of :mod:`robodance.retarget.branches`),
changed only where the offline pipeline looks ahead:

* the One-Euro filter runs forward only (:class:`~robodance.pose.signal.OneEuroStream`), no
  zero-phase pass; a missing keypoint holds its last value (a gap cannot be interpolated before
  its end is seen);
* the dancer's bone lengths and shoulder width are calibrated once, from frames known before the
  dance (the model's own primes, or a warm-up), not from the whole take;
* a chain that lost its branch changes branch at the frame the loss is confirmed, forward in time
  (offline it restarts from the frame the loss began).

:class:`StreamTracker` is the last stage, :class:`~robodance.retarget.motion.ServoTracker` in a
receding horizon: its state (position, speed, acceleration, last target) is carried from frame
to frame and can be saved and put back, so a window that fails its check is planned again from
the last frame that passed.

Both keep every state they carry in :meth:`snapshot`/:meth:`restore`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from robodance._types import F64, Bool
from robodance.errors import FormatError
from robodance.pose.sequence import PoseSequence
from robodance.pose.signal import OneEuroStream
from robodance.pose.skeleton import MIRROR, index_of
from robodance.retarget.branches import (
    CANDIDATES,
    BranchSelector,
    atlas_cost_floor,
    atlas_costs,
    distinct_best,
    find_chains,
)
from robodance.retarget.ik import BoneIK, robot_bones
from robodance.retarget.lifting import BONES, bone_directions, calibrate_lengths, prepare_keypoints
from robodance.retarget.motion import ServoTracker, TrackerStats
from robodance.retarget.pipeline import BRANCH_MARGIN, BRANCH_RATIO, resolve_options
from robodance.robot.config import RobotConfig
from robodance.robot.model import RobotModel, load_model

__all__ = ["CausalRetargeter", "StreamTracker", "TrackerState"]

log = logging.getLogger(__name__)

_NECK, _RS, _LS = index_of("neck"), index_of("r_shoulder"), index_of("l_shoulder")


class CausalRetargeter:
    """Pose frames in, IK joint targets out, one frame at a time (see the module docstring).

    Args:
        robot: The robot.
        fps: Frame rate of the frames it will get, Hz.
        calibration: Frames known before the dance (same frame kind as the stream) for the
            dancer's bone lengths and shoulder width.
        model: An already loaded model of ``robot``.
        **options: Retarget options as for :func:`~robodance.retarget.retarget_poses`
            (``zero_phase`` is ignored: the filter is causal).
    """

    def __init__(self, robot: RobotConfig, fps: float, calibration: PoseSequence, *,
                 model: RobotModel | None = None, **options: Any) -> None:  # fmt: skip
        opts = resolve_options(robot, options)
        self.opts = opts
        self.robot = robot
        self.fps = float(fps)
        self.dt = 1.0 / self.fps
        self.frame = calibration.frame
        self.rm = model if model is not None else load_model(robot)
        rm = self.rm
        weights = {"upper_arm": 1.0, "forearm": 1.0, "head": float(opts["head_weight"])}
        self.bones = robot_bones(rm, BONES, weights)
        proportional = {}
        if rm.shoulder_width > 0:
            proportional = {BONES[b.index].group: b.length / rm.shoulder_width
                            for b in self.bones if BONES[b.index].group == "head"}  # fmt: skip
        pts, good, usable, scale = prepare_keypoints(
            calibration, confidence=opts["confidence"], max_gap=0, min_cutoff=0.0, beta=0.0,
            d_cutoff=1.0, zero_phase=False,
        )  # fmt: skip
        arms = [all(usable[index_of(f"{s}_{k}")] for k in ("shoulder", "elbow", "wrist")) for s in "lr"]
        if not any(arms):
            raise FormatError("live retargeting: the calibration frames show no arm (shoulder, elbow, wrist)")
        self.scale = scale
        self.lengths = calibrate_lengths(pts, good, scale, BONES, proportional)
        self.active = np.array(
            [bool(usable[index_of(b.parent)] and usable[index_of(b.child)]) for b in BONES]
        )
        held = np.zeros(robot.num_joints, dtype=bool)
        self.chains = find_chains(rm, self.bones)
        for chain in self.chains:
            if not any(self.active[self.bones[k].index] for k in chain.bones):
                held[chain.joints] = True
        self.ik = BoneIK(rm, self.bones, depth_weight=float(opts["depth_weight"]),
                         posture_cost=opts["posture_cost"], collision=opts["collision"],
                         limit_margin=opts["limit_margin"], limit_cost=opts["limit_cost"],
                         limit_band=opts["limit_band"], held=held)  # fmt: skip
        self.mirror = bool(opts["mirror"])
        self._filter = OneEuroStream(self.fps, min_cutoff=float(opts["min_cutoff"]), beta=float(opts["beta"]),
                                     d_cutoff=float(opts["d_cutoff"]))  # fmt: skip
        self._filter_on = float(opts["min_cutoff"]) > 0
        self._last = np.zeros((len(MIRROR), 2))  # last seen body-plane point of each keypoint
        self._seen = np.zeros(len(MIRROR), dtype=bool)
        self._selector: BranchSelector | None = None
        self._lost = [0] * len(self.chains)
        self._quiet = [0] * len(self.chains)
        self.frames = 0
        self.switches = 0
        hold = max(1, round(float(opts["branch_hold"]) * self.fps))
        self._hold = hold
        self._branches = bool(opts["branches"]) and bool(self.bones)

    # -- state --------------------------------------------------------------------------------
    def snapshot(self) -> tuple[Any, ...]:
        """Everything the next frame depends on."""
        return (self._filter.state(), self._last.copy(), self._seen.copy(), self.ik.positions.copy(),
                list(self._lost), list(self._quiet), self.frames, self.switches, self.mirror)  # fmt: skip

    def restore(self, snap: tuple[Any, ...]) -> None:
        filt, last, seen, q, lost, quiet, frames, switches, mirror = snap
        self._filter.set_state(filt)
        self._last, self._seen = last.copy(), seen.copy()
        self.ik.reset(q)
        self._lost, self._quiet = list(lost), list(quiet)
        self.frames, self.switches, self.mirror = frames, switches, mirror

    # -- one frame ----------------------------------------------------------------------------
    def directions(self, keypoints: F64) -> F64:
        """(B, 3) bone directions of one (18, 3) frame, gated, held and filtered causally."""
        kp = np.asarray(keypoints, dtype=np.float64)
        yz = kp[:, :2].copy()
        if self.frame == "pixels":
            yz[:, 1] = -yz[:, 1]
        conf = kp[:, 2]
        if self.mirror:
            yz, conf = yz[MIRROR], conf[MIRROR]
            yz[:, 0] = -yz[:, 0]
        good = conf >= self.opts["confidence"]
        if not good[_NECK] and good[_RS] and good[_LS]:
            yz[_NECK], good[_NECK] = 0.5 * (yz[_RS] + yz[_LS]), True
        self._last[good] = yz[good]
        self._seen |= good
        pts = self._last / self.scale
        if self._filter_on:
            pts = self._filter(pts)
        out: F64 = bone_directions((pts * self.scale)[None], self.lengths, BONES)[0]
        return out

    def step(self, keypoints: F64) -> F64:
        """The IK's (J,) joint target for the next pose frame (18, 3)."""
        u = self.directions(keypoints)
        active = self.active & np.array([bool(self._seen[index_of(b.parent)] and self._seen[index_of(b.child)])
                                         for b in BONES])  # fmt: skip
        opts = self.opts
        if self.frames == 0:
            if self._branches:
                self._selector = BranchSelector(self.ik, u[None], active, self.fps, ratio=BRANCH_RATIO,
                                                margin=BRANCH_MARGIN, hold=float(opts["branch_hold"]),
                                                chains=self.chains)  # fmt: skip
                q = self._selector.first_frame(u, active, self.dt, opts["first_iterations"])
            else:
                q = self.ik.step(u, active, self.dt, opts["first_iterations"], first=True)
        else:
            q = self.ik.step(u, active, self.dt, opts["iterations"])
            if self._selector is not None:
                q = self._forward_branch(q, u, active)
        self.frames += 1
        return np.asarray(q, dtype=np.float64).copy()

    def _forward_branch(self, q: F64, u: F64, active: Bool) -> F64:
        """After a tracking loss confirmed now, move a chain to a clearly better branch now."""
        sel = self._selector
        assert sel is not None
        idx = [b.index for b in self.bones]
        lengths = np.array([b.length for b in self.bones])
        targets = u[idx] * lengths[:, None] * self.ik.row_weights
        act = active[idx]
        cur = self.ik.chain_costs(None, u, active, self.chains, depth=False)
        out = q.copy()
        moved = False
        for ci, a in enumerate(sel.atlases):
            if self.frames < self._quiet[ci]:
                continue
            k = list(a.chain.bones)
            if (
                cur[ci]
                <= BRANCH_RATIO * atlas_cost_floor(a, targets[k], act[k], depth=False) + sel.margins[ci]
            ):
                self._lost[ci] = 0  # not lost whatever the atlas's best cell costs (most frames)
                continue
            costs = atlas_costs(a, targets[None, k], act[k], depth=False)[0]
            best = float(costs.min())
            lost = cur[ci] > BRANCH_RATIO * best + sel.margins[ci]
            self._lost[ci] = self._lost[ci] + 1 if lost else 0
            if self._lost[ci] < self._hold:
                continue
            self._lost[ci] = 0
            self._quiet[ci] = self.frames + self._hold
            joints = a.chain.joints
            full = atlas_costs(a, targets[None, k], act[k], depth=True)[0]
            found: tuple[float, F64] | None = None
            for i in distinct_best(full, a.samples, CANDIDATES, exclude=out[joints]):
                start = out.copy()
                start[joints] = a.samples[i]
                ref = sel._refine(start, u, active, self.dt, self.opts["first_iterations"])
                if ref is None:
                    continue
                image = self.ik.chain_costs(ref, u, active, [a.chain], depth=False)[0]
                if BRANCH_RATIO * image + sel.margins[ci] >= cur[ci]:
                    continue
                cost = self.ik.chain_costs(ref, u, active, [a.chain], depth=True)[0]
                if found is None or cost < found[0]:
                    found = (cost, ref)
            if found is not None:
                out[joints] = found[1][joints]
                self.switches += 1
                moved = True
                log.debug("live frame %d: chain %s changes branch", self.frames, joints.tolist())
        self.ik.reset(out)
        if moved:
            return out
        return q


@dataclass(frozen=True)
class TrackerState:
    """Where the servo tracker is: position, speed, last acceleration, last target (J,) each."""

    q: F64
    v: F64
    a: F64
    target: F64


class StreamTracker:
    """:class:`~robodance.retarget.motion.ServoTracker`, frame by frame, its state carried.

    Args:
        rm: The robot model.
        fps: Frame rate, Hz.
        opts: Resolved retarget options (speed, torque and limit margins, collision).
        start: The first frame's position (J,) rad; the robot is at rest there.
    """

    def __init__(self, rm: RobotModel, fps: float, opts: dict[str, Any], start: F64) -> None:
        self.tracker = ServoTracker(rm, fps, speed_margin=float(opts["speed_margin"]),
                                    torque_margin=float(opts["torque_margin"]),
                                    limit_margin=float(opts["limit_margin"]),
                                    collision=bool(opts["collision"]))  # fmt: skip
        q0 = np.clip(np.asarray(start, dtype=np.float64), self.tracker.lower, self.tracker.upper)
        zero = np.zeros_like(q0)
        self.state = TrackerState(q0, zero, zero, q0)
        self.stats = TrackerStats()

    def step(self, target: F64) -> F64:
        """The next frame (J,) rad toward ``target`` within speed, acceleration, torque and clearance."""
        s = self.state
        q, v, a = self.tracker.step(s.q, s.v, s.a, target, s.target, self.stats)
        q = np.clip(q, self.tracker.rm.config.lower, self.tracker.rm.config.upper)
        self.state = TrackerState(q, v, a, np.asarray(target, dtype=np.float64).copy())
        self.stats.frames += 1
        return q

    def at_rest(self, tol: float = 1e-3) -> bool:
        """Whether the last two frames are still (speed below ``tol`` rad/s on every joint)."""
        return bool(
            np.max(np.abs(self.state.v), initial=0.0) < tol and np.max(np.abs(self.state.a)) < 1e3 * tol
        )
