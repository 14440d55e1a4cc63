"""The one error type for everything a user can get wrong.

Anything a user can cause (a bad file, a bad flag, a missing port, an infeasible dance) raises a
:class:`RobodanceError` subclass whose message names the thing and what would be valid. The CLI
prints ``robodance: error: <message>`` on one line and exits with status 2. Any other exception is
a bug and keeps its traceback.

This module imports nothing else from robodance.
"""

from __future__ import annotations

__all__ = [
    "BusError",
    "ChoreographyError",
    "ConfigError",
    "FormatError",
    "InfeasibleError",
    "ModelError",
    "OutputError",
    "PlayFailed",
    "PortLost",
    "RobodanceError",
    "UsageError",
]


class RobodanceError(Exception):
    """Base of every error a user can cause. The message is one line, shown as is."""

    exit_code: int = 2

    def __init__(self, message: str) -> None:
        # Keep the promise of one line even when a wrapped third-party message has newlines.
        super().__init__(" ".join(str(message).split()))


class UsageError(RobodanceError):
    """A bad flag or an impossible combination of options."""


class FormatError(RobodanceError):
    """An input file that cannot be read as the format it claims to be."""


class OutputError(RobodanceError):
    """An output path that cannot be written (unwritable, a folder, equal to an input)."""


class ConfigError(RobodanceError):
    """A robot config (TOML) or MJCF model that is invalid."""


class ChoreographyError(FormatError):
    """A choreography file (``*.chor.json``) that breaks its contract."""


class ModelError(RobodanceError):
    """A generator model or training run that cannot be used (corrupt, foreign, wrong skeleton)."""


class InfeasibleError(RobodanceError):
    """A dance that the robot cannot perform within its limits."""


class BusError(RobodanceError):
    """A servo bus problem: port missing or busy, servo silent, wrong model, hardware error."""


class PlayFailed(RobodanceError):
    """A dance that ran but failed in simulation: the robot leaned past its limit, fell, or
    touched the floor with something other than its feet or stand. Exit status 1: the input was
    valid, the performance was not."""

    exit_code: int = 1


class PortLost(BusError):
    """The serial port itself went away (USB adapter unplugged or without power): no servo on it
    can be reached any more, so code that stops servos one by one gives up on all of them."""
