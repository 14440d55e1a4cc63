"""Serving the studio: one process, on 127.0.0.1 unless told otherwise, at an address with the token.

:class:`StudioServer` binds the socket first (port 0: a free one), so the address is known before
the first request and tests can run a real server in a thread. Any host but a loopback one is
served only when asked for (``--host``) and logged as a warning: whoever has the token can then
read and write the folder's scores.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import socket
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from robodance.errors import UsageError
from robodance.studio.files import Folder, kind_of

__all__ = ["DEFAULT_HOST", "StudioOptions", "StudioServer", "has_display", "is_loopback"]

log = logging.getLogger(__name__)

DEFAULT_HOST: Final[str] = "127.0.0.1"


@dataclass(frozen=True)
class StudioOptions:
    """How to start the studio.

    Attributes:
        file: A score, choreography or pose file to open (its folder becomes the studio's
            folder), a folder, or None (the current folder).
        robot: Robot name or config path (None: a choreography's own robot, else robodancer).
        music: A song the score's sections follow instead of its own.
        host: Interface to serve on (127.0.0.1 unless given).
        port: TCP port (0: any free port).
        token: The API token (None: a new random one).
    """

    file: Path | None = None
    robot: str | None = None
    music: Path | None = None
    host: str = DEFAULT_HOST
    port: int = 0
    token: str | None = None


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def has_display() -> bool:
    """Whether a browser window could appear (a desktop session)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _robot_of(path: Path) -> str | None:
    """A choreography's own robot (so that `robodance studio x.chor.json` needs no --robot)."""
    from robodance.robot.choreo import load_choreography

    return load_choreography(path).robot


class StudioServer:
    """The studio, served by uvicorn on its own socket (:meth:`run` blocks; :meth:`start` runs
    it in a thread and returns once it answers)."""

    def __init__(self, options: StudioOptions) -> None:
        import uvicorn

        from robodance.studio.app import create_app, new_token
        from robodance.studio.state import Studio

        if not 0 <= options.port <= 65535:
            raise UsageError(f"--port must be from 0 to 65535, got {options.port}")
        target = Path(options.file) if options.file is not None else Path.cwd()
        if not target.exists():
            raise UsageError(f"{target}: no such file or folder")
        is_file = target.is_file()
        if is_file and kind_of(target.name) not in ("score", "choreography", "poses"):
            raise UsageError(f"{target}: the studio opens scores (.score.toml), choreographies (.chor.json) "
                             "and pose files (.npz)")  # fmt: skip
        if options.music is not None and not Path(options.music).is_file():
            raise UsageError(f"{options.music}: no such song")
        folder = Folder.at(target.parent if is_file else target)
        robot = options.robot
        if robot is None and is_file and kind_of(target.name) == "choreography":
            robot = _robot_of(target)
        music = Path(options.music).resolve() if options.music is not None else None
        self.studio = Studio(folder, robot, music)
        if is_file:
            self.studio.open(folder.relative(target))
        self.token = options.token or new_token()
        self.host = options.host
        if not is_loopback(self.host):
            log.warning("serving on %s, not only this computer: anyone who can reach it and has the token "
                        "can read and write the scores in %s", self.host, folder.root)  # fmt: skip
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self.socket = socket.socket(family, socket.SOCK_STREAM)
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.socket.bind((self.host, options.port))
        except OSError as e:
            self.socket.close()
            raise UsageError(f"cannot serve on {self.host}:{options.port}: {e.strerror}") from None
        self.port = int(self.socket.getsockname()[1])
        hostport = f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"
        allowed = None
        if is_loopback(self.host):
            allowed = {hostport, f"localhost:{self.port}", f"127.0.0.1:{self.port}", f"[::1]:{self.port}"}
        self.app = create_app(self.studio, self.token, allowed_hosts=allowed)
        config = uvicorn.Config(self.app, log_level="warning", access_log=False, lifespan="off")
        self.server = uvicorn.Server(config)
        self.url = f"http://{hostport}/?token={self.token}"
        self._thread: threading.Thread | None = None

    @property
    def address(self) -> tuple[str, int]:
        """The bound socket's (host, port)."""
        name = self.socket.getsockname()
        return str(name[0]), int(name[1])

    def run(self) -> None:
        """Serve until interrupted (Ctrl-C) or :meth:`stop`."""
        self.socket.listen(64)
        try:
            self.server.run(sockets=[self.socket])
        finally:
            self.socket.close()

    def start(self, timeout: float = 30.0) -> str:
        """Serve in a background thread; returns the address once the server is up."""
        import time

        self._thread = threading.Thread(target=self.run, name="robodance-studio", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self.server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise UsageError("the studio's server did not start")
            time.sleep(0.02)
        return self.url

    def stop(self) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10.0)
