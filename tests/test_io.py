from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robodance.errors import OutputError
from robodance.io import (
    atomic_dir,
    atomic_output,
    check_output_path,
    clean_stale_temporaries,
    read_json,
    write_json,
)


def test_atomic_output_replaces_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer died")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]  # no temp file left
    with atomic_output(target) as tmp:
        assert tmp.suffix == ".txt" and tmp.parent == tmp_path
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert oct(target.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode


def test_atomic_output_leaves_nothing_when_new(tmp_path: Path) -> None:
    target = tmp_path / "new.npz"
    with pytest.raises(ValueError), atomic_output(target) as tmp:
        tmp.write_bytes(b"x")
        raise ValueError
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir(tmp_path: Path) -> None:
    target = tmp_path / "frames"
    with pytest.raises(KeyError), atomic_dir(target) as d:
        (d / "a.json").write_text("{}")
        raise KeyError
    assert list(tmp_path.iterdir()) == []
    with atomic_dir(target) as d:
        (d / "a.json").write_text("{}")
    with atomic_dir(target) as d:
        (d / "b.json").write_text("{}")
    assert sorted(p.name for p in target.iterdir()) == ["b.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]


def test_check_output_path_errors(tmp_path: Path) -> None:
    src = tmp_path / "in.npz"
    src.write_bytes(b"")
    with pytest.raises(OutputError, match="same as the input"):
        check_output_path(src, inputs=[src])
    with pytest.raises(OutputError, match="does not exist"):
        check_output_path(tmp_path / "nope" / "x.npz")
    with pytest.raises(OutputError, match="is a folder"):
        check_output_path(tmp_path)
    if os.getuid() != 0:  # root can write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(OutputError, match="not writable"):
            check_output_path(ro / "x.npz")


def test_json_round_trip_and_errors(tmp_path: Path) -> None:
    p = write_json(tmp_path / "a.json", {"a": [1, 2.5]})
    assert read_json(p) == {"a": [1, 2.5]}
    with pytest.raises(OutputError, match="NaN"):
        write_json(tmp_path / "b.json", {"a": float("nan")})
    assert not (tmp_path / "b.json").exists()
    (tmp_path / "c.json").write_text("{not json")
    from robodance.errors import FormatError

    with pytest.raises(FormatError, match=r"c.json: not valid JSON"):
        read_json(tmp_path / "c.json")


# --- stale temporaries of writers killed outright -------------------------------------------------

_WRITER = r"""
import sys, time
from pathlib import Path
from robodance.io import atomic_dir, atomic_output
target = Path(sys.argv[1])
with atomic_output(target) as tmp, atomic_dir(target.with_name("frames")) as d:
    tmp.write_text("half a file")
    (d / "0001.json").write_text("{}")
    print("writing", flush=True)
    time.sleep(60)
"""


def _writer(target: Path) -> subprocess.Popen[str]:
    p = subprocess.Popen([sys.executable, "-c", _WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "writing"
    return p


def _hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_temporaries_of_a_killed_writer_are_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "dance.npz"
    p = _writer(target)
    os.kill(p.pid, signal.SIGKILL)  # no finally, no cleanup
    p.wait(timeout=30)
    left = _hidden(tmp_path)
    assert any(n.startswith(".dance.npz.tmp-") for n in left) and any(
        n.startswith(".frames.tmp-") for n in left
    )
    write_json(tmp_path / "other.json", {})  # another name: its neighbours' temporaries stay
    assert _hidden(tmp_path) == left
    with atomic_output(target) as tmp:
        tmp.write_text("whole")
    with atomic_dir(tmp_path / "frames") as d:
        (d / "0001.json").write_text("{}")
    assert _hidden(tmp_path) == []
    assert target.read_text() == "whole" and (tmp_path / "frames" / "0001.json").exists()


def test_a_live_writers_temporaries_are_left_alone(tmp_path: Path) -> None:
    target = tmp_path / "dance.npz"
    p = _writer(target)
    try:
        left = _hidden(tmp_path)
        assert len(left) == 2
        assert clean_stale_temporaries(target) == [] and clean_stale_temporaries(tmp_path / "frames") == []
        assert _hidden(tmp_path) == left
    finally:
        p.kill()
        p.wait(timeout=30)


def test_temporaries_without_a_pid_go_when_old(tmp_path: Path) -> None:
    """Older versions named them ``.NAME.tmp-XXXX`` (no pid): stale after an hour."""
    target = tmp_path / "song.beats.json"
    old = tmp_path / ".song.beats.json.tmp-k3j2_x.json"
    new = tmp_path / ".song.beats.json.tmp-a8f1q0.json"
    old_dir = tmp_path / ".song.beats.json.tmp-zz9"
    for f in (old, new):
        f.write_text("{")
    old_dir.mkdir()
    (old_dir / "x").write_text("")
    hour_ago = time.time() - 3700
    for f in (old, old_dir):
        os.utime(f, (hour_ago, hour_ago))
    removed = clean_stale_temporaries(target)
    assert sorted(removed) == sorted([old, old_dir])
    assert new.exists() and not old.exists() and not old_dir.exists()
