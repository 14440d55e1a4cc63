"""Atomic file output and input-path checks shared by every format.

Every writer in robodance goes through :func:`atomic_output` (a file) or :func:`atomic_dir` (a
folder): the data goes to a temporary sibling first and is moved into place with
:func:`os.replace` only when the writer finished without an exception, so a failed run never
leaves a partial output behind. A run killed outright (``kill -9``) cannot tidy up; the next
write to the same place removes what it left (:func:`clean_stale_temporaries`).

This module imports nothing else from robodance but :mod:`robodance.errors`.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from robodance.errors import FormatError, OutputError, RobodanceError

__all__ = [
    "atomic_dir",
    "atomic_output",
    "check_input_file",
    "check_output_path",
    "check_version",
    "clean_stale_temporaries",
    "onnx_session",
    "read_json",
    "write_json",
    "write_text",
]

PathLike = str | os.PathLike[str]

#: The header field of every versioned format: a ``"major.minor"`` string (docs/formats.md).
VERSION_FIELD = "version"
#: The name older pose files, corpus indexes and model metadata use for it;
#: readers still take it from files written then.
LEGACY_VERSION_FIELD = "format_version"


def check_version(
    header: Mapping[str, Any],
    supported: str,
    *,
    what: str,
    where: str,
    prefix: str = "",
    error: type[RobodanceError] = FormatError,
) -> str:
    """The version of a versioned file, checked against the ``"major.minor"`` this robodance writes.

    Args:
        header: The file's header fields (a JSON object, an ``.npz``'s arrays, model metadata).
        supported: The version this robodance writes, e.g. ``"1.0"``; any version with the same
            major is read.
        what: What the file is, for the message (``"pose format"``, ``"checkpoint"``).
        where: The file, for the message.
        prefix: Prefix of the field names (``"robodance."`` in ONNX metadata).
        error: The error type to raise.

    The version is read from ``version``, else from the legacy ``format_version`` of older files.
    Old checkpoints store a bare int (``1``), read as its major.

    Returns:
        The file's version as a string.

    Raises:
        ``error``: ``"<where>: <what> version <v> is not supported (this robodance reads 1.x)"``
        when the version is missing or has another major.
    """
    found = header.get(prefix + VERSION_FIELD)
    if found is None:
        found = header.get(prefix + LEGACY_VERSION_FIELD)
    version = "" if found is None else str(found)
    major = supported.split(".")[0]
    if version.split(".")[0] != major:
        raise error(
            f"{where}: {what} version {version or 'missing'} is not supported (this robodance reads {major}.x)"
        )
    return version


def check_input_file(path: PathLike, *, what: str = "file") -> Path:
    """Return ``path`` as a :class:`Path` if it is an existing, readable file, else raise."""
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{p}: no such {what}")
    if p.is_dir():
        raise FormatError(f"{p}: is a folder, expected a {what}")
    if not os.access(p, os.R_OK):
        raise FormatError(f"{p}: not readable")
    return p


def check_output_path(
    path: PathLike, *, inputs: Sequence[PathLike] = (), allow_dir: bool = False, suffixes: Sequence[str] = ()
) -> Path:
    """Check, before any work is done, that ``path`` can be written.

    Raises :class:`OutputError` when the output is one of the ``inputs``, is an existing folder
    (unless ``allow_dir``), its parent folder is missing or not writable, or, with ``suffixes``
    (e.g. ``(".npz",)``, ``(".chor.json", ".json")``), its name ends in none of them: a file
    is written in one format, and a name that says another would only mislead the next command.
    """
    p = Path(path)
    for src in inputs:
        with contextlib.suppress(OSError):
            if Path(src).resolve() == p.resolve():
                raise OutputError(f"{p}: output is the same as the input; choose another path")
    if p.is_dir() and not allow_dir:
        raise OutputError(f"{p}: is a folder, expected a file path")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise OutputError(f"{p}: folder {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{p}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{p}: folder {parent} is not writable")
    if suffixes and not any(p.name.lower().endswith(s.lower()) for s in suffixes):
        raise OutputError(
            f"{p}: this output is written as {suffixes[0]}; give a path ending in {' or '.join(suffixes)}"
        )
    return p


#: A temporary of unknown owner (no pid in its name) older than this is stale, s.
_STALE_AGE = 3600.0


def _tmp_prefix(name: str) -> str:
    """Prefix of the temporaries of output ``name``: ``.NAME.tmp-<pid>-`` (the pid says whose)."""
    return f".{name}.tmp-{os.getpid()}-"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


def clean_stale_temporaries(target: PathLike) -> list[Path]:
    """Remove the hidden temporaries (``.NAME.tmp-*``, ``.NAME.old-*``) that an earlier write
    of ``target`` left behind when it was killed (``kill -9``, power loss) before it could tidy up.

    A temporary is stale when the process named in it is gone, or, for one without a pid (older
    versions), when it is over an hour old. A live writer's temporaries are left alone. Returns
    what was removed; failures to remove are ignored (the next write tries again).
    """
    t = Path(target)
    parent = t.parent if str(t.parent) else Path(".")
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for kind in ("tmp", "old"):
        prefix = f".{t.name}.{kind}-"
        for entry in entries:
            if not entry.name.startswith(prefix):
                continue
            head = entry.name[len(prefix) :].split("-", 1)[0]
            if kind == "old":
                head = head.split(".", 1)[0]
            pid = int(head) if head.isdigit() else None
            if pid is not None:
                if pid == os.getpid() or _pid_alive(pid):
                    continue
            else:
                try:
                    age = time.time() - entry.stat(follow_symlinks=False).st_mtime
                except OSError:
                    continue
                if age < _STALE_AGE:
                    continue
            path = Path(entry.path)
            try:
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(path)
                else:
                    path.unlink()
            except OSError:
                continue
            removed.append(path)
    return removed


@contextlib.contextmanager
def atomic_output(path: PathLike, *, inputs: Sequence[PathLike] = ()) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block succeeds.

    The temporary name keeps the suffix of ``path`` (``.mp4``, ``.npz``...) so that libraries that
    pick a container from the extension still work. On any exception the temporary file is
    removed and ``path`` is left as it was.
    """
    target = check_output_path(path, inputs=inputs)
    clean_stale_temporaries(target)
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=_tmp_prefix(target.name), suffix=target.suffix, dir=target.parent or "."
        )
    except OSError as e:  # e.g. /proc or /sys: "writable" by access() yet refusing new files
        raise OutputError(f"{target}: cannot create a file in {target.parent} ({e.strerror})") from e
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise OutputError(f"{target}: the writer produced no file")
        # mkstemp creates 0600; give the result the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_dir(path: PathLike, *, inputs: Sequence[PathLike] = ()) -> Iterator[Path]:
    """Like :func:`atomic_output` for a folder of files.

    The folder is built under a temporary name and renamed into place at the end. An existing
    folder at ``path`` is replaced only when the new one is complete.
    """
    target = Path(path)
    check_output_path(target, inputs=inputs, allow_dir=True)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: exists and is not a folder")
    clean_stale_temporaries(target)
    tmp = Path(tempfile.mkdtemp(prefix=_tmp_prefix(target.name), dir=target.parent or "."))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_text(path: PathLike, text: str, *, inputs: Sequence[PathLike] = ()) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_output(path, inputs=inputs) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: PathLike, obj: Any, *, inputs: Sequence[PathLike] = (), indent: int = 1) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically. NaN and infinity are refused."""
    try:
        text = json.dumps(obj, indent=indent, allow_nan=False)
    except ValueError as e:
        raise OutputError(f"{path}: refusing to write NaN or infinity to JSON") from e
    return write_text(path, text + "\n", inputs=inputs)


def read_json(path: PathLike, *, what: str = "JSON file") -> Any:
    """Read a JSON file, turning every failure into a one-line :class:`FormatError`."""
    p = check_input_file(path, what=what)
    try:
        with p.open("rb") as f:
            return json.load(f)
    except json.JSONDecodeError as e:
        raise FormatError(f"{p}: not valid JSON ({e.msg} at line {e.lineno})") from e
    except UnicodeDecodeError as e:
        raise FormatError(f"{p}: not valid JSON (not UTF-8 text)") from e


def onnx_session(model: str | bytes, *, threads: int = 1) -> Any:
    """An onnxruntime CPU session for a small shipped graph (the generator, the lifter).

    ``threads`` intra-op threads (1 is fastest for these small graphs), sequential execution, all
    graph optimisations, warnings silenced. onnxruntime's own exceptions pass through: callers turn
    them into their :class:`~robodance.errors.ModelError`.
    """
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    return ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])
