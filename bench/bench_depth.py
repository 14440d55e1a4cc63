"""Depth: how well the robot's 3-D bones follow the dancer's, by where the depth comes from.

    python bench/bench_depth.py [--quick] [--minutes 1]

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
    ap.add_argument("--lifter", action="store_true",
                    help="the learned lifter against the prior from 2-D only, no IK, and its speed (section depth-lifter)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.input_only:
        return _input_only()
    if args.lifter:
        return _lifter(args.quick)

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
