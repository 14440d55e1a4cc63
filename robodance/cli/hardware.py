"""Servo bus commands: ``scan`` (what is on the port), ``doctor`` (is it ready to dance),
``calibrate`` (zero offsets and directions into the robot config) and ``vbus`` (a virtual
Dynamixel bus on a pseudo-terminal, for trying all of this without hardware).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robodance.cli.parsing import Commands, add_port_options
from robodance.errors import OutputError, RobodanceError, UsageError
from robodance.limits import baud_arg

if TYPE_CHECKING:
    from robodance.backends.dynamixel.backend import DynamixelBackend
    from robodance.robot.config import RobotConfig

log = logging.getLogger(__name__)


def register(cmds: Commands) -> None:
    """Add ``scan``, ``doctor``, ``calibrate`` and ``vbus``."""
    p = cmds.command(
        "scan",
        "list the Dynamixel servos on a serial port (IDs, models, firmware)",
        "PING the servos on a port at one or more baud rates. Without --ids a broadcast "
        "PING is used (about 1 s per baud). Exit 0 when servos were found, 1 when none.",
    )
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument(
        "--baud", action="append", type=int, metavar="B",
        help="baud rate to try (repeatable; default: 1000000 and the factory 57600)",
    )  # fmt: skip
    p.add_argument("--all-bauds", action="store_true", help="try every X-series baud rate")
    p.add_argument(
        "--protocol", choices=("1", "2", "both"), default="both",
        help="Dynamixel protocol to ping in (default both: 2.0, then 1.0 one ID at a time)",
    )  # fmt: skip
    p.add_argument("--ids", metavar="A-B", help="ping only these IDs one by one (e.g. 0-20 or 1,3,5)")
    p.add_argument(
        "--draft-config", type=Path, metavar="OUT.toml",
        help="write a robot config template (refused when the file exists, unless --overwrite)",
    )  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="let --draft-config replace an existing file")
    p.set_defaults(func=run_scan)

    p = cmds.command(
        "doctor",
        "check a servo bus against a robot config (IDs, models, voltage, errors, latency)",
        "Exit 0 when healthy, 1 when something needs fixing (each problem says how).",
    )
    add_port_options(p)
    p.add_argument("--reboot", action="store_true", help="REBOOT servos that report a hardware error")
    p.set_defaults(func=run_doctor)

    p = cmds.command(
        "calibrate",
        "record zero offsets and directions into the robot config",
        "Torque stays off: move the joints by hand. Interactive by default (each joint to "
        "its zero, then a little in its positive direction); --from-current-pose takes the pose the "
        "robot is in as its home pose. The config keeps its comments.",
    )
    add_port_options(p)
    p.add_argument("--from-current-pose", action="store_true",
                   help="non-interactive: the robot stands in its home pose now")  # fmt: skip
    p.add_argument("--jog", action="store_true",
                   help="servos that report no position (RD-PWM12 board): move each with the arrow keys to "
                        "its zero, a known angle and its two safe ends; stored on the board and in the config")  # fmt: skip
    p.add_argument("--angle", type=float, default=45.0,
                   help="with --jog: the known angle (degrees, positive direction) to move to (default 45)")  # fmt: skip
    p.add_argument("--joint", action="append", metavar="NAME", help="calibrate only this joint (repeatable)")
    p.add_argument(
        "-o", "--output", type=Path,
        help="write the calibrated config here (default: in place; an existing other file needs --overwrite)",
    )  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="let -o replace an existing file")
    p.set_defaults(func=run_calibrate)

    from robodance.backends.vbus.faults import FAULT_HELP

    p = cmds.command(
        "vbus",
        "serve a virtual Dynamixel bus for a robot on a pseudo-terminal",
        "The robot's servos, with their control tables, answer Protocol 2.0 on a pty "
        "until Ctrl-C. Point --port of play, scan, doctor and calibrate at the printed path.",
    )
    p.add_argument("--robot", default="robodancer", help="robot name or config path (default %(default)s)")
    p.add_argument(
        "--link", type=Path,
        help="also expose the pty at this path (a symlink; refused when something is there, unless --overwrite)",
    )  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="let --link replace an existing file or link")
    p.add_argument("--baud", type=baud_arg, help="the servos' baud rate (default: the robot config's)")
    p.add_argument(
        "--sim", action="store_true", help="digital twin: the MuJoCo robot moves as the bus is driven"
    )
    p.add_argument(
        "--fault", action="append", default=[], metavar="SPEC", help=f"inject a fault: {FAULT_HELP}"
    )
    p.add_argument("--no-timing", action="store_true", help="answer at once instead of at wire speed")
    p.add_argument(
        "--protocol", type=int, choices=(1, 2),
        help="Dynamixel protocol the servos speak (default: the robot config's; 1 needs AX/MX models)",
    )  # fmt: skip
    p.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    p.set_defaults(func=run_vbus)


# --- scan -----------------------------------------------------------------------------------


def parse_ids(text: str) -> list[int]:
    """``"0-20"``, ``"1,3,5"``, ``"1-3,7"`` -> sorted unique IDs (0-252)."""
    ids: set[int] = set()
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise UsageError(f"--ids {text!r}: expected IDs like 0-20 or 1,3,5")
        a, b = int(m[1]), int(m[2] or m[1])
        if not 0 <= a <= b <= 252:
            raise UsageError(f"--ids {text!r}: IDs run from 0 to 252, low to high")
        ids.update(range(a, b + 1))
    return sorted(ids)


def run_scan(args: argparse.Namespace) -> int:
    from robodance.backends.dynamixel.scan import FACTORY_BAUD, XSERIES_BAUDS, draft_config, scan
    from robodance.io import check_output_path, write_text

    if args.all_bauds and args.baud:
        raise UsageError("give --baud or --all-bauds, not both")
    bauds = list(XSERIES_BAUDS) if args.all_bauds else (args.baud or [1_000_000, FACTORY_BAUD])
    ids = parse_ids(args.ids) if args.ids else None
    if args.draft_config is not None:
        if args.draft_config.suffix != ".toml":
            raise UsageError(f"{args.draft_config}: --draft-config writes a .toml robot config")
        check_output_path(args.draft_config)
        if (args.draft_config.exists() or args.draft_config.is_symlink()) and not args.overwrite:
            # A draft is a template; the file there may be a config someone measured and calibrated.
            raise OutputError(
                f"{args.draft_config}: exists (it may be a robot config you edited); choose another "
                "--draft-config name, or add --overwrite to replace it"
            )
    elif args.overwrite:
        raise UsageError("--overwrite applies to --draft-config; give --draft-config OUT.toml")
    protocols = {"1": (1.0,), "2": (2.0,), "both": (2.0, 1.0)}[args.protocol]
    found = scan(
        args.port,
        bauds,
        ids,
        on_baud=lambda b: log.debug("scanning %s at %d baud", args.port, b),
        protocols=protocols,
    )
    if not found:
        print(f"no servo answered on {args.port} at {', '.join(str(b) for b in bauds)} baud")
        hint = "" if args.all_bauds else " or try --all-bauds"
        print(f"check the servo power supply and the data cable{hint}")
        return 1
    print(f"{'ID':>4}  {'model':<14} {'number':>6}  {'firmware':>8}  {'baud':>8}  protocol")
    for f in found:
        print(f"{f.id:>4}  {f.model:<14} {f.model_number:>6}  {f.firmware:>8}  {f.baud:>8}  {f.protocol:.1f}")
    ids_found = [f.id for f in found]
    dupes = sorted({i for i in ids_found if ids_found.count(i) > 1})
    print(f"found {len(found)} servo(s)")
    if dupes:
        print(f"note: ID(s) {', '.join(map(str, dupes))} answer at several bauds: give each servo its own ID")
    if args.draft_config is not None:
        name = re.sub(r"[^a-z0-9_]+", "_", args.draft_config.stem.lower()).strip("_") or "my_robot"
        text = draft_config(found, name)
        _check_draft(text, args.draft_config)
        write_text(args.draft_config, text)
        print(f"wrote a draft robot config to {args.draft_config}: rename the joints and measure the limits")
    return 0


def _check_draft(text: str, path: Path) -> None:
    import tomllib

    from robodance.robot.config import parse_robot

    parse_robot(tomllib.loads(text), path=path.resolve())


# --- doctor -----------------------------------------------------------------------------------


def run_doctor(args: argparse.Namespace) -> int:
    from robodance.backends.dynamixel.doctor import run_doctor as doctor
    from robodance.robot.config import load_robot

    robot = load_robot(args.robot)
    rep = doctor(robot, args.port, baud=args.baud, reboot=args.reboot)
    marks = {"ok": "ok  ", "warn": "WARN", "fail": "FAIL"}
    for c in rep.checks:
        print(f"{marks[c.verdict]}  {c.what}: {c.detail}")
    fails = sum(c.verdict == "fail" for c in rep.checks)
    warns = sum(c.verdict == "warn" for c in rep.checks)
    if rep.healthy:
        print(f"healthy ({warns} warning(s))" if warns else "healthy")
        return 0
    print(f"{fails} problem(s), {warns} warning(s)")
    if rep.hint:
        print(rep.hint)  # once: what the FAIL lines above have in common
    return 1


# --- calibrate ---------------------------------------------------------------------------------


_NO_STDIN = "interactive calibration needs answers on a terminal (stdin is closed); use --from-current-pose"


def _input(text: str) -> str:
    """The prompt function of interactive calibration (tests replace it)."""
    try:
        return input(text)
    except (EOFError, OSError, RuntimeError):  # RuntimeError: "input(): lost sys.stdin"
        raise UsageError(_NO_STDIN) from None


def _stdin_closed() -> bool:
    """True when no answer can come: stdin closed (``<&-``), ``/dev/null``, or an empty file.
    Checked before the bus is touched and before the first prompt is printed, so the refusal
    is the only line. Unknown kinds (a pipe, a test's stand-in) count as open."""
    import stat
    import sys

    if sys.stdin is None or sys.stdin.closed:
        return True
    try:
        st = os.fstat(sys.stdin.fileno())
        if stat.S_ISCHR(st.st_mode):
            return st.st_rdev == os.stat(os.devnull).st_rdev
        if stat.S_ISREG(st.st_mode):
            return os.lseek(sys.stdin.fileno(), 0, os.SEEK_CUR) >= st.st_size
    except (OSError, ValueError):
        return False
    return False


def _check_calibration_target(out: Path, config: Path | None, *, overwrite: bool) -> None:
    """Refuse to write over a shipped robot config (by resolved path: ``sim/robodancer/...``
    under any name or link), or over an existing file other than the config being calibrated
    unless ``overwrite``."""
    from robodance.robot.config import builtin_robot_dir

    target = out.resolve()
    if target.is_relative_to(builtin_robot_dir().resolve()):
        raise UsageError(
            f"{out}: is a built-in robot config shipped with robodance; give -o my_robot.toml to write "
            "a calibrated copy"
        )
    in_place = config is not None and target == Path(config).resolve()
    if (out.exists() or out.is_symlink()) and not in_place and not overwrite:
        raise OutputError(
            f"{out}: exists and is not the config being calibrated; choose another -o name, or add "
            "--overwrite to replace it"
        )


def _read_key() -> str:
    """One key press from the terminal, raw (arrow keys as their escape sequences); tests
    replace it."""
    import sys
    import termios
    import tty

    if not sys.stdin.isatty():
        raise UsageError("calibrate --jog needs a terminal for the arrow keys (stdin is not one)")
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        ch = sys.stdin.read(1)
        if ch == "\x1b":
            import select

            if select.select([sys.stdin], [], [], 0.05)[0]:
                ch += sys.stdin.read(2)
        return ch
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def run_calibrate(args: argparse.Namespace) -> int:
    from robodance.backends.dynamixel.backend import DynamixelBackend
    from robodance.backends.dynamixel.backend1 import Dynamixel1Backend
    from robodance.backends.dynamixel.calibration import apply_calibration, from_current_pose, interactive
    from robodance.io import check_output_path
    from robodance.robot.config import list_builtin_robots, load_robot

    robot = load_robot(args.robot)
    if args.output is None:
        if str(args.robot) in list_builtin_robots() and not str(args.robot).endswith(".toml"):
            raise UsageError(
                f"{args.robot} is a built-in robot: give -o my_robot.toml to write a calibrated copy"
            )
        out = Path(robot.path) if robot.path else Path(f"{robot.name}.toml")
    else:
        out = args.output
    if out.suffix != ".toml":
        raise UsageError(f"{out}: the calibrated robot config is written as .toml")
    check_output_path(out)
    _check_calibration_target(out, robot.path, overwrite=args.overwrite)
    for name in args.joint or []:
        robot.index(name)  # an unknown joint name: ConfigError listing the joints
    if args.from_current_pose and args.joint:
        raise UsageError("--from-current-pose calibrates every joint; leave out --joint")
    if args.from_current_pose and args.jog:
        raise UsageError("--jog and --from-current-pose are two ways to calibrate: give one")
    if not args.from_current_pose and not args.jog and _stdin_closed():
        raise UsageError(_NO_STDIN)
    backend: DynamixelBackend | Dynamixel1Backend
    if robot.bus.protocol == 1:
        if args.jog:
            raise UsageError("--jog is for servos that report no position (the RD-PWM12 board); AX and MX servos "
                             "report theirs: move them by hand, or use --from-current-pose")  # fmt: skip
        backend = Dynamixel1Backend(robot, args.port, baud=args.baud)
    else:
        backend = DynamixelBackend(robot, args.port, baud=args.baud)
    blind = [j.name for j, m in zip(robot.joints, backend.models, strict=True) if not m.position_feedback]
    if blind and not args.jog:
        raise UsageError(
            f"joints {', '.join(blind)} are {backend.models[robot.index(blind[0])].name} servos that report no "
            "position (the board's Present Position is its own guess), so "
            + ("--from-current-pose" if args.from_current_pose else "calibrating by moving them by hand")
            + " would write offsets from that guess: use `robodance calibrate --jog` (arrow keys)"
        )
    if args.jog:
        assert isinstance(backend, DynamixelBackend)
        return _run_jog(args, robot, backend, out)
    backend.open_checked()
    try:
        was_on = backend.torque_off()
        if was_on:
            log.warning("turned torque off on servos %s: support the robot", ", ".join(map(str, was_on)))
        res = [m.resolution for m in backend.models]
        if args.from_current_pose:
            cal = from_current_pose(robot, backend.present_ticks(), res)
        else:
            cal = interactive(
                robot,
                lambda k: backend.present_ticks()[k],
                res,
                prompt=lambda t: _input(t),
                joints=args.joint,
            )
    finally:
        backend.bus.close()
    path = apply_calibration(robot, cal, out)
    for c in cal:
        print(f"{c.name:>20}: zero_offset {c.zero_offset:5d}  direction {c.direction:+d}")
    print(f"calibrated {len(cal)} joint(s) of {robot.name} into {path}")
    return 0


def _run_jog(args: argparse.Namespace, robot: RobotConfig, backend: DynamixelBackend, out: Path) -> int:
    from robodance.backends.dynamixel.calibration import JointCalibration, apply_calibration
    from robodance.backends.dynamixel.jog import jog_calibrate

    backend.open_checked()
    try:
        was_on = backend.torque_off()
        if was_on:
            log.warning("turned torque off on servos %s: support the robot", ", ".join(map(str, was_on)))
        jog = jog_calibrate(
            backend.bus,
            robot,
            backend.models,
            lambda: _read_key(),
            print,
            joints=args.joint,
            angle_deg=args.angle,
        )
    finally:
        with contextlib.suppress(RobodanceError):
            backend.torque_off()
        backend.bus.close()
    cal = [JointCalibration(c.name, 2048, 1, lower=c.lower, upper=c.upper) for c in jog]
    path = apply_calibration(robot, cal, out)
    for c in jog:
        print(
            f"{c.name:>20}: {c.pulse_at_0}/{c.pulse_at_4095} us at tick 0/4095, limits {c.min_ticks}..{c.max_ticks} "
            f"({c.lower:+.3f}..{c.upper:+.3f} rad)"
        )
    print(f"calibrated {len(jog)} joint(s) of {robot.name}: the board's EEPROM and {path}")
    return 0


# --- vbus ----------------------------------------------------------------------------------------


def run_vbus(args: argparse.Namespace) -> int:
    from robodance.backends.vbus import VBus, parse_fault
    from robodance.backends.vbus.faults import FaultPlan
    from robodance.robot.config import load_robot

    robot = load_robot(args.robot)
    plan = FaultPlan()
    for spec in args.fault:
        plan.merge(parse_fault(spec))
    if args.seconds is not None and not args.seconds > 0:
        raise UsageError(f"--seconds must be > 0, got {args.seconds}")
    if args.overwrite and args.link is None:
        raise UsageError("--overwrite applies to --link; give --link PATH")
    protocol = args.protocol or int(robot.bus.protocol)
    if protocol == 1:
        return _run_vbus1(args, robot, plan)
    vb = VBus(robot, baud=args.baud, link=args.link, timing=not args.no_timing, faults=plan,
              overwrite=args.overwrite)  # fmt: skip
    if args.sim:
        from robodance.backends.vbus.twin import DigitalTwin

        vb.server.on_tick = DigitalTwin(robot, vb.bus)
    with vb:
        ids = ", ".join(str(j.servo_id) for j in robot.joints)
        print(f"vbus: {vb.port}", flush=True)
        log.info(
            "robot %s: servos %s at %d baud%s", robot.name, ids, vb.baud, " (MuJoCo twin)" if args.sim else ""
        )
        _serve(vb.server, args.seconds)
    trips = sum(1 for s in vb.bus.servos.values() if s.watchdog_tripped)
    print(
        f"vbus: served {vb.bus.packets} packets, {len(vb.goal_writes)} goal writes, "
        f"{len(vb.torque_events)} torque changes, {trips} watchdog trip(s)"
    )
    return 0


def _serve(server: Any, seconds: float | None) -> None:
    """Serve until ``seconds`` have passed (None: until Ctrl-C or SIGTERM); a server that stopped on an
    error raises. Both signals end it cleanly (the summary is printed, the link removed), also in a
    process that started with SIGINT ignored, as ``cmd &`` does in a script, like ``play``."""
    import signal
    import threading

    stop = threading.Event()
    t_end = None if seconds is None else time.monotonic() + seconds
    on_main = threading.current_thread() is threading.main_thread()
    old = (
        {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
        if on_main
        else {}
    )
    try:
        while (t_end is None or time.monotonic() < t_end) and not stop.wait(0.1):
            if server.error is not None:
                raise RuntimeError("the virtual bus stopped") from server.error
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _run_vbus1(args: argparse.Namespace, robot: Any, plan: Any) -> int:
    """``vbus --protocol 1``: the robot's AX/MX servos answer Protocol 1.0."""
    from robodance.backends.dynamixel.tables import load_model
    from robodance.backends.vbus.protocol1 import VBus1

    two = sorted({j.servo_model for j in robot.joints if load_model(j.servo_model).protocol != 1})
    if two:
        raise UsageError(f"--protocol 1: {', '.join(two)} speak Protocol 2.0; use a robot of AX or MX servos")
    if args.sim:
        raise UsageError("--sim (the MuJoCo twin) is only available with Protocol 2.0 servos")
    vb = VBus1(
        robot,
        baud=args.baud,
        link=args.link,
        timing=not args.no_timing,
        faults=plan,
        overwrite=args.overwrite,
    )
    with vb:
        print(f"vbus: {vb.port} (Protocol 1.0)", flush=True)
        _serve(vb.server, args.seconds)
    print(f"vbus: {len(vb.goal_writes)} goal writes")
    return 0
