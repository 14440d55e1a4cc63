"""Third-party robots the robot-side tests run on, beside the built-in ones.

Each folder holds a robot from a public, permissively licensed model collection (MuJoCo
Menagerie), as published (``upstream/``, meshes not included), its "lite" variant made by
``tools/menagerie_lite.py`` (meshes replaced by primitives, everything else unchanged), the
collection's LICENSE, a README saying what changed, and a robodance config (TOML only: no MJCF
edits). Nothing in robodance knows these robots: tests pick joints by their properties.
"""

from __future__ import annotations

from pathlib import Path

from robodance.robot.config import list_builtin_robots

HERE = Path(__file__).resolve().parent

#: folder -> (upstream MJCF file name, config file name, kind)
THIRD_PARTY: dict[str, tuple[str, str, str]] = {
    "booster_t1": ("t1.xml", "t1.toml", "humanoid"),
    "unitree_g1": ("g1.xml", "g1.toml", "humanoid"),
    "trossen_wx250s": ("wx250s.xml", "wx250s.toml", "arm"),
    "trs_so_arm100": ("so_arm100.xml", "so_arm100.toml", "arm"),
}

#: Config paths of the third-party robots, humanoids first.
THIRD_PARTY_CONFIGS: list[str] = [str(HERE / f / cfg) for f, (_, cfg, _) in THIRD_PARTY.items()]
HUMANOIDS: list[str] = [
    str(HERE / f / cfg) for f, (_, cfg, kind) in THIRD_PARTY.items() if kind == "humanoid"
]
ARMS: list[str] = [str(HERE / f / cfg) for f, (_, cfg, kind) in THIRD_PARTY.items() if kind == "arm"]

#: Every robot the robot-side tests run on: built-ins by name, third-party robots by path.
ALL_ROBOTS: list[str] = [*list_builtin_robots(), *THIRD_PARTY_CONFIGS]
#: Robots with two arms (built-ins and third-party humanoids).
TWO_ARMED: list[str] = [*list_builtin_robots(), *HUMANOIDS]


def robot_id(name: str) -> str:
    """Test id of a robot argument: the name, or the config's folder."""
    p = Path(name)
    return p.parent.name if p.suffix == ".toml" else name
