"""What every command module builds its parser from: subcommands that carry the common flags, and
the options several commands share. Numeric option types live in :mod:`robodance.limits` (one
place for the CLI, the library and the studio)."""

from __future__ import annotations

import argparse
import inspect
from typing import Any, TypeAlias

__all__ = ["Commands", "Subparsers", "add_port_options"]

Subparsers: TypeAlias = "argparse._SubParsersAction[Any]"  # of any ArgumentParser subclass


class Commands:
    """The subcommands of one parser; each gets the common flags (``-q``, ``-v``, ``--debug``)."""

    def __init__(self, sub: Subparsers, common: argparse.ArgumentParser) -> None:
        self.sub = sub
        self.common = common

    def command(
        self, name: str, help: str, description: str | None = None, **kw: Any
    ) -> argparse.ArgumentParser:
        """Add subcommand ``name``. A description or epilog with line breaks of its own (a
        docstring) is shown as written, dedented; one paragraph is wrapped to the terminal."""
        if description:
            description = inspect.cleandoc(description)
        if any("\n" in (t or "") for t in (description, kw.get("epilog"))):
            kw["formatter_class"] = argparse.RawDescriptionHelpFormatter
        parser: argparse.ArgumentParser = self.sub.add_parser(
            name, parents=[self.common], help=help, description=description, **kw
        )
        return parser

    def nested(
        self, parser: argparse.ArgumentParser, dest: str, metavar: str, *, required: bool = False
    ) -> Commands:
        """The subcommands of ``parser`` (``robodance poses import``, ...), of the same parser class."""
        sub = parser.add_subparsers(dest=dest, metavar=metavar, parser_class=type(parser))
        sub.required = required
        return Commands(sub, self.common)


def add_port_options(p: argparse.ArgumentParser) -> None:
    """``--port``, ``--robot`` (both required) and ``--baud`` of a command that talks to servos."""
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument("--robot", required=True, help="robot name or config path")
    p.add_argument("--baud", type=int, help="baud rate (default: the robot config's)")
