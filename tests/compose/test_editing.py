"""Editable generation in the torch-free runtime: continuation, in-betweening, held keypoints."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.compose.render import render_pose, score_dancer, torso_unit
from robodance.errors import UsageError
from robodance.generate.editing import continue_from, inbetween, landing_error, min_jerk
from robodance.generate.metrics import jerk
from robodance.generate.runtime import Generator
from robodance.pose.sequence import PoseSequence


@pytest.fixture(scope="module")
def gen() -> Generator:
    return Generator.load()


def _prime(name: str = "natyarambhe") -> PoseSequence:
    d = score_dancer(0)
    return PoseSequence(keypoints=render_pose(d, name, 20, torso_unit(d)), fps=30.0, frame="normalized")


def test_inbetween_lands_on_the_target_no_jerkier_than_the_free_dance(gen: Generator) -> None:
    d = score_dancer(0)
    target = render_pose(d, "overhead", 1, torso_unit(d))[0]
    ib = inbetween(gen, _prime(), target, 75, seed=4, candidates=4)
    assert ib.poses.num_frames == 75
    assert len(ib.errors) == 4 and ib.raw_error in ib.errors
    assert ib.seed == 4 + ib.errors.index(ib.raw_error)
    assert ib.error < 1e-4 < ib.raw_error
    assert ib.jerk == pytest.approx(jerk(ib.poses.keypoints, 30.0), rel=1e-6)
    frees = [jerk(continue_from(gen, _prime(), 75, seed=4 + k).keypoints, 30.0) for k in range(4)]
    assert ib.free_jerk == pytest.approx(float(np.mean(frees)), rel=1e-6)
    assert ib.jerk <= ib.free_jerk
    # The chosen candidate is the free roll-out of its seed, corrected: the same first frame.
    free = continue_from(gen, _prime(), 75, seed=ib.seed)
    assert np.allclose(ib.poses.keypoints[0, :, :2], free.keypoints[0, :, :2], atol=1e-3)
    assert landing_error(free.keypoints[-1], target, gen.codec.joints) == pytest.approx(
        ib.raw_error, abs=1e-6
    )
    # The correction is a smooth ramp: it adds little jerk to the free roll-out's.
    assert jerk(ib.poses.keypoints, 30.0) < 1.2 * jerk(free.keypoints, 30.0) + 1.0


def test_held_keypoints_stay_where_the_prime_left_them(gen: Generator) -> None:
    prime = _prime()
    out = continue_from(gen, prime, 60, seed=1, hold=[0])  # the nose
    assert np.allclose(out.keypoints[:, 0, :2], prime.keypoints[-1, 0, :2], atol=1e-5)
    assert np.ptp(out.keypoints[:, 4, :2], axis=0).max() > 0.05  # the rest still dances
    assert out.metadata["hold"] == ["nose"]
    with pytest.raises(UsageError, match="not a COCO-18 keypoint"):
        continue_from(gen, prime, 10, seed=1, hold=[40])


def test_inbetween_refuses_what_cannot_be_done(gen: Generator) -> None:
    with pytest.raises(UsageError, match="at least 2 frames"):
        inbetween(gen, _prime(), _prime().keypoints[0], 1, seed=0)
    with pytest.raises(UsageError, match="shares no keypoint"):
        inbetween(gen, _prime(), np.zeros((18, 3), np.float32), 10, seed=0, candidates=1)


def test_min_jerk_profile() -> None:
    s = np.linspace(0, 1, 101)
    y = min_jerk(s)
    assert y[0] == 0 and y[-1] == 1 and np.all(np.diff(y) >= 0)
    assert np.allclose(y + y[::-1], 1.0)  # symmetric
