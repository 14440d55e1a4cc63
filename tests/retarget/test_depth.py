"""Retargeting from 3-D points: the depth the image cannot tell comes from keypoints_3d."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.errors import FormatError, UsageError
from robodance.pose.skeleton import index_of
from robodance.retarget import forward_keypoints, load_model, retarget_poses
from robodance.retarget.lifting import BONES, with_3d_depth
from robodance.retarget.metrics import bone_angle_errors, bone_angle_errors_3d
from robodance.robot.config import load_robot
from tests.retarget.trajectories import FRONTAL, RANGES, smooth_random

ARMS = ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm")


def _behind_dance(seed: int = 3, frames: int = 240) -> np.ndarray:
    """robodancer: a frontal second, then arms swinging in front of *and behind* the body
    (shoulder pitch below 0 takes the upper arm behind)."""
    cfg = load_robot("robodancer")
    ranges = dict(RANGES["robodancer"])
    ranges["r_shoulder_pitch"] = ranges["l_shoulder_pitch"] = (-0.9, 0.9)
    lo = np.array([ranges[j][0] for j in cfg.joint_names])
    hi = np.array([ranges[j][1] for j in cfg.joint_names])
    q = smooth_random(np.random.default_rng(seed), lo, hi, frames, 30.0, fmax=0.3)
    frontal = q[0].copy()
    for j, v in FRONTAL["robodancer"].items():
        frontal[cfg.index(j)] = v
    w = np.clip(2.0 - np.arange(frames) / 30.0, 0.0, 1.0)[:, None]
    return np.asarray(w * frontal + (1 - w) * q)


def test_3d_points_give_the_depth_the_prior_gets_wrong() -> None:
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    q = _behind_dance()
    poses = forward_keypoints(cfg, q, 30.0, model=rm)
    assert poses.keypoints_3d is not None
    k3 = poses.keypoints_3d
    behind = k3[:, index_of("r_elbow"), 2] < k3[:, index_of("r_shoulder"), 2] - 0.03
    assert behind.mean() > 0.15  # the dance really goes behind the body
    auto = retarget_poses(poses, cfg, model=rm, verify=False)
    prior = retarget_poses(poses, cfg, model=rm, verify=False, depth="prior")
    assert auto.source["depth"]["source"] == "3d" and auto.source["depth"]["share_3d"] == 1.0
    assert auto.source["depth"]["weight"] == 0.3
    assert prior.source["depth"] == {"source": "prior", "share_3d": 0.0, "weight": 0.3}
    err = {}
    for name, chor in (("auto", auto), ("prior", prior)):
        back = forward_keypoints(cfg, chor.positions, 30.0, model=rm)
        e3 = np.concatenate([v for k, v in bone_angle_errors_3d(poses, back).items() if k in ARMS])
        e2 = np.concatenate([v for k, v in bone_angle_errors(poses, back).items() if k in ARMS])
        err[name] = (float(np.median(e3)), float(np.percentile(e3, 90)), float(np.median(e2)))
    assert err["auto"][0] < 2.0 and err["auto"][1] < 6.0, err
    assert err["prior"][1] > 20.0, err  # the prior puts the arm in front where it was behind
    assert err["auto"][2] <= err["prior"][2] + 0.2, err  # the front view is not given up for it


def test_in_plane_direction_is_kept_and_depth_taken_from_3d() -> None:
    rng = np.random.default_rng(0)
    t = 50
    points = rng.normal(size=(t, 18, 2))
    lengths = {"upper_arm": 3.0, "forearm": 3.0, "head": 3.0}
    prior = rng.normal(size=(t, len(BONES), 3))
    d3 = rng.normal(size=(t, len(BONES), 3))
    d3 /= np.linalg.norm(d3, axis=-1, keepdims=True)
    known = rng.uniform(size=(t, len(BONES))) < 0.7
    out = with_3d_depth(prior, points, lengths, d3, known)
    np.testing.assert_array_equal(out[~known], prior[~known])
    for k, b in enumerate(BONES):
        img = points[:, index_of(b.child)] - points[:, index_of(b.parent)]
        long = known[:, k] & (np.linalg.norm(img, axis=-1) > 0.15 * 3.0)
        np.testing.assert_allclose(np.linalg.norm(out[long, k], axis=-1), 1.0)
        np.testing.assert_allclose(out[long, k, 0], d3[long, k, 0])  # sin of the lean from 3-D
        cross = out[long, k, 1] * img[long, 1] - out[long, k, 2] * img[long, 0]
        np.testing.assert_allclose(cross, 0.0, atol=1e-12)  # the image direction kept ...
        assert np.all(np.sum(out[long, k, 1:] * img[long], axis=-1) > 0)  # (same way, not reversed)
        short = known[:, k] & ~long
        np.testing.assert_array_equal(out[short, k], d3[short, k])  # ... unless it points at the camera


def test_depth_option() -> None:
    cfg = load_robot("robodancer")
    poses = forward_keypoints(cfg, np.tile(cfg.home, (20, 1)), 30.0)
    flat = poses.with_(keypoints_3d=None)
    assert retarget_poses(flat, cfg, verify=False).source["depth"]["source"] == "prior"
    with pytest.raises(FormatError, match="depth=3d, but the poses have no 3-D points"):
        retarget_poses(flat, cfg, depth="3d")
    with pytest.raises(
        UsageError, match="retarget option depth must be one of auto, 3d, lifter, prior, got 'sonar'"
    ):
        retarget_poses(poses, cfg, depth="sonar")
    with pytest.raises(
        UsageError, match="retarget option depth must be one of auto, 3d, lifter, prior, got 1.0"
    ):
        retarget_poses(poses, cfg, depth=1.0)


def test_cli_depth_option(tmp_path, cli) -> None:  # type: ignore[no-untyped-def]
    from robodance.pose.sequence import save_poses
    from robodance.robot.choreo import load_choreography
    from tests.conftest import assert_one_line_error

    cfg = load_robot("robodancer")
    dance = save_poses(tmp_path / "d.npz", forward_keypoints(cfg, np.tile(cfg.home, (15, 1)), 30.0))
    out = tmp_path / "d.chor.json"
    code, _, err = cli("retarget", dance, "-o", out, "--set", "depth=prior", "-q")
    assert code == 0, err
    assert load_choreography(out).source["depth"]["source"] == "prior"
    code, _, err = cli("retarget", dance, "-o", tmp_path / "x.chor.json", "--set", "depth=sonar")
    assert code == 2
    assert_one_line_error(err, "retarget option depth must be one of auto, 3d, lifter, prior, got 'sonar'")
    assert not (tmp_path / "x.chor.json").exists()
