"""``robodance studio``: see, compose and edit a dance in the browser.

Serves a local page on 127.0.0.1 (only this computer) with the robot in 3-D, the dancer's stick
figure, the timeline of the score's sections on the song's beat and thala grid, and the editing
tools (reorder, trim, duplicate, laya/side/cycles, mirror, improvisation, undo/redo, save,
export). The address it prints carries a random token that guards the studio's API; files are
read and written only inside the folder of FILE (or the current folder). A browser opens where
there is a display; elsewhere open the printed address yourself. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robodance.cli.parsing import Commands


def register(commands: Commands) -> None:
    p = commands.command(
        "studio",
        help="edit and watch a dance in the browser: 3-D robot, stick figure, timeline (local web studio)",
        description=__doc__,
    )
    p.add_argument(
        "file", type=Path, nargs="?", help="score (.score.toml), choreography (.chor.json) or poses (.npz)"
    )
    p.add_argument("--robot", help="robot name or config path (default: the choreography's, else robodancer)")
    p.add_argument("--music", type=Path, help="a song (WAV/MP3/OGG) for the score's sections to follow")
    p.add_argument("--port", type=int, default=0, help="TCP port (default: any free port)")
    p.add_argument(
        "--host",
        default=None,
        help="serve on this interface instead of 127.0.0.1 (e.g. 0.0.0.0: other computers can reach it)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser, only print the address")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import webbrowser

    from robodance.studio.server import DEFAULT_HOST, StudioOptions, StudioServer, has_display

    # A host other than 127.0.0.1 is logged as a warning by the server (what it exposes, to whom).
    server = StudioServer(
        StudioOptions(args.file, args.robot, args.music, args.host or DEFAULT_HOST, args.port)
    )
    print(f"robodance studio: {server.studio.folder.root}")
    print(f"  open {server.url}", flush=True)
    if not args.no_browser and has_display():
        webbrowser.open(server.url)
    print("  Ctrl-C stops it", flush=True)
    server.run()
    return 0
