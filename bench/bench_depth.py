"""Depth: how well the robot's 3-D bones follow the dancer's, by where the depth comes from.

    python bench/bench_depth.py [--quick] [--minutes 1]
    python bench/bench_depth.py --breakdown [--robots robodancer] [--sample 4]

For the shared Kinect takes (``../shared/data/bharatanatyam-kinect/``; skipped with a message when
absent) and the procedural corpus (its 3-D truth is noise-free; its 2-D has detector noise), per
robot and depth source (the ``depth`` retarget option, plus the takes imported with their mirrored
labels as written, ``--sides as-is``, as every figure before the anatomy check was):

* 3-D: the angle between each dancer arm bone and the robot's, in 3-D
  (:func:`robodance.retarget.metrics.bone_angle_errors_3d`): median, p90, share over 30°;
* depth sign: of the frames where the dancer's bone is more than 20° out of the image plane, the
  share in which the robot's bone leans the same way (toward or away from the camera);
* 2-D: the front-view arm-bone angle of ``bench_retarget.py``.

Goals on the Kinect takes with their 3-D points: median 3-D arm-bone error ≤ 3°, p90 ≤ 10°, 2-D
unchanged or better than the prior's.

``--breakdown`` (section depth-breakdown) says where the error comes from, per bone-frame of the
Kinect takes: what the retargeter asks for (the lifted directions), the IK's trajectory, and the
servo tracker's (the choreography); and for each bone-frame more than 10° off in the end, the
first stage that is: the asked direction; out of reach (the best static pose the IK finds from
the atlas's distinct best cells, ignoring speed, is more than 10° off); the IK's path (branch or
its speed limit); the tracker's speed and acceleration limits, its torque budget, or its
clearance (the IK's trajectory run through the tracker with each added in turn).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._common import SHARED_DATA, verdict, write_section

ROBOTS = ("robodancer", "marionette")
ARMS = ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm")
ARM_ENDS = {"r_upper_arm": ("r_shoulder", "r_elbow"), "r_forearm": ("r_elbow", "r_wrist"),
            "l_upper_arm": ("l_shoulder", "l_elbow"), "l_forearm": ("l_elbow", "l_wrist")}  # fmt: skip


def depth_sign_agreement(dancer: Any, robot: Any, *, out_of_plane_deg: float = 20.0) -> tuple[int, int]:
    """(right, judged): arm-bone frames where the dancer's bone leans more than ``out_of_plane_deg``
    out of the image plane, and how many of them the robot's bone leans the same way."""
    from robodance.pose.skeleton import index_of

    a, b = dancer.keypoints_3d.astype(np.float64), robot.keypoints_3d.astype(np.float64)
    right = judged = 0
    for p, c in ARM_ENDS.values():
        ip, ic = index_of(p), index_of(c)
        ok = (dancer.confidence[:, ip] >= 0.3) & (dancer.confidence[:, ic] >= 0.3)
        va, vb = a[ok, ic] - a[ok, ip], b[ok, ic] - b[ok, ip]
        sin_a = va[:, 2] / np.maximum(np.linalg.norm(va, axis=-1), 1e-9)
        out = np.abs(sin_a) > np.sin(np.radians(out_of_plane_deg))
        judged += int(out.sum())
        right += int((np.sign(vb[out, 2]) == np.sign(va[out, 2])).sum())
    return right, judged


def evaluate(seqs: list[Any], robot: str, **options: Any) -> dict[str, Any]:
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.retarget.metrics import bone_angle_errors, bone_angle_errors_3d
    from robodance.robot.config import load_robot

    cfg = load_robot(robot)
    rm = load_model(cfg)
    e2: list[np.ndarray] = []
    e3: list[np.ndarray] = []
    right = judged = frames = 0
    seconds = 0.0
    sources: set[str] = set()
    for s in seqs:
        t0 = time.perf_counter()
        chor = retarget_poses(s, cfg, model=rm, verify=False, **options)
        seconds += time.perf_counter() - t0
        frames += s.num_frames
        sources.add(chor.source["depth"]["source"])
        back = forward_keypoints(cfg, chor.positions, s.fps, model=rm)
        e2 += [v for k, v in bone_angle_errors(s, back).items() if k in ARMS]
        e3 += [v for k, v in bone_angle_errors_3d(s, back).items() if k in ARMS]
        r, j = depth_sign_agreement(s, back)
        right, judged = right + r, judged + j
    a2, a3 = np.concatenate(e2), np.concatenate(e3)
    return {
        "frames": frames,
        "fps": frames / seconds,
        "depth_source": sorted(sources),
        "2d": {"median": float(np.median(a2)), "p90": float(np.percentile(a2, 90))},
        "3d": {
            "median": float(np.median(a3)),
            "p90": float(np.percentile(a3, 90)),
            "over_30": float((a3 > 30).mean()),
        },
        "depth_sign": {"right": right, "judged": judged, "share": right / max(judged, 1)},
    }


def input_errors(seqs: list[Any], short_in_image: float = 0.15, depth: str = "3d") -> dict[str, Any]:
    """What the retargeter *asks* the robot for (no IK): the 3-D angle between its bone directions
    and the dancer's 3-D bones, and the image angle between them and the dancer's 2-D bones, with
    bones whose image is shorter than ``short_in_image`` of their length taken wholly from 3-D
    (1.01: every bone wholly from 3-D). ``depth`` is the retarget option; for anything but
    ``3d`` the lift sees the 2-D only (the 3-D points are the truth it is judged against). Also
    the depth-sign share right where the dancer's bone is > 20° out of the image plane, and the
    lifting time."""
    import robodance.retarget.lifting as lf
    from robodance.pose.sequence import PoseSequence
    from robodance.pose.skeleton import index_of
    from robodance.retarget.pipeline import DEFAULT_OPTIONS as opt

    saved = lf._SHORT_IN_IMAGE
    lf._SHORT_IN_IMAGE = short_in_image  # type: ignore[misc]
    e3: list[np.ndarray] = []
    e2: list[np.ndarray] = []
    right = judged = frames = 0
    seconds = 0.0
    try:
        for s in seqs:
            truth = lf.robot_frame_3d(s)
            seen_by = s if depth == "3d" else PoseSequence(
                keypoints=s.keypoints, fps=s.fps, frame=s.frame, image_size=s.image_size)  # fmt: skip
            t0 = time.perf_counter()
            got = lf.lift(seen_by, confidence=opt["confidence"], max_gap=round(opt["max_gap"] * s.fps),
                          min_cutoff=opt["min_cutoff"], beta=opt["beta"], d_cutoff=opt["d_cutoff"],
                          zero_phase=opt["zero_phase"], mirror=False, depth=depth)  # fmt: skip
            seconds += time.perf_counter() - t0
            frames += s.num_frames
            plane = lf.body_plane(s)
            for k, b in enumerate(lf.BONES[:4]):
                p, c = index_of(b.parent), index_of(b.child)
                seen = (s.confidence[:, p] >= 0.3) & (s.confidence[:, c] >= 0.3)
                v = truth[seen, c] - truth[seen, p]
                v /= np.linalg.norm(v, axis=-1, keepdims=True)
                u = got.directions[seen, k]
                e3.append(np.degrees(np.arccos(np.clip(np.sum(v * u, axis=-1), -1.0, 1.0))))
                img = plane[seen, c] - plane[seen, p]
                cross = img[:, 0] * u[:, 2] - img[:, 1] * u[:, 1]
                e2.append(np.degrees(np.abs(np.arctan2(cross, np.sum(img * u[:, 1:], axis=-1)))))
                out = np.abs(v[:, 0]) > np.sin(np.radians(20.0))
                judged += int(out.sum())
                right += int((np.sign(u[out, 0]) == np.sign(v[out, 0])).sum())
    finally:
        lf._SHORT_IN_IMAGE = saved  # type: ignore[misc]
    a3, a2 = np.concatenate(e3), np.concatenate(e2)
    return {"3d": [float(np.median(a3)), float(np.percentile(a3, 90))],
            "2d": [float(np.median(a2)), float(np.percentile(a2, 90))],
            "over_30": float((a3 > 30).mean()), "sign": [right, judged],
            "lift_fps": frames / max(seconds, 1e-9)}  # fmt: skip


def _row(label: str, robot: str, r: dict[str, Any]) -> str:
    return (f"| {label} | {robot} | {r['3d']['median']:.2f}° | {r['3d']['p90']:.1f}° | {100 * r['3d']['over_30']:.1f}% | "
            f"{100 * r['depth_sign']['share']:.1f}% of {r['depth_sign']['judged']:,} | {r['2d']['median']:.2f}° | "
            f"{r['2d']['p90']:.1f}° | {r['fps']:,.0f} |")  # fmt: skip


HEADER = (
    "| depth from | robot | 3-D median | 3-D p90 | 3-D > 30° | depth sign right (bone > 20° out of plane) "
    "| 2-D median | 2-D p90 | frames/s |\n|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=1.0, help="procedural corpus length (default 1)")
    ap.add_argument("--quick", action="store_true", help="3 Kinect takes, robodancer only")
    ap.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated robots (default both)")
    ap.add_argument("--input-only", action="store_true",
                    help="only what the retargeter asks for on the Kinect takes (no IK; section depth-input)")  # fmt: skip
    ap.add_argument("--breakdown", action="store_true",
                    help="where the 3-D error comes from, per bone-frame of the Kinect takes (section depth-breakdown)")  # fmt: skip
    ap.add_argument("--sample", type=int, default=4,
                    help="--breakdown: test the reach of every N-th frame with a bone > 10° off (default 4)")  # fmt: skip
    ap.add_argument("--lifter", action="store_true",
                    help="the learned lifter against the prior from 2-D only, no IK, and its speed (section depth-lifter)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.input_only:
        return _input_only()
    if args.lifter:
        return _lifter(args.quick)
    if args.breakdown:
        return _breakdown(args.robots.split(",")[0] if args.robots else ROBOTS[0], args.sample, args.quick)

    from robodance import progress
    from robodance.pose.corpus import synthesize
    from robodance.pose.loaders import load_sequences

    progress.set_enabled(False)
    robots = ROBOTS[:1] if args.quick else tuple(args.robots.split(","))
    data: dict[str, Any] = {"goal_3d_median_deg": 3.0, "goal_3d_p90_deg": 10.0}
    md: list[str] = []
    variants: dict[str, dict[str, Any]] = {
        "the prior (in front)": {"depth": "prior"},
        "3-D points": {"depth": "3d"},
    }
    kinect_dir = SHARED_DATA / "bvh"
    if kinect_dir.is_dir():
        files = sorted(kinect_dir.glob("*.bvh"))[: 3 if args.quick else None]
        fixed = [s for f in files for s in load_sequences(f)]
        as_written = [s for f in files for s in load_sequences(f, sides="as-is")]
        res: dict[str, dict[str, Any]] = {}
        for robot in robots:
            res[f"mirrored labels as written, the prior|{robot}"] = evaluate(as_written, robot, depth="prior")
            for label, opts in variants.items():
                res[f"{label}|{robot}"] = evaluate(fixed, robot, **opts)
        data["kinect"] = res
        n = sum(s.num_frames for s in fixed)
        best = {r: res[f"3-D points|{r}"] for r in robots}
        ok = all(v["3d"]["median"] <= 3.0 and v["3d"]["p90"] <= 10.0 for v in best.values())
        ok_2d = all(
            best[r]["2d"]["median"] <= res[f"the prior (in front)|{r}"]["2d"]["median"] + 0.05 for r in robots
        )
        md.append(
            f"### Kinect takes ({len(files)} takes, {n:,} frames; left/right fixed by the anatomy check)\n\n"
            + HEADER + "\n" + "\n".join(_row(k.split("|")[0], k.split("|")[1], v) for k, v in res.items())
            + f"\n\nGoal with 3-D points (median ≤ 3°, p90 ≤ 10°): {verdict(ok)}; "
            f"2-D unchanged or better than with the prior (within 0.05°): {verdict(ok_2d)}."
        )  # fmt: skip
    else:
        print(f"bench_depth: {kinect_dir} not found; skipping the Kinect evaluation", file=sys.stderr)
        md.append("### Kinect takes\n\nSkipped: the shared data set is not on this machine.")
    corpus = synthesize(args.minutes, 0)
    res_c = {
        f"{label}|{robot}": evaluate(corpus, robot, **opts)
        for robot in robots
        for label, opts in variants.items()
    }
    data["corpus"] = res_c
    md.append(
        f"### Procedural corpus ({args.minutes:g} min, seed 0; noisy 2-D, noise-free 3-D)\n\n" + HEADER + "\n"
        + "\n".join(_row(k.split("|")[0], k.split("|")[1], v) for k, v in res_c.items())
    )  # fmt: skip
    md.append(
        "3-D: angle between the dancer's and the robot's arm bones in 3-D; 2-D: in the front view. "
        "Retargeted with the defaults (feasibility check off: it does not change the angles). "
        "`python bench/bench_depth.py` reproduces it."
    )
    path = write_section("depth", "Depth (3-D arm bones)", "\n\n".join(md), data)
    print(path.read_text())
    return 0


def _input_only() -> int:
    from robodance.pose.loaders import load_sequences

    kinect_dir = SHARED_DATA / "bvh"
    if not kinect_dir.is_dir():
        print(f"bench_depth: {kinect_dir} not found; nothing to measure", file=sys.stderr)
        return 0
    seqs = load_sequences(kinect_dir)
    res = {f"{t:g}": input_errors(seqs, t) for t in (0.15, 0.5, 1.01)}
    label = {"0.15": "image direction from 2-D, lean from 3-D (default)", "0.5": "... wholly 3-D below half length",
             "1.01": "every bone wholly from 3-D"}  # fmt: skip
    md = (
        f"What the retargeter asks the robot for on the {len(seqs)} Kinect takes ({sum(s.num_frames for s in seqs):,} "
        "frames), before the IK: median / p90 angle of its arm-bone directions against the dancer's 3-D bones and "
        "against the dancer's image (the importer's perspective camera at 4 m).\n\n"
        "| bone directions | 3-D | 2-D (image) |\n|---|---|---|\n"
        + "\n".join(f"| {label[k]} | {v['3d'][0]:.2f}° / {v['3d'][1]:.1f}° | {v['2d'][0]:.2f}° / {v['2d'][1]:.1f}° |"
                    for k, v in res.items())
    )  # fmt: skip
    path = write_section("depth-input", "Depth: what the retargeter asks for", md, res)
    print(path.read_text())
    return 0


def _unit_bones(points: np.ndarray) -> np.ndarray:
    """(T, 4, 3) unit arm-bone vectors of (T, 18, 3) points."""
    from robodance.pose.skeleton import index_of

    v = np.stack([points[:, index_of(c)] - points[:, index_of(p)] for p, c in ARM_ENDS.values()], axis=1)
    return np.asarray(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))))


def _image_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.asarray(np.degrees(np.abs(np.arctan2(cross, np.sum(a * b, axis=-1)))))


#: Bone-frames more than this far off (degrees) are attributed to a stage by ``--breakdown``.
OFF_DEG = 10.0
STAGES = ("asked", "out of reach", "IK path", "tracker: speed, acceleration", "tracker: torque",
          "tracker: clearance")  # fmt: skip


def _stages(s: Any, cfg: Any, rm: Any, sample: int, **options: Any) -> dict[str, Any]:
    """One take through the pipeline with its intermediate results kept, the per-bone-frame errors
    of each stage, and the attribution of the bone-frames more than ``OFF_DEG`` off."""
    import robodance.retarget.pipeline as pl
    from robodance.pose.skeleton import index_of
    from robodance.retarget import forward_keypoints
    from robodance.retarget.branches import atlas_costs, build_atlases, distinct_best, find_chains
    from robodance.retarget.lifting import body_plane, robot_frame_3d
    from robodance.retarget.motion import ServoTracker

    kept: dict[str, Any] = {}
    real_lift, real_tracker, real_ik = pl.lift, pl.ServoTracker, pl.BoneIK

    def lift(*a: Any, **k: Any) -> Any:
        kept["lifted"] = real_lift(*a, **k)
        return kept["lifted"]

    class Tracker(real_tracker):  # type: ignore[misc, valid-type]
        def run(self, target: np.ndarray) -> Any:
            kept["ik"] = np.array(target, copy=True)
            return super().run(target)

    class IK(real_ik):  # type: ignore[misc, valid-type]
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            kept["solver"] = self

    pl.lift, pl.ServoTracker, pl.BoneIK = lift, Tracker, IK  # type: ignore[misc]
    try:
        chor = pl.retarget_poses(s, cfg, model=rm, verify=False, **options)
    finally:
        pl.lift, pl.ServoTracker, pl.BoneIK = real_lift, real_tracker, real_ik  # type: ignore[misc]
    opts = pl.resolve_options(cfg, options)
    truth = _unit_bones(robot_frame_3d(s))
    ok = np.stack([(s.confidence[:, index_of(p)] >= 0.3) & (s.confidence[:, index_of(c)] >= 0.3)
                   for p, c in ARM_ENDS.values()], axis=1)  # fmt: skip
    lifted, q_ik = kept["lifted"], kept["ik"]

    def robot_bones(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        back = forward_keypoints(cfg, q, s.fps, model=rm)
        plane = body_plane(back)
        img = np.stack([plane[:, index_of(c)] - plane[:, index_of(p)] for p, c in ARM_ENDS.values()], axis=1)
        return _unit_bones(robot_frame_3d(back)), img

    plane = body_plane(s)
    dancer_img = np.stack(
        [plane[:, index_of(c)] - plane[:, index_of(p)] for p, c in ARM_ENDS.values()], axis=1
    )
    asked = lifted.directions[:, :4]
    e3 = {"asked": _angles(asked, truth)}
    e2 = {"asked": _image_angles(dancer_img, asked[..., 1:])}
    for name, q in (("IK", q_ik), ("choreography", chor.positions)):
        b3, b2 = robot_bones(q)
        e3[name], e2[name] = _angles(b3, truth), _image_angles(dancer_img, b2)

    def tracked(torque: bool, collision: bool) -> np.ndarray:
        tr = ServoTracker(rm, s.fps, speed_margin=float(opts["speed_margin"]),
                          torque_margin=float(opts["torque_margin"]) if torque else 0.0,
                          limit_margin=float(opts["limit_margin"]), collision=collision)  # fmt: skip
        return _angles(robot_bones(tr.run(q_ik)[0])[0], truth)

    speed_only, with_torque = tracked(False, False), tracked(True, False)
    off = ok & (e3["choreography"] > OFF_DEG)
    # Reach: on every `sample`-th frame with a bone off, the best static pose the IK finds from where
    # it is and from the atlas's distinct best cells (as for a first frame: no speed limit).
    ik = kept["solver"]
    chains = find_chains(rm, ik.bones)
    ik_chains = build_atlases(rm, ik.bones, chains, ik.row_weights, ik.prior_model)
    lengths = np.array([b.length for b in ik.bones])
    idx = [b.index for b in ik.bones]
    frames = np.flatnonzero(off.any(axis=1))[::sample]
    reach = np.full(off.shape, np.nan)
    for t in frames:
        u, act = lifted.directions[t], lifted.active
        targets = u[idx] * lengths[:, None] * ik.row_weights
        tries = [q_ik[t].copy()]
        picks = [distinct_best(atlas_costs(a, targets[None, list(a.chain.bones)], act[idx][list(a.chain.bones)])[0],
                               a.samples, 3) for a in ik_chains]  # fmt: skip
        for r in range(3):
            start = q_ik[t].copy()
            for a, p in zip(ik_chains, picks, strict=True):
                if r < len(p):
                    start[a.chain.joints] = a.samples[p[r]]
            if ik.clear(start):
                ik.reset(start)
                tries.append(ik.step(u, act, 1.0 / s.fps, int(opts["first_iterations"]), first=True))
        costs = np.array([ik.chain_costs(q, u, act, chains) for q in tries])
        best = tries[0].copy()
        for ci, a in enumerate(ik_chains):
            best[a.chain.joints] = tries[int(np.argmin(costs[:, ci]))][a.chain.joints]
        reach[t] = _angles(robot_bones(best[None])[0][0], truth[t])
    counts = dict.fromkeys(STAGES, 0)
    judged = off & np.isin(np.arange(off.shape[0]), frames)[:, None]
    for t, b in zip(*np.nonzero(judged), strict=True):
        if e3["asked"][t, b] > OFF_DEG:
            counts["asked"] += 1
        elif reach[t, b] > OFF_DEG:
            counts["out of reach"] += 1
        elif e3["IK"][t, b] > OFF_DEG:
            counts["IK path"] += 1
        elif speed_only[t, b] > OFF_DEG:
            counts["tracker: speed, acceleration"] += 1
        elif with_torque[t, b] > OFF_DEG:
            counts["tracker: torque"] += 1
        else:
            counts["tracker: clearance"] += 1
    # weights for the figures on the frames the robot could reach: every bone-frame not off counts
    # once, a judged one found reachable (and asked right) `sample` times, the others not at all
    weight = np.where(off, 0.0, 1.0)
    weight[judged & ~(reach > OFF_DEG) & ~(e3["asked"] > OFF_DEG)] = float(sample)
    return {"ok": ok, "e3": e3, "e2": e2, "counts": counts, "weight": weight,
            "switches": chor.source.get("branches", {}).get("switches", 0)}  # fmt: skip


def _weighted_percentile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(x)
    c = np.cumsum(w[order])
    return float(x[order][min(int(np.searchsorted(c, q / 100.0 * c[-1])), x.size - 1)])


def _breakdown(robot: str, sample: int, quick: bool) -> int:
    from robodance import progress
    from robodance.pose.loaders import load_sequences
    from robodance.retarget import load_model
    from robodance.robot.config import load_robot

    progress.set_enabled(False)
    kinect_dir = SHARED_DATA / "bvh"
    if not kinect_dir.is_dir():
        print(f"bench_depth: {kinect_dir} not found; nothing to measure", file=sys.stderr)
        return 0
    files = sorted(kinect_dir.glob("*.bvh"))[: 3 if quick else None]
    seqs = [s for f in files for s in load_sequences(f)]
    cfg = load_robot(robot)
    rm = load_model(cfg)
    variants = {"switch where the loss begins (before)": {"branch_travel": False},
                "switch where the travel costs least (default)": {}}  # fmt: skip
    data: dict[str, Any] = {"robot": robot, "frames": sum(x.num_frames for x in seqs), "sample": sample}
    md = [f"Where the arm-bone error comes from, per bone-frame of the {len(seqs)} Kinect takes "
          f"({data['frames']:,} frames), {robot}, depth from the 3-D points. Each cell: median / p90, "
          f"share of bone-frames more than {OFF_DEG:g}° off.\n\n"
          "| branch switches | stage | 3-D | 2-D (front view) |\n|---|---|---|---|"]  # fmt: skip
    attribution = []
    for label, opts in variants.items():
        parts = [_stages(x, cfg, rm, sample, **opts) for x in seqs]
        ok = np.concatenate([p["ok"] for p in parts])
        res: dict[str, Any] = {}
        for stage in ("asked", "IK", "choreography"):
            a3 = np.concatenate([p["e3"][stage] for p in parts])[ok]
            a2 = np.concatenate([p["e2"][stage] for p in parts])[ok]
            res[stage] = {"3d": [float(np.median(a3)), float(np.percentile(a3, 90)), float((a3 > OFF_DEG).mean())],
                          "2d": [float(np.median(a2)), float(np.percentile(a2, 90)), float((a2 > OFF_DEG).mean())]}  # fmt: skip
            name = {"asked": "asked for (lifted directions)", "IK": "the IK's trajectory",
                    "choreography": "the servo tracker's (the dance)"}[stage]  # fmt: skip
            c3, c2 = res[stage]["3d"], res[stage]["2d"]
            md.append(f"| {label} | {name} | {c3[0]:.2f}° / {c3[1]:.1f}°, {100 * c3[2]:.1f} % | "
                      f"{c2[0]:.2f}° / {c2[1]:.1f}°, {100 * c2[2]:.1f} % |")  # fmt: skip
        counts = {k: sum(p["counts"][k] for p in parts) for k in STAGES}
        fin = np.concatenate([p["e3"]["choreography"] for p in parts])[ok]
        fin2 = np.concatenate([p["e2"]["choreography"] for p in parts])[ok]
        w = np.concatenate([p["weight"] for p in parts])[ok]
        res["counts"] = counts
        res["reachable"] = {"share": float(w.sum() / w.size),
                            "3d": [_weighted_percentile(fin, w, 50), _weighted_percentile(fin, w, 90)],
                            "2d": [_weighted_percentile(fin2, w, 50), _weighted_percentile(fin2, w, 90)]}  # fmt: skip
        res["switches"] = sum(p["switches"] for p in parts)
        data[label] = res
        n = int(ok.sum())
        attribution.append(f"| {label} | " + " | ".join(f"{100 * sample * counts[k] / n:.1f} %" for k in STAGES)
                           + f" | {100 * (fin > OFF_DEG).mean():.1f} % |")  # fmt: skip
    md.append(
        f"\nThe bone-frames more than {OFF_DEG:g}° off in 3-D in the end, by the first stage that is (share of all "
        f"bone-frames; every {sample}th frame with a bone off judged; \"out of reach\": the best static pose the IK "
        "finds from the atlas's distinct best cells, ignoring speed, is off too; \"IK path\": reachable, but the "
        "IK's trajectory is off (its branch, or its speed limit); tracker: the IK's trajectory is within, the tracker "
        "leaves it for the servos' speed and acceleration limits, the torque budget, or the clearance):\n\n"
        "| branch switches | " + " | ".join(STAGES) + " | all |\n|---|" + "---|" * (len(STAGES) + 1) + "\n"
        + "\n".join(attribution)
    )  # fmt: skip
    rows = []
    for label in variants:
        r = data[label]["reachable"]
        rows.append(f"| {label} | {100 * r['share']:.1f} % | {r['3d'][0]:.2f}° / {r['3d'][1]:.1f}° | "
                    f"{r['2d'][0]:.2f}° / {r['2d'][1]:.1f}° |")  # fmt: skip
    md.append(
        "\nOn the bone-frames the robot can reach and the retargeter asks right for (leaving out those the "
        "breakdown puts on the asked direction or out of reach):\n\n"
        "| branch switches | share of bone-frames | 3-D median / p90 | 2-D median / p90 |\n|---|---|---|---|\n"
        + "\n".join(rows)
        + "\n\n`python bench/bench_depth.py --breakdown` reproduces it."
    )  # fmt: skip
    path = write_section("depth-breakdown", "Depth: where the 3-D error comes from", "\n".join(md), data)
    print(path.read_text())
    return 0


def _lifter_row(label: str, r: dict[str, Any]) -> str:
    right, judged = r["sign"]
    return (f"| {label} | {r['3d'][0]:.2f}° | {r['3d'][1]:.1f}° | {100 * r['over_30']:.1f}% | "
            f"{100 * right / max(judged, 1):.1f}% of {judged:,} | {r['2d'][0]:.2f}° / {r['2d'][1]:.1f}° |")  # fmt: skip


def _lifter(quick: bool) -> int:
    """Section depth-lifter: prior vs lifter from 2-D only, on the Kinect takes and held-out corpus
    seeds (the shipped lifter is trained on seed 0 only), and the lifter's speed on one core."""
    from robodance import progress
    from robodance.pose.corpus import synthesize
    from robodance.pose.loaders import load_sequences
    from robodance.retarget.lifter import DEFAULT_LIFTER, Lifter
    from robodance.retarget.lifting import prepare_keypoints
    from robodance.retarget.pipeline import DEFAULT_OPTIONS as opt

    progress.set_enabled(False)
    head = ("| depth from | 3-D median | 3-D p90 | 3-D > 30° | depth sign right (bone > 20° out of plane) "
            "| 2-D median / p90 |\n|---|---|---|---|---|---|")  # fmt: skip
    data: dict[str, Any] = {"goal_3d_median_deg": 10.0, "goal_sign_share": 0.9}
    md: list[str] = []
    kinect_dir = SHARED_DATA / "bvh"
    sets: dict[str, list[Any]] = {}
    if kinect_dir.is_dir():
        files = sorted(kinect_dir.glob("*.bvh"))[: 3 if quick else None]
        sets["kinect"] = [s for f in files for s in load_sequences(f)]
    else:
        print(f"bench_depth: {kinect_dir} not found; skipping the Kinect evaluation", file=sys.stderr)
    minutes = 0.5 if quick else 2.0
    sets["corpus"] = [s for seed in (101, 102, 103) for s in synthesize(minutes, seed)]
    sets["corpus_wide"] = synthesize(minutes * 3, 104, max_yaw=75.0)
    titles = {
        "kinect": "Kinect takes, 2-D only (the importer's camera; 3-D used only to judge)",
        "corpus": f"Held-out corpus, seeds 101-103 ({3 * minutes:g} min; cameras within 30° of the front)",
        "corpus_wide": f"Held-out corpus, seed 104 ({3 * minutes:g} min; cameras within 75° of the front)",
    }
    for key, seqs in sets.items():
        res = {
            d: input_errors(seqs, depth=d)
            for d in (("prior", "lifter", "3d") if key == "kinect" else ("prior", "lifter"))
        }
        data[key] = res
        n = sum(s.num_frames for s in seqs)
        rows = [_lifter_row({"prior": "the prior (in front)", "lifter": "the lifter",
                             "3d": "3-D points (not 2-D only; for reference)"}[d], r) for d, r in res.items()]  # fmt: skip
        text = f"### {titles[key]}: {len(seqs)} takes, {n:,} frames\n\n" + head + "\n" + "\n".join(rows)
        if key == "kinect":
            r = res["lifter"]
            share = r["sign"][0] / max(r["sign"][1], 1)
            ok = r["3d"][0] <= 10.0 and share >= 0.9
            data["kinect_goal_met"] = ok
            text += (f"\n\nGoal from 2-D only (median ≤ 10°, depth sign right in ≥ 90 % of the bones > 20° out of "
                     f"the image plane): {verdict(ok)}.")  # fmt: skip
        md.append(text)
    # Speed: the network alone and the whole lifting step, one onnxruntime thread.
    lifter = Lifter.load(threads=1)
    seqs = sets.get("kinect") or sets["corpus"]
    prepared = [prepare_keypoints(s, confidence=opt["confidence"], max_gap=round(opt["max_gap"] * s.fps),
                                  min_cutoff=opt["min_cutoff"], beta=opt["beta"], d_cutoff=opt["d_cutoff"],
                                  zero_phase=opt["zero_phase"]) for s in seqs]  # fmt: skip
    frames = sum(p[0].shape[0] for p in prepared)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for points, good, _, scale in prepared:
            lifter.directions(points, good, scale)
        best = min(best, time.perf_counter() - t0)
    fps = frames / best
    size = DEFAULT_LIFTER.stat().st_size
    data["speed"] = {"frames": frames, "fps": fps, "bytes": size, "meta": lifter.meta}
    train = lifter.meta.get("train", {})
    md.append(
        "### The shipped lifter\n\n`robodance/retarget/models/lifter.onnx`: "
        f"{size / 1e6:.2f} MB (goal < 5 MB: {verdict(size < 5e6)}), {train.get('parameters', 0):,} parameters, "
        f"receptive field {lifter.meta['receptive_field']} frames; trained by `make lifter` on {train.get('minutes')} min "
        f"of the corpus (seed {train.get('seed')}, {train.get('train_frames', 0):,} filmed frames, {train.get('steps')} steps, "
        f"{train.get('seconds')} s). Speed on one core (onnxruntime, 1 thread, features and network, best of 3 over "
        f"{frames:,} frames): **{fps:,.0f} frames/s** (goal ≥ 5,000: {verdict(fps >= 5000)})."
    )
    md.append(
        "What the retargeter asks the robot for, before the IK (as in *Depth: what the retargeter asks for*): "
        "the angle between its arm-bone directions and the dancer's 3-D bones; 2-D: against the dancer's image. "
        "`python bench/bench_depth.py --lifter` reproduces it."
    )
    path = write_section("depth-lifter", "Depth: the learned lifter (2-D only)", "\n\n".join(md), data)
    print(path.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
