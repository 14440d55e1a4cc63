"""Composing: sections on the beat grid, every frame labelled, smooth joins, feasible on a robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.compose import BeatClock, compose, load_score, parse_score
from robodance.compose.blend import blend_join
from robodance.compose.labels import ADAVU_LABELS
from robodance.compose.render import mirror_keypoints
from robodance.pose.sequence import load_poses
from tests.compose.conftest import write_score

PIECE = """
[[section]]
rest = true
beats = 2

[[section]]
name = "tatta first speed"
adavu = "tatta"
variant = 1
cycles = 1

[[section]]
name = "natta second speed"
adavu = "natta"
variant = 2
laya = 2
cycles = 1

[[section]]
pose = "natyarambhe"
beats = 2

[[section]]
hold = true
beats = 2
"""


def _doc(body: str, **top: object) -> dict[str, object]:
    import tomllib

    doc = tomllib.loads('format = "robodance.score"\nversion = "1.0"\ntempo = 90\n' + body)
    doc.update(top)
    return doc


def test_sections_snap_to_the_beat_and_every_frame_is_labelled(tmp_path: Path) -> None:
    comp = compose(load_score(write_score(tmp_path / "p.score.toml", PIECE)))
    p = comp.poses
    fps, period = p.fps, 60.0 / 90
    assert [s.start_beat for s in comp.spans] == [0, 2, 10, 18, 20]
    for s in comp.spans:
        assert s.start_frame == round(s.start_beat * period * fps)
        assert np.all(p.labels["section"][s.start_frame : s.end_frame] == s.index)
        assert abs(float(p.labels["beat"][s.start_frame]) - s.start_beat) < 1.0 / (period * fps) + 1e-6
    assert p.num_frames == comp.spans[-1].end_frame == round(22 * period * fps)
    names = p.metadata["adavu_names"]
    assert names == list(ADAVU_LABELS)
    adavu = [names[c] for c in p.labels["adavu"][[s.start_frame for s in comp.spans]]]
    assert adavu == ["samapada", "tatta", "natta", "none", "none"]
    assert p.metadata["section_names"][2] == "tatta first speed"
    cb = p.labels["cycle_beat"]
    assert cb[comp.spans[1].start_frame] == 2 and cb[comp.spans[2].start_frame] == 2  # beat 10 = 3rd of adi
    hold = comp.spans[-1]
    assert np.allclose(
        p.keypoints[hold.start_frame :, :, :2], p.keypoints[hold.start_frame - 1, :, :2], atol=1e-6
    )


def test_labels_survive_the_pose_file(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    path = write_score(tmp_path / "p.score.toml", PIECE)
    code, out, err = cli("compose", path, "-o", tmp_path / "p.npz")
    assert code == 0, err
    assert "natta second speed" in out
    p = load_poses(tmp_path / "p.npz")
    comp = compose(load_score(path))
    for k in ("section", "adavu", "beat", "cycle_beat"):
        assert np.array_equal(p.labels[k], comp.poses.labels[k])
    assert p.metadata["compose"]["format"] == "robodance.compose"
    assert [s["name"] for s in p.metadata["compose"]["sections"]][1] == "tatta first speed"


def test_a_song_clock_moves_the_sections_with_its_beats() -> None:
    body = '[[section]]\nadavu = "tatta"\nbeats = 4\n[[section]]\nadavu = "natta"\nbeats = 4\n'
    score = parse_score(_doc(body))
    beats = np.array([0.5, 1.1, 1.8, 2.4, 3.2, 3.9, 4.5, 5.3, 6.0])  # a wandering tempo
    comp = compose(score, song_beats=beats)
    lead, first, second = comp.spans
    assert lead.kind == "lead-in" and lead.end_frame == round(0.5 * 30)
    assert first.start_frame == round(0.5 * 30) and second.start_frame == round(3.2 * 30)
    assert abs(float(comp.poses.labels["beat"][round(2.4 * 30)]) - 3.0) < 0.05


def test_mirror_is_the_left_right_image(tmp_path: Path) -> None:
    one = '[[section]]\nadavu = "natta"\nvariant = 3\ncycles = 1\n'
    plain = compose(parse_score(_doc(one))).poses.keypoints
    mirrored = compose(parse_score(_doc(one.replace("cycles", "mirror = true\ncycles")))).poses.keypoints
    assert np.allclose(mirrored, mirror_keypoints(plain), atol=1e-6)
    assert not np.allclose(mirrored, plain, atol=1e-2)


def test_one_side_dances_that_side_only() -> None:
    base = '[[section]]\nadavu = "natta"\nvariant = 1\ncycles = 1\nside = "{}"\n'
    kp = {s: compose(parse_score(_doc(base.format(s)))).poses.keypoints for s in ("both", "right", "left")}
    half = len(kp["both"]) // 2
    # Danced as taught, the right side comes first: "right" matches it there, "left" later.
    assert np.allclose(kp["right"][: half - 20], kp["both"][: half - 20], atol=2e-3)  # moves start early
    assert np.allclose(kp["left"][half:], kp["both"][half:], atol=2e-3)
    # Each half opens with the stretch, one stroke (20 frames at 90 bpm) long.
    assert not np.allclose(kp["right"][half : half + 20], kp["both"][half : half + 20], atol=1e-2)
    assert not np.allclose(kp["left"][:20], kp["both"][:20], atol=1e-2)


def test_amplitude_scales_the_movement() -> None:
    base = '[[section]]\nadavu = "visharu"\ncycles = 1\namplitude = {}\n'
    wrist = {a: compose(parse_score(_doc(base.format(a)))).poses.keypoints[:, 7, :2] for a in ("1.0", "0.5")}
    spread = {a: float(np.ptp(w, axis=0).max()) for a, w in wrist.items()}
    assert spread["0.5"] < 0.75 * spread["1.0"]


def test_joins_are_smooth() -> None:
    # natyarambhe straight into overhead: a big jump without the blend.
    body = '[[section]]\npose = "natyarambhe"\nbeats = 2\n[[section]]\npose = "overhead"\nbeats = 4\n'
    for blend, smooth in ((0.0, False), (2.0, True)):
        kp = compose(parse_score(_doc(body, blend=blend))).poses.keypoints
        step = float(np.abs(np.diff(kp[:, [4, 7], :2], axis=0)).max())
        assert (step < 0.1) is smooth, (blend, step)


finite = st.floats(-3, 3, allow_nan=False, width=32)


@settings(max_examples=40, deadline=None)
@given(
    before=arrays(np.float64, (3, 4), elements=finite),
    after=arrays(np.float64, (12, 4), elements=finite),
    frames=st.integers(1, 12),
)
def test_blend_continues_position_and_velocity_and_then_lets_go(before, after, frames) -> None:  # type: ignore[no-untyped-def]
    out = blend_join(before, after, frames)
    v_before = before[-1] - before[-2]
    assert np.allclose(out[0], before[-1] + v_before)  # where the motion was headed
    if frames >= 2:
        # The velocity carries over, up to the quintic's curvature over one frame:
        # |h0(1/n) - 1| <= 10/n³ of the gap and |n h1(1/n) - 1| <= 6/n² of the velocity mismatch.
        gap = before[-1] + v_before - after[0]
        vel = v_before - (after[1] - after[0])
        bound = 6.0 / frames**2 * np.abs(vel) + 10.0 / frames**3 * np.abs(gap) + 1e-9
        assert np.all(np.abs((out[1] - out[0]) - v_before) <= bound)
    assert np.allclose(out[frames:], after[frames:])


def test_beat_clock_round_trips() -> None:
    c = BeatClock(80.0, np.array([0.2, 0.9, 1.7, 2.4]))
    b = np.array([-1.0, 0.0, 0.5, 2.0, 3.0, 5.5])
    assert np.allclose(c.beat(c.time(b)), b)
    assert np.allclose(BeatClock(120.0).time([0, 1, 4]), [0.0, 0.5, 2.0])


def test_a_composed_choreography_passes_check_and_keeps_its_labels(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    from robodance.compose.labels import labels_of
    from robodance.robot.choreo import load_choreography

    path = write_score(tmp_path / "p.score.toml", PIECE)
    out = tmp_path / "p.chor.json"
    code, text, err = cli("compose", path, "--robot", "robodancer", "-o", out)
    assert code == 0, err
    assert "feasible" in text
    code, text, _ = cli("check", out)
    assert code == 0 and "no violations" in text
    chor = load_choreography(out)
    labels, names = labels_of(chor)
    comp = compose(load_score(path))
    assert chor.num_frames == comp.poses.num_frames
    assert np.array_equal(labels["section"], comp.poses.labels["section"])
    assert names["section"][3] == "natta second speed"
    assert chor.metadata["compose"]["sections"][2]["adavu"] == "natta"
    assert chor.source["kind"] == "score"


def test_a_choreography_clip_comes_back_through_its_robot(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    src = write_score(tmp_path / "src.score.toml", '[[section]]\nadavu = "natta"\nvariant = 2\nbeats = 4\n')
    assert cli("compose", src, "-o", tmp_path / "src.chor.json")[0] == 0
    body = '[[section]]\npose = "natyarambhe"\nbeats = 1\n[[section]]\nclip = { file = "src.chor.json", from = 0.5 }\n'
    comp = compose(load_score(write_score(tmp_path / "c.score.toml", body)))
    clip = comp.spans[1]
    assert clip.kind == "clip" and clip.end_beat - clip.start_beat == 3  # 2.17 s at 90 bpm: 3.25 beats
    kp = comp.poses.keypoints[clip.start_frame : clip.end_frame]
    assert np.all(kp[:, [2, 3, 4, 5, 6, 7], 2] > 0)  # the robot's arm sites
    assert np.ptp(kp[:, 4, :2], axis=0).max() > 0.1  # and they move


def test_the_same_score_gives_the_same_dance(tmp_path: Path) -> None:
    body = PIECE + '[[section]]\ngenerate = { seed = 5, end = "chest", candidates = 2 }\nbeats = 4\n'
    path = write_score(tmp_path / "p.score.toml", body)
    a, b = (compose(load_score(path)).poses for _ in range(2))
    assert np.array_equal(a.keypoints, b.keypoints)
    assert a.metadata == b.metadata
    other = compose(
        load_score(write_score(tmp_path / "q.score.toml", body.replace("seed = 5", "seed = 6")))
    ).poses
    assert not np.array_equal(a.keypoints, other.keypoints)
