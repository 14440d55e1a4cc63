"""Load pose sequences from whatever a user points at.

:func:`load_sequences` accepts a pose file (``.npz``), a folder of them, a ``.bvh`` file, a folder
of ``.bvh`` files, an OpenPose output folder (``*_keypoints.json``, one sequence), or a folder
whose subfolders are OpenPose output folders (one sequence each). The format is detected from
the path; ``format=`` forces it (and picks one kind in a folder that mixes several). Import
options go to the importer of that format:

* ``bvh``: :func:`robodance.pose.bvh.bvh_to_poses` (``joint_map``, ``camera``, ``view``,
  ``units``, ``up``, ``fps``, ``sides``);
* ``openpose``: :func:`robodance.pose.openpose.read_openpose` (``skeleton``, ``image_size``,
  ``fps``, ``tracking``);
* ``npz``: none.

Sequences come back in file-name order. Any unreadable file is an error naming it.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Final, Literal

from robodance.errors import FormatError, UsageError
from robodance.io import PathLike
from robodance.pose.sequence import PoseSequence, load_poses

__all__ = ["FORMATS", "PoseFormat", "detect_format", "load_sequence", "load_sequences"]

log = logging.getLogger(__name__)

PoseFormat = Literal["npz", "bvh", "openpose"]
FORMATS: Final[tuple[str, ...]] = ("npz", "bvh", "openpose")

_OPTIONS: Final[dict[str, frozenset[str]]] = {
    "npz": frozenset(),
    "bvh": frozenset({"joint_map", "camera", "view", "units", "up", "fps", "sides"}),
    "openpose": frozenset({"skeleton", "image_size", "fps", "tracking"}),
}


def _is_openpose_dir(d: Path) -> bool:
    return any(p.name.endswith("_keypoints.json") for p in d.iterdir())


def detect_format(path: PathLike, format: str | None = None) -> tuple[PoseFormat, list[Path]]:
    """The format of ``path`` and the items to load (files, or OpenPose folders)."""
    if format is not None and format not in FORMATS:
        raise UsageError(f"unknown pose format {format!r}; valid: {', '.join(FORMATS)}")
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{p}: no such file or folder")
    if p.is_file():
        suffix = p.suffix.lower()
        if p.name.endswith("_keypoints.json"):
            raise FormatError(f"{p}: one OpenPose frame; give the folder that holds all the frames")
        kind = {".npz": "npz", ".bvh": "bvh"}.get(suffix)
        if format is not None:
            if format == "openpose":
                raise FormatError(f"{p}: OpenPose input is a folder of *_keypoints.json files, not a file")
            kind = format
        if kind is None:
            raise FormatError(
                f"{p}: unknown pose file type {suffix or '(no extension)'!r}; "
                "expected .npz, .bvh or an OpenPose folder"
            )
        return kind, [p]  # type: ignore[return-value]
    try:
        entries = sorted(p.iterdir(), key=lambda e: e.name)
    except OSError as e:
        raise FormatError(f"{p}: cannot list folder: {e.strerror or e}") from e
    found: dict[str, list[Path]] = {
        "npz": [e for e in entries if e.is_file() and e.suffix.lower() == ".npz"],
        "bvh": [e for e in entries if e.is_file() and e.suffix.lower() == ".bvh"],
        "openpose": [p] if any(e.name.endswith("_keypoints.json") for e in entries) else [],
    }
    if not found["openpose"]:
        found["openpose"] = [e for e in entries if e.is_dir() and _is_openpose_dir(e)]
    if format is not None:
        if not found[format]:
            raise FormatError(f"{p}: no {format} pose data in this folder")
        return format, found[format]  # type: ignore[return-value]
    kinds = [k for k in FORMATS if found[k]]
    if not kinds:
        raise FormatError(f"{p}: no pose data in this folder (.npz, .bvh or OpenPose *_keypoints.json)")
    if len(kinds) > 1:
        raise FormatError(f"{p}: folder mixes {' and '.join(kinds)} pose data; choose one with --format")
    return kinds[0], found[kinds[0]]  # type: ignore[return-value]


def _load(kind: str, items: list[Path], import_options: dict[str, Any]) -> list[PoseSequence]:
    opts = {k: v for k, v in import_options.items() if v is not None}
    unknown = set(opts) - _OPTIONS[kind]
    if unknown:
        valid = ", ".join(sorted(_OPTIONS[kind])) or "none"
        raise UsageError(
            f"option(s) {', '.join(sorted(unknown))} do not apply to {kind} input (valid: {valid})"
        )
    if kind == "npz":
        return [load_poses(p) for p in items]
    if kind == "bvh":
        from robodance.pose.bvh import read_bvh_poses

        return [read_bvh_poses(p, **opts) for p in items]
    from robodance.pose.openpose import read_openpose

    return [read_openpose(p, **opts) for p in items]


def load_sequences(path: PathLike, *, format: str | None = None, **import_options: Any) -> list[PoseSequence]:
    """Every pose sequence at ``path`` (see the module doc), in file-name order.

    Options whose value is None are ignored, so callers can pass optional flags through.
    """
    kind, items = detect_format(path, format)
    out = _load(kind, items, import_options)
    log.debug("loaded %d %s sequence(s) from %s", len(out), kind, path)
    return out


def load_sequence(path: PathLike, *, format: str | None = None, **import_options: Any) -> PoseSequence:
    """Like :func:`load_sequences` for a path that must hold exactly one sequence."""
    kind, items = detect_format(path, format)
    if len(items) != 1:
        raise UsageError(f"{path}: holds {len(items)} pose sequences; give one of them")
    return _load(kind, items, import_options)[0]
