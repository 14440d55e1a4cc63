from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from robodance.errors import FormatError, UsageError
from robodance.pose.bvh import (
    choose_joint_map,
    detect_unit_scale,
    forward_kinematics,
    load_joint_map,
    parse_bvh,
    read_bvh,
    read_bvh_poses,
)
from robodance.pose.camera import Camera
from robodance.pose.skeleton import index_of
from tests.pose import samples

SHOULDERS = (index_of("r_shoulder"), index_of("l_shoulder"))


def _chain(order: tuple[str, ...], angles: tuple[float, ...], offset: tuple[float, float, float]) -> str:
    chans = " ".join(order)
    vals = " ".join(f"{a:.10f}" for a in angles)
    return (
        f"HIERARCHY\nROOT A\n{{\n OFFSET 0 0 0\n CHANNELS {len(order)} {chans}\n End Site\n {{\n"
        f"  OFFSET {offset[0]!r} {offset[1]!r} {offset[2]!r}\n }}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.04\n{vals}\n"
    )


@settings(max_examples=60, deadline=None)
@given(
    order=st.permutations(["X", "Y", "Z"]),
    angles=st.tuples(*[st.floats(-180, 180)] * 3),
    offset=st.tuples(*[st.floats(-10, 10)] * 3),
)
def test_fk_matches_intrinsic_euler(
    order: list[str], angles: tuple[float, ...], offset: tuple[float, ...]
) -> None:
    # BVH rotation channels multiply left to right in listed order: intrinsic rotations, which
    # scipy spells with upper-case axes.
    text = _chain(tuple(f"{a}rotation" for a in order), angles, offset)  # type: ignore[arg-type]
    bvh = parse_bvh(text)
    pos = forward_kinematics(bvh)
    expected = Rotation.from_euler("".join(order), angles, degrees=True).apply(offset)
    np.testing.assert_allclose(pos[0, 1], expected, atol=1e-9)
    assert bvh.names == ("A", "A_End")
    assert bvh.fps == pytest.approx(25.0)


def test_fk_chain_and_positions_in_any_order() -> None:
    text = (
        "HIERARCHY\nROOT R\n{\n OFFSET 1 0 0\n CHANNELS 4 Yposition Zrotation Xposition Zposition\n"
        " JOINT B\n {\n  OFFSET 2 0 0\n  CHANNELS 1 Zrotation\n  End Site\n  {\n   OFFSET 3 0 0\n  }\n }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n0 0 0 0 0\n5 90 1 2 90\n"
    )
    pos = forward_kinematics(parse_bvh(text))
    np.testing.assert_allclose(pos[0], [[1, 0, 0], [3, 0, 0], [6, 0, 0]], atol=1e-12)
    # Frame 2: root at offset + (x=1, y=5, z=2) = (2, 5, 2), rotated 90° about z; B adds 90° more.
    np.testing.assert_allclose(pos[1], [[2, 5, 2], [2, 7, 2], [-1, 7, 2]], atol=1e-12)


def test_kinect_layout_maps_by_bone_length(tmp_path: Path) -> None:
    path = samples.write_bvh(tmp_path / "k.bvh", samples.kinect_spec(), samples.kinect_rows())
    bvh = read_bvh(path)
    name, idx = choose_joint_map(bvh)
    assert name == "kinect"
    assert bvh.names[idx[index_of("r_elbow")][0]] == "RightArm"
    assert bvh.names[idx[index_of("r_wrist")][0]] == "RightForeArm"
    assert detect_unit_scale(bvh) == (0.01, "cm")
    seq = read_bvh_poses(path)
    assert seq.metadata["joint_map"] == "kinect" and seq.metadata["bvh_units"] == "cm"
    assert seq.frame == "pixels" and seq.image_size == (640, 480) and seq.num_frames == 40
    conf = seq.confidence
    assert np.all(conf[:, :14] == 1.0) and np.all(conf[:, 14:] == 0.0)  # eyes and ears missing
    xy = seq.xy
    # Front view: the dancer's right shoulder is on the image's left, the head above the neck.
    assert np.all(xy[:, SHOULDERS[0], 0] < xy[:, SHOULDERS[1], 0])
    assert np.all(xy[:, index_of("nose"), 1] < xy[:, index_of("neck"), 1])
    assert np.all(xy[:, index_of("neck"), 1] < xy[:, index_of("r_hip"), 1])
    # Neck = midpoint of the shoulders; 3-D in metres: shoulder width 2 x 20 cm.
    k3 = seq.keypoints_3d
    assert k3 is not None
    np.testing.assert_allclose(k3[:, 1], k3[:, list(SHOULDERS)].mean(axis=1), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(k3[:, 2] - k3[:, 5], axis=-1), 0.40, atol=1e-5)
    # Upper arm (shoulder -> elbow) is 28 cm in the file.
    np.testing.assert_allclose(np.linalg.norm(k3[:, 3] - k3[:, 2], axis=-1), 0.28, atol=1e-5)
    # The camera looks at the dancer from 4 m: all points in front, at about 4 m depth.
    assert np.all(k3[:, :14, 2] < 0)
    assert np.mean(k3[:, :14, 2]) == pytest.approx(-4.0, abs=0.3)
    # Fitted into the image with the margin.
    assert xy[:, :14].min() >= 0 and xy[:, :14, 0].max() <= 640 and xy[:, :14, 1].max() <= 480


def test_cmu_layout_and_views(tmp_path: Path) -> None:
    path = samples.write_bvh(tmp_path / "c.bvh", samples.cmu_spec(), samples.cmu_rows())
    front = read_bvh_poses(path)
    assert front.metadata["joint_map"] == "cmu"
    r, left_ = SHOULDERS
    assert np.all(front.xy[:, r, 0] < front.xy[:, left_, 0])
    back = read_bvh_poses(path, view="back")
    assert np.all(back.xy[:, r, 0] > back.xy[:, left_, 0])
    left = read_bvh_poses(path, view="left", camera=Camera(projection="orthographic"))
    # From the dancer's left the shoulders line up along the view axis.
    assert np.allclose(left.xy[:, r, 0], left.xy[:, left_, 0], atol=1e-3)
    assert left.keypoints_3d is not None
    assert np.all(left.keypoints_3d[:, left_, 2] > left.keypoints_3d[:, r, 2])  # left nearer the camera
    above = read_bvh_poses(path, camera=Camera(pitch=60))
    # Seen from above, the head projects nearer the feet than in the front view.
    span = lambda s: s.xy[0, index_of("r_ankle"), 1] - s.xy[0, index_of("nose"), 1]  # noqa: E731
    assert (
        span(above) / above.metadata["camera"]["focal_px"]
        < span(front) / front.metadata["camera"]["focal_px"]
    )


def test_orthographic_keeps_proportions(tmp_path: Path) -> None:
    path = samples.write_bvh(tmp_path / "c.bvh", samples.cmu_spec(), samples.cmu_rows())
    seq = read_bvh_poses(path, camera=Camera(projection="orthographic", focal=500.0, image_size=(800, 800)))
    xy = seq.xy[0]
    # CMU sample: shoulder joints 2 x (3 + 16) cm apart, frontal plane: 0.38 m at 500 px/m.
    assert np.linalg.norm(xy[2] - xy[5]) == pytest.approx(0.38 * 500, rel=1e-5)
    assert seq.metadata["camera"]["focal_px"] == 500.0


def test_fps_resample_and_units_override(tmp_path: Path) -> None:
    path = samples.write_bvh(tmp_path / "k.bvh", samples.kinect_spec(), samples.kinect_rows(30))
    seq = read_bvh_poses(path, fps=15)
    assert seq.fps == 15 and seq.num_frames == 15
    metres = read_bvh_poses(path, units="m", camera=Camera(projection="orthographic"))
    assert metres.keypoints_3d is not None
    np.testing.assert_allclose(
        np.linalg.norm(metres.keypoints_3d[0, 2] - metres.keypoints_3d[0, 5]), 40.0, rtol=1e-5
    )
    with pytest.raises(UsageError, match="unknown units 'furlong'"):
        read_bvh_poses(path, units="furlong")
    with pytest.raises(UsageError, match="unknown view 'top'"):
        read_bvh_poses(path, view="top")


def test_joint_map_files(tmp_path: Path) -> None:
    path = samples.write_bvh(tmp_path / "k.bvh", samples.kinect_spec(), samples.kinect_rows(5))
    jm = tmp_path / "map.toml"
    jm.write_text('neck = "Neck"\nnose = ["Head", "Neck"]\nr_wrist = "RightForeArm"\n')
    seq = read_bvh_poses(path, joint_map=jm)
    present = seq.confidence[0] > 0
    assert present.sum() == 3 and present[index_of("r_wrist")]
    assert seq.metadata["joint_map"] == str(jm)
    js = tmp_path / "map.json"
    js.write_text(json.dumps({"neck": "Neck", "r_wrist": "RightWrist"}))
    with pytest.raises(
        FormatError, match=r"joint 'RightWrist' \(for r_wrist\) is not in .*k\.bvh; its joints are: Hips, "
    ):
        read_bvh_poses(path, joint_map=js)
    js.write_text(json.dumps({"tail": "Hips"}))
    with pytest.raises(FormatError, match="unknown keypoint 'tail'; valid: nose, neck"):
        load_joint_map(js)
    js.write_text("{not json")
    with pytest.raises(FormatError, match="not a valid joint map"):
        load_joint_map(js)
    with pytest.raises(UsageError, match="unknown joint map 'mixamo'"):
        read_bvh_poses(path, joint_map="mixamo")
    # From Python a mapping works too; a bare string is one joint.
    seq = read_bvh_poses(path, joint_map={"neck": "Neck", "nose": ("Head",)})
    assert seq.metadata["joint_map"] == "custom" and (seq.confidence[0] > 0).sum() == 2
    # Case and a namespace prefix do not matter for the built-in maps.
    text = samples.bvh_text(samples.cmu_spec(), samples.cmu_rows(2)).replace("JOINT ", "JOINT mixamorig:")
    mixamo = tmp_path / "mx.bvh"
    mixamo.write_text(text)
    assert read_bvh_poses(mixamo).metadata["joint_map"] == "cmu"


def test_no_builtin_map_fits(tmp_path: Path) -> None:
    p = tmp_path / "x.bvh"
    p.write_text(_chain(("Zrotation",), (0.0,), (1, 0, 0)))
    with pytest.raises(
        FormatError, match=r"no built-in joint map .* fits its joints \(A\); give one with --joint-map"
    ):
        read_bvh_poses(p)


GOOD = samples.bvh_text(samples.kinect_spec(), samples.kinect_rows(3))


def _lines(text: str) -> list[str]:
    return text.split("\n")


def _edit_row(text: str, k: int, edit: Callable[[str], str]) -> str:
    """``text`` with MOTION row k (0-based) replaced by ``edit(row)``."""
    lines = _lines(text)
    i = _motion_line(k) - 1
    return "\n".join([*lines[:i], edit(lines[i]), *lines[i + 1 :]])


def _motion_line(k: int) -> int:
    """1-based line number of MOTION row k (0-based) in GOOD."""
    return _lines(GOOD).index("MOTION") + 4 + k


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: "", "empty file"),
        (lambda t: "hello\n", r":1: not a BVH file: expected HIERARCHY"),
        (lambda t: t.replace("Frames: 3", "Frames: 4"), "Frames says 4 but the file has 3 frame rows"),
        (lambda t: t.replace("Frames: 3", "Frames: 2"), "Frames says 2 but the file has 3 frame rows"),
        (lambda t: t[: t.rindex(" ", 0, len(t) - 40)], "truncated mid-frame"),
        (lambda t: t.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation Wrotation", 1),
         "unknown channel 'Wrotation'; valid: Xposition"),
        (lambda t: t.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 2 Zrotation Xrotation", 1),
         rf":{_motion_line(0)}: frame 1 has \d+ values, expected \d+"),
        (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation", 1), "CHANNELS says 4 but lists 3"),
        (lambda t: t.replace("Frame Time: 0.03333333", "Frame Time: 0"), r"Frame Time must be > 0 s \(fps > 0\)"),
        (lambda t: t.replace("Frame Time: 0.03333333", "Frame Time: -0.5"), r"Frame Time must be > 0 s"),
        (lambda t: t.replace("MOTION", "MOTON"), "unknown keyword 'MOTON'"),
        (lambda t: t[: t.index("MOTION")], "file ends inside HIERARCHY"),
        (lambda t: t.replace("OFFSET 0 0 12", "OFFSET 0 zero 12"), "OFFSET must be numbers"),
        (lambda t: t.replace("OFFSET 0 0 12", "OFFSET 0 nan 12"), "OFFSET contains NaN"),
        (lambda t: t.replace("OFFSET 0 0 12", ""), "joint 'Spine' has no OFFSET"),
        (lambda t: _edit_row(t, 1, lambda r: "nan " + r.split(" ", 1)[1]),
         rf":{_motion_line(1)}: frame 2 contains NaN or infinity"),
        (lambda t: _edit_row(t, 2, lambda r: "x" + r),
         rf":{_motion_line(2)}: frame 3: 'x[-0-9.]+' is not a number"),
        (lambda t: t.replace("JOINT Neck", "JOINT Spine"), "joint name 'Spine' used twice"),
        (lambda t: t.replace("Frames: 3", "Frames: three"), "frame count must be an integer"),
    ],
)  # fmt: skip
def test_bad_bvh(tmp_path: Path, mutate, message: str) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "bad.bvh"
    p.write_text(mutate(GOOD))
    with pytest.raises(FormatError, match=message) as e:
        read_bvh(p)
    assert str(p) in str(e.value)


@pytest.mark.data
def test_real_kinect_data_if_present() -> None:
    from tests.conftest import SHARED_DATA

    files = sorted((SHARED_DATA / "bvh").glob("*.bvh")) if SHARED_DATA.exists() else []
    if not files:
        pytest.skip(f"shared Kinect data not at {SHARED_DATA}")
    seq = read_bvh_poses(files[0])
    assert seq.metadata["joint_map"] == "kinect"
    assert seq.metadata["bvh_units"] == "cm"
    k3 = seq.keypoints_3d
    assert k3 is not None
    # The README's claim, checked by bone lengths: shoulder->elbow and elbow->wrist are both arm
    # bones of about 33 cm (RightShoulder->RightArm, RightArm->RightForeArm).
    upper = np.linalg.norm(k3[:, 3] - k3[:, 2], axis=-1)
    fore = np.linalg.norm(k3[:, 4] - k3[:, 3], axis=-1)
    assert 0.25 < upper.mean() < 0.40 and 0.25 < fore.mean() < 0.40


def _scaled(spec: samples.Spec, factor: float) -> samples.Spec:
    name, off, ch, kids = spec
    return (name, tuple(v * factor for v in off), ch, [_scaled(k, factor) for k in kids])  # type: ignore[return-value]


@settings(max_examples=40, deadline=None)
@given(height=st.floats(1.25, 2.05), unit=st.sampled_from(["m", "cm", "mm", "in", "cmu"]))
def test_units_guessed_from_a_human_height(height: float, unit: str) -> None:
    from robodance.pose.bvh import UNIT_SCALES, skeleton_height

    base = parse_bvh(samples.bvh_text(samples.cmu_spec(), samples.cmu_rows(1)))
    metres = skeleton_height(base) * 0.01  # the sample is in cm
    spec = _scaled(samples.cmu_spec(), height / metres / UNIT_SCALES[unit] * 0.01)
    bvh = parse_bvh(samples.bvh_text(spec, samples.cmu_rows(1) * 0))
    scale, name = detect_unit_scale(bvh)
    assert name == unit and scale == UNIT_SCALES[unit]
    assert skeleton_height(bvh) * scale == pytest.approx(height, rel=1e-4)


def test_cmu_file_of_28_units_is_read_in_cmu_units(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    # A CMU conversion 28 units tall came out 0.28 m under the old "H <= 300: cm" rule.
    base = parse_bvh(samples.bvh_text(samples.cmu_spec(), samples.cmu_rows(1)))
    from robodance.pose.bvh import skeleton_height

    spec = _scaled(samples.cmu_spec(), 28.0 / skeleton_height(base))
    path = samples.write_bvh(tmp_path / "cmu.bvh", spec, samples.cmu_rows(3) * 0)
    with caplog.at_level("INFO", logger="robodance.pose.bvh"):
        seq = read_bvh_poses(path)
    assert seq.metadata["bvh_units"] == "cmu"
    assert any("units guessed as cmu: the skeleton is 1.58 m tall" in r.getMessage() for r in caplog.records)
    # Nothing human-sized: the nearest guess, with a warning that says to give --units.
    tiny = samples.write_bvh(
        tmp_path / "tiny.bvh", _scaled(samples.cmu_spec(), 0.001), samples.cmu_rows(2) * 0
    )
    caplog.clear()
    with caplog.at_level("WARNING", logger="robodance.pose.bvh"):
        read_bvh_poses(tiny)
    assert any("no unit makes the skeleton" in r.getMessage() and "give --units" in r.getMessage()
               for r in caplog.records)  # fmt: skip


def test_daz_poser_joint_map(tmp_path: Path) -> None:
    spec = samples.daz_spec()
    rows = np.zeros((10, samples.channel_count(spec)))
    rows[:, 0:3] = [0.0, 100.0, 0.0]
    path = samples.write_bvh(tmp_path / "daz.bvh", spec, rows)
    bvh = read_bvh(path)
    name, idx = choose_joint_map(bvh)
    assert name == "daz"
    for kp, joint in (("r_shoulder", "rShldr"), ("r_elbow", "rForeArm"), ("r_wrist", "rHand"),
                      ("l_hip", "lThigh"), ("l_knee", "lShin"), ("l_ankle", "lFoot"), ("nose", "head")):  # fmt: skip
        assert [bvh.names[i] for i in idx[index_of(kp)]] == [joint]
    seq = read_bvh_poses(path)
    assert seq.metadata["joint_map"] == "daz" and seq.metadata["bvh_units"] == "cm"
    # The toes (rToe, 12 cm in front of the ankle) vote: the labels agree with the body.
    assert seq.metadata["sides"]["anatomy"]["cues"]["feet"]["agree"] == 1.0
    assert np.all(seq.xy[:, SHOULDERS[0], 0] < seq.xy[:, SHOULDERS[1], 0])
    assert seq.keypoints_3d is not None
    np.testing.assert_allclose(np.linalg.norm(seq.keypoints_3d[:, 3] - seq.keypoints_3d[:, 2], axis=-1), 0.28,
                               atol=1e-5)  # fmt: skip
