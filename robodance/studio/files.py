"""The one folder the studio may read and write: every path the page names is resolved here.

The studio is started in (or on a file in) a project folder. A path from the page is relative to
that folder; it is refused when it is absolute, climbs out with ``..``, or reaches outside through
a symbolic link (the resolved path must lie inside the resolved folder). Hidden files and folders
(``.git``, ``.venv``) are neither listed nor opened.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Final

from robodance.errors import UsageError

__all__ = ["KINDS", "Folder", "PathRefused", "kind_of"]

#: What the studio opens, by file name ending.
KINDS: Final[dict[str, str]] = {
    ".score.toml": "score",
    ".chor.json": "choreography",
    ".npz": "poses",
    ".wav": "song",
    ".ogg": "song",
    ".mp3": "song",
    ".flac": "song",
}
#: Folders never listed (tool caches, environments).
_SKIP: Final[frozenset[str]] = frozenset({"node_modules", "__pycache__"})
#: At most this many files are listed (a studio started in a huge folder stays responsive).
_MAX_LIST: Final[int] = 2000


class PathRefused(UsageError):
    """A path outside the studio's folder (or otherwise not allowed)."""


def kind_of(name: str) -> str | None:
    """``score``, ``choreography``, ``poses``, ``song``, or None for a file the studio does not open."""
    low = name.lower()
    for end, kind in KINDS.items():
        if low.endswith(end):
            return kind
    return None


@dataclass(frozen=True)
class Folder:
    """The folder the studio was started in."""

    root: Path

    @classmethod
    def at(cls, path: Path) -> Folder:
        root = Path(path).resolve()
        if not root.is_dir():
            raise UsageError(f"{path}: not a folder")
        return cls(root)

    def resolve(self, rel: str, *, must_exist: bool = True) -> Path:
        """The absolute path of ``rel`` (a ``/``-separated path relative to the folder).

        Raises:
            PathRefused: empty, absolute, with ``..``, hidden, or (after following links) outside
                the folder; or missing when ``must_exist``.
        """
        if not isinstance(rel, str) or not rel.strip() or "\x00" in rel:
            raise PathRefused("give a file path relative to the studio's folder")
        text = rel.strip().replace("\\", "/")
        pure = PurePosixPath(text)
        if pure.is_absolute() or (len(text) > 1 and text[1] == ":"):
            raise PathRefused(f"{rel}: absolute paths are refused; give a path inside {self.root}")
        if any(part == ".." for part in pure.parts):
            raise PathRefused(f"{rel}: '..' is refused; the studio only reaches files inside {self.root}")
        if any(part.startswith(".") for part in pure.parts if part != "."):
            raise PathRefused(f"{rel}: hidden files and folders are not opened")
        full = (self.root / Path(*pure.parts)).resolve()
        if full != self.root and self.root not in full.parents:
            raise PathRefused(f"{rel}: leads outside {self.root} (through a link); refused")
        if must_exist and not full.is_file():
            raise PathRefused(f"{rel}: no such file in {self.root}")
        if not must_exist and not full.parent.is_dir():
            raise PathRefused(f"{rel}: folder {full.parent.relative_to(self.root)} does not exist")
        return full

    def relative(self, path: Path) -> str:
        """``path`` (inside the folder) as the page names it."""
        return Path(path).resolve().relative_to(self.root).as_posix()

    def files(self) -> Iterator[tuple[str, str]]:
        """(relative path, kind) of every file the studio opens, sorted, links out of the folder
        left out."""
        found: list[tuple[str, str]] = []
        for dirpath, dirnames, filenames in os.walk(self.root):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in _SKIP)
            for f in filenames:
                kind = kind_of(f)
                if kind is None or f.startswith("."):
                    continue
                p = Path(dirpath) / f
                full = p.resolve()
                if self.root not in full.parents:
                    continue
                found.append((p.relative_to(self.root).as_posix(), kind))
                if len(found) >= _MAX_LIST:
                    break
            if len(found) >= _MAX_LIST:
                break
        yield from sorted(found)
