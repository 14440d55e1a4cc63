"""``retarget_poses``: a 2-D keypoint dance -> a choreography of this robot's joint angles.

Stages (``docs/retargeting.md`` has the maths and the measured accuracy):

1. gate keypoints by confidence, fill short gaps, hold long ones; One-Euro filter (zero-phase);
2. self-calibrate the dancer's bone lengths and lift each bone to a 3-D unit direction: its image
   direction from the 2-D, its lean out of the image from the input's 3-D points where it has
   them (``depth="auto"``), else an "in front" foreshortening depth prior
   (:mod:`robodance.retarget.lifting`);
3. per frame, mink IK on the robot's own MJCF pulls each robot bone along the dancer's direction,
   with the robot's own lengths, within joint limits, speed limits and (optionally) self-collision
   (:mod:`robodance.retarget.ik`), warm-started from the previous frame; the head follows the
   dancer's neck-to-nose bone through whatever joints move the robot's nose site
   (:mod:`robodance.retarget.head`);
4. follow the IK's trajectory within the servos' speed, acceleration and torque and the robot's
   self-collision clearance, frame by frame (:class:`~robodance.retarget.motion.ServoTracker`),
   inside the position limits less ``limit_margin``;
5. check the result with the feasibility checker (``verify``): the choreography's
   ``source["feasibility"]`` says what it found.

Options come from three places, later ones winning: the defaults below, the robot config's
``[retarget]`` table, and keyword arguments.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from typing import Any, Final

import numpy as np

from robodance.errors import ConfigError, FormatError, UsageError
from robodance.pose.sequence import PoseSequence
from robodance.progress import progress
from robodance.retarget.branches import BranchSelector, find_chains
from robodance.retarget.follow import FOLLOW, MOUNTS, follow_mirror, robot_arm_side, upright
from robodance.retarget.head import head_joints
from robodance.retarget.ik import BoneIK, robot_bones
from robodance.retarget.lifting import BONES, DEPTH_SOURCES, lift
from robodance.retarget.motion import ServoTracker
from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import check_feasibility
from robodance.robot.model import RobotModel, load_model

__all__ = ["DEFAULT_OPTIONS", "METHOD", "resolve_options", "retarget_poses"]

log = logging.getLogger(__name__)

METHOD: Final[str] = (
    "robodance.retarget: bone directions (image plane from 2-D; depth from 3-D points or a foreshortening prior) + mink IK"
)

#: A chain's IK is lost when its cost exceeds this many times the best pose of its atlas ...
BRANCH_RATIO: Final[float] = 2.0
#: ... plus the cost of each of its bones this many rad off (see robodance.retarget.branches).
BRANCH_MARGIN: Final[float] = 0.05

#: Every option with its default. Units: s, Hz, rad, m; weights are relative.
DEFAULT_OPTIONS: Final[dict[str, Any]] = {
    "confidence": 0.3,  # keypoints below this confidence are missing
    "max_gap": 0.2,  # s; longer gaps hold the last value instead of interpolating
    "min_cutoff": 2.0,  # Hz, One-Euro cutoff at rest (0 disables the filter)
    "beta": 0.5,  # One-Euro speed coefficient, per shoulder width per second
    "d_cutoff": 1.0,  # Hz, One-Euro speed-estimate cutoff
    "zero_phase": True,  # run the One-Euro filter forward and backward (offline)
    "mirror": False,  # swap the dancer's left and right
    "follow": "mapped",  # a single arm follows: mapped (same-named keypoints), right_arm, left_arm, auto
    "arm_mount": "hanging",  # a single arm: hanging (follows directions as they are) or upright (down <-> up)
    "depth": "auto",  # bone depth from: auto (3-D points where the input has them, else the prior), 3d, prior
    "depth_weight": 0.3,  # weight of the depth prior against the image-plane components
    "depth_weight_3d": 0.3,  # weight of the depth rows when the depth comes from 3-D points
    "posture_cost": 0.001,  # pull toward the neutral posture (home, clipped into the middle half of the range)
    "limit_cost": 0.05,  # limit avoidance: a joint at its limit costs like a bone this many rad off
    "limit_band": 0.15,  # rad; limit avoidance acts this close to each limit (at most a quarter of the range)
    "branches": True,  # seed the IK from the best distinct branches and switch after a tracking loss
    "image_angles": "auto",  # follow the bones' angles in the image (BoneAngleTask): auto (a single upright arm), on, off
    "branch_plan": "auto",  # plan each chain's branch over the whole take (robodance.retarget.plan): auto (a single arm), on, off
    "branch_hold": 0.3,  # s; a tracking loss must last this long, and decisions are this far apart
    "branch_travel": True,  # offline: start a change of branch where the servos' travel costs least
    "head_weight": 0.5,  # weight of the head bone against the arm bones
    "iterations": 2,  # IK iterations per frame
    "first_iterations": 60,  # IK iterations for the first frame (from home, no speed limit)
    "collision": True,  # keep collision geoms 1 cm apart (IK ClearanceLimit and the servo tracker)
    "speed_margin": 0.95,  # use this fraction of each joint's max_speed and max_accel
    "torque_margin": 0.9,  # use this fraction of each joint's max_torque (0: no torque budget)
    "limit_margin": 0.01,  # rad, keep this far inside each joint's position limits
    "verify": True,  # check the result with robodance.robot.feasibility (logs a warning if infeasible)
}
_TYPES: Final[dict[str, type | tuple[type, ...]]] = {
    k: (
        bool
        if isinstance(v, bool)
        else str
        if isinstance(v, str)
        else int
        if isinstance(v, int)
        else (int, float)
    )
    for k, v in DEFAULT_OPTIONS.items()
}
_CHOICES: Final[dict[str, tuple[str, ...]]] = {
    "depth": DEPTH_SOURCES,
    "follow": FOLLOW,
    "arm_mount": MOUNTS,
    "branch_plan": ("auto", "on", "off"),
    "image_angles": ("auto", "on", "off"),
}
_RANGES: Final[dict[str, tuple[float, float]]] = {
    "confidence": (0.0, 1.0), "max_gap": (0.0, math.inf), "min_cutoff": (0.0, math.inf),
    "beta": (0.0, math.inf), "d_cutoff": (1e-6, math.inf), "depth_weight": (0.0, 10.0),
    "depth_weight_3d": (0.0, 10.0),
    "posture_cost": (0.0, 10.0), "limit_cost": (0.0, 10.0), "limit_band": (0.0, 1.0),
    "branch_hold": (0.0, 60.0), "head_weight": (0.0, 10.0), "iterations": (1, 50),
    "first_iterations": (1, 1000), "speed_margin": (0.1, 1.0), "torque_margin": (0.0, 1.0),
    "limit_margin": (0.0, 0.2),
}  # fmt: skip


def _check(
    options: Mapping[str, Any], where: str, error: type[ConfigError] | type[UsageError]
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key not in DEFAULT_OPTIONS:
            raise error(f"{where}: unknown retarget option {key!r}; valid: {', '.join(DEFAULT_OPTIONS)}")
        typ = _TYPES[key]
        ok = isinstance(value, typ) and (typ is bool or not isinstance(value, bool))
        if key in _CHOICES and value not in _CHOICES[key]:
            raise error(
                f"{where}: retarget option {key} must be one of {', '.join(_CHOICES[key])}, got {value!r}"
            )
        if not ok:
            want = "true or false" if typ is bool else "an integer" if typ is int else "a number"
            raise error(f"{where}: retarget option {key} must be {want}, got {value!r}")
        if key in _RANGES:
            lo, hi = _RANGES[key]
            if not (math.isfinite(float(value)) and lo <= value <= hi):
                raise error(f"{where}: retarget option {key} must lie in [{lo:g}, {hi:g}], got {value!r}")
        out[key] = value
    return out


def resolve_options(robot: RobotConfig, options: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults < the robot's ``[retarget]`` table < ``options``, each validated."""
    where = str(robot.path or robot.name)
    return {**DEFAULT_OPTIONS, **_check(robot.retarget, f"{where}: [retarget]", ConfigError),
            **_check(options, "retarget", UsageError)}  # fmt: skip


def retarget_poses(poses: PoseSequence, robot: RobotConfig, *, source_file: str | None = None,
                   model: RobotModel | None = None, **options: Any) -> Choreography:  # fmt: skip
    """Retarget a 2-D keypoint dance to ``robot``.

    Args:
        poses: COCO-18 keypoints, ``"pixels"`` (y down) or ``"normalized"`` (y up).
        robot: The robot config; its MJCF is loaded and checked against it.
        source_file: Recorded in the choreography's ``source`` (the pose file's path).
        model: An already loaded model of ``robot`` (saves compiling it again).
        **options: Overrides of :data:`DEFAULT_OPTIONS`.

    Returns:
        A :class:`Choreography` at the input's fps, one frame per input frame, joints in config
        order, within the config's limits, speeds and accelerations.

    Raises:
        FormatError: the poses have no frames, or no usable arm keypoints.
        ConfigError: the robot's MJCF does not load or does not match the config, or its
            ``[retarget]`` table is invalid.
        UsageError: an unknown or invalid option.
    """
    opts = resolve_options(robot, options)
    where = source_file or "poses"
    if poses.num_frames == 0:
        raise FormatError(f"{where}: has no frames; nothing to retarget")
    rm = model if model is not None else load_model(robot)
    t0 = time.perf_counter()
    weights = {"upper_arm": 1.0, "forearm": 1.0, "head": float(opts["head_weight"])}
    bones = robot_bones(rm, BONES, weights)
    # The head's length cannot be calibrated from foreshortening (see calibrate_lengths): give the
    # dancer the robot's head length per shoulder width.
    proportional = {}
    if rm.shoulder_width > 0:
        proportional = {BONES[b.index].group: b.length / rm.shoulder_width
                        for b in bones if BONES[b.index].group == "head"}  # fmt: skip
    # Arm mode: a single arm follows the dancer arm `follow` picks (mirrored when it is the other side).
    flip, followed_arm = follow_mirror(str(opts["follow"]), set(rm.sites), poses,
                                       confidence=float(opts["confidence"]), where=str(robot.path or robot.name))  # fmt: skip
    mirror = bool(opts["mirror"]) != flip
    lifted = lift(
        poses, confidence=opts["confidence"], max_gap=round(opts["max_gap"] * poses.fps),
        min_cutoff=opts["min_cutoff"], beta=opts["beta"], d_cutoff=opts["d_cutoff"],
        zero_phase=opts["zero_phase"], mirror=mirror, bones=BONES, proportional=proportional,
        where=where, depth=opts["depth"],
    )  # fmt: skip
    flipped = upright(str(opts["arm_mount"]), set(rm.sites), where=str(robot.path or robot.name))
    # A single arm cannot turn its bones along the dancer's in 3-D: it follows their angles in the
    # image (BoneAngleTask) and plans its branches over the take (robodance.retarget.plan).
    single_arm = robot_arm_side(set(rm.sites)) is not None
    plan = opts["branch_plan"] == "on" or (opts["branch_plan"] == "auto" and single_arm)
    # (The angle task is for an arm standing up: hung, a desk arm points into its table, and
    # there the angles made it worse: SO-ARM100 52 deg median against 7.3 on the corpus take.)
    angles = opts["image_angles"] == "on" or (opts["image_angles"] == "auto" and single_arm and flipped)
    if flipped:  # an arm standing on its base follows the dancer's arm turned upside down
        lifted = dataclasses.replace(lifted, directions=lifted.directions * np.array([1.0, 1.0, -1.0]))
    # With 3-D points the depth rows are data, not a weak prior.
    depth_weight = float(opts["depth_weight_3d"] if lifted.depth == "3d" else opts["depth_weight"])
    held = np.zeros(robot.num_joints, dtype=bool)  # joints of chains whose bones are never seen
    chains = find_chains(rm, bones)
    for chain in chains:
        if not any(lifted.active[bones[k].index] for k in chain.bones):
            held[chain.joints] = True
    ik = BoneIK(rm, bones, depth_weight=depth_weight, posture_cost=opts["posture_cost"],
                collision=opts["collision"], limit_margin=opts["limit_margin"],
                limit_cost=opts["limit_cost"], limit_band=opts["limit_band"], held=held,
                image_angles=angles)  # fmt: skip
    dt = 1.0 / poses.fps
    t_count = poses.num_frames
    selector = None
    if opts["branches"] and bones and t_count:
        selector = BranchSelector(ik, lifted.directions, lifted.active, poses.fps, ratio=BRANCH_RATIO,
                                  margin=BRANCH_MARGIN, hold=opts["branch_hold"], chains=chains,
                                  plan=plan, speed_margin=float(opts["speed_margin"]),
                                  travel=bool(opts["branch_travel"]), iterations=int(opts["iterations"]),
                                  speed=float(opts["speed_margin"]) * robot.max_speed,
                                  accel=float(opts["speed_margin"]) * robot.max_accel)  # fmt: skip
    q = np.empty((t_count, robot.num_joints))
    u, active = lifted.directions, lifted.active
    bar = progress(range(t_count), total=t_count, desc=f"retarget {robot.name}", unit="frame")
    done = 0  # frames reported to the progress bar
    t = 0
    while t < t_count:
        if t == 0:
            if selector is not None:
                q[t] = selector.first_frame(u[t], active, dt, opts["first_iterations"])
            else:
                q[t] = ik.step(u[t], active, dt, opts["first_iterations"], first=True)
        else:
            q[t] = ik.step(u[t], active, dt, opts["iterations"])
            if selector is not None:
                resume = selector.after_step(t, q, dt, opts["first_iterations"])
                if resume is not None:  # a chain changed branch at frame `resume`: solve on from there
                    t = resume
        t += 1
        while done < t:
            next(bar, None)
            done += 1
    for _ in bar:  # close the bar
        pass
    if selector is not None:
        log.debug("branches: %s", selector.stats)
    tracker = ServoTracker(rm, poses.fps, speed_margin=float(opts["speed_margin"]),
                           torque_margin=float(opts["torque_margin"]), limit_margin=float(opts["limit_margin"]),
                           collision=bool(opts["collision"]))  # fmt: skip
    q, stats = tracker.run(q)
    log.debug("servo tracker: %s", stats)
    q = np.clip(q, robot.lower, robot.upper)  # rounding only: the tracker already stays inside
    chor = Choreography(robot=robot.name, joints=robot.joint_names, positions=q, fps=poses.fps)
    feasibility = "not checked"
    if opts["verify"]:
        report = check_feasibility(chor, robot)
        feasibility = report.summary()
        if not report.ok:
            log.warning("%s: the retargeted dance is not feasible on %s: %s", where, robot.name, feasibility)
    elapsed = time.perf_counter() - t0
    log.debug(
        "retargeted %d frames in %.2f s (%.0f frames/s)", t_count, elapsed, t_count / max(elapsed, 1e-9)
    )
    followed = [b.name for b in bones if lifted.active[b.index]]
    source: dict[str, Any] = {
        "kind": "poses",
        "file": source_file,
        "fps": poses.fps,
        "frames": t_count,
        "frame": poses.frame,
        "method": METHOD,
        "options": opts,
        "bones": followed,
        "head_joints": list(head_joints(rm)),
        "dancer_bone_lengths": {k: round(v / lifted.scale, 4) for k, v in lifted.lengths.items()},
        "depth": {"source": lifted.depth, "share_3d": round(lifted.depth_share, 4), "weight": depth_weight},
        "feasibility": feasibility,
        "mirrored": mirror,
        "upright": flipped,
    }
    if followed_arm is not None:
        source["followed_arm"] = followed_arm
    if selector is not None:
        st = selector.stats
        source["branches"] = {"seeded_chains": st.seeds, "checks": st.checks, "switches": st.switches,
                              "moved_back": st.moved_back, "switch_frames": list(st.switch_frames)}  # fmt: skip
    if isinstance(poses.metadata.get("source"), str | dict):
        source["poses_source"] = poses.metadata["source"]
    return dataclasses.replace(chor, source=source)
