"""Every robot, built-in and third-party (``tests/robots``), on the shared Kinect takes.

    python bench/bench_robots.py [--takes N] [--max-frames F] [--sim-seconds S] [--robots a,b]

Per robot: the arm-bone accuracy (median / p90 of the angle between each dancer bone the robot
has and the robot's matching bone in the front view, over every frame of every take), the takes
with an arm bone more than 45° off for more than 0.5 s, retargeting frames/s, the feasibility
violations of the retargeted takes before and after ``check --fix`` (``fix_choreography``), and
in simulation the largest tilt of a floating base (and whether the play failed: fall, lean past
``max_tilt``, floor contact) over the first ``--sim-seconds`` of the first take.

Goals (issue 11): humanoids median ≤ 2°, p90 ≤ 8°, no take with an arm bone > 45° off for
> 0.5 s; arms median ≤ 5° (their one arm's upper arm and forearm).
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

ARM_BONES = ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm")


def _robots() -> list[tuple[str, str]]:
    from robodance.robot.config import list_builtin_robots
    from tests.robots import THIRD_PARTY_CONFIGS, robot_id

    return [(n, n) for n in list_builtin_robots()] + [(robot_id(p), p) for p in THIRD_PARTY_CONFIGS]


def _head(s: Any, frames: int) -> Any:
    """The first ``frames`` frames of a pose sequence."""
    import dataclasses

    if s.num_frames <= frames:
        return s
    k3 = None if s.keypoints_3d is None else s.keypoints_3d[:frames]
    return dataclasses.replace(s, keypoints=s.keypoints[:frames], keypoints_3d=k3)


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for x in mask:
        run = run + 1 if x else 0
        best = max(best, run)
    return best


def _sim_tilt(chor: Any, robot: Any, seconds: float) -> dict[str, Any]:
    import math

    import mujoco

    from robodance.backends.sim import SimBackend
    from robodance.errors import PlayFailed
    from robodance.play import play
    from robodance.robot.choreo import Choreography

    n = min(chor.num_frames, round(seconds * chor.fps))
    short = Choreography(chor.robot, chor.joints, chor.positions[:n], chor.fps)
    be = SimBackend(robot)
    root = be._root
    worst = 0.0
    ref = None

    def on_tick(t: float, cmd: Any, state: Any) -> None:
        nonlocal worst, ref
        if root < 0:
            return
        axis = be.data.xmat[root].reshape(3, 3)[:, 2]
        ref = be._ref_axis
        worst = max(worst, math.degrees(math.acos(max(-1.0, min(1.0, float(axis @ ref))))))

    failed = ""
    try:
        with be:
            play(short, robot, be, on_tick=on_tick)
    except PlayFailed as e:
        failed = str(e)
    del mujoco
    return {"seconds": n / chor.fps, "max_tilt_deg": worst if root >= 0 else None, "failed": failed}


def _robot(name: str, arg: str, seqs: list[Any], sim_seconds: float) -> dict[str, Any]:
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.retarget.metrics import bone_angle_errors
    from robodance.robot.config import load_robot
    from robodance.robot.feasibility import check_feasibility, fix_choreography

    cfg = load_robot(arg)
    rm = load_model(cfg)
    errs: list[np.ndarray] = []
    bad_takes = []
    frames, seconds = 0, 0.0
    before = after = 0
    first = None
    for s in seqs:
        t0 = time.perf_counter()
        chor = retarget_poses(s, cfg, model=rm, verify=False)
        seconds += time.perf_counter() - t0
        frames += s.num_frames
        first = first or chor
        back = forward_keypoints(cfg, chor.positions, s.fps, model=rm)
        e = bone_angle_errors(
            s, back, mirror=bool(chor.source["mirrored"]), upright=bool(chor.source["upright"])
        )
        arm = [e[b] for b in ARM_BONES if b in e and np.isfinite(e[b]).any()]
        if arm:
            stack = np.vstack(arm)
            errs.append(stack[np.isfinite(stack)])
            off = np.nan_to_num(stack, nan=0.0) > 45.0
            if max(_longest_run(row) for row in off) > 0.5 * s.fps:
                bad_takes.append(str(s.metadata.get("source", "?")))
        rep = check_feasibility(chor, cfg)
        before += sum(rep.counts().values())
        fixed, _ = fix_choreography(chor, cfg)
        after += sum(check_feasibility(fixed, cfg).counts().values())
    all_err = np.concatenate(errs) if errs else np.array([np.nan])
    sim = _sim_tilt(first, cfg, sim_seconds) if first is not None else {}
    kind = "humanoid" if {"l_shoulder", "r_shoulder"} <= set(rm.sites) else "arm"
    med, p90 = float(np.median(all_err)), float(np.percentile(all_err, 90))
    ok = (med <= 2.0 and p90 <= 8.0 and not bad_takes) if kind == "humanoid" else med <= 5.0
    return {"robot": name, "kind": kind, "frames": frames, "fps": frames / max(seconds, 1e-9),
            "median": med, "p90": p90, "bad_takes": bad_takes, "violations_before": before,
            "violations_after": after, "sim": sim, "goal": ok}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--takes", type=int, default=0, help="use only the first N takes (0: all)")
    ap.add_argument(
        "--max-frames", type=int, default=0, help="use only the first F frames of each take (0: all)"
    )
    ap.add_argument("--sim-seconds", type=float, default=20.0)
    ap.add_argument("--robots", default="", help="comma-separated subset (names as in the table)")
    a = ap.parse_args()
    kinect_dir = SHARED_DATA / "bvh"
    if not kinect_dir.is_dir():  # a git worktree under /work/wt/<name>: the data is in /work/shared
        kinect_dir = SHARED_DATA.parent.parent.parent.parent / "shared" / "data" / SHARED_DATA.name / "bvh"
    if not kinect_dir.is_dir():
        print(f"bench_robots: {kinect_dir} not found; nothing to measure", file=sys.stderr)
        return
    from robodance.pose.loaders import load_sequences

    seqs = load_sequences(kinect_dir)
    if a.takes:
        seqs = seqs[: a.takes]
    if a.max_frames:
        seqs = [_head(s, a.max_frames) for s in seqs]
    wanted = set(a.robots.split(",")) if a.robots else None
    rows = []
    for name, arg in _robots():
        if wanted and name not in wanted:
            continue
        t0 = time.perf_counter()
        r = _robot(name, arg, seqs, a.sim_seconds)
        rows.append(r)
        print(f"{name}: median {r['median']:.2f}° p90 {r['p90']:.2f}° bad {len(r['bad_takes'])} "
              f"viol {r['violations_before']}->{r['violations_after']} sim {r['sim']} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    if wanted:  # a subset: keep the other robots' rows of the last full run
        import json

        from bench._common import RESULTS

        old = RESULTS / "robots.json"
        if old.is_file():
            fresh = {r["robot"] for r in rows}
            kept = [r for r in json.loads(old.read_text())["rows"] if r["robot"] not in fresh]
            order = [n for n, _ in _robots()]
            rows = sorted(
                [*rows, *kept], key=lambda r: order.index(r["robot"]) if r["robot"] in order else 99
            )
    frames = rows[0]["frames"] if rows else 0
    md = [
        f"Every robot on the shared Kinect takes ({len(seqs)} takes"
        + (f", the first {a.max_frames} frames of each" if a.max_frames else "")
        + f"; {frames:,} frames), default options.",
        "Accuracy: angle between each dancer arm bone and the robot's matching bone in the front view",
        "(the bones the robot has: both arms on a humanoid; on an arm, its one arm against the dancer arm it followed, in the arm-mode view: mirrored and upside down as retargeted, `docs/robots.md`). Frames/s: retargeting speed on a shared, loaded 2-core machine. Violations: "
        "feasibility-check findings summed over the takes, as retargeted and after `check --fix`. "
        f"Tilt: the floating base's largest tilt over the first {a.sim_seconds:g} s of the first take "
        "played in simulation (— for a fixed base). Goals: humanoids median ≤ 2°, p90 ≤ 8°, no take "
        "with an arm bone > 45° off for > 0.5 s; arms median ≤ 5°.",
        "",
        "| robot | kind | median | p90 | takes > 45° for > 0.5 s | frames/s | violations before → after --fix "
        "| base tilt in sim | sim play | goal |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        tilt = r["sim"].get("max_tilt_deg")
        play_txt = (
            "failed: " + r["sim"]["failed"]
            if r["sim"].get("failed")
            else f"{r['sim'].get('seconds', 0):.0f} s ok"
        )
        md.append(
            f"| {r['robot']} | {r['kind']} | {r['median']:.2f}° | {r['p90']:.2f}° | {len(r['bad_takes'])} | "
            f"{r['fps']:,.0f} | {r['violations_before']} → {r['violations_after']} | "
            f"{'—' if tilt is None else f'{tilt:.1f}°'} | {play_txt} | {verdict(r['goal'])} |"
        )
    write_section("robots", "Every robot on the Kinect takes", "\n".join(md), {"rows": rows})
    print("wrote bench/results/robots.md")


if __name__ == "__main__":
    main()
