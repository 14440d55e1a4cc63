"""The ``robodance`` command line.

Each command group lives in its own module with a ``register(cmds)`` function (``cmds`` a
:class:`~robodance.cli.parsing.Commands`: subcommands that carry the common flags); heavy
libraries are imported inside the command functions, so ``robodance play --port`` runs without
torch or mujoco installed. Errors a user can cause are :class:`~robodance.errors.RobodanceError`:
they print ``robodance: error: <one line>`` and exit 2 (``--debug`` adds the traceback). Library
code logs; only this package prints.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

from robodance import __version__, progress
from robodance.errors import RobodanceError, UsageError

__all__ = ["main"]

log = logging.getLogger("robodance")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose mistakes are one-line :class:`UsageError`, not usage dumps."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def _common_parser() -> argparse.ArgumentParser:
    # SUPPRESS defaults let the flags go before or after the subcommand without one clobbering
    # the other.
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("output")
    g.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="only warnings and errors, no progress bars",
    )
    g.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help="debug logging")
    g.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show a traceback on errors")  # fmt: skip
    return common


def build_parser() -> Parser:
    """The full parser with every subcommand."""
    from robodance.cli import (
        check,
        compose,
        corpus,
        demo,
        gen,
        hardware,
        live,
        music,
        play,
        poses,
        robot,
        studio,
    )
    from robodance.cli.parsing import Commands

    common = _common_parser()
    parser = Parser(
        prog="robodance",
        description="Generate dance, retarget it to a servo robot, check it, and play it "
        "in MuJoCo or on Dynamixel servos.",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"robodance {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for module in (poses, corpus, gen, robot, check, play, live, hardware, music, compose, demo, studio):
        module.register(Commands(sub, common))
    _plain_help(parser)
    return parser


class _StderrHandler(logging.Handler):
    """Writes to whatever ``sys.stderr`` is at emit time (tests and wrappers swap it)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
        except Exception:
            self.handleError(record)


def _plain_help(parser: argparse.ArgumentParser) -> None:
    """Help texts come from docstrings: drop their reST literal markers (````x```` -> ``x``)."""
    if parser.description:
        parser.description = parser.description.replace("``", "")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _plain_help(child)


def _configure_logging(verbose: bool, quiet: bool) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    handler = _StderrHandler()
    handler.setFormatter(
        logging.Formatter("robodance: %(message)s" if not verbose else "robodance: %(name)s: %(message)s")
    )
    root = logging.getLogger("robodance")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False
    progress.set_enabled(False if quiet else None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 a negative answer such as violations,
    2 a user error, 130 interrupted)."""
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        debug = bool(getattr(args, "debug", False))
        _configure_logging(bool(getattr(args, "verbose", False)), bool(getattr(args, "quiet", False)))
        status = args.func(args)
        return int(status or 0)
    except RobodanceError as e:
        if debug:
            traceback.print_exc()
        print(f"robodance: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("robodance: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into `head` and friends: not an error of ours.
        return 0
