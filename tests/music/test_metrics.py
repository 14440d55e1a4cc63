from __future__ import annotations

import math

import numpy as np
import pytest

from robodance.music.metrics import (
    BAS_SIGMA,
    beat_alignment_score,
    dance_bas,
    joint_speed,
    motion_beats,
)
from tests.music.helpers import stroke_dance


def test_bas_by_hand() -> None:
    # Beat 1 has a motion beat on it, beat 2 one 50 ms (one sigma) away, beat 3 none near.
    score = beat_alignment_score([1.0, 2.05, 9.0], [1.0, 2.0, 3.0])
    assert pytest.approx(0.05) == BAS_SIGMA
    expected = (1.0 + math.exp(-0.5) + math.exp(-(6.0**2) / (2 * 0.05**2))) / 3
    assert score == pytest.approx(expected, rel=1e-12)


def test_bas_uses_the_nearest_motion_beat() -> None:
    # 2.0 is 0.1 from 1.9 and 0.02 from 2.02: the nearer counts, wherever it sits in the list.
    assert beat_alignment_score([2.02, 1.9], [2.0]) == pytest.approx(math.exp(-(0.02**2) / (2 * 0.05**2)))


def test_bas_edge_cases() -> None:
    assert beat_alignment_score([], [1.0, 2.0]) == 0.0
    assert math.isnan(beat_alignment_score([1.0], []))
    assert beat_alignment_score([5.0], [5.0]) == 1.0
    # The span drops music beats outside the dance.
    assert beat_alignment_score([1.0], [1.0, 100.0], span=(0.0, 10.0)) == 1.0
    assert beat_alignment_score([1.0], [1.0, 1.1], sigma=0.1) == pytest.approx((1 + math.exp(-0.5)) / 2)


def test_joint_speed_by_hand() -> None:
    # One keypoint moving 2 units per frame in x at 10 fps: 20 units/s everywhere.
    xy = np.zeros((5, 1, 2))
    xy[:, 0, 0] = 2.0 * np.arange(5)
    np.testing.assert_allclose(joint_speed(xy, 10.0), 20.0)


def test_joint_speed_leaves_out_missing_points() -> None:
    xy = np.zeros((5, 2, 2))
    xy[:, 0, 0] = np.arange(5)  # 1 unit/frame
    xy[2, 1] = 1000.0  # garbage while missing
    conf = np.ones((5, 2))
    conf[2, 1] = 0.0
    speed = joint_speed(xy, 1.0, conf)
    # Frames 1..3 see point 1 missing in themselves or a neighbour: only point 0 counts.
    np.testing.assert_allclose(speed[1:4], 1.0)
    np.testing.assert_allclose(speed[[0, 4]], 0.5)  # both points, the second still


@pytest.mark.parametrize(("fps", "jitter", "tolerance"), [(30.0, 0.0, 0.035), (60.0, 0.0, 0.035),
                                                         (30.0, 0.2, 0.05), (60.0, 0.2, 0.05)])  # fmt: skip
def test_motion_beats_are_the_stroke_ends(fps: float, jitter: float, tolerance: float) -> None:
    # The 83 ms smoothing pulls a minimum toward the slower of the two strokes around it (strokes
    # of equal length still cover different distances): by up to 2 frames at 60 fps for regular
    # strokes, and by less than one BAS sigma (50 ms) for strokes of +-20 % length.
    poses, strokes = stroke_dance(20.0, fps=fps, period=0.6, jitter=jitter, seed=2)
    found = motion_beats(poses.xy, fps, poses.confidence)
    inner = strokes[(strokes > 0.5) & (strokes < 19.5)]
    nearest = np.abs(found[None, :] - inner[:, None]).min(axis=1)
    assert nearest.max() <= tolerance + 1e-9


def test_dance_bas_of_a_dance_on_its_own_strokes_and_off_them() -> None:
    poses, strokes = stroke_dance(20.0, period=0.5, jitter=0.0, seed=1)
    assert dance_bas(poses, strokes[1:]) > 0.95
    assert dance_bas(poses, strokes[1:] + 0.25) < 0.05  # half a stroke late: nothing lands


def test_beat_f_measure_as_mir_eval_defines_it() -> None:
    from robodance.music.metrics import beat_f_measure

    ref = np.arange(0.0, 30.0, 0.5)
    assert beat_f_measure(ref, ref) == 1.0
    assert beat_f_measure(ref, ref + 0.069) == 1.0  # inside ±70 ms
    assert beat_f_measure(ref, ref + 0.071) == 0.0
    assert beat_f_measure(ref, ref + 0.25) == 0.0  # the off-beats
    assert beat_f_measure(ref, ref[::2]) == pytest.approx(2 * 1.0 * 0.5 / 1.5)  # half tempo
    # beats before 5 s do not count, on either side
    assert beat_f_measure(ref, np.concatenate([ref[:10] + 0.25, ref[10:]])) == 1.0
    assert beat_f_measure([], []) == 1.0 and beat_f_measure(ref, []) == 0.0
    # each true beat is matched once: two detections near one beat are one hit and one false alarm
    two = np.sort(np.concatenate([ref, ref[ref >= 5] + 0.03]))
    hits = np.sum(ref >= 5)
    assert beat_f_measure(ref, two) == pytest.approx(2 * (hits / (2 * hits)) * 1.0 / (0.5 + 1.0))


def test_sam_accuracy() -> None:
    from robodance.music.metrics import sam_accuracy

    beats = np.arange(0.0, 40.0, 0.5)
    sams = beats[::8]
    assert sam_accuracy(sams, beats, sams) == 1.0
    assert sam_accuracy(sams, beats, beats[2::8]) == 0.0  # shifted by an anga
    assert sam_accuracy(sams, beats, sams[::2]) == pytest.approx(0.5, abs=0.1)
