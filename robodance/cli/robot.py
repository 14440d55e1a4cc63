"""``robodance retarget`` (keypoints -> a robot's joint angles) and ``robodance robots`` (built-ins)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robodance.cli.parsing import Commands
from robodance.errors import UsageError

DEFAULT_ROBOT = "robodancer"

RETARGET_DOC = """\
Retarget a 2-D keypoint dance (COCO-18) to a robot's joint angles and write a choreography.

The dancer's bone directions are recovered from the keypoints with a foreshortening depth prior
("in front"), scaled per bone to the robot, solved by IK on the robot's own MJCF within its joint,
speed and collision limits, and smoothed within its servo limits. See docs/retargeting.md.

Options of the method (see `robodance robots show R` for a robot's [retarget] table) can be set
with --set KEY=VALUE, e.g. --set depth_weight=0.5 --set collision=false.
"""

ROBOTS_DOC = """\
List the built-in robots, or show one robot's joints, limits and keypoint sites.

ROBOT is a built-in name or a path to a robot config (.toml); `show` also compiles its MJCF and
checks it against the config.
"""


def register(cmds: Commands) -> None:
    """Add ``retarget`` and ``robots``."""
    p = cmds.command(
        "retarget", "keypoints (.npz, BVH, OpenPose JSON) -> a robot choreography (.chor.json)", RETARGET_DOC
    )
    p.add_argument(
        "poses", type=Path, help="pose sequence (.npz), or anything `robodance poses import` reads"
    )
    p.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name or config path (default: %(default)s)")
    p.add_argument("-o", "--output", type=Path, required=True, help="choreography to write (.chor.json)")
    p.add_argument("--mirror", action="store_true", help="swap the dancer's left and right")
    p.add_argument("--no-collision", action="store_true", help="no self-collision avoidance in the IK")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="set a retarget option (repeatable); see docs/retargeting.md")  # fmt: skip
    p.set_defaults(func=run_retarget)

    r = cmds.command("robots", "list the built-in robots, or show one", ROBOTS_DOC)
    rsub = cmds.nested(r, "robots_command", "{list,show,init}")
    rsub.command("list", "list the built-in robots (the default)")
    show = rsub.command("show", "joints, limits and keypoints of one robot")
    show.add_argument("robot", help="robot name or config path")
    show.add_argument("--picture", type=Path, default=None, metavar="PNG",
                      help="also draw the robot at home from the front with its keypoints labelled")  # fmt: skip
    init = rsub.command("init", "draft a robot config (TOML) from an MJCF as published")
    init.add_argument("mjcf", type=Path, help="the robot's MJCF (e.g. a model collection's robot.xml)")
    init.add_argument("-o", "--output", type=Path, required=True, help="config to write (.toml)")
    init.add_argument("--name", default=None, help="robot name (default: the MJCF file's stem)")
    r.set_defaults(func=run_robots)


def _parse_value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--set: {text!r} is not a number or true/false") from None
    if not math.isfinite(value):
        raise UsageError(f"--set: {text!r} is not a finite number")
    return value


def _parse_sets(items: list[str]) -> dict[str, Any]:
    from robodance.retarget.pipeline import DEFAULT_OPTIONS

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set takes KEY=VALUE, got {item!r}")
        words = isinstance(DEFAULT_OPTIONS.get(key.strip()), str)  # e.g. depth=prior
        out[key.strip()] = value.strip() if words else _parse_value(value)
    return out


def run_retarget(args: argparse.Namespace) -> int:
    from robodance.io import check_input_file, check_output_path
    from robodance.pose.loaders import load_sequence
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.retarget.metrics import bone_angle_errors, summarize
    from robodance.retarget.pipeline import resolve_options
    from robodance.robot.choreo import SUFFIXES, save_choreography
    from robodance.robot.config import load_robot

    options = _parse_sets(args.set)
    if args.mirror:
        options["mirror"] = True
    if args.no_collision:
        options["collision"] = False
    if args.poses.suffix == ".npz" or not args.poses.is_dir():
        check_input_file(args.poses, what="pose file")
    check_output_path(args.output, inputs=[args.poses], suffixes=SUFFIXES)
    robot = load_robot(args.robot)
    resolve_options(robot, options)  # bad options fail before the work
    model = load_model(robot)
    poses = load_sequence(args.poses)
    chor = retarget_poses(poses, robot, source_file=str(args.poses), model=model, **options)
    back = forward_keypoints(robot, chor.positions, chor.fps, model=model)
    summary = summarize(
        bone_angle_errors(
            poses, back, mirror=bool(chor.source["mirrored"]), upright=bool(chor.source["upright"])
        )
    )
    save_choreography(args.output, chor, inputs=(args.poses,))
    arms = summary.get("arms", {}).get("median", float("nan"))
    print(
        f"wrote {args.output}: {chor.num_frames} frames ({chor.duration:.1f} s at {chor.fps:g} fps) for "
        f"{robot.name}; bones {', '.join(chor.source['bones'])}"
        + (
            f" (following the dancer's {chor.source['followed_arm'].replace('_', ' ')})"
            if "followed_arm" in chor.source
            else ""
        )
        + f"; median arm bone error {arms:.1f}° in the image"
    )
    print(f"check: {chor.source['feasibility']}")
    return 0


def run_robots(args: argparse.Namespace) -> int:
    from robodance.robot.config import list_builtin_robots, load_robot

    if getattr(args, "robots_command", None) == "init":
        return _init(args)
    if getattr(args, "robots_command", None) != "show":
        rows: list[tuple[str, ...]] = []
        for name in list_builtin_robots():
            r = load_robot(name)
            servos = sorted({j.servo_model for j in r.joints})
            rows.append((name, str(r.num_joints), ", ".join(servos), r.description))
        _table(("robot", "joints", "servos", "description"), rows)
        return 0
    return _show(load_robot(args.robot), picture=args.picture)


def _table(header: tuple[str, ...], rows: Sequence[tuple[str, ...]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip())
    for row in rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


def _init(args: argparse.Namespace) -> int:
    from robodance.errors import UsageError
    from robodance.io import check_input_file, check_output_path, write_text
    from robodance.robot.draft import draft_config

    mjcf = check_input_file(args.mjcf, what="MJCF file")
    if args.output.suffix != ".toml":
        raise UsageError(f"{args.output}: a robot config is written as .toml")
    check_output_path(args.output, inputs=(mjcf,))
    draft = draft_config(mjcf, name=args.name)
    write_text(args.output, draft.text, inputs=(mjcf,))
    print(f"wrote {args.output}: {len(draft.joints)} joints ({', '.join(draft.joints)}); "
          f"keypoints {', '.join(draft.keypoints)}")  # fmt: skip
    if draft.held:
        print(f"held at the reference pose (not listed): {', '.join(draft.held)}")
    if draft.unranged:
        print(f"no range in the MJCF, write min/max in the config: {', '.join(draft.unranged)}")
    print(f"review every value, then: robodance robots show {args.output} --picture keypoints.png")
    return 0


def _show(robot: Any, picture: Path | None = None) -> int:
    from robodance.retarget import load_model
    from robodance.retarget.head import head_joints
    from robodance.retarget.pipeline import resolve_options

    model = load_model(robot)  # checks the MJCF against the config
    print(f"{robot.name}: {robot.description}" if robot.description else robot.name)
    print(f"config {robot.path}")
    print(f"model  {robot.mjcf} (matches the config); scene {robot.scene}")
    print(
        f"stop policy {robot.stop_policy}, control rate {robot.control_rate:g} Hz, servo lag {robot.servo_lag:g} s"
    )
    print()
    rows: list[tuple[str, ...]] = []
    for j in robot.joints:
        rows.append((
            j.name, str(j.servo_id), j.servo_model, f"{j.direction:+d}", f"{j.min:+.2f}", f"{j.max:+.2f}",
            f"{math.degrees(j.min):+.0f}..{math.degrees(j.max):+.0f}", f"{j.max_speed:g}", f"{j.max_accel:g}",
            f"{j.max_torque:g}", f"{j.home:+.2f}",
        ))  # fmt: skip
    _table(
        ("joint", "id", "servo", "dir", "min rad", "max rad", "deg", "rad/s", "rad/s²", "N·m", "home"), rows
    )
    print()
    print("keypoints: " + ", ".join(f"{k}={s}" for k, s in robot.keypoint_sites.items()))
    if len(model.held_actuators):
        names = [model.model.actuator(int(a)).name for a in model.held_actuators]
        print(f"held at the reference pose (not in the config): {', '.join(names)}")
    heads = head_joints(model)
    print(f"head joints (found from the kinematics): {', '.join(heads) if heads else 'none'}")
    opts = resolve_options(robot, {})
    custom = {k: v for k, v in robot.retarget.items()}
    print("retarget options: " + ", ".join(f"{k}={v}" for k, v in opts.items())
          + (f" (from [retarget]: {', '.join(custom)})" if custom else ""))  # fmt: skip
    if picture is not None:
        from robodance.backends.render import keypoint_picture
        from robodance.io import check_output_path

        check_output_path(picture)
        keypoint_picture(robot, picture)
        print(f"wrote {picture}")
    return 0
