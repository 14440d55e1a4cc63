"""Metrics against closed forms: FID of Gaussians, kinetic features of known motion, jerk of a cubic."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.generate import metrics
from robodance.pose.skeleton import L_ELBOW, L_SHOULDER, L_WRIST, NECK, NOSE, R_ELBOW, R_SHOULDER, R_WRIST

FPS = 30.0


def _still(frames: int = 60) -> np.ndarray:
    """A standing pose (normalized frame), every keypoint present."""
    kp = np.zeros((frames, 18, 3), np.float32)
    kp[..., 2] = 1.0
    pose = {NOSE: (0, 0.6), R_SHOULDER: (-0.4, 0), L_SHOULDER: (0.4, 0), R_ELBOW: (-0.5, -0.5),
            L_ELBOW: (0.5, -0.5), R_WRIST: (-0.5, -1.0), L_WRIST: (0.5, -1.0), 8: (-0.2, -1), 11: (0.2, -1)}  # fmt: skip
    for j, xy in pose.items():
        kp[:, j, :2] = xy
    return kp


def test_frechet_distance_of_gaussians_matches_closed_form():
    rng = np.random.default_rng(0)
    n = 20_000
    real = rng.normal(0, 1, size=(n, 2))
    gen = rng.normal([1.0, 0.0], [2.0, 1.0], size=(n, 2))
    # Closed form for diagonal Gaussians: |dmu|^2 + sum (s_g - s_r)^2 (after z-scoring with real's stats).
    assert metrics.frechet_distance(gen, real) == pytest.approx(1.0 + 1.0, abs=0.1)
    assert metrics.frechet_distance(real[: n // 2], real[n // 2 :], ref=real) == pytest.approx(0.0, abs=0.01)


def test_frechet_distance_grows_with_shift():
    rng = np.random.default_rng(1)
    real = rng.normal(size=(200, 6))
    d = [metrics.frechet_distance(real + s, real) for s in (0.0, 0.5, 1.0, 2.0)]
    assert d[0] < 1e-6 and d[0] < d[1] < d[2] < d[3]


def test_diversity_of_a_point_set():
    ref = np.array([[0.0], [2.0]])  # mean 1, std 1
    feats = np.array([[0.0], [2.0], [4.0]])
    # z = -1, 1, 3: pairwise |dz| = 2, 4, 2 -> mean 8/3
    assert metrics.diversity(feats, ref=ref) == pytest.approx(8 / 3)
    assert metrics.diversity(feats[:1], ref=ref) == 0.0


def test_kinetic_features_of_constant_velocity():
    kp = _still(90)
    t = np.arange(90) / FPS
    kp[:, R_WRIST, 0] += 0.6 * t  # 0.6 torso/s to the right
    kp[:, R_WRIST, 1] += -0.3 * t
    f = metrics.kinetic_features(kp, FPS).reshape(len(metrics.FEATURE_JOINTS), 3)
    i = metrics.FEATURE_JOINTS.index(R_WRIST)
    np.testing.assert_allclose(f[i], [0.36, 0.09, 0.0], atol=1e-5)
    others = np.delete(f, i, axis=0)
    np.testing.assert_allclose(others, 0.0, atol=1e-9)


def test_jerk_of_a_cubic_trajectory():
    kp = _still(60)
    t = np.arange(60) / FPS
    kp[:, L_WRIST, 0] += (2.0 * t**3).astype(np.float32)  # third derivative 12 torso/s^3
    joints = [L_WRIST]
    assert metrics.jerk(kp, FPS, joints) == pytest.approx(12.0, rel=1e-2)


def test_bone_consistency():
    kp = _still(40)
    joints = list(metrics.FEATURE_JOINTS)
    assert metrics.bone_consistency(kp, joints) == pytest.approx(0.0, abs=1e-7)
    stretched = kp.copy()
    stretched[::2, R_WRIST, 1] -= 0.5  # forearm alternates 0.5 and 1.0 long
    assert metrics.bone_consistency(stretched, joints) > 0.01


def test_geometric_features_on_known_poses():
    kp = _still(10)
    names = metrics.geometric_names(metrics.FEATURE_JOINTS)
    g = dict(zip(names, metrics.geometric_features(kp, FPS, names), strict=True))
    assert g["r_wrist_below_hip"] == 0.0 and g["r_wrist_above_head"] == 0.0
    assert g["r_elbow_bent"] == 0.0  # shoulder-elbow-wrist about 169 degrees
    assert g["r_arm_straight"] == 1.0
    up = kp.copy()
    up[:5, R_WRIST, :2] = (-0.3, 1.0)  # half the frames above the head
    g2 = dict(zip(names, metrics.geometric_features(up, FPS, names), strict=True))
    assert g2["r_wrist_above_head"] == 0.5
    assert g2["r_wrist_fast"] > 0.0  # the jump in and out is fast


def test_geometric_features_need_their_joints():
    names = metrics.geometric_names([NOSE, R_WRIST])
    assert "r_wrist_above_head" in names and "r_elbow_bent" not in names
    assert NECK not in metrics.FEATURE_JOINTS  # the origin never moves


def test_next_frame_accuracy_and_copy_baseline():
    true = _still(20)
    true[:, R_WRIST, 0] += np.arange(20, dtype=np.float32) * 0.2  # moves 0.2 torso a frame
    valid = np.ones(20, bool)
    perfect = metrics.next_frame_accuracy(true, true, valid)
    assert perfect.model == 1.0 and perfect.frames == 19
    # Copying the previous frame misses only the moving wrist: 8 of 9 joints hit.
    assert perfect.copy_last == pytest.approx(8 / 9)
    off = true.copy()
    off[:, :, 0] += 1.0
    assert metrics.next_frame_accuracy(off, true, valid).model == 0.0


def test_windows():
    kp = np.zeros((10, 18, 3), np.float32)
    assert [len(w) for w in metrics.windows(kp, 4)] == [4, 4]
    assert len(metrics.windows(kp, 4, hop=2)) == 4


# -- long dances -------------------------------------------------------------------------------------

_ARMS = [R_ELBOW, R_WRIST, L_ELBOW, L_WRIST]


def _waving(frames: int, seed: int) -> np.ndarray:
    """Arms that wander smoothly and never repeat (a random walk through a smoothing kernel)."""
    rng = np.random.default_rng(seed)
    kp = _still(frames)
    walk = np.cumsum(rng.normal(0.0, 0.02, size=(frames, len(_ARMS), 2)), axis=0)
    kp[:, _ARMS, :2] += walk.astype(np.float32)
    return kp


def test_speed_profile_sees_a_dance_freeze():
    kp = _waving(900, seed=0)
    kp[600:] = kp[600]  # the last 10 s stand still
    speed = metrics.speed_profile(kp, 30.0, _ARMS, 5.0)
    assert speed.shape == (5,)  # 899 frame steps make 5 whole blocks of 150
    assert (speed[:4] > 0.1).all() and speed[4] == 0.0


def test_repetition_finds_a_loop_and_not_a_wander():
    phrase = _waving(150, seed=1)  # 5 s
    looped = np.concatenate([phrase] * 6)  # 30 s of the same 5 s phrase
    wander = _waving(900, seed=2)
    rep_loop = metrics.repetition(looped, 30.0, _ARMS)
    rep_wander = metrics.repetition(wander, 30.0, _ARMS)
    assert rep_loop.shape == rep_wander.shape == (27,)  # 4 s windows every second in 30 s
    assert np.isinf(rep_loop[:4]).all()  # the first windows have no earlier window beside them
    assert np.median(rep_loop[np.isfinite(rep_loop)]) < 0.1  # ... but then a loop: it has been danced
    assert np.median(rep_wander[np.isfinite(rep_wander)]) > 0.3  # a wander is far from its past
    # A window that recurs exactly 5 s later (aligned to the phrase) scores 0.
    assert rep_loop[5] == pytest.approx(0.0, abs=1e-6)


def test_bone_profile_sees_a_limb_grow():
    kp = _still(120)
    kp[60:, R_WRIST, :2] = kp[60:, R_ELBOW, :2] + 2.0 * (kp[60:, R_WRIST, :2] - kp[60:, R_ELBOW, :2])
    bones, lengths = metrics.bone_profile(kp, 30.0, 2.0, [NOSE, *_ARMS, R_SHOULDER, L_SHOULDER])
    assert lengths.shape == (2, len(bones)) and (R_ELBOW, R_WRIST) in bones
    k = bones.index((R_ELBOW, R_WRIST))
    assert lengths[1, k] / lengths[0, k] > 1.8
    others = [i for i in range(len(bones)) if i != k]
    np.testing.assert_allclose(lengths[1, others], lengths[0, others], rtol=1e-6)
