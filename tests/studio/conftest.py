"""The studio's tests: a copy of examples/ as the studio's folder, a real server on 127.0.0.1 in a
thread, and a small HTTP client (the standard library's; the API is plain JSON)."""

from __future__ import annotations

import http.client
import json
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from robodance.studio.server import StudioOptions, StudioServer
from tests.conftest import REPO

EXAMPLES = REPO / "examples"


def copy_examples(dest: Path) -> Path:
    """The example scores, their clip and song, in ``dest``/project (the studio's folder)."""
    project = dest / "project"
    (project / "clips").mkdir(parents=True)
    for f in EXAMPLES.glob("*.score.toml"):
        shutil.copy(f, project / f.name)
    shutil.copy(EXAMPLES / "drums.ogg", project / "drums.ogg")
    shutil.copy(EXAMPLES / "clips" / "visharu_take.npz", project / "clips" / "visharu_take.npz")
    return project


@dataclass
class Client:
    """Requests to a running studio (with its token unless told otherwise)."""

    server: StudioServer

    def request(self, method: str, path: str, body: Any = None, *, token: str | None = "",
                headers: dict[str, str] | None = None) -> tuple[int, Any]:  # fmt: skip
        host, port = self.server.address
        conn = http.client.HTTPConnection(host, port, timeout=120)
        h = {"Content-Type": "application/json", **(headers or {})}
        if token is not None:
            h["X-Studio-Token"] = token or self.server.token
        try:
            conn.request(method, path, body=None if body is None else json.dumps(body), headers=h)
            res = conn.getresponse()
            data = res.read()
        finally:
            conn.close()
        kind = res.getheader("Content-Type", "")
        return res.status, json.loads(data) if "json" in kind else data

    def get(self, path: str, **kw: Any) -> tuple[int, Any]:
        return self.request("GET", path, **kw)

    def post(self, path: str, body: Any = None, **kw: Any) -> tuple[int, Any]:
        return self.request("POST", path, {} if body is None else body, **kw)


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return copy_examples(tmp_path_factory.mktemp("studio"))


@pytest.fixture(scope="module")
def server(project: Path) -> Iterator[StudioServer]:
    s = StudioServer(StudioOptions(file=project / "piece.score.toml"))
    s.start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def client(server: StudioServer) -> Client:
    return Client(server)
