"""``robodance live``: the robot improvises, every move retargeted and checked ahead of it.

The shipped generator streams a dance for as long as it runs (``--seconds``, or until Ctrl-C);
each frame is retargeted causally, tracked within the servos' limits and checked (limits, speed,
acceleration, torque, clearance) in a look-ahead window before the play loop gets it. The play
loop is the one of ``robodance play``: ramp, clamp, rate limit, stop policy, watchdog, telemetry.
Steer it through ``--control SOCKET`` (one command a line: ``energy up``, ``mirror``, ``hold``,
``home``, ``dance``, ``bpm N``, ``tap``, ``finish``, ``status``). ``docs/live.md`` has the details.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from robodance.cli.parsing import Commands
from robodance.errors import UsageError
from robodance.limits import DANCE_SECONDS

log = logging.getLogger(__name__)


def register(commands: Commands) -> None:
    p = commands.command(
        "live", "improvise a dance live in simulation (--sim) or on servos (--port), checked ahead", __doc__
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--sim", action="store_true", help="dance in the MuJoCo simulation")
    where.add_argument("--port", help="serial port of the servo bus, e.g. /dev/ttyUSB0")
    p.add_argument("--robot", default="robodancer", help="robot name or config path (default robodancer)")
    p.add_argument("--model", type=Path, help="generator model (.onnx; default: the shipped one)")
    p.add_argument("--seconds", type=float, help="dance this long, then home (default: until Ctrl-C)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generator (default 0)")
    p.add_argument("--record", type=Path, help="write what was danced as a choreography (.chor.json) + poses")
    p.add_argument("--telemetry", type=Path, help="per-tick telemetry with the live series (.npz or .csv)")
    p.add_argument("--plot", type=Path, help="(--port) PNG of commanded versus measured angles")
    p.add_argument("--control", type=Path, help="Unix socket for steering commands (see above)")
    p.add_argument("--energy", type=int, default=3, help="starting energy, 1 (calm) to 5 (lively); default 3")
    p.add_argument("--temperature", type=float, default=1.0, help="base sampling temperature (default 1.0)")
    p.add_argument("--mirror", action="store_true", help="start mirrored (left and right swapped)")
    p.add_argument("--baud", type=int, help="(--port) baud rate (default: the robot config's)")
    mus = p.add_argument_group("music (one of)")
    beat = mus.add_mutually_exclusive_group()
    beat.add_argument("--music", type=Path, help="a song whose beats and thala drive the dance")
    beat.add_argument("--tap", action="store_true", help="set the tempo by tapping (`tap` on --control)")
    beat.add_argument("--mic", nargs="?", const="", metavar="FILE",
                      help="follow the beats heard on the sound card (or in FILE, played as if heard)")  # fmt: skip
    mus.add_argument(
        "--bpm", type=float, help="a steady tempo (with --music: the song's, if detection is wrong)"
    )
    mus.add_argument("--thala", default="adi", help="the song's thala (default adi)")
    mus.add_argument("--no-warp", action="store_true",
                     help="follow the beat by the model's conditioning only (no bar-by-bar time warp)")  # fmt: skip
    p.set_defaults(func=run)


@contextlib.contextmanager
def _panel(controls: Any) -> Iterator[None]:
    """The key panel when stdin is a terminal (cbreak mode, restored on the way out)."""
    if not sys.stdin.isatty():
        yield
        return
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    termios.tcflush(fd, termios.TCIFLUSH)  # keys typed before the dance are not commands
    print(PANEL_HELP, file=sys.stderr)
    panel = KeyPanel(fd, controls, sys.stderr)
    try:
        yield
    finally:
        panel.close()
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        print(file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from robodance.live.session import LiveOptions, run_live
    from robodance.play import exit_status, session_signals
    from robodance.robot.config import load_robot

    if args.seconds is not None:
        if not args.seconds > 0:
            raise UsageError(f"--seconds must be > 0, got {args.seconds}")
        DANCE_SECONDS.check(args.seconds, "--seconds")
    if args.sim and (args.baud is not None or args.plot is not None):
        raise UsageError("--baud and --plot: only with --port; leave them out")
    if not args.temperature > 0:
        raise UsageError(f"--temperature must be > 0, got {args.temperature}")
    if args.record is not None and not args.record.name.endswith(".json"):
        raise UsageError(f"--record {args.record}: a choreography is written as .chor.json")
    if args.telemetry is not None and args.telemetry.suffix not in (".npz", ".csv"):
        raise UsageError(f"--telemetry {args.telemetry}: telemetry is written as .npz or .csv")
    if args.sim:
        from robodance.backends.render import configure_gl

        configure_gl()
    robot = load_robot(args.robot)
    opt = LiveOptions(port=args.port, seconds=args.seconds, seed=args.seed, model=args.model, bpm=args.bpm,
                      music=args.music, thala=args.thala, tap=args.tap, mic=args.mic, record=args.record,
                      telemetry=args.telemetry, plot=args.plot, control=args.control,
                      temperature=args.temperature, energy=args.energy, mirror=args.mirror, baud=args.baud, warp=not args.no_warp)  # fmt: skip
    if args.seconds is None:
        log.warning("dancing until Ctrl-C (the robot then stops by its stop policy)")
    from robodance.live.control import Controls

    controls = Controls()
    with session_signals(), _panel(controls):
        res = run_live(robot, opt, controls=controls)
    rep, st = res.report, res.stats
    where = f"on {robot.name} at {args.port}" if args.port else f"on {robot.name} in simulation"
    print(f"danced {rep.dance_time:.1f} s live {where} ({rep.stop_reason}); {st.chunks} windows checked, "
          f"{st.rejected} resampled, {st.recoveries} recoveries, {st.slowed_ticks} ticks slowed "
          f"({st.timing_checks} slowed timings checked), {st.unchecked_samples + st.unchecked_timing} unchecked; look-ahead margin min {st.min_margin:.2f} s; "
          f"tracking RMS {np.degrees(float(rep.tracking_rms.max(initial=0.0))):.1f}° (worst joint)")  # fmt: skip
    for path in res.recorded:
        print(f"wrote {path}")
    if args.telemetry is not None and args.port is None:
        print(f"wrote {args.telemetry}")
    return exit_status(rep)


#: Panel keys -> steering commands.
KEYS = {"+": "energy up", "=": "energy up", "-": "energy down", "m": "mirror", "h": "hold", "0": "home",
        "d": "dance", " ": "tap", "q": "finish"}  # fmt: skip
PANEL_HELP = "keys: + / - energy, m mirror, h hold, 0 home, d dance, Space tap, q finish"


class KeyPanel:
    """The terminal control panel: single keys from ``fd`` become steering commands, and a line of
    live figures is redrawn on ``out`` twice a second. Runs in a thread; :meth:`close` ends it."""

    def __init__(self, fd: int, controls: Any, out: Any, *, period: float = 0.5) -> None:
        import threading

        self.fd, self.controls, self.out, self.period = fd, controls, out, period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-panel", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import os
        import select
        import time

        next_draw = 0.0
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.05)
            if ready:
                data = os.read(self.fd, 64)
                if not data:
                    return
                for ch in data.decode("utf-8", "replace"):
                    cmd = KEYS.get(ch)
                    if cmd is not None:
                        self.controls.answer(cmd)
            now = time.monotonic()
            if now >= next_draw:
                next_draw = now + self.period
                self._draw()

    def _draw(self) -> None:
        try:
            f = self.controls.figures()
            s = self.controls.settings()
        except Exception:  # figures before the dance starts
            return
        line = (f"\r{s.describe()} | tempo {f.get('tempo', 0):.1f} BPM, beat {f.get('beat_phase', 0):.2f} | "
                f"look-ahead {f.get('margin', 0):.2f} s | worst load {100 * f.get('worst_load', 0):.0f} % | "
                f"rate {f.get('rate', 1):.2f}   ")  # fmt: skip
        self.out.write(line)
        self.out.flush()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
