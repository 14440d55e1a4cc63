"""One header check for every versioned format (robodance.io.check_version): the same field name,
the same message, and the files written before the field had one name still read."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robodance.errors import ChoreographyError, FormatError, ModelError, RobodanceError
from robodance.io import check_version

REPO = Path(__file__).resolve().parent.parent


def _poses(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.pose.sequence import PoseSequence, load_poses, save_poses

    path = tmp / "p.npz"
    save_poses(path, PoseSequence(keypoints=np.ones((3, 18, 3), np.float32), fps=30.0, frame="normalized"))
    data = {k: v for k, v in np.load(path).items() if k != "version"}
    data.update({k: np.array(v) for k, v in header.items()})
    np.savez(path, **data)
    load_poses(path)


def _choreography(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.robot.choreo import Choreography

    doc = {"format": "robodance.choreography", "robot": "tiny", "fps": 2, "joints": ["j0"],
           "positions": [[0.0], [0.1]], **header}  # fmt: skip
    Choreography.from_json(doc, where=str(tmp / "c.chor.json"))


def _beats(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.music.beats import beat_grid_from_dict

    doc = {"format": "robodance.beats", "tempo": 120.0, "duration": 2.0, "beats": [0.5, 1.0, 1.5], **header}
    beat_grid_from_dict(doc, where=str(tmp / "b.beats.json"))


def _corpus(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.pose.corpus.folder import load_corpus

    (tmp / "c").mkdir()
    (tmp / "c" / "index.json").write_text(json.dumps({"format": "robodance.corpus", "takes": [], **header}))
    load_corpus(tmp / "c")


def _model(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.generate.runtime import _read_meta

    meta = {
        "robodance.format": "robodance.generator",
        **{f"robodance.{k}": str(v) for k, v in header.items()},
    }
    try:
        _read_meta(tmp / "m.onnx", meta)
    except ModelError as e:  # the header passed; the rest of this made-up metadata does not
        if "version" in str(e):
            raise


def _checkpoint(tmp: Path, header: dict[str, Any]) -> None:
    import torch

    from robodance.generate.train import CHECKPOINT_FORMAT, load_checkpoint

    torch.save({"format": CHECKPOINT_FORMAT, **header}, tmp / "ck.pt")
    load_checkpoint(tmp / "ck.pt")


def _score(tmp: Path, header: dict[str, Any]) -> None:
    from robodance.compose import load_score

    lines = [f'{k} = "{v}"' for k, v in header.items()]
    body = '\n[[section]]\nadavu = "tatta"\ncycles = 1\n'
    (tmp / "s.score.toml").write_text('format = "robodance.score"\ntempo = 80\n' + "\n".join(lines) + body)
    load_score(tmp / "s.score.toml")


#: format -> (reader of a file with the given header fields, what the message calls it, the file, error)
READERS: dict[str, tuple[Callable[[Path, dict[str, Any]], None], str, str, type[RobodanceError]]] = {
    "poses": (_poses, "pose format", "p.npz", FormatError),
    "choreography": (_choreography, "choreography", "c.chor.json", ChoreographyError),
    "beats": (_beats, "beat file", "b.beats.json", FormatError),
    "corpus": (_corpus, "corpus index", "c/index.json", FormatError),
    "model": (_model, "model format", "m.onnx", ModelError),
    "checkpoint": (_checkpoint, "checkpoint", "ck.pt", ModelError),
    "score": (_score, "score", "s.score.toml", FormatError),
}


@pytest.mark.parametrize("fmt", sorted(READERS))
@pytest.mark.parametrize("version", ["2.0", "0.9", None])
def test_every_reader_refuses_another_major_with_one_message(
    tmp_path: Path, fmt: str, version: str | None
) -> None:
    read, what, name, error = READERS[fmt]
    header = {} if version is None else {"version": version}
    with pytest.raises(error) as info:
        read(tmp_path, header)
    shown = version or "missing"
    assert str(info.value) == (
        f"{tmp_path / name}: {what} version {shown} is not supported (this robodance reads 1.x)"
    )


@pytest.mark.parametrize("fmt", sorted(READERS))
def test_every_reader_takes_any_minor_of_its_major(tmp_path: Path, fmt: str) -> None:
    READERS[fmt][0](tmp_path, {"version": "1.7"})


@pytest.mark.parametrize("fmt", ["poses", "corpus", "model"])
def test_the_old_field_name_still_reads(tmp_path: Path, fmt: str) -> None:
    read, what, _, error = READERS[fmt]
    old, future = tmp_path / "old", tmp_path / "future"
    old.mkdir()
    future.mkdir()
    read(old, {"format_version": "1.0"})
    with pytest.raises(error, match=f"{what} version 2.0 is not supported"):
        read(future, {"format_version": "2.0"})


def test_the_old_int_checkpoint_version_still_reads(tmp_path: Path) -> None:
    _checkpoint(tmp_path, {"version": 1})
    with pytest.raises(ModelError, match="checkpoint version 2 is not supported"):
        _checkpoint(tmp_path, {"version": 2})


def test_files_on_disk_with_the_old_field_name_load() -> None:
    """The frozen demo dance and the shipped model were written with ``format_version``."""
    from robodance.generate.runtime import Generator
    from robodance.pose.sequence import load_poses

    golden = REPO / "tests" / "golden" / "demo_seed0.poses.npz"
    with np.load(golden) as z:
        assert "format_version" in z.files and "version" not in z.files
    assert load_poses(golden).num_frames > 0
    gen = Generator.load(REPO / "robodance" / "generate" / "models" / "default.onnx")
    assert gen.info.fps > 0


def test_check_version_prefers_the_new_field_and_reads_prefixed_metadata() -> None:
    assert check_version({"version": "1.2", "format_version": "9.0"}, "1.0", what="x", where="f") == "1.2"
    assert (
        check_version({"robodance.format_version": "1.1"}, "1.0", what="x", where="f", prefix="robodance.")
        == "1.1"
    )
    with pytest.raises(
        ModelError, match=r"^f: x version missing is not supported \(this robodance reads 3.x\)$"
    ):
        check_version({"version_of": "3.0"}, "3.1", what="x", where="f", error=ModelError)
