"""Anatomy checks of 3-D imports: mirrored labels are found and fixed, the dancer faces the camera."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import UsageError
from robodance.pose.anatomy import check_anatomy, sequence_anatomy
from robodance.pose.bvh import read_bvh_poses
from robodance.pose.corpus.synth import synthesize
from robodance.pose.sequence import load_poses
from robodance.pose.skeleton import MIRROR, index_of
from tests.conftest import SHARED_DATA, assert_one_line_error
from tests.pose import samples

R_SH, L_SH = index_of("r_shoulder"), index_of("l_shoulder")


def _pair(tmp_path: Path, yaw: float = 0.0) -> tuple[Path, Path]:
    """The same dance written with true labels and with Left/Right swapped in the names."""
    text = samples.bvh_text(samples.kinect_spec(), samples.dancing_kinect_rows(yaw=yaw))
    true, mirrored = tmp_path / "true.bvh", tmp_path / "mirrored.bvh"
    true.write_text(text)
    mirrored.write_text(samples.mirror_labels(text))
    return true, mirrored


def _faces_camera(seq) -> float:  # type: ignore[no-untyped-def]
    assert seq.keypoints_3d is not None
    rep, facing = sequence_anatomy(seq.keypoints_3d, seq.confidence)
    assert rep.mirrored is False, rep.as_dict()
    assert facing is not None
    return facing


@pytest.mark.parametrize("yaw", [0.0, 70.0, -150.0])
def test_mirrored_bvh_is_swapped_and_faces_the_camera(tmp_path: Path, yaw: float,
                                                      caplog: pytest.LogCaptureFixture) -> None:  # fmt: skip
    true, mirrored = _pair(tmp_path, yaw)
    a = read_bvh_poses(true)
    with caplog.at_level("WARNING", logger="robodance.pose.bvh"):
        m = read_bvh_poses(mirrored)
    lines = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert (
        len(lines) == 1 and "left and right look mirrored" in lines[0] and "knees bend backwards" in lines[0]
    )
    assert a.metadata["sides"]["swapped"] is False and a.metadata["sides"]["anatomy"]["mirrored"] is False
    assert m.metadata["sides"]["swapped"] is True and m.metadata["sides"]["anatomy"]["mirrored"] is True
    # Swapping the names back gives exactly the dancer of the true file, filmed from her front.
    np.testing.assert_array_equal(a.keypoints, m.keypoints)
    assert a.keypoints_3d is not None and m.keypoints_3d is not None
    np.testing.assert_array_equal(a.keypoints_3d, m.keypoints_3d)
    assert _faces_camera(a) > 0.95 and _faces_camera(m) > 0.95
    # Front view: the dancer's right shoulder on the image's left, her knees toward the camera.
    assert np.all(m.xy[:, R_SH, 0] < m.xy[:, L_SH, 0])
    k3 = m.keypoints_3d
    for side in ("r", "l"):
        knee, hip, ankle = (k3[:, index_of(f"{side}_{p}"), 2] for p in ("knee", "hip", "ankle"))
        assert np.all(knee > (hip + ankle) / 2)


def test_sides_can_be_forced(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    true, mirrored = _pair(tmp_path)
    kept = read_bvh_poses(mirrored, sides="as-is")
    assert kept.metadata["sides"] == {**kept.metadata["sides"], "option": "as-is", "swapped": False}
    assert kept.keypoints_3d is not None
    rep, facing = sequence_anatomy(kept.keypoints_3d, kept.confidence)
    assert rep.mirrored is True  # the labels' front is the dancer's back, where the camera stood:
    assert facing is not None and facing < -0.95  # the body faces away from it
    knee = kept.keypoints_3d[:, index_of("r_knee"), 2]
    hip_ankle = (
        kept.keypoints_3d[:, index_of("r_hip"), 2] + kept.keypoints_3d[:, index_of("r_ankle"), 2]
    ) / 2
    assert np.all(knee < hip_ankle)  # knees away from the camera: filmed from behind
    forced = read_bvh_poses(true, sides="swap")
    assert forced.metadata["sides"]["swapped"] is True
    np.testing.assert_array_equal(forced.keypoints, kept.keypoints)
    with pytest.raises(UsageError, match="sides must be one of auto, as-is, swap"):
        read_bvh_poses(true, sides="mirror")


def test_feet_alone_decide_a_standing_take(tmp_path: Path) -> None:
    # Straight legs, arms out in a T: only the feet (End Sites in front of the ankles) can tell.
    text = samples.bvh_text(samples.kinect_spec(), samples.kinect_rows())
    (tmp_path / "k.bvh").write_text(text)
    (tmp_path / "m.bvh").write_text(samples.mirror_labels(text))
    seq, mir = read_bvh_poses(tmp_path / "k.bvh"), read_bvh_poses(tmp_path / "m.bvh")
    assert set(seq.metadata["sides"]["anatomy"]["cues"]) == {"feet"}
    assert seq.metadata["sides"]["swapped"] is False and mir.metadata["sides"]["swapped"] is True
    np.testing.assert_array_equal(seq.keypoints, mir.keypoints)


def test_cli_sides(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    _, mirrored = _pair(tmp_path)
    code, out, err = cli("poses", "import", mirrored, "-o", tmp_path / "m.npz")
    assert code == 0, err
    assert "left and right look mirrored" in err and err.count("mirrored (") == 1
    assert load_poses(tmp_path / "m.npz").metadata["sides"]["swapped"] is True
    code, out, err = cli("poses", "import", mirrored, "-o", tmp_path / "k.npz", "--sides", "as-is")
    assert code == 0 and "--sides as-is, but the anatomy says" in err
    assert load_poses(tmp_path / "k.npz").metadata["sides"]["swapped"] is False
    code, out, _ = cli("poses", "info", tmp_path / "m.npz")
    assert code == 0 and "anatomy       faces the camera, left/right agree with the body" in out
    code, out, _ = cli("poses", "info", tmp_path / "k.npz", "--json")
    assert code == 0 and json.loads(out)["anatomy"]["mirrored"] is True
    code, _, err = cli("poses", "import", mirrored, "-o", tmp_path / "x.npz", "--sides", "sideways")
    assert code == 2 and "invalid choice: 'sideways'" in err
    code, _, err = cli("poses", "import", _openpose(tmp_path), "-o", tmp_path / "o.npz", "--sides", "swap")
    assert code == 2
    assert_one_line_error(err, "--sides")
    assert not (tmp_path / "o.npz").exists() and not (tmp_path / "x.npz").exists()


def _openpose(tmp_path: Path) -> Path:
    return samples.write_openpose_frames(tmp_path / "op", [[samples.standing_person(320, 150, 100)]] * 3)


def test_corpus_3d_faces_the_camera_and_is_not_mirrored() -> None:
    for seq in synthesize(0.6, seed=11):
        assert seq.keypoints_3d is not None
        facing = _faces_camera(seq)
        yaw = abs(float(seq.metadata["camera"]["yaw_deg"]))
        assert facing == pytest.approx(np.cos(np.radians(yaw)), abs=0.15)
        # The same take with its labels swapped (and nothing else): found out.
        rep, _ = sequence_anatomy(seq.keypoints_3d[:, MIRROR], seq.confidence[:, MIRROR])
        assert rep.mirrored is True and set(rep.cues) >= {"knees", "face", "elbows"}


def test_check_anatomy_without_cues() -> None:
    pts = np.zeros((5, 18, 3))
    rep = check_anatomy(pts, np.zeros((5, 18), dtype=bool), np.array([0.0, 1.0, 0.0]))
    assert rep.cues == {} and rep.score == 0.0 and rep.mirrored is None and rep.front is None
    assert rep.describe().startswith("no anatomical cue")


@pytest.mark.data
def test_every_shared_kinect_take_faces_the_camera_unmirrored() -> None:
    files = sorted((SHARED_DATA / "bvh").glob("*.bvh")) if SHARED_DATA.exists() else []
    if not files:
        pytest.skip(f"shared Kinect data not at {SHARED_DATA}")
    for f in files:
        seq = read_bvh_poses(f)
        # The family's labels are mirrored (the README): every take must be found out.
        assert seq.metadata["sides"]["swapped"] is True, (f.name, seq.metadata["sides"])
        assert _faces_camera(seq) > 0.9, f.name
        assert seq.keypoints_3d is not None
        k3 = seq.keypoints_3d
        # Wrists in front of the shoulders (toward the camera) in most frames, as a dancer's are
        # (both wrists pooled: one take holds the arms out to the sides, level with the shoulders).
        ahead = [k3[:, index_of(f"{s}_wrist"), 2] > k3[:, index_of(f"{s}_shoulder"), 2] for s in ("r", "l")]
        assert np.mean(ahead) > 0.5, (f.name, np.mean(ahead))
