"""``robodance check ENSEMBLE`` and ``robodance play ENSEMBLE``: the ``*.ensemble.toml`` side of
``check`` and ``play`` (those commands hand a file that ends in ``.ensemble.toml`` over to here).

``check``: every member's part against its robot's limits (the single-robot checks), then the
whole group replayed in one MuJoCo scene for collisions *between* robots. Exit 0 when all is
well, 1 with violations.

``play --sim``: every robot simulated on one clock; ``--record`` films the group from the
audience camera. ``play --port P1,P2,...``: one port per member in member order (or the
members' ``port`` keys), all driven on one clock; a fault on one stops all.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from robodance.errors import UsageError

log = logging.getLogger(__name__)


def is_ensemble(path: Path | None) -> bool:
    return path is not None and path.name.endswith(".ensemble.toml")


def run_check(args: argparse.Namespace) -> int:
    from robodance.ensemble import load_ensemble
    from robodance.ensemble_scene import build_scene, check_collisions
    from robodance.robot.feasibility import check_feasibility

    if args.fix or args.output is not None or args.json is not None or args.robot:
        raise UsageError(
            f"{args.file}: --fix, -o, --json and --robot apply to one choreography, not an ensemble"
        )
    checks = [c.strip() for c in args.checks.split(",") if c.strip()]
    ens = load_ensemble(args.file)
    ok = True
    print(f"{args.file}: ensemble {ens.name!r}, {len(ens.members)} robots, {ens.duration:.2f} s")
    for m in ens.members:
        rep = check_feasibility(m.part, m.robot, checks=checks, speed=args.speed)
        print(f"  {m.name} ({m.robot.name}): {rep.summary()}")
        if not rep.ok:
            ok = False
            print("    " + rep.table().replace("\n", "\n    "))
    if "collision" in checks:
        hits = check_collisions(ens, build_scene(ens))
        if hits:
            ok = False
            print(f"  between robots: {len(hits)} collision(s)")
            for h in hits:
                print(f"    {h.describe()}")
        else:
            print("  between robots: no collision")
    return 0 if ok else 1


def run_play(args: argparse.Namespace) -> int:
    from robodance.ensemble import load_ensemble, play_ensemble

    single = {"--robot": args.robot, "--force": args.force, "--speed": args.speed != 1.0,
              "--music": args.music is not None, "--telemetry": args.telemetry is not None,
              "--plot": args.plot is not None, "--side-by-side": args.side_by_side,
              "--view": args.view != "front"}  # fmt: skip
    if any(single.values()):
        given = [flag for flag, on in single.items() if on]
        raise UsageError(f"{args.file}: {', '.join(given)} apply to one robot, not an ensemble; leave "
                         f"{'them' if len(given) > 1 else 'it'} out")  # fmt: skip
    ens = load_ensemble(args.file)
    if args.sim:  # (cli.play chose the GL backend before anything imported mujoco)
        from robodance.backends.sim import SimBackend

        sims = [SimBackend(m.robot) for m in ens.members]
        for sim in sims:
            sim.connect()
        rep = play_ensemble(ens, sims, go_home=args.home)
        print(f"played {ens.name!r} in simulation: {rep.ticks} ticks, {rep.stop_reason}")
        if args.record is not None:
            import numpy as np

            from robodance.ensemble_scene import render_ensemble

            fps = 30.0
            size = (960, 540)
            if args.size:
                from robodance.backends.render import parse_size

                size = parse_size(args.size)
            # The measured trajectories, resampled to the video rate.
            dt = 1.0 / min(m.robot.control_rate for m in ens.members)
            step = max(1, round(1.0 / (fps * dt)))
            trajs = [np.asarray(rep.telemetry[m.name].measured)[::step] for m in ens.members]
            render_ensemble(ens, args.record, fps=1.0 / (step * dt), size=size, trajectories=trajs)
            print(f"wrote {args.record}")
        return 0 if rep.completed else 130
    from robodance.backends.dynamixel.backend import DynamixelBackend
    from robodance.backends.dynamixel.backend1 import Dynamixel1Backend

    ports = [p for p in args.port.split(",") if p] if args.port != "ensemble" else []
    if not ports:
        ports = [m.port or "" for m in ens.members]
    if len(ports) != len(ens.members) or not all(ports):
        raise UsageError(
            f"{args.file}: {len(ens.members)} robots need {len(ens.members)} ports (--port P1,P2,... in member "
            "order, or a port key per member)"
        )
    backends: list[DynamixelBackend | Dynamixel1Backend] = []
    try:
        for m, port in zip(ens.members, ports, strict=True):
            be = (Dynamixel1Backend if m.robot.bus.protocol == 1.0 else DynamixelBackend)(
                m.robot, port, baud=args.baud
            )
            be.connect()
            backends.append(be)
        rep = play_ensemble(ens, backends, go_home=args.home)
    finally:
        for be in backends:
            be.close()
    import numpy as np

    spread = 1000 * float(np.percentile(rep.spread, 99)) if len(rep.spread) else 0.0
    print(f"played {ens.name!r} on {len(ports)} buses: {rep.ticks} ticks, {rep.stop_reason}; "
          f"command spread p99 {spread:.2f} ms")  # fmt: skip
    return 0 if rep.completed else 130
