"""Steering a live dance: the settings a person changes while the robot dances, and the commands
that change them (the same from the terminal panel's keys and from the local control socket).

Commands (one per line on the socket; the panel maps keys onto them):

=================  ==========================================================================
``energy up``      livelier: higher temperature and full amplitude (5 levels, 3 at the start)
``energy down``    calmer: lower temperature, smaller moves around home
``energy N``       set the level (1-5)
``mirror``         swap the dancer's left and right (toggle)
``hold``           freeze where the robot is (toggle; ``dance`` resumes)
``home``           go to the home pose and stay there (``dance`` resumes)
``dance``          dance again after ``hold`` or ``home``
``bpm N``          set the tempo (with ``--bpm`` or ``--tap``)
``tap``            one tap of the tap tempo
``finish``         end the dance: home, at rest, then the play loop's stop policy
``status``         only answer with the live figures
=================  ==========================================================================

Every command is answered with one line of JSON: ``{"ok": true, "settings": ..., "figures": ...}``
or ``{"ok": false, "error": "..."}``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from robodance.errors import UsageError

__all__ = ["ENERGY", "ControlServer", "Controls", "Settings", "parse_command", "send"]

log = logging.getLogger(__name__)

#: Energy level -> (temperature factor, amplitude around home).
ENERGY: Final[dict[int, tuple[float, float]]] = {
    1: (0.6, 0.45),
    2: (0.8, 0.7),
    3: (1.0, 1.0),
    4: (1.15, 1.0),
    5: (1.3, 1.0),
}


@dataclass(frozen=True)
class Settings:
    """What the steering has set. ``mode``: ``dance``, ``hold`` or ``home``."""

    energy: int = 3
    mirror: bool = False
    mode: str = "dance"
    finish: bool = False
    temperature: float = 1.0  # base temperature (--temperature), times the energy's factor

    @property
    def amplitude(self) -> float:
        return ENERGY[self.energy][1]

    @property
    def sampling_temperature(self) -> float:
        return self.temperature * ENERGY[self.energy][0]

    def with_temperature(self, factor: float) -> Settings:
        """The same settings with the base temperature times ``factor`` (a retry)."""
        return dataclasses.replace(self, temperature=self.temperature * factor)

    def describe(self) -> str:
        parts = [f"energy {self.energy}", self.mode]
        if self.mirror:
            parts.append("mirrored")
        if self.finish:
            parts.append("finishing")
        return ", ".join(parts)

    def to_json(self) -> dict[str, Any]:
        return {"energy": self.energy, "mirror": self.mirror, "mode": self.mode, "finish": self.finish}


def parse_command(line: str) -> tuple[str, str]:
    """``(verb, argument)`` of one command line; a bad command raises :class:`UsageError`."""
    words = line.strip().lower().split()
    if not words:
        raise UsageError("empty command")
    verb, arg = words[0], " ".join(words[1:])
    if verb == "energy":
        if arg not in ("up", "down", "+", "-") and not (arg.isdigit() and int(arg) in ENERGY):
            raise UsageError(f"energy takes up, down or 1-5, got {arg!r}")
    elif verb in ("mirror", "hold", "home", "dance", "finish", "status", "tap"):
        if arg:
            raise UsageError(f"{verb} takes no argument, got {arg!r}")
    elif verb == "bpm":
        try:
            float(arg)
        except ValueError:
            raise UsageError(f"bpm takes a number, got {arg!r}") from None
    else:
        raise UsageError(
            f"unknown command {verb!r}; valid: energy, mirror, hold, home, dance, bpm, tap, finish, status"
        )
    return verb, arg


class Controls:
    """The settings, changed from any thread; :attr:`version` grows with every change.

    Args:
        settings: The starting settings.
        on_bpm: Called with a new tempo (``bpm N``); None: ``bpm`` is refused.
        on_tap: Called for a tap (``tap``, the Space key); None: refused.
        clock: Wall time (s) for the record of when each command arrived (the bench's latency).
    """

    def __init__(self, settings: Settings | None = None, *, on_bpm: Callable[[float], None] | None = None,
                 on_tap: Callable[[], None] | None = None,
                 clock: Callable[[], float] | None = None) -> None:  # fmt: skip
        import time

        self._lock = threading.Lock()
        self._settings = settings or Settings()
        self.version = 0
        self.on_bpm = on_bpm
        self.on_tap = on_tap
        self.clock = clock or time.perf_counter
        #: (wall time, command) of every accepted command.
        self.log: list[tuple[float, str]] = []
        #: Called for ``status``: the live figures (tempo, margin, ...).
        self.figures: Callable[[], dict[str, Any]] = dict

    def settings(self) -> Settings:
        with self._lock:
            return self._settings

    def apply(self, line: str) -> Settings:
        """Carry out one command (see the module docstring); returns the new settings."""
        verb, arg = parse_command(line)
        with self._lock:
            s = self._settings
            new = s
            if verb == "energy":
                level = s.energy + (1 if arg in ("up", "+") else -1) if not arg.isdigit() else int(arg)
                new = dataclasses.replace(s, energy=min(max(level, 1), max(ENERGY)))
            elif verb == "mirror":
                new = dataclasses.replace(s, mirror=not s.mirror)
            elif verb == "hold":
                new = dataclasses.replace(s, mode="dance" if s.mode == "hold" else "hold")
            elif verb in ("home", "dance"):
                new = dataclasses.replace(s, mode=verb)
            elif verb == "finish":
                new = dataclasses.replace(s, finish=True)
            changed = new != s
            if changed:
                self._settings = new
                self.version += 1
            self.log.append((self.clock(), line.strip()))
        if verb == "bpm":
            if self.on_bpm is None:
                raise UsageError(
                    "bpm: this dance follows a song or the microphone; its tempo is not set by hand"
                )
            self.on_bpm(float(arg))
        elif verb == "tap":
            if self.on_tap is None:
                raise UsageError("tap: start the dance with --tap to set the tempo by tapping")
            self.on_tap()
        return new

    def answer(self, line: str) -> str:
        """One command line in, one JSON line out (never raises for a bad command)."""
        try:
            s = self.apply(line)
        except UsageError as e:
            return json.dumps({"ok": False, "error": str(e)})
        try:
            figures = self.figures()
        except Exception as e:  # figures are informative; a failure must not break steering
            figures = {"error": str(e)}
        return json.dumps({"ok": True, "settings": s.to_json(), "figures": figures})


class ControlServer:
    """The controls on a local Unix socket: one command per line, one JSON line back per command.

    Only this user can connect (the socket file is made mode 0600). :meth:`close` stops it and
    removes the file.
    """

    def __init__(self, controls: Controls, path: Path) -> None:
        from robodance.io import check_output_path

        self.controls = controls
        self.path = Path(path)
        if self.path.exists() and not self.path.is_socket():
            raise UsageError(f"--control {self.path}: exists and is not a socket; choose another path")
        check_output_path(self.path.parent, allow_dir=True)
        if self.path.exists():
            self.path.unlink()  # a stale socket of an earlier run
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old = os.umask(0o177)
        try:
            self._sock.bind(str(self.path))
        finally:
            os.umask(old)
        self._sock.listen(4)
        self._sock.settimeout(0.2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="live-control", daemon=True)
        self._thread.start()
        log.info("steering on %s (one command a line: energy up, mirror, hold, home, ...)", self.path)

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rw", encoding="utf-8", newline="\n") as f:
            conn.settimeout(None)
            for line in f:
                if self._stop.is_set():
                    return
                if not line.strip():
                    continue
                f.write(self.controls.answer(line) + "\n")
                f.flush()

    def close(self) -> None:
        self._stop.set()
        self._sock.close()
        self._thread.join(timeout=2.0)
        if self.path.exists():
            self.path.unlink()


def send(path: Path, *commands: str, timeout: float = 5.0) -> list[dict[str, Any]]:
    """Send commands to a live dance's control socket; their answers (for scripts and tests)."""
    out: list[dict[str, Any]] = []
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        s.connect(str(path))
        with s.makefile("rw", encoding="utf-8", newline="\n") as f:
            for c in commands:
                f.write(c.strip() + "\n")
                f.flush()
                out.append(json.loads(f.readline()))
    return out
