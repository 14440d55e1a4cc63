"""The studio's web application (Starlette): the page, and a JSON API guarded by a per-run token.

Every ``/api/`` request must carry the run's token (header ``X-Studio-Token``, or ``?token=`` in
the URL): without it the answer is 403 and nothing is read or done. The page itself is served at
``/?token=...`` (the address the studio prints); its assets are public build files. Requests
whose ``Host`` is not the address the studio serves on are refused (a web page elsewhere cannot
reach the studio by pointing a domain name at 127.0.0.1). Paths from the page go through
:class:`~robodance.studio.files.Folder`: nothing outside the folder the studio was started in is
read or written.

Errors: a user's mistake (:class:`~robodance.errors.RobodanceError`) is ``{"error": one line}``
with 400 (403 for a refused path, 409 for an infeasible export that was not confirmed).
"""

from __future__ import annotations

import hmac
import logging
import secrets
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, Final

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Receive, Scope, Send

from robodance.errors import InfeasibleError, RobodanceError, UsageError
from robodance.studio.files import PathRefused
from robodance.studio.state import Studio

__all__ = ["STATIC", "TOKEN_HEADER", "create_app", "new_token"]

log = logging.getLogger(__name__)

#: The built front end (``make web`` writes it; the wheel ships it).
STATIC: Final[Path] = Path(__file__).resolve().parent / "static"
TOKEN_HEADER: Final[str] = "X-Studio-Token"


def new_token() -> str:
    """A random token for one run of the studio (32 bytes, URL-safe)."""
    return secrets.token_urlsafe(32)


def _error(e: Exception) -> JSONResponse:
    status = 403 if isinstance(e, PathRefused) else 409 if isinstance(e, InfeasibleError) else 400
    return JSONResponse({"error": str(e)}, status_code=status)


Handler = Callable[[Request], Awaitable[Response]]


def create_app(studio: Studio, token: str, *, allowed_hosts: set[str] | None = None,
               static: Path = STATIC) -> ASGIApp:  # fmt: skip
    """The application for ``studio``.

    Args:
        studio: The studio's state.
        token: The run's token.
        allowed_hosts: ``Host`` header values accepted (e.g. ``{"127.0.0.1:8765"}``); None: any.
        static: The built front end.
    """

    def authorised(request: Request) -> bool:
        given = request.headers.get(TOKEN_HEADER) or request.query_params.get("token") or ""
        return hmac.compare_digest(given.encode(), token.encode())

    def api(fn: Callable[[Request, Any], Any], *, body: bool = False) -> Handler:
        async def endpoint(request: Request) -> Response:
            if not authorised(request):
                return JSONResponse({"error": "missing or wrong studio token"}, status_code=403)
            args: Any = {}
            if body:
                try:
                    args = await request.json()
                except ValueError:
                    return JSONResponse({"error": "the request body is not JSON"}, status_code=400)
                if not isinstance(args, dict):
                    return JSONResponse({"error": "the request body must be a JSON object"}, status_code=400)
            from starlette.concurrency import run_in_threadpool

            try:
                out = await run_in_threadpool(fn, request, args)
            except RobodanceError as e:
                return _error(e)
            return out if isinstance(out, Response) else JSONResponse(out)

        return endpoint

    def state(_: Request, __: Any) -> Any:
        return studio.state()

    def robot(_: Request, __: Any) -> Any:
        return studio.renderer.scene.description()

    def open_(_: Request, a: Any) -> Any:
        return studio.open(a.get("path"))

    def edit(_: Request, a: Any) -> Any:
        args = a.get("args", {})
        if not isinstance(args, dict):
            raise UsageError("edit: args must be a JSON object")
        return studio.edit(str(a.get("op", "")), args)

    def undo(_: Request, __: Any) -> Any:
        return studio.undo()

    def redo(_: Request, __: Any) -> Any:
        return studio.redo()

    def render(_: Request, __: Any) -> Any:
        return studio.render().meta()

    def array(request: Request, _: Any) -> Response:
        data = studio.array(request.path_params["key"], request.path_params["name"])
        return Response(data, media_type="application/octet-stream", headers={"Cache-Control": "no-store"})

    def song(_: Request, __: Any) -> Any:
        return studio.song()

    def song_audio(_: Request, __: Any) -> Response:
        path = studio.song_path()
        return FileResponse(path, headers={"Cache-Control": "no-store"})

    def save(_: Request, a: Any) -> Any:
        return studio.save(a.get("path"))

    def export(_: Request, a: Any) -> Any:
        return studio.export(a.get("path"), force=bool(a.get("force", False)))

    async def index(request: Request) -> Response:
        if not authorised(request):
            return Response("robodance studio: open the address the studio printed (it carries the token)\n",
                            status_code=403, media_type="text/plain")  # fmt: skip
        page = static / "index.html"
        if not page.is_file():
            return Response("robodance studio: the front end is not built (run `make web`)\n", status_code=500,
                            media_type="text/plain")  # fmt: skip
        return FileResponse(page, headers={"Cache-Control": "no-store"})

    routes: list[Route | Mount] = [
        Route("/", index),
        Route("/api/state", api(state)),
        Route("/api/robot", api(robot)),
        Route("/api/open", api(open_, body=True), methods=["POST"]),
        Route("/api/edit", api(edit, body=True), methods=["POST"]),
        Route("/api/undo", api(undo, body=True), methods=["POST"]),
        Route("/api/redo", api(redo, body=True), methods=["POST"]),
        Route("/api/render", api(render)),
        Route("/api/render/{key}/{name}.bin", api(array)),
        Route("/api/song", api(song)),
        Route("/api/song/audio", api(song_audio)),
        Route("/api/save", api(save, body=True), methods=["POST"]),
        Route("/api/export", api(export, body=True), methods=["POST"]),
    ]
    if (static / "assets").is_dir():
        routes.append(Mount("/assets", app=StaticFiles(directory=static / "assets"), name="assets"))
    app = Starlette(routes=routes)
    if allowed_hosts is None:
        return app
    return _HostCheck(app, frozenset(allowed_hosts))


class _HostCheck:
    """ASGI middleware: HTTP requests whose ``Host`` header is not one of ``hosts`` get 403."""

    def __init__(self, app: ASGIApp, hosts: frozenset[str]) -> None:
        self.app = app
        self.hosts = hosts

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            host = dict(scope.get("headers", [])).get(b"host", b"").decode("latin-1")
            if host not in self.hosts:
                response = JSONResponse({"error": f"unexpected Host header {host!r}"}, status_code=403)
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)
