"""``robodance demo``: the whole pipeline once, with no camera and no robot (what ``make demo`` runs).

1. generate a fresh dance with the shipped model (COCO-18 keypoints);
2. retarget it to the robot (joint angles) -> ``<out>/demo.chor.json``;
3. check it against the robot's limits, and fix it (clamp, retime) if needed;
4. play it in the MuJoCo simulation, recorded with the source stick figure beside the robot
   -> ``<out>/demo.mp4``;
5. plot commanded versus simulated joint angles -> ``<out>/demo.png``.

``--frame PATH`` also saves one mid-dance frame as a PNG (the README's picture).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from robodance.cli.parsing import Commands

DEMO_SECONDS = 12.0
STEPS = 5


def register(cmds: Commands) -> None:
    """Add ``robodance demo``."""
    p = cmds.command(
        "demo",
        "generate, retarget, check and play a dance in simulation -> out/demo.mp4 (make demo)",
        __doc__,
    )
    p.add_argument(
        "-o", "--output", type=Path, default=Path("out"), help="output folder (default %(default)s)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the generated dance (default %(default)s)")
    p.add_argument(
        "--seconds", type=float, default=DEMO_SECONDS, help="length of the dance (default %(default)s)"
    )
    p.add_argument("--robot", default="robodancer", help="robot name or config path (default %(default)s)")
    p.add_argument("--size", default="640x480", help="size WxH of each video panel (default %(default)s)")
    p.add_argument(
        "--frame", type=Path, help="also save a mid-dance frame as PNG (e.g. docs/img/demo_frame.png)"
    )
    p.set_defaults(func=run)


def _step(k: int, text: str) -> None:
    print(f"[{k}/{STEPS}] {text}", flush=True)


def run(args: argparse.Namespace) -> int:
    from robodance.backends.render import configure_gl

    configure_gl()  # before anything imports mujoco
    import numpy as np

    from robodance.backends.render import parse_size
    from robodance.errors import ModelError, OutputError, UsageError
    from robodance.io import atomic_output, check_output_path
    from robodance.robot.choreo import save_choreography
    from robodance.robot.config import load_robot

    if not 1.0 <= args.seconds <= 600.0:
        raise UsageError(f"--seconds must lie in [1, 600], got {args.seconds:g}")
    size = parse_size(args.size)
    out_dir: Path = args.output
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a folder")
    chor_path, video, plot = out_dir / "demo.chor.json", out_dir / "demo.mp4", out_dir / "demo.png"
    if out_dir.exists():
        for p in (chor_path, video, plot):
            check_output_path(p)
    else:
        check_output_path(out_dir, allow_dir=True)  # created once the dance is generated
    if args.frame is not None:
        check_output_path(args.frame)
    if args.frame is not None and args.frame.suffix.lower() != ".png":
        raise UsageError(f"{args.frame}: --frame is written as .png")
    robot = load_robot(args.robot)
    t_start = time.perf_counter()

    # 1. generate
    t0 = time.perf_counter()
    try:
        from robodance.generate.runtime import Generator
    except ImportError as e:  # a build without the generator
        raise ModelError(f"demo step 1 (generate) is not available in this build: {e}") from e
    gen = Generator.load()
    poses = gen.generate(seconds=args.seconds, seed=args.seed)
    out_dir.mkdir(exist_ok=True)
    _step(1, f"generated {poses.duration:.1f} s of dance ({poses.num_frames} frames at {poses.fps:g} fps, "
             f"seed {args.seed}) in {time.perf_counter() - t0:.1f} s")  # fmt: skip

    # 2. retarget
    t0 = time.perf_counter()
    from robodance.retarget import retarget_poses

    chor = retarget_poses(poses, robot)
    save_choreography(chor_path, chor)
    _step(2, f"retargeted to {robot.name} ({robot.num_joints} joints) in {time.perf_counter() - t0:.1f} s "
             f"-> {chor_path}")  # fmt: skip

    # 3. check (and fix)
    t0 = time.perf_counter()
    from robodance.robot.feasibility import check_feasibility, fix_choreography

    report = check_feasibility(chor, robot)
    if report.ok:
        _step(3, f"checked: {report.summary()} ({time.perf_counter() - t0:.1f} s)")
    else:
        fixed, changes = fix_choreography(chor, robot)
        after = check_feasibility(fixed, robot)
        _step(3, f"checked: {report.summary()}; fixed: {'; '.join(changes)}")
        if not after.ok:
            print(f"      still: {after.summary()} (played anyway: this is a simulation)")
        chor = fixed
        save_choreography(chor_path, chor)
        print(f"      wrote the fixed dance to {chor_path}")

    # 4. play in simulation
    from robodance.session import SimOptions, simulate

    res = simulate(chor, robot, SimOptions(record=video, size=size, poses=poses, from_first_pose=True,
                                           snapshot_at=chor.duration / 2 if args.frame else None))  # fmt: skip
    rms = float(np.degrees(res.report.tracking_rms.max(initial=0.0)))
    w, h = res.video_size
    _step(4, f"played in simulation in {res.wall:.1f} s ({res.frames / max(res.wall, 1e-9):.0f} frames/s), "
             f"tracking RMS {rms:.1f}° worst joint -> {video} ({res.frames} frames, {w}x{h})")  # fmt: skip

    # 5. plot
    res.telemetry.plot(plot, title=f"demo: {robot.name} in simulation, commanded vs simulated")
    _step(5, f"plotted commanded vs simulated angles -> {plot}")
    if args.frame is not None and res.snapshot is not None:
        from PIL import Image

        with atomic_output(args.frame) as tmp:
            Image.fromarray(res.snapshot).save(tmp, format="PNG")
        print(f"      wrote a mid-dance frame -> {args.frame}")
    print(f"demo done in {time.perf_counter() - t_start:.1f} s: watch {video}")
    return 0
