"""retarget_poses end to end: round trips on both robots, the output contract, options, noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robodance.errors import ConfigError, UsageError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import index_of
from robodance.retarget import forward_keypoints, load_model, retarget_poses
from robodance.retarget.metrics import bone_angle_errors, summarize
from robodance.robot.choreo import load_choreography, save_choreography
from robodance.robot.config import load_robot
from tests.retarget.trajectories import contact_frames, in_front_dance, min_bone_depths

pytest.importorskip("mink")

#: Seeds whose dances are well posed (checked by the preconditions below).
ROUND_TRIPS = [("robodancer", 0), ("robodancer", 4), ("marionette", 1), ("marionette", 4)]


def _to_normalized(p: PoseSequence) -> PoseSequence:
    """The same keypoints in the contract's normalised frame (neck origin, y up, torso units)."""
    xy = p.xy.astype(np.float64)
    neck = xy[:, index_of("neck")]
    hips = 0.5 * (xy[:, index_of("l_hip")] + xy[:, index_of("r_hip")])
    unit = float(np.median(np.linalg.norm(hips - neck, axis=-1)))
    out = p.keypoints.copy()
    out[..., 0] = (xy[..., 0] - neck[:, None, 0]) / unit
    out[..., 1] = -(xy[..., 1] - neck[:, None, 1]) / unit
    return PoseSequence(out, fps=p.fps, frame="normalized")


@pytest.mark.parametrize(("robot", "seed"), ROUND_TRIPS)
def test_round_trip_recovers_the_angles(robot: str, seed: int) -> None:
    """robot angles -> FK -> front-view keypoints -> retarget -> the same angles within 2°."""
    cfg = load_robot(robot)
    rm = load_model(cfg)
    q = in_front_dance(cfg, seed)
    poses = forward_keypoints(cfg, q, 30.0, model=rm)
    # Preconditions: a well-posed dance (see tests/retarget/trajectories.py).
    assert min_bone_depths(poses.keypoints_3d).min() > -0.005
    assert contact_frames(rm.model, rm.qpos_adr, q) == 0
    assert np.abs(np.diff(q, axis=0)).max() * 30 < 0.8 * cfg.max_speed.min()
    # Exact input needs no smoothing; the filter is tested on noisy input below.
    for p in (poses, _to_normalized(poses)):
        chor = retarget_poses(p, cfg, model=rm, min_cutoff=0.0)
        err = np.degrees(np.abs(chor.positions - q))
        assert err.max() < 2.0, (p.frame, err.max(axis=0).round(2))


@pytest.mark.parametrize("robot", ["robodancer", "marionette"])
def test_default_options_stay_close_on_a_round_trip(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    q = in_front_dance(cfg, 4)
    chor = retarget_poses(forward_keypoints(cfg, q, 30.0, model=rm), cfg, model=rm)
    err = np.degrees(np.abs(chor.positions - q))
    assert np.median(err) < 1.0 and np.percentile(err, 95) < 5.0, (np.median(err), np.percentile(err, 95))


def test_mirror_on_a_mirror_symmetric_robot_swaps_the_arms() -> None:
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    q = in_front_dance(cfg, 0)
    mirrored = retarget_poses(forward_keypoints(cfg, q, 30.0, model=rm), cfg, model=rm, min_cutoff=0.0,
                              mirror=True)  # fmt: skip
    other = {"l_": "r_", "r_": "l_"}
    swap = [cfg.index(other.get(n[:2], n[:2]) + n[2:]) for n in cfg.joint_names]
    expect = q[:, swap]
    expect[:, cfg.index("neck_pan")] *= -1  # looking left becomes looking right
    assert np.degrees(np.abs(mirrored.positions - expect)).max() < 2.0


@pytest.mark.parametrize("robot", ["robodancer", "marionette"])
def test_output_contract_and_servo_limits(robot: str, tmp_path: Path) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    rng = np.random.default_rng(0)
    # A dance far too fast and wide for the robot: the output must still respect every limit.
    t = np.arange(150) / 25.0
    q = cfg.lower + (cfg.upper - cfg.lower) * (
        0.5 + 0.45 * np.sin(2 * np.pi * 2.0 * t[:, None] + rng.uniform(0, 6, cfg.num_joints))
    )
    poses = forward_keypoints(cfg, q, 25.0, model=rm)
    chor = retarget_poses(poses, cfg, model=rm, source_file="dance.npz")
    assert chor.robot == robot and chor.joints == cfg.joint_names and chor.fps == 25.0
    assert chor.num_frames == 150
    assert np.all(chor.positions >= cfg.lower - 1e-9) and np.all(chor.positions <= cfg.upper + 1e-9)
    v = np.diff(chor.positions, axis=0) * 25.0
    a = np.diff(v, axis=0) * 25.0
    assert np.all(np.abs(v) <= cfg.max_speed * 0.95 + 1e-6)
    assert np.all(np.abs(a) <= cfg.max_accel * 0.95 + 1e-6)
    src = chor.source
    assert (
        src["file"] == "dance.npz"
        and src["fps"] == 25.0
        and src["frames"] == 150
        and src["frame"] == "pixels"
    )
    assert src["method"].startswith("robodance.retarget") and src["options"]["depth_weight"] == 0.3
    assert set(src["bones"]) >= {"r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm"}
    assert ("head" in src["bones"]) == (robot == "robodancer")
    out = save_choreography(tmp_path / "x.chor.json", chor)
    back = load_choreography(out)
    np.testing.assert_allclose(back.positions, chor.positions, atol=1e-6)
    assert back.source == src


def test_retargeted_dance_passes_the_feasibility_checker() -> None:
    from robodance.robot.feasibility import check_feasibility

    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    chor = retarget_poses(forward_keypoints(cfg, in_front_dance(cfg, 0), 30.0, model=rm), cfg, model=rm)
    report = check_feasibility(chor, cfg, checks=("limits", "speed", "accel", "collision"))
    assert report.ok, report.summary()


@pytest.mark.parametrize("robot", ["robodancer", "marionette"])
def test_noisy_keypoints_still_match_the_image(robot: str) -> None:
    """3 px detector noise: the robot's bones match the clean dancer's bones to a few degrees."""
    cfg = load_robot(robot)
    rm = load_model(cfg)
    q = in_front_dance(cfg, 4)
    clean = forward_keypoints(cfg, q, 30.0, model=rm)
    kp = clean.keypoints.copy()
    kp[..., :2] += np.random.default_rng(1).normal(0, 3.0, kp[..., :2].shape).astype(np.float32)
    noisy = clean.with_(keypoints=kp)
    chor = retarget_poses(noisy, cfg, model=rm)
    robot_kp = forward_keypoints(cfg, chor.positions, 30.0, model=rm)
    res = summarize(bone_angle_errors(clean, robot_kp))
    unfiltered = retarget_poses(noisy, cfg, model=rm, min_cutoff=0.0)
    res_raw = summarize(
        bone_angle_errors(clean, forward_keypoints(cfg, unfiltered.positions, 30.0, model=rm))
    )
    assert res["arms"]["median"] < 3.0, res
    assert res["arms"]["median"] < res_raw["arms"]["median"]  # the One-Euro filter helps


def test_options_are_validated() -> None:
    cfg = load_robot("marionette")
    poses = forward_keypoints(cfg, np.tile(cfg.home, (5, 1)), 30.0)
    with pytest.raises(UsageError, match="unknown retarget option 'depht'; valid: confidence, max_gap"):
        retarget_poses(poses, cfg, depht=1.0)
    with pytest.raises(UsageError, match="retarget option iterations must be an integer, got 2.5"):
        retarget_poses(poses, cfg, iterations=2.5)
    with pytest.raises(UsageError, match=r"retarget option confidence must lie in \[0, 1\], got 3"):
        retarget_poses(poses, cfg, confidence=3)
    with pytest.raises(UsageError, match="collision must be true or false"):
        retarget_poses(poses, cfg, collision=1)


def test_retarget_table_of_the_config_is_used_and_checked(tmp_path: Path) -> None:
    src = load_robot("marionette").path
    assert src is not None
    for f in src.parent.iterdir():
        (tmp_path / f.name).write_bytes(f.read_bytes())
    toml = tmp_path / "marionette.toml"
    toml.write_text(toml.read_text() + "\n[retarget]\nmirror = true\ndepth_weight = 0.5\n")
    cfg = load_robot(toml)
    poses = forward_keypoints(cfg, np.tile(cfg.home, (5, 1)), 30.0)
    chor = retarget_poses(poses, cfg)
    assert chor.source["options"]["mirror"] is True and chor.source["options"]["depth_weight"] == 0.5
    assert retarget_poses(poses, cfg, mirror=False).source["options"]["mirror"] is False  # kwargs win
    toml.write_text(toml.read_text().replace("depth_weight = 0.5", "depth_wieght = 0.5"))
    with pytest.raises(
        ConfigError, match=r"marionette.toml: \[retarget\]: unknown retarget option 'depth_wieght'"
    ):
        retarget_poses(poses, load_robot(toml))


def test_forward_keypoints_layout() -> None:
    cfg = load_robot("robodancer")
    p = forward_keypoints(cfg, np.tile(cfg.home, (3, 1)), 30.0, image_size=(1280, 720))
    assert p.frame == "pixels" and p.image_size == (1280, 720) and p.num_frames == 3
    c = p.confidence[0]
    assert c[index_of("l_knee")] == 0 and c[index_of("nose")] == 1 and c[index_of("l_ear")] == 1
    xy = p.xy[0]
    # Image right is the robot's left; the head is above the shoulders; everything fits.
    assert xy[index_of("l_shoulder"), 0] > xy[index_of("r_shoulder"), 0]
    assert xy[index_of("nose"), 1] < xy[index_of("neck"), 1]
    seen = xy[c > 0]
    assert seen.min() >= 0 and seen[:, 0].max() <= 1280 and seen[:, 1].max() <= 720
    assert p.keypoints_3d is not None and p.keypoints_3d[0, index_of("nose"), 2] > 0  # nose toward the camera
    # Arms straight up still fit in the image.
    up = cfg.home.copy()
    up[cfg.index("l_shoulder_roll")] = np.pi - 0.35
    up[cfg.index("l_elbow")] = 0.0
    assert forward_keypoints(cfg, up[None], 30.0).xy[0, index_of("l_wrist"), 1] > 0
    with pytest.raises(UsageError, match="unknown view 'side'; views: front"):
        forward_keypoints(cfg, up[None], 30.0, view="side")
    with pytest.raises(UsageError, match="positions have 3 columns but robot 'robodancer' has 10 joints"):
        forward_keypoints(cfg, np.zeros((2, 3)), 30.0)


def test_missing_arm_holds_home() -> None:
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    q = in_front_dance(cfg, 0, frames=60)
    poses = forward_keypoints(cfg, q, 30.0, model=rm)
    kp = poses.keypoints.copy()
    kp[:, index_of("l_elbow"), 2] = 0.0  # the left elbow is never detected
    chor = retarget_poses(poses.with_(keypoints=kp), cfg, model=rm, min_cutoff=0.0)
    left = [cfg.index(n) for n in ("l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow")]
    right = [cfg.index(n) for n in ("r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow")]
    np.testing.assert_allclose(chor.positions[:, left], np.tile(cfg.home[left], (60, 1)), atol=0.02)
    assert np.degrees(np.abs(chor.positions[:, right] - q[:, right])).max() < 2.0
