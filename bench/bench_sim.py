"""Simulation benchmark: simulated play, recording, feasibility, and ``make demo``.

    python bench/bench_sim.py [--seconds 20] [--no-demo] [--no-write]

Measures, on every built-in robot where it applies:

1. simulated play without rendering (the play loop at the control rate on ``SimBackend``):
   real-time factor, goal >= 20x;
2. recording a 640×480 video (sim + offscreen EGL render + H.264 encode, one frame per 1/30 s of
   simulated time, through the same ``on_tick`` path as ``play --sim``): frames per second, goal
   >= 60; and what each part costs per frame (render, encode, physics), to say what dominates;
   also the side-by-side video (robot + stick figure, 1280×480);
3. ``check_feasibility`` and ``fix_choreography`` on a long dance;
4. ``robodance demo`` wall time (goal: under a minute), run as a subprocess like ``make demo``.

The dance is the procedural corpus retargeted to each robot (no shared data needed).
Writes ``bench/results/sim.{md,json}``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import verdict, write_section

RTF_GOAL = 20.0
REC_GOAL = 60.0
DEMO_GOAL = 60.0


def _dance(robot: Any, seconds: float) -> tuple[Any, Any]:
    """A corpus dance retargeted to ``robot`` and made feasible: (choreography, poses)."""
    from robodance.pose.corpus import synthesize
    from robodance.retarget import retarget_poses
    from robodance.robot.feasibility import fix_choreography

    seqs = synthesize(minutes=seconds / 60.0 + 0.1, seed=0)
    poses = max(seqs, key=lambda s: s.num_frames)
    poses = poses.slice(0, round(seconds * poses.fps))
    chor, _ = fix_choreography(retarget_poses(poses, robot), robot)
    return chor, poses


def bench_play(robot: Any, chor: Any) -> dict[str, float]:
    from robodance.backends.sim import SimBackend
    from robodance.play import play

    best = float("inf")
    ticks = 0
    for _ in range(3):
        with SimBackend(robot) as be:
            t0 = time.perf_counter()
            rep = play(chor, robot, be)
            best = min(best, time.perf_counter() - t0)
            ticks = rep.ticks
    sim_s = ticks / robot.control_rate
    return {"sim_seconds": sim_s, "wall": best, "rtf": sim_s / best, "ticks_per_s": ticks / best}


def bench_record(
    robot: Any, chor: Any, poses: Any | None, size: tuple[int, int], repeat: int = 2
) -> dict[str, Any]:
    """Best of ``repeat`` recordings (the machine is shared: the best run is the least disturbed)."""
    from robodance.session import SimOptions, simulate

    walls = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            res = simulate(
                chor,
                robot,
                SimOptions(record=Path(tmp) / "v.mp4", size=size, poses=poses, from_first_pose=True),
            )
        walls.append(res.wall)
    wall = min(walls)
    return {"frames": res.frames, "wall": wall, "walls": walls, "fps": res.frames / wall,
            "video": f"{res.video_size[0]}x{res.video_size[1]}"}  # fmt: skip


def bench_parts(robot: Any, size: tuple[int, int], n: int = 120) -> dict[str, float]:
    """Per-frame cost (ms) of each part of recording, measured apart."""
    import mujoco

    from robodance.backends.render import SimRenderer
    from robodance.backends.sim import SimBackend
    from robodance.video import VideoWriter

    be = SimBackend(robot)
    be.arm(robot.home)
    steps_per_frame = (1 / 30) / be.model.opt.timestep
    t0 = time.perf_counter()
    for _ in range(n):
        be.send(robot.home)
        be.advance(1 / 30)
    physics = (time.perf_counter() - t0) / n
    ren = SimRenderer(be.model, *size)
    frames = []
    t0 = time.perf_counter()
    for k in range(n):
        be.data.qpos[be.robot_model.qpos_adr] = robot.home + 0.3 * np.sin(k / 10)
        mujoco.mj_kinematics(be.model, be.data)
        frames.append(ren.render(be.data).copy())
    render = (time.perf_counter() - t0) / n
    ren.close()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with VideoWriter(Path(tmp) / "v.mp4", 30, size) as w:
            for f in frames:
                w.write(f)
        encode = (time.perf_counter() - t0) / n
    from robodance.pose.render import View, render_frame

    kp = np.zeros((18, 3), np.float32)
    kp[:, 0], kp[:, 1], kp[:, 2] = np.linspace(100, 500, 18), np.linspace(80, 420, 18), 1.0
    view = View.fit(kp, "pixels", size)
    t0 = time.perf_counter()
    for _ in range(n // 2):
        render_frame(kp, view, size, caption="source poses  1.00 s")
    stick = (time.perf_counter() - t0) / (n // 2)
    return {"physics_ms": physics * 1e3, "steps_per_frame": steps_per_frame, "render_ms": render * 1e3,
            "encode_ms": encode * 1e3, "stick_ms": stick * 1e3}  # fmt: skip


def bench_check(robot: Any, chor: Any) -> dict[str, float]:
    from robodance.robot.feasibility import check_feasibility, fix_choreography

    t0 = time.perf_counter()
    rep = check_feasibility(chor, robot)
    check = time.perf_counter() - t0
    t0 = time.perf_counter()
    fix_choreography(chor, robot)
    fix = time.perf_counter() - t0
    return {"dance_s": chor.duration, "check_s": check, "fix_s": fix, "violations": len(rep.violations)}


#: Runs ``robodance demo`` with the procedural corpus in place of the generator model (for when
#: the shipped model is not built): everything else is the real pipeline.
_STAND_IN = """
import sys
import robodance.generate.runtime as rt
from robodance.pose.corpus import synthesize
class CorpusGenerator:
    @classmethod
    def load(cls, *a, **k):
        return cls()
    def generate(self, seconds, seed, **k):
        s = max(synthesize(minutes=seconds / 60 + 0.05, seed=seed), key=lambda s: s.num_frames)
        return s.slice(0, round(seconds * s.fps))
rt.Generator = CorpusGenerator
from robodance.cli import main
sys.exit(main(sys.argv[1:]))
"""


def bench_demo(stand_in: bool = False) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        head = [sys.executable, "-c", _STAND_IN] if stand_in else [sys.executable, "-m", "robodance"]
        t0 = time.perf_counter()
        r = subprocess.run([*head, "demo", "-o", tmp], capture_output=True, text=True, cwd=tmp, check=False)
        wall = time.perf_counter() - t0
    if r.returncode != 0:
        return {"ok": False, "wall": wall, "error": (r.stderr.strip().splitlines() or ["?"])[-1]}
    return {"ok": True, "wall": wall, "log": r.stdout.strip().splitlines()}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="dance length (default %(default)s)")
    ap.add_argument("--no-demo", action="store_true", help="skip the demo run")
    ap.add_argument("--no-write", action="store_true", help="print only, do not write bench/results")
    args = ap.parse_args(argv)

    from robodance.robot.config import list_builtin_robots, load_robot

    data: dict[str, Any] = {"robots": {}}
    rows_play, rows_rec, rows_parts, rows_check = [], [], [], []
    for name in list_builtin_robots():
        robot = load_robot(name)
        chor, poses = _dance(robot, args.seconds)
        play_r = bench_play(robot, chor)
        rec = bench_record(robot, chor, None, (640, 480))
        sbs = bench_record(robot, chor, poses, (640, 480))
        parts = bench_parts(robot, (640, 480))
        chk = bench_check(robot, _dance(robot, 60.0)[0])
        data["robots"][name] = {
            "play": play_r,
            "record": rec,
            "side_by_side": sbs,
            "parts": parts,
            "check": chk,
        }
        print(name, data["robots"][name], flush=True)
        rows_play.append(f"| {name} | {play_r['sim_seconds']:.1f} | {play_r['wall']:.3f} | "
                         f"**{play_r['rtf']:.0f}×** | {verdict(play_r['rtf'] >= RTF_GOAL)} |")  # fmt: skip
        rows_rec.append(f"| {name} | {rec['video']} | {rec['frames']} | {rec['wall']:.2f} | **{rec['fps']:.0f}** | "
                        f"{verdict(rec['fps'] >= REC_GOAL)} |")  # fmt: skip
        rows_rec.append(f"| {name}, side by side | {sbs['video']} | {sbs['frames']} | {sbs['wall']:.2f} | "
                        f"{sbs['fps']:.0f} | (no goal) |")  # fmt: skip
        rows_parts.append(f"| {name} | {parts['physics_ms']:.2f} ({parts['steps_per_frame']:.0f} steps) | "
                          f"{parts['render_ms']:.1f} | {parts['encode_ms']:.1f} | {parts['stick_ms']:.1f} |")  # fmt: skip
        rows_check.append(f"| {name} | {chk['dance_s']:.0f} | {chk['check_s']:.2f} | {chk['fix_s']:.2f} |")
    demo = None if args.no_demo else bench_demo()
    stand_in = None if demo is None or demo["ok"] else bench_demo(stand_in=True)
    data["demo"], data["demo_stand_in"] = demo, stand_in

    parts_all = [r["parts"] for r in data["robots"].values()]
    share = sum(p["render_ms"] for p in parts_all) / sum(
        p["render_ms"] + p["encode_ms"] + p["physics_ms"] for p in parts_all
    )
    load = os.getloadavg()
    data["loadavg"] = load
    md = [
        f"Dances: {args.seconds:g} s of the procedural corpus, retargeted to each robot and made feasible "
        "(`fix_choreography`). Best of 3 for play, best of 2 for recording, one run for the rest. "
        f"Load average when done: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min; other work on "
        "the machine slows rendering, which uses both cores).",
        "",
        f"### Simulated play without rendering (goal ≥ {RTF_GOAL:g}× real time)",
        "",
        "| robot | simulated s | wall s | real-time factor | goal |",
        "|---|---|---|---|---|",
        *rows_play,
        "",
        f"### Recording (sim + render + encode; goal ≥ {REC_GOAL:g} frames/s at 640×480)",
        "",
        "| robot | video | frames | wall s | frames/s | goal |",
        "|---|---|---|---|---|---|",
        *rows_rec,
        "",
        "Per video frame, measured apart (ms): physics for 1/30 s, EGL render (llvmpipe, cheap flags), "
        "H.264 encode (libx264 veryfast), and the stick figure of the side-by-side view.",
        "",
        "| robot | physics | render 640×480 | encode 640×480 | stick figure 640×480 |",
        "|---|---|---|---|---|",
        *rows_parts,
        "",
        f"Rendering is {share:.0%} of these parts; most of it is `mjr_readPixels` waiting for llvmpipe to "
        "finish rasterising (cProfile). So the frame rate follows the CPU time the renderer gets: other work "
        "on the machine lowers it (see the load average above).",
        "",
        "### Feasibility",
        "",
        "| robot | dance s | check s | fix s |",
        "|---|---|---|---|",
        *rows_check,
    ]
    if demo is not None:
        md += ["", f"### `robodance demo` (goal < {DEMO_GOAL:g} s)", ""]
        if demo["ok"]:
            md.append(f"Wall time **{demo['wall']:.1f} s** {verdict(demo['wall'] < DEMO_GOAL)} "
                      "(subprocess, including Python start-up and imports).")  # fmt: skip
        else:
            md.append(f"**Not measured**: the demo failed after {demo['wall']:.1f} s: `{demo['error']}`")
            if stand_in is not None and stand_in["ok"]:
                md += ["", f"With the procedural corpus standing in for the generator (everything else real): "
                       f"**{stand_in['wall']:.1f} s** {verdict(stand_in['wall'] < DEMO_GOAL)}.", "", "```",
                       *stand_in["log"], "```"]  # fmt: skip
            elif stand_in is not None:
                md.append(f"The stand-in run failed too: `{stand_in['error']}`")
    text = "\n".join(md)
    print(text)
    if not args.no_write:
        path = write_section("sim", "Simulation: play, recording, feasibility, demo", text, data)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
