"""A corpus on disk: one pose ``.npz`` per take, ``index.json`` listing them, and a README.

``index.json`` (format ``robodance.corpus``, version 1.x) holds the seed, fps, total minutes and
options the corpus was made with, the licence, the adavu vocabulary, and per take: its file,
frames, duration, thala, laya, bpm, dancer, adavus (in order) and the per-take seed key.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Final

from robodance import __version__
from robodance.errors import FormatError, OutputError
from robodance.io import (
    PathLike,
    atomic_dir,
    check_output_path,
    check_version,
    read_json,
    write_json,
    write_text,
)
from robodance.pose.corpus.adavus import ADAVU_NAMES
from robodance.pose.corpus.synth import GENERATOR, LICENCE, SOURCE, CorpusOptions, _check_args, synthesize
from robodance.pose.sequence import PoseSequence, load_poses, save_poses

__all__ = ["INDEX_FORMAT", "INDEX_VERSION", "check_corpus_dir", "load_corpus", "write_corpus"]

INDEX_FORMAT: Final[str] = "robodance.corpus"
INDEX_VERSION: Final[str] = "1.0"
INDEX_NAME: Final[str] = "index.json"


def _is_corpus(path: Path) -> bool:
    try:
        index = read_json(path / INDEX_NAME)
    except FormatError:
        return False
    return isinstance(index, dict) and index.get("format") == INDEX_FORMAT


def check_corpus_dir(out_dir: PathLike) -> Path:
    """Check, before any work, that ``out_dir`` may be (re)written as a corpus folder.

    A new path or an empty folder is fine; so is an earlier corpus (it is replaced as a whole).
    Anything else (a file, a folder with other content, an unwritable parent) is an
    :class:`OutputError`: writing a corpus must never delete a user's files.
    """
    p = Path(out_dir)
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{p}: {parent} is not a folder")
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: exists and is not a folder; choose a folder path for the corpus")
    if p.is_dir() and any(p.iterdir()) and not _is_corpus(p):
        raise OutputError(
            f"{p}: folder is not empty and holds no robodance corpus; choose a new or empty folder"
        )
    check_output_path(p, allow_dir=True)
    if p.is_dir() and not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"{p}: folder is not writable")
    return p


def _readme(index: dict[str, Any]) -> str:
    takes = index["takes"]
    minutes = sum(t["duration_s"] for t in takes) / 60.0
    return (
        "# robodance procedural corpus\n\n"
        f"{len(takes)} take{'s' if len(takes) != 1 else ''}, {minutes:.2f} minutes at {index['fps']:g} fps, seed {index['seed']}, made by "
        f"robodance {index['robodance_version']} ({GENERATOR}).\n\n"
        f"Licence: {LICENCE}.\n\n"
        "Each `take_NNN.npz` is a robodance pose file (`robodance poses info FILE`); `index.json` lists\n"
        "the takes with their adavus, thala, laya, tempo and dancer. See docs/corpus.md in robodance.\n"
    )


def write_corpus(
    out_dir: PathLike, minutes: float, seed: int, fps: float = 30.0, **options: Any
) -> list[Path]:
    """Synthesise a corpus and write it to ``out_dir`` atomically.

    Arguments are those of :func:`~robodance.pose.corpus.synth.synthesize`. The folder appears
    complete or not at all; an earlier corpus at ``out_dir`` is replaced.

    Returns:
        The take files, in order (``out_dir/take_000.npz``...).
    """
    _check_args(minutes, seed, fps)
    opts = CorpusOptions.from_options(**options)
    target = check_corpus_dir(out_dir)
    takes = synthesize(minutes, seed, fps, **options)
    names = [f"take_{i:03d}.npz" for i in range(len(takes))]
    index: dict[str, Any] = {
        "format": INDEX_FORMAT,
        "version": INDEX_VERSION,
        "source": SOURCE,
        "generator": GENERATOR,
        "robodance_version": __version__,
        "licence": LICENCE,
        "seed": int(seed),
        "fps": float(fps),
        "minutes": float(minutes),
        "options": opts.as_dict(),
        "adavu_names": list(ADAVU_NAMES),
        "dancers": {seq.metadata["dancer"]["id"]: seq.metadata["dancer"] for seq in takes},
        "takes": [
            {
                "file": name,
                "frames": seq.num_frames,
                "duration_s": round(seq.duration, 4),
                "thala": seq.metadata["thala"],
                "beats_per_cycle": seq.metadata["beats_per_cycle"],
                "laya": seq.metadata["laya"],
                "bpm": seq.metadata["bpm"],
                "dancer": seq.metadata["dancer"]["id"],
                "adavus": seq.metadata["adavus"],
                "image_size": list(seq.image_size or ()),
                "seed": [int(seed), i],
            }
            for i, (name, seq) in enumerate(zip(names, takes, strict=True))
        ],
    }
    try:
        with atomic_dir(target) as tmp:
            for name, seq in zip(names, takes, strict=True):
                save_poses(tmp / name, seq)
            write_json(tmp / INDEX_NAME, index)
            write_text(tmp / "README.md", _readme(index))
    except OSError as e:
        raise OutputError(f"{target}: cannot write the corpus: {e.strerror or e}") from e
    return [target / n for n in names]


def load_corpus(path: PathLike) -> list[PoseSequence]:
    """Read every take of a corpus folder, in ``index.json`` order.

    Raises:
        FormatError: The folder, its index or a take is missing or invalid.
    """
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{p}: no such corpus folder")
    if not p.is_dir():
        raise FormatError(f"{p}: is a file, expected a corpus folder")
    index = read_json(p / INDEX_NAME, what="corpus index (index.json)")
    if not isinstance(index, dict) or index.get("format") != INDEX_FORMAT:
        raise FormatError(f"{p / INDEX_NAME}: not a robodance corpus index")
    check_version(index, INDEX_VERSION, what="corpus index", where=str(p / INDEX_NAME))
    takes = index.get("takes")
    if not isinstance(takes, list) or not all(
        isinstance(t, dict) and isinstance(t.get("file"), str) for t in takes
    ):
        raise FormatError(f"{p / INDEX_NAME}: 'takes' must be a list of {{\"file\": ...}} entries")
    return [load_poses(p / t["file"]) for t in takes]
