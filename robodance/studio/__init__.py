"""``robodance studio``: see, compose and edit a dance in the browser.

A local web server (Starlette + uvicorn, :mod:`robodance.studio.server`) on 127.0.0.1 serves a
page (TypeScript + three.js, built into ``static/`` and shipped in the wheel) and a JSON API
guarded by a per-run token (:mod:`robodance.studio.app`). The API calls the CLI's own library:
scores are edited through :mod:`robodance.compose` (:mod:`robodance.studio.document`), rendered
by compose, retarget and the feasibility checker, and the robot is posed by MuJoCo on the server
(:mod:`robodance.studio.scene`), so the page only draws. Files are read and written only inside
the folder the studio was started in (:mod:`robodance.studio.files`). See docs/studio.md.
"""

from __future__ import annotations

from robodance.studio.server import DEFAULT_HOST, StudioOptions, StudioServer

__all__ = ["DEFAULT_HOST", "StudioOptions", "StudioServer"]
