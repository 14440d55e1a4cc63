"""``robodance check``: can the robot perform this choreography?

Reports every violation of the robot's limits with its time and joint (or geom pair): joint
limits, speed, acceleration, torque (MuJoCo inverse dynamics against the servo's limit) and
self-collision. Exit status 0 when feasible, 1 with violations, 2 on a user error.

``--fix -o fixed.chor.json`` clamps positions into the limits and retimes (slows down) the parts
that are too fast, writes the result, says what it changed and checks the result again.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robodance.cli.parsing import Commands
from robodance.errors import ChoreographyError, UsageError
from robodance.limits import SPEED


def register(cmds: Commands) -> None:
    p = cmds.command(
        "check", "check a choreography against the robot's limits (and fix it with --fix)", __doc__
    )
    p.add_argument("file", type=Path, help="choreography (.chor.json) or ensemble (.ensemble.toml)")
    p.add_argument("--robot", help="robot name or config path (default: the choreography's robot)")
    p.add_argument(
        "--checks",
        default="limits,speed,accel,torque,collision",
        help="comma-separated checks to run (default: %(default)s)",
    )
    p.add_argument("--speed", type=float, default=1.0, help="tempo factor it will be played at (default 1.0)")
    p.add_argument("--fix", action="store_true", help="clamp and retime; needs -o")
    p.add_argument("-o", "--output", type=Path, help="where --fix writes the fixed choreography")
    p.add_argument("--json", type=Path, help="also write the report as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from robodance.io import check_input_file, check_output_path, write_json
    from robodance.robot.choreo import SUFFIXES, load_choreography, save_choreography
    from robodance.robot.config import load_robot
    from robodance.robot.feasibility import check_feasibility, fix_choreography

    checks = [c.strip() for c in args.checks.split(",") if c.strip()]
    if not checks:
        raise UsageError("--checks must name at least one check")
    from robodance.cli.ensemble import is_ensemble

    if is_ensemble(args.file):
        from robodance.cli.ensemble import run_check

        return run_check(args)
    if not args.speed > 0:
        raise UsageError(f"--speed must be > 0, got {args.speed}")
    SPEED.check(args.speed, "--speed")
    if args.fix and args.output is None:
        raise UsageError("--fix needs -o FILE for the fixed choreography")
    if args.output is not None and not args.fix:
        raise UsageError("-o is only used with --fix")
    if args.fix and args.speed != 1.0:
        raise UsageError("--fix retimes at the dance's own tempo; leave out --speed")
    check_input_file(args.file, what="choreography file")
    if args.output is not None:
        check_output_path(args.output, inputs=[args.file], suffixes=SUFFIXES)
    if args.json is not None:
        check_output_path(args.json, inputs=[args.file], suffixes=(".json",))
    if args.output is not None and args.json is not None and args.output.resolve() == args.json.resolve():
        raise UsageError(f"{args.output}: -o and --json must be different files")

    chor = load_choreography(args.file)
    robot = load_robot(args.robot or chor.robot)
    if args.robot and chor.robot != robot.name:
        raise UsageError(
            f"{args.file}: choreography is for robot {chor.robot!r}, not {robot.name!r}; "
            f"retarget its poses for {robot.name!r} first"
        )
    try:
        chor = chor.reorder(robot.joint_names)
    except ChoreographyError as e:
        raise ChoreographyError(f"{args.file}: {e}") from None  # which file, as for every other error
    report = check_feasibility(chor, robot, checks=checks, speed=args.speed)
    print(f"{args.file}:")
    print(report.table())
    final = report
    if args.fix:
        fixed, changes = fix_choreography(chor, robot)
        final = check_feasibility(fixed, robot, checks=checks)
        save_choreography(args.output, fixed, inputs=(args.file,))
        print()
        if changes:
            print(f"fixed ({len(changes)} change{'s' if len(changes) != 1 else ''}):")
            for c in changes:
                print(f"  - {c}")
        else:
            print("nothing to fix")
        print(f"wrote {args.output}")
        print(final.table() if not final.ok else f"{args.output}: {final.summary()}")
    if args.json is not None:
        doc = report.to_json()
        doc["file"] = str(args.file)
        if args.fix:
            doc["fixed"] = {"file": str(args.output), **final.to_json()}
        write_json(args.json, doc, inputs=(args.file,))
    return 0 if final.ok else 1
