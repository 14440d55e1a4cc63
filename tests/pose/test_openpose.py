from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.errors import FormatError, OutputError, UsageError
from robodance.pose.openpose import SIDECAR, frame_files, infer_image_size, read_openpose, write_openpose
from robodance.pose.sequence import PoseSequence
from robodance.pose.tracking import track_main_person
from tests.pose.samples import standing_person, wave_sequence, write_openpose_frames


def test_coco18_folder(tmp_path: Path) -> None:
    people = [[standing_person(300 + t, 150, 100)] for t in range(5)]
    people[2] = []  # nobody in frame 2
    d = write_openpose_frames(tmp_path / "op", people)
    seq = read_openpose(d, image_size=(640, 480), fps=25)
    assert seq.num_frames == 5 and seq.fps == 25 and seq.image_size == (640, 480)
    np.testing.assert_allclose(seq.keypoints[0], standing_person(300, 150, 100), rtol=1e-6)
    assert np.all(seq.confidence[2] == 0) and np.all(seq.keypoints[2] == 0)
    assert seq.metadata["openpose"]["skeleton"] == "coco18"
    assert seq.metadata["source_format"] == "openpose"


def test_body25_maps_to_coco18(tmp_path: Path) -> None:
    people = [[standing_person(300, 150 + t, 100)] for t in range(3)]
    d = write_openpose_frames(tmp_path / "op", people, body25=True)
    seq = read_openpose(d)
    assert seq.metadata["openpose"]["skeleton"] == "body25"
    np.testing.assert_allclose(seq.keypoints[1], standing_person(300, 151, 100), rtol=1e-6)
    with pytest.raises(
        FormatError, match=r"is BODY_25 data \(75 values\), but the skeleton was given as COCO-18"
    ):
        read_openpose(d, skeleton="coco18")
    coco = write_openpose_frames(tmp_path / "coco", people)
    with pytest.raises(
        FormatError, match=r"is COCO-18 data \(54 values\), but the skeleton was given as BODY_25"
    ):
        read_openpose(coco, skeleton="body25")


def test_frame_order_and_missing_numbers(tmp_path: Path) -> None:
    # Unpadded numbers sort numerically (2 before 10); 5..9 missing become empty frames.
    nums = [10, 2, 3, 4, 11]
    people = [[standing_person(100 + n, 150, 80)] for n in nums]
    d = write_openpose_frames(tmp_path / "op", people, numbers=nums, width=1)
    assert [n for n, _ in frame_files(d)] == [2, 3, 4, 10, 11]
    seq = read_openpose(d)
    assert seq.num_frames == 10
    assert seq.metadata["openpose"]["first_frame"] == 2
    np.testing.assert_allclose(seq.keypoints[0, 1, 0], 102)
    np.testing.assert_allclose(seq.keypoints[8, 1, 0], 110)
    assert np.all(seq.confidence[3:8] == 0)


def test_several_videos_in_one_folder(tmp_path: Path) -> None:
    d = write_openpose_frames(tmp_path / "op", [[standing_person(1, 1, 1)]], stem="a")
    write_openpose_frames(d, [[standing_person(1, 1, 1)]], stem="b")
    with pytest.raises(FormatError, match=r"holds frames of 2 videos \('a', 'b'\)"):
        frame_files(d)


def test_main_dancer_is_tracked_not_first_person(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    frames = []
    for t in range(40):
        dancer = standing_person(320 + 40 * np.sin(t / 6), 150, 100)
        bystander = standing_person(560, 180, 110)  # bigger, off to the side
        people = [dancer, bystander] if rng.uniform() < 0.5 else [bystander, dancer]
        if 20 <= t < 24:
            people = [bystander]  # the dancer is briefly undetected
        frames.append(people)
    d = write_openpose_frames(tmp_path / "op", frames)
    seq = read_openpose(d, image_size=(640, 480))
    neck = seq.keypoints[:, 1]
    present = seq.confidence[:, 1] > 0
    assert np.all(present[:20]) and not present[20:24].any() and np.all(present[24:])
    np.testing.assert_allclose(neck[present, 1], 150)  # never the bystander (neck at y=180)
    tr = seq.metadata["openpose"]["tracking"]
    assert tr["crowded_frames"] == 36 and tr["acquisitions"] == 1 and tr["rejected_frames"] == 4


def test_tracker_acquires_prominent_and_reacquires() -> None:
    small_centre = standing_person(320, 200, 60)
    big_side = standing_person(80, 200, 100)
    big_centre = standing_person(330, 200, 100)
    res = track_main_person([np.stack([small_centre, big_side, big_centre])], (640, 480))
    assert res.choice.tolist() == [2]
    # Person jumps far away: not matched until lost_after frames, then re-acquired.
    frames = [np.stack([standing_person(100, 200, 80)])] * 3 + [
        np.stack([standing_person(500, 200, 80)])
    ] * 40
    from robodance.pose.tracking import TrackParams

    res = track_main_person(frames, (640, 480), TrackParams(lost_after=10))
    assert res.choice[:3].tolist() == [0, 0, 0]
    assert res.choice[3:13].tolist() == [-1] * 10
    assert res.choice[13:].tolist() == [0] * 30
    assert res.acquisitions == 2
    # Dropped keypoints (no neck, no hips) do not break the track: matching uses shared points.
    frames = []
    for t in range(10):
        p = standing_person(300 + 3 * t, 200, 90)
        if t % 3 == 1:
            p[[1, 8, 11], 2] = 0
        frames.append(np.stack([standing_person(550, 200, 95), p]))
    res = track_main_person(frames, (640, 480))
    assert res.choice.tolist() == [1] * 10 and res.rejected_frames == 0
    # Too few points: ignored.
    sparse = standing_person(320, 200, 80)
    sparse[3:, 2] = 0
    assert track_main_person([sparse[None]]).choice.tolist() == [-1]


def test_infer_image_size() -> None:
    kp = np.zeros((2, 18, 3))
    kp[0, 0] = (600, 400, 1)
    assert infer_image_size(kp) == (640, 480)
    kp[0, 0] = (1000, 700, 1)
    assert infer_image_size(kp) == (1280, 720)
    kp[0, 0] = (900, 1700, 1)
    assert infer_image_size(kp) == (1080, 1920)
    kp[0, 0] = (5000, 100, 1)
    assert infer_image_size(kp) == (5008, 112)
    kp[0, 0, 2] = 0
    assert infer_image_size(kp) == (640, 480)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", r"not valid JSON \(Expecting property name"),
        ("[]", "no 'people' list"),
        ('{"people": [{"x": 1}]}', "person 0 has no 'pose_keypoints_2d' list"),
        ('{"people": [{"pose_keypoints_2d": [1, 2, 3]}]}', r"person 0 has 3 values in pose_keypoints_2d; expected 54 \(COCO-18\) or 75"),
        ('{"people": [{"pose_keypoints_2d": [NaN' + ", 1" * 53 + "]}]}", "person 0 has NaN or infinite values"),
        ('{"people": [{"pose_keypoints_2d": [Infinity' + ", 1" * 53 + "]}]}", "NaN or infinite"),
        ('{"people": [{"pose_keypoints_2d": [null' + ", 1" * 53 + "]}]}", "non-numeric values"),
        ('{"people": [{"pose_keypoints_2d": [1, 1, 2' + ", 1" * 51 + "]}]}", r"keypoint 0 has confidence 2, outside \[0, 1\]"),
    ],
)  # fmt: skip
def test_bad_frame_files(tmp_path: Path, content: str, message: str) -> None:
    d = tmp_path / "op"
    d.mkdir()
    (d / "v_000000000000_keypoints.json").write_text(content)
    with pytest.raises(FormatError, match=message) as e:
        read_openpose(d)
    assert "v_000000000000_keypoints.json" in str(e.value)


def test_mixed_models_and_empty_folders(tmp_path: Path) -> None:
    d = write_openpose_frames(tmp_path / "op", [[standing_person(1, 1, 1)]])
    write_openpose_frames(tmp_path / "b", [[standing_person(1, 1, 1)]], body25=True, stem="video")
    (tmp_path / "b" / "video_000000000000_keypoints.json").rename(d / "video_000000000001_keypoints.json")
    with pytest.raises(FormatError, match="BODY_25 data, but .* was COCO-18; one body model per folder"):
        read_openpose(d)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FormatError, match=r"empty: no OpenPose \*_keypoints.json files"):
        read_openpose(tmp_path / "empty")
    with pytest.raises(FormatError, match="nope: no such folder"):
        read_openpose(tmp_path / "nope")
    with pytest.raises(UsageError, match="fps must be > 0"):
        read_openpose(d, fps=0)


@settings(max_examples=25, deadline=None)
@given(
    kp=arrays(
        np.float32,
        st.tuples(st.integers(1, 12), st.just(18), st.just(3)),
        elements=st.floats(0, 1, width=32),
    ),
    scale=st.sampled_from([1.0, 640.0, 1921.5]),
    fps=st.floats(1, 120),
)
def test_export_import_round_trip(
    tmp_path_factory: pytest.TempPathFactory, kp: np.ndarray, scale: float, fps: float
) -> None:
    kp = kp.copy()
    kp[..., :2] *= np.float32(scale)
    seq = PoseSequence(
        keypoints=kp,
        fps=fps,
        image_size=(1920, 1080),
        labels={
            "adavu": np.arange(kp.shape[0], dtype=np.int16),
            "beat": np.linspace(0, 1, kp.shape[0], dtype=np.float32),
        },
        metadata={"source": "rt.npz", "dancer": "A"},
    )
    d = tmp_path_factory.mktemp("rt") / "op"
    write_openpose(seq, d)
    # The tracker must not drop detections: keep them whatever their shape.
    from robodance.pose.tracking import TrackParams

    back = read_openpose(d, tracking=TrackParams(min_points=1, max_jump=1e9, max_scale_change=1e9))
    present = kp[..., 2] > 0
    # Frames where nobody is present come back empty; every present keypoint comes back exactly.
    np.testing.assert_array_equal(back.confidence, np.where(present, kp[..., 2], 0))
    np.testing.assert_array_equal(back.xy[present], kp[..., :2][present])
    assert back.fps == fps and back.image_size == (1920, 1080)
    np.testing.assert_array_equal(back.labels["adavu"], seq.labels["adavu"])
    assert back.labels["beat"].dtype == np.float32
    assert back.metadata["dancer"] == "A"


def test_export_details(tmp_path: Path) -> None:
    seq = wave_sequence(3)
    d = write_openpose(seq, tmp_path / "op", stem="my take")
    names = sorted(p.name for p in d.iterdir())
    assert names == [f"my_take_{i:012d}_keypoints.json" for i in range(3)] + [SIDECAR]
    data = json.loads((d / "my_take_000000000001_keypoints.json").read_text())
    assert len(data["people"]) == 1 and len(data["people"][0]["pose_keypoints_2d"]) == 54
    # Without the sidecar: plain OpenPose; fps defaults to 30 and the size is inferred.
    (d / SIDECAR).unlink()
    plain = read_openpose(d)
    assert plain.fps == 30 and plain.image_size == (640, 480)
    assert plain.metadata["openpose"]["image_size_inferred"] is True
    # A re-export replaces an earlier export, but never a folder with other files.
    write_openpose(seq, d)
    back = read_openpose(d)  # default tracking keeps a plausible dancer in every frame
    np.testing.assert_array_equal(back.keypoints, seq.keypoints)
    (d / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"holds other files \(notes.txt\)"):
        write_openpose(seq, d)
    assert (d / "notes.txt").read_text() == "mine"
    from robodance.pose.clean import normalize

    with pytest.raises(UsageError, match="needs image pixels"):
        write_openpose(normalize(seq), tmp_path / "n")


def test_image_size_that_does_not_fit_the_points_warns(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    d = write_openpose_frames(tmp_path / "op", [[standing_person(300, 150, 100)] for _ in range(3)])
    with caplog.at_level("WARNING", logger="robodance.pose.openpose"):
        read_openpose(d, image_size=(640, 480))
    assert not caplog.records  # the dancer fits: no word
    with caplog.at_level("WARNING", logger="robodance.pose.openpose"):
        seq = read_openpose(d, image_size=(100, 100))
    assert seq.image_size == (100, 100)  # the user's size is kept: it is a warning, not an error
    assert any(
        "lie outside the 100x100 image; is the image size right?" in r.getMessage() for r in caplog.records
    )


def _frame_json(people: list[np.ndarray], *, version: object = 1.3, field: str = "pose_keypoints_2d") -> str:
    body: dict[str, object] = {"people": [{"person_id": [-1], field: p.reshape(-1).tolist()} for p in people]}
    if version is not None:
        body = {"version": version, **body}
    return json.dumps(body)


def test_confidences_slightly_above_one_are_clipped_with_one_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # As in a real multi-person OpenPose folder: body confidences of 1.0008 .. 1.022.
    d = tmp_path / "op"
    d.mkdir()
    over = [1.0008, 1.022, 1.0113]
    for t in range(3):
        a, b = standing_person(200, 150, 100), standing_person(450, 160, 90)
        a[t + 2, 2] = over[t]
        b[5, 2] = 1.0031
        (d / f"v_{t:012d}_keypoints.json").write_text(_frame_json([a, b]))
    with caplog.at_level("WARNING", logger="robodance.pose.openpose"):
        seq = read_openpose(d, image_size=(640, 480))
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1
    assert "6 confidences above 1 (up to 1.022) in 3 of 3 files clipped to 1" in warnings[0]
    assert seq.confidence.max() == 1.0 and seq.metadata["openpose"]["confidences_clipped"] == 6
    assert seq.confidence[0, 2] == 1.0  # the clipped point is kept, not dropped


@pytest.mark.parametrize("bad", [1.1001, 1.5, -0.02])
def test_clearly_wrong_confidences_are_refused_with_their_value(tmp_path: Path, bad: float) -> None:
    d = tmp_path / "op"
    d.mkdir()
    p = standing_person(300, 150, 100)
    p[7, 2] = bad
    (d / "v_000000000000_keypoints.json").write_text(_frame_json([p]))
    with pytest.raises(FormatError, match=rf"person 0 keypoint 7 has confidence {bad:g}, outside \[0, 1\]"):
        read_openpose(d)


@pytest.mark.parametrize("version", [1.0, "1.0", 0.1])
def test_old_layout_pose_keypoints(tmp_path: Path, version: object) -> None:
    # OpenPose 1.0 wrote "pose_keypoints" (1.2 onwards: "pose_keypoints_2d").
    d = tmp_path / "op"
    d.mkdir()
    for t in range(4):
        (d / f"old_{t:012d}_keypoints.json").write_text(
            _frame_json([standing_person(300 + t, 150, 100)], version=version, field="pose_keypoints")
        )
    seq = read_openpose(d, image_size=(640, 480))
    np.testing.assert_allclose(seq.keypoints[3], standing_person(303, 150, 100), rtol=1e-6)
    assert seq.metadata["openpose"]["versions"] == [str(version)]
    (d / "old_000000000004_keypoints.json").write_text(json.dumps({"version": 1.0, "people": [{"face": []}]}))
    with pytest.raises(FormatError, match=r"person 0 has no 'pose_keypoints_2d' list \(nor version 1.0's"):
        read_openpose(d)


def test_single_point_detections_are_tracked_across_the_image(tmp_path: Path) -> None:
    """Regression (found by the round trip above): a first detection of one keypoint had a body
    size of 1e-6 px, so the next one, 1,700 px away, cost 1.7e9 and was dropped even with
    max_jump=1e9."""
    from robodance.pose.tracking import TrackParams

    kp = np.zeros((2, 18, 3), np.float32)
    kp[0, 2] = (10.0, 20.0, 0.9)
    kp[1, 16] = (1700.0, 900.0, 0.8)
    seq = PoseSequence(keypoints=kp, fps=30.0, image_size=(1920, 1080))
    write_openpose(seq, tmp_path / "op")
    back = read_openpose(
        tmp_path / "op", tracking=TrackParams(min_points=1, max_jump=1e9, max_scale_change=1e9)
    )
    np.testing.assert_array_equal(back.confidence, kp[..., 2])
    np.testing.assert_array_equal(back.xy[kp[..., 2] > 0], kp[..., :2][kp[..., 2] > 0])
