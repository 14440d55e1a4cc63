"""Retargeting: speed and accuracy on both built-in robots, plus the servo model's lag.

    python bench/bench_retarget.py [--minutes 5] [--quick]

Accuracy is the angle between each of the dancer's bones in the image and the matching robot bone
projected to the same (front) view, per bone, over

* the shared Kinect data set (``../shared/data/bharatanatyam-kinect/``; skipped with a message
  when absent), imported with ``robodance.pose.loaders.load_sequences``;
* the procedural corpus, ``robodance.pose.corpus.synthesize(minutes, seed=0)`` (detector noise,
  dropouts and camera yaw included, so part of the angle is the input's own jitter);
* round trips: robot angles -> forward kinematics -> keypoints -> retarget -> angles;
* branch choice and limit avoidance (``robodance.retarget.branches``, ``.posture``): the share of
  frames with a joint pressed on a limit and the arm-bone accuracy, with each switched off, on the
  ``make demo`` dance (``tests/golden/demo_seed0.poses.npz``) and the corpus; and the mirror test
  (the mirrored dancer must give the mirror-image dance).

Goals: ≥ 1,000 frames/s; median ≤ 3° for every bone the robot can move.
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
FIGURE = Path(__file__).resolve().parent.parent / "docs" / "img" / "retarget_branches.png"
BONE_ORDER = ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm", "shoulders", "head")


def _retarget_back(s: Any, cfg: Any, rm: Any, options: dict[str, Any]) -> tuple[Any, Any, float]:
    """Retarget ``s`` (timed) and the robot's keypoints back: (choreography, keypoints, seconds)."""
    from robodance.retarget import forward_keypoints, retarget_poses

    t0 = time.perf_counter()
    chor = retarget_poses(s, cfg, model=rm, **options)
    seconds = time.perf_counter() - t0
    return chor, forward_keypoints(cfg, chor.positions, s.fps, model=rm), seconds


def _accuracy(seqs: list[Any], robot: str, **options: Any) -> dict[str, Any]:
    from robodance.retarget import load_model
    from robodance.retarget.head import head_joints
    from robodance.retarget.metrics import bone_angle_errors, summarize
    from robodance.robot.config import load_robot

    cfg = load_robot(robot)
    rm = load_model(cfg)
    errs: dict[str, list[np.ndarray]] = {}
    frames, seconds = 0, 0.0
    for s in seqs:
        _chor, back, dt = _retarget_back(s, cfg, rm, options)
        seconds += dt
        frames += s.num_frames
        for k, v in bone_angle_errors(s, back).items():
            errs.setdefault(k, []).append(v)
    summary = summarize({k: np.concatenate(v) for k, v in errs.items()})
    movable = {"r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm", "shoulders"}
    if head_joints(rm):
        movable.add("head")
    return {"frames": frames, "fps": frames / seconds, "bones": summary, "judged": sorted(movable)}


def _round_trip(robot: str) -> dict[str, Any]:
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.robot.config import load_robot
    from tests.retarget.trajectories import in_front_dance

    cfg = load_robot(robot)
    rm = load_model(cfg)
    out: dict[str, Any] = {}
    for label, opts in (("filter off", {"min_cutoff": 0.0}), ("defaults", {})):
        errs = []
        for seed in (0, 1, 4, 5) if robot == "robodancer" else (1, 2, 4, 5):
            q = in_front_dance(cfg, seed)
            chor = retarget_poses(forward_keypoints(cfg, q, 30.0, model=rm), cfg, model=rm, **opts)
            errs.append(np.degrees(np.abs(chor.positions - q)))
        e = np.concatenate(errs)
        out[label] = {
            "median": float(np.median(e)),
            "p95": float(np.percentile(e, 95)),
            "max": float(e.max()),
        }
    return out


def _stage_times(seqs: list[Any], robot: str) -> dict[str, float]:
    """ms per frame of lifting, the whole pipeline (with and without collision avoidance) and the servo tracker."""
    from robodance.retarget import load_model, retarget_poses
    from robodance.retarget.lifting import lift
    from robodance.retarget.motion import ServoTracker
    from robodance.robot.config import load_robot

    cfg = load_robot(robot)
    rm = load_model(cfg)
    n = sum(s.num_frames for s in seqs)
    t0 = time.perf_counter()
    for s in seqs:
        lift(
            s,
            confidence=0.3,
            max_gap=6,
            min_cutoff=2.0,
            beta=0.5,
            d_cutoff=1.0,
            zero_phase=True,
            mirror=False,
        )
    t_lift = time.perf_counter() - t0
    out = {"lift": 1e3 * t_lift / n}
    for collision in (True, False):
        t0 = time.perf_counter()
        for s in seqs:
            chor = retarget_poses(s, cfg, model=rm, collision=collision)
        out[f"total, collision {'on' if collision else 'off'}"] = 1e3 * (time.perf_counter() - t0) / n
    # The servo tracker (speed, acceleration, torque, clearance) on its own, on the final output.
    tracker = ServoTracker(rm, 30.0, speed_margin=0.95, torque_margin=0.9, limit_margin=0.01, collision=True)
    q = np.tile(chor.positions, (max(1, n // chor.num_frames), 1))
    t0 = time.perf_counter()
    tracker.run(q)
    out["limiter"] = 1e3 * (time.perf_counter() - t0) / len(q)
    return out


def _servo_lag(robot: str) -> float:
    """Lag (s) of a 1 Hz, 0.3 rad sine command through the widest joint's actuator in MuJoCo."""
    from robodance.retarget import load_model
    from robodance.robot.config import load_robot
    from robodance.robot.model import measure_servo_lag

    return measure_servo_lag(load_model(load_robot(robot), scene=True))


#: A joint "on its limit": closer than this, rad.
ON_LIMIT = 0.05
BRANCH_VARIANTS: dict[str, dict[str, Any]] = {
    "from home, no limit avoidance (before)": {"branches": False, "limit_cost": 0.0},
    "limit avoidance only": {"branches": False},
    "defaults (atlas seeds and switches)": {},
}


def _branches(seqs: list[Any], robot: str) -> dict[str, Any]:
    """Per variant: frames/s, arm-bone median/p90 (deg), the share of frames with any joint
    within ON_LIMIT of a limit, the worst joint's share, and the atlas's decisions."""
    from robodance.retarget import load_model
    from robodance.retarget.metrics import bone_angle_errors, limit_proximity
    from robodance.robot.config import load_robot

    cfg = load_robot(robot)
    rm = load_model(cfg)
    out: dict[str, Any] = {}
    for name, opts in BRANCH_VARIANTS.items():
        errs, any_on, per_joint, frames, seconds, switches = [], 0.0, np.zeros(cfg.num_joints), 0, 0.0, 0
        for s in seqs:
            chor, back, dt = _retarget_back(s, cfg, rm, opts)
            seconds += dt
            frames += s.num_frames
            e = bone_angle_errors(s, back)
            errs.append(
                np.concatenate([e[k] for k in ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm")])
            )
            q = chor.positions
            gap = np.minimum(q - cfg.lower, cfg.upper - q)
            any_on += float((gap < ON_LIMIT).any(axis=1).sum())
            per_joint += limit_proximity(q, cfg.lower, cfg.upper, ON_LIMIT) * s.num_frames
            switches += chor.source.get("branches", {}).get("switches", 0)
        allv = np.concatenate(errs)
        worst = int(np.argmax(per_joint))
        out[name] = {
            "fps": frames / seconds,
            "median": float(np.median(allv)),
            "p90": float(np.percentile(allv, 90)),
            "any_on_limit": any_on / frames,
            "worst_joint": cfg.joint_names[worst],
            "worst_on_limit": float(per_joint[worst] / frames),
            "switches": switches,
        }
    return out


def _mirror(seq: Any, robot: str) -> float:
    """Largest joint difference (deg) between the dance of the mirrored dancer and the mirror
    image of the dance."""
    from robodance.retarget import load_model, retarget_poses
    from robodance.retarget.metrics import mirror_errors
    from robodance.retarget.symmetry import mirror_map, mirror_poses
    from robodance.robot.config import load_robot

    cfg = load_robot(robot)
    rm = load_model(cfg)
    mm = mirror_map(rm)
    if mm is None:
        return float("nan")
    a = retarget_poses(seq, cfg, model=rm).positions
    b = retarget_poses(mirror_poses(seq), cfg, model=rm).positions
    return float(mirror_errors(a, b, mm.partner, mm.sign).max())


def branch_figure(demo: Any, path: Path) -> None:
    """robodancer's right humeral twist over the demo dance, per variant, against its limits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robodance.retarget import load_model, retarget_poses
    from robodance.robot.config import load_robot

    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    j = cfg.index("r_shoulder_yaw")
    t = np.arange(demo.num_frames) / demo.fps
    fig, ax = plt.subplots(figsize=(9, 3.6))
    styles = ["tab:red", "tab:orange", "tab:blue"]
    for (name, opts), colour in zip(BRANCH_VARIANTS.items(), styles, strict=True):
        q = retarget_poses(demo, cfg, model=rm, **opts).positions[:, j]
        ax.plot(t, np.degrees(q), color=colour, lw=1.3, label=name)
    for lim in (cfg.lower[j], cfg.upper[j]):
        ax.axhline(np.degrees(lim), color="0.3", ls="--", lw=0.8)
    ax.axhspan(np.degrees(cfg.lower[j]), np.degrees(cfg.lower[j] + ON_LIMIT), color="0.85", zorder=0)
    ax.axhspan(np.degrees(cfg.upper[j] - ON_LIMIT), np.degrees(cfg.upper[j]), color="0.85", zorder=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("r_shoulder_yaw [deg]")
    ax.set_title(
        "robodancer's right humeral twist on the make demo dance (dashed: limits; grey: on the limit)"
    )
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3, frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _branch_table(results: dict[str, dict[str, Any]]) -> str:
    rows = [
        "| robot | variant | frames on a limit (any joint) | worst joint: frames on its limit | "
        "arm-bone median / p90 | switches | frames/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for robot, variants in results.items():
        for k, (name, v) in enumerate(variants.items()):
            rows.append(
                f"| {robot if k == 0 else ''} | {name} | {100 * v['any_on_limit']:.1f} % | "
                f"{v['worst_joint']} {100 * v['worst_on_limit']:.1f} % | {v['median']:.2f}° / {v['p90']:.1f}° | "
                f"{v['switches']} | {v['fps']:,.0f} |"
            )
    return "\n".join(rows)


def _table(results: dict[str, dict[str, Any]]) -> str:
    head = "| robot | frames | frames/s | " + " | ".join(BONE_ORDER) + " | arms (all four) | goal ≤ 3° |"
    rows = [head, "|" + "---|" * (len(BONE_ORDER) + 5)]
    for robot, r in results.items():
        cells = []
        for b in BONE_ORDER:
            s = r["bones"].get(b)
            mark = "" if b in r["judged"] else " ¹"
            cells.append(f"{s['median']:.2f}° / {s['p90']:.1f}°{mark}" if s else "n/a")
        ok = all(r["bones"][b]["median"] <= 3.0 for b in r["judged"] if b in r["bones"])
        arms = r["bones"]["arms"]
        rows.append(f"| {robot} | {r['frames']:,} | {r['fps']:,.0f} | " + " | ".join(cells)
                    + f" | {arms['median']:.2f}° / {arms['p90']:.1f}° | {verdict(ok)} |")  # fmt: skip
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=5.0, help="procedural corpus length (default 5)")
    ap.add_argument("--quick", action="store_true", help="3 Kinect takes only")
    ap.add_argument("--kinect-only", action="store_true",
                    help="re-measure only the Kinect table; every other figure is kept from bench/results/retarget.json")  # fmt: skip
    args = ap.parse_args(argv)

    from robodance import progress
    from robodance.pose.corpus import synthesize

    progress.set_enabled(False)
    if args.kinect_only:
        return _kinect_only(args.quick)
    data: dict[str, Any] = {"goal_fps": 1000, "goal_median_deg": 3.0}

    corpus = synthesize(args.minutes, 0)
    data["corpus"] = {r: _accuracy(corpus, r) for r in ROBOTS}

    kinect_dir = SHARED_DATA / "bvh"
    if kinect_dir.is_dir():
        from robodance.pose.loaders import load_sequences

        kinect = load_sequences(kinect_dir)
        if args.quick:
            kinect = kinect[:3]
        data["kinect"] = {r: _accuracy(kinect, r) for r in ROBOTS}
    else:
        print(f"bench_retarget: {kinect_dir} not found; skipping the Kinect evaluation", file=sys.stderr)

    data["stages_ms_per_frame"] = {r: _stage_times(corpus[:2], r) for r in ROBOTS}
    data["round_trip_deg"] = {r: _round_trip(r) for r in ROBOTS}
    data["servo_lag_s"] = {r: _servo_lag(r) for r in ROBOTS}
    ablation = {
        "defaults": data["corpus"]["robodancer"]["bones"]["arms"]["median"],
        "no One-Euro filter": _accuracy(corpus, "robodancer", min_cutoff=0.0)["bones"]["arms"]["median"],
        "no depth prior (depth_weight 0)": _accuracy(corpus, "robodancer", depth_weight=0.0)["bones"]["arms"]["median"],
        "no collision avoidance": _accuracy(corpus, "robodancer", collision=False)["bones"]["arms"]["median"],
    }  # fmt: skip
    data["ablation_corpus_robodancer_arms_median_deg"] = ablation
    from robodance.pose.sequence import load_poses

    demo = load_poses(Path(__file__).resolve().parent.parent / "tests" / "golden" / "demo_seed0.poses.npz")
    data["branches_demo"] = {r: _branches([demo], r) for r in ROBOTS}
    data["branches_corpus"] = {r: _branches(corpus, r) for r in ROBOTS}
    data["mirror_max_deg"] = {r: _mirror(demo, r) for r in ROBOTS}
    branch_figure(demo, FIGURE)
    data["minutes"] = args.minutes
    path = write_section("retarget", "Retargeting", _markdown(data), data)
    print(path.read_text())
    return 0


def _kinect_only(quick: bool) -> int:
    """Re-measure the Kinect table (after a change to the importer), keep the rest of the last run."""
    import json

    from bench._common import RESULTS, today
    from robodance.pose.loaders import load_sequences

    kinect_dir = SHARED_DATA / "bvh"
    if not kinect_dir.is_dir():
        print(f"bench_retarget: {kinect_dir} not found; nothing to measure", file=sys.stderr)
        return 0
    data = json.loads((RESULTS / "retarget.json").read_text())
    kinect = load_sequences(kinect_dir)[: 3 if quick else None]
    data["kinect"] = {r: _accuracy(kinect, r) for r in ROBOTS}
    data.setdefault("measured_before", data["date"])
    data["kinect_measured"] = today()
    for key in ("name", "date", "machine"):
        data.pop(key, None)
    path = write_section("retarget", "Retargeting", _markdown(data), data)
    print(path.read_text())
    return 0


def _markdown(data: dict[str, Any]) -> str:
    md: list[str] = []
    minutes = data.get("minutes", 5.0)
    ablation = data["ablation_corpus_robodancer_arms_median_deg"]
    if "kinect_measured" in data:
        md.append(
            f"The Kinect table was re-measured on {data['kinect_measured']} (takes imported with the anatomy "
            f"check's side swap); every other figure of this section is from {data['measured_before']}, "
            "and the speed range is the corpus'. The Kinect frames/s column is of a machine shared by six jobs."
        )
    fps_keys = ("corpus",) if "kinect_measured" in data else ("corpus", "kinect")
    fps_all = [v["fps"] for k in fps_keys if k in data for v in data[k].values()]
    md.append(
        "Retargeting speed (whole pipeline: gating, One-Euro, lifting, mink IK with self-collision "
        f"avoidance, servo tracker, feasibility check of the result): **{min(fps_all):,.0f}–{max(fps_all):,.0f} frames/s** "
        f"(goal ≥ 1,000: {verdict(min(fps_all) >= 1000)})."
    )
    md.append(
        "Accuracy: median / p90 angle between each dancer bone and the robot bone in the front view. "
        "¹ not judged: marionette has no neck, so its head cannot follow."
    )
    if "kinect" in data:
        n = sum(v["frames"] for v in data["kinect"].values()) // len(ROBOTS)
        md.append(f"### Kinect data set ({n:,} frames, every take)\n\n" + _table(data["kinect"]))
    else:
        md.append("### Kinect data set\n\nSkipped: the shared data set is not on this machine.")
    md.append(
        f"### Procedural corpus ({minutes:g} min, seed 0; detector noise, dropouts, camera yaw ≤ 30°)\n\n"
        + _table(data["corpus"])
    )
    st = data["stages_ms_per_frame"]
    md.append(
        "### Where the time goes (ms per frame, corpus; the servo tracker: speed, acceleration, torque, clearance)\n\n| robot | lifting | servo tracker | total, collision on | total, collision off |\n|---|---|---|---|---|\n"
        + "\n".join(
            f"| {r} | {s['lift']:.3f} | {s['limiter']:.3f} | {s['total, collision on']:.3f} | "
            f"{s['total, collision off']:.3f} |"
            for r, s in st.items()
        )
    )
    rt = data["round_trip_deg"]
    md.append(
        "### Round trip (joint angles, degrees; 4 well-posed dances of 10 s per robot)\n\n"
        "| robot | filter off: median / p95 / max | defaults: median / p95 / max |\n|---|---|---|\n"
        + "\n".join(
            f"| {r} | {v['filter off']['median']:.2f} / {v['filter off']['p95']:.2f} / {v['filter off']['max']:.2f} | "
            f"{v['defaults']['median']:.2f} / {v['defaults']['p95']:.2f} / {v['defaults']['max']:.2f} |"
            for r, v in rt.items()
        )
    )
    md.append(
        "### Ablation (robodancer, corpus, median arm-bone angle)\n\n| variant | median |\n|---|---|\n"
        + "\n".join(f"| {k} | {v:.2f}° |" for k, v in ablation.items())
    )
    md.append(
        f"### Branch choice and limit avoidance (a joint within {ON_LIMIT} rad of a limit is on it)\n\n"
        "The `make demo` dance (seed 0, 20 s of it; the demo plays the first 12; frozen in `tests/golden/demo_seed0.poses.npz`):\n\n"
        + _branch_table(data["branches_demo"])
        + f"\n\nProcedural corpus ({minutes:g} min, seed 0):\n\n"
        + _branch_table(data["branches_corpus"])
        + "\n\nMirror test on the demo dance (largest joint difference between the mirrored dancer's "
        "dance and the mirror image of the dance): "
        + ", ".join(f"{r} {v:.1e}°" for r, v in data["mirror_max_deg"].items())
        + f"\n\nFigure: [docs/img/{FIGURE.name}](img/{FIGURE.name})."
    )
    md.append(
        "### Servo model lag (1 Hz sine command through a position actuator in MuJoCo)\n\n"
        + "\n".join(f"- {r}: **{1e3 * v:.0f} ms**" for r, v in data["servo_lag_s"].items())
    )
    return "\n\n".join(md)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
