from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.errors import FormatError
from robodance.pose.sequence import PoseSequence, load_poses, save_poses
from robodance.pose.skeleton import BODY25_TO_COCO18, BONES, MIRROR, UPPER_BODY, index_of


def _seq(t: int = 5, **kw: object) -> PoseSequence:
    rng = np.random.default_rng(0)
    kp = np.concatenate([rng.uniform(0, 640, (t, 18, 2)), rng.uniform(0, 1, (t, 18, 1))], axis=2)
    args: dict[str, object] = {"keypoints": kp, "fps": 30.0, "image_size": (640, 480)}
    args.update(kw)
    return PoseSequence(**args)  # type: ignore[arg-type]


def test_skeleton_tables() -> None:
    assert index_of("l_wrist") == 7
    assert sorted(MIRROR[MIRROR]) == list(range(18))  # an involution
    assert all(MIRROR[MIRROR[i]] == i for i in range(18))
    assert len(UPPER_BODY) == 14 and 9 not in UPPER_BODY and 13 not in UPPER_BODY
    assert BODY25_TO_COCO18[8] == 9  # COCO r_hip is BODY_25's 9 (8 is MidHip)
    assert all(0 <= a < 18 and 0 <= b < 18 for a, b in BONES)
    with pytest.raises(KeyError, match="valid: nose"):
        index_of("tail")


@settings(max_examples=30, deadline=None)
@given(
    kp=arrays(
        np.float32, st.tuples(st.integers(1, 20), st.just(18), st.just(3)), elements=st.floats(0, 1, width=32)
    ),
    fps=st.floats(1, 240),
    with_3d=st.booleans(),
)
def test_npz_round_trip(
    tmp_path_factory: pytest.TempPathFactory, kp: np.ndarray, fps: float, with_3d: bool
) -> None:
    path = tmp_path_factory.mktemp("rt") / "p.npz"
    seq = PoseSequence(
        keypoints=kp,
        fps=fps,
        frame="normalized",
        keypoints_3d=kp * 2 if with_3d else None,
        labels={"adavu": np.arange(kp.shape[0], dtype=np.int16)},
        metadata={"source": "test", "licence": "CC0"},
    )
    save_poses(path, seq)
    back = load_poses(path)
    np.testing.assert_array_equal(back.keypoints, seq.keypoints)
    assert back.fps == pytest.approx(fps)
    assert back.frame == "normalized" and back.image_size is None
    assert (back.keypoints_3d is None) == (not with_3d)
    np.testing.assert_array_equal(back.labels["adavu"], seq.labels["adavu"])
    assert back.labels["adavu"].dtype == np.int16
    assert back.metadata == {"source": "test", "licence": "CC0"}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"keypoints": np.zeros((4, 17, 3))}, r"shape \(T, 18, 3\)"),
        ({"keypoints": np.full((4, 18, 3), np.nan)}, "NaN"),
        ({"fps": 0}, "fps must be a positive"),
        ({"fps": -3.0}, "fps must be a positive"),
        ({"image_size": None}, "needs image_size"),
        ({"frame": "world"}, "frame must be one of"),
        ({"labels": {"beat": np.zeros(3)}}, "label 'beat' must have shape"),
        ({"metadata": {"x": object()}}, "JSON-serialisable"),
    ],
)
def test_contract_violations(change: dict[str, object], message: str) -> None:
    with pytest.raises(FormatError, match=message):
        _seq(4, **change)


def test_confidence_range() -> None:
    kp = np.zeros((2, 18, 3))
    kp[0, 0, 2] = 1.5
    with pytest.raises(FormatError, match=r"confidence must lie in \[0, 1\]"):
        PoseSequence(keypoints=kp, fps=30, frame="normalized")


def test_load_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(FormatError, match="bad.npz: not a robodance pose file: not an .npz archive$"):
        load_poses(bad)
    bad.write_text('{"format": "robodance.choreography"}')  # a choreography under a pose name
    with pytest.raises(
        FormatError, match="not an .npz archive .it holds JSON: a choreography is read from a .chor.json"
    ):
        load_poses(bad)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(FormatError, match="format 'missing'"):
        load_poses(other)
    with pytest.raises(FormatError, match="no such pose file"):
        load_poses(tmp_path / "nope.npz")
    future = tmp_path / "future.npz"
    seq = _seq()
    save_poses(future, seq)
    data = dict(np.load(future))
    data["version"] = np.array("2.0")
    np.savez(future, **data)
    with pytest.raises(FormatError, match="version 2.0 is not supported"):
        load_poses(future)


def test_slice_keeps_labels() -> None:
    seq = _seq(10, labels={"beat": np.linspace(0, 4, 10, dtype=np.float32)})
    part = seq.slice(2, 5)
    assert part.num_frames == 3
    np.testing.assert_allclose(part.labels["beat"], seq.labels["beat"][2:5])
    assert part.duration == pytest.approx(0.1)
