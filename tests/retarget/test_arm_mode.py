"""Arm mode: a single robot arm follows one of the dancer's arms (``follow``), standing up from its
base (``arm_mount = "upright"``), and matches the dancer's upper-arm and forearm directions in the
metric's view."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robodance.errors import ConfigError, UsageError
from robodance.pose.corpus import synthesize
from robodance.pose.sequence import PoseSequence
from robodance.retarget import forward_keypoints, load_model, retarget_poses
from robodance.retarget.follow import best_reachable, expressiveness, robot_arm_side
from robodance.retarget.metrics import bone_angle_errors
from robodance.robot.config import load_robot
from tests.retarget.trajectories import sideways_arms
from tests.robots import ARMS, robot_id

pytest.importorskip("mujoco")

WX250S = ARMS[0]


def _one_arm_waves(side: str, fps: float = 30.0, seconds: float = 3.0) -> PoseSequence:
    """A dancer facing the camera whose ``side`` arm sweeps from hanging to straight out
    sideways and back while the other arm hangs still."""
    t = int(fps * seconds)
    return sideways_arms({side: (0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, t))) * np.pi / 2}, fps)


def test_the_robot_arm_side_and_the_more_expressive_dancer_arm() -> None:
    assert robot_arm_side({"r_shoulder", "r_elbow", "r_wrist"}) == "r"
    assert robot_arm_side({"l_shoulder", "l_elbow"}) == "l"
    assert robot_arm_side({"l_shoulder", "l_elbow", "r_shoulder", "r_elbow"}) is None
    poses = _one_arm_waves("l")
    assert expressiveness(poses, "l", confidence=0.3) > 0.01
    assert expressiveness(poses, "r", confidence=0.3) == 0.0


@pytest.mark.parametrize("side", ["r", "l"])
def test_auto_follows_the_arm_that_moves(side: str) -> None:
    cfg = load_robot(WX250S)
    assert cfg.retarget["follow"] == "auto" and cfg.retarget["arm_mount"] == "upright"
    rm = load_model(cfg)
    poses = _one_arm_waves(side)
    chor = retarget_poses(poses, cfg, model=rm, verify=False)
    assert chor.source["followed_arm"] == ("right_arm" if side == "r" else "left_arm")
    assert chor.source["mirrored"] is (side == "l")  # the arm's keypoints are named r_
    back = forward_keypoints(cfg, chor.positions, poses.fps, model=rm)
    e = bone_angle_errors(poses, back, mirror=chor.source["mirrored"], upright=True)
    # The arm hangs, then goes out sideways: standing up, then out sideways, as the view turned
    # upside down sees it.
    assert float(np.median(e["r_upper_arm"])) < 5.0 and float(np.median(e["r_forearm"])) < 5.0
    # Following the still arm instead gives a robot that does not move.
    still = retarget_poses(
        poses, cfg, model=rm, verify=False, follow="left_arm" if side == "r" else "right_arm"
    )
    assert np.ptp(still.positions, axis=0).max() < 0.1 < np.ptp(chor.positions, axis=0).max()


def test_follow_and_mount_are_for_a_single_arm() -> None:
    cfg = load_robot("robodancer")
    (poses,) = synthesize(0.05, 0)
    with pytest.raises(
        ConfigError, match=r"follow = 'right_arm' is for a robot with one arm.*both arms"
    ) as e:
        retarget_poses(poses, cfg, follow="right_arm")
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match='arm_mount = "upright" is for a robot with one arm'):
        retarget_poses(poses, cfg, arm_mount="upright")
    with pytest.raises(UsageError, match="follow must be one of mapped, right_arm, left_arm, auto"):
        retarget_poses(poses, cfg, follow="both")
    bad = dataclasses.replace(load_robot(WX250S), retarget={"arm_mount": "sideways"})
    with pytest.raises(ConfigError, match="arm_mount must be one of hanging, upright"):
        retarget_poses(poses, bad)


def _arm_error(name: str, motion: str = "calibrated", **options: object) -> float:
    """Median of the upper-arm and forearm errors (deg) of 24 s of corpus (``motion``: its
    parameters) on arm ``name``, in the metric's view (mirrored and upside down as the dance was
    retargeted)."""
    cfg = load_robot(name)
    rm = load_model(cfg)
    (poses,) = synthesize(0.4, 0, motion=motion)
    chor = retarget_poses(poses, cfg, model=rm, verify=False, **options)
    back = forward_keypoints(cfg, chor.positions, poses.fps, model=rm)
    e = bone_angle_errors(poses, back, mirror=chor.source["mirrored"], upright=chor.source["upright"])
    return float(np.median(np.concatenate([e["r_upper_arm"], e["r_forearm"]])))


@pytest.mark.parametrize("name", ARMS, ids=robot_id)
def test_a_corpus_dance_on_an_arm_meets_the_goal(name: str) -> None:
    """Goal of issue 11 item 5, on corpus (the Kinect takes are in bench/results/robots.md):
    median error <= 5 deg between the dancer's and the arm's upper arm and forearm."""
    assert _arm_error(name) <= 5.0


def test_upright_is_what_makes_a_desk_arm_follow() -> None:
    """Followed as they are, a dancer's hanging arms point the desk arm into its table: measured
    2.4 deg upright against 20 deg hanging on this dance (trossen_wx250s). The dance is the
    hand-tuned corpus's take (generator 1), whose arms hang for much of it: on the calibrated take
    of the same seed, which holds them up or on the waist, the hanging mount too follows within
    5 deg (4.4 deg measured)."""
    hanging = _arm_error(WX250S, "hand_tuned", arm_mount="hanging")
    assert _arm_error(WX250S, "hand_tuned") <= 5.0 < hanging


@pytest.mark.parametrize("name", ARMS, ids=robot_id)
def test_the_best_reachable_pose_bounds_the_retargeter(name: str) -> None:
    """``best_reachable`` searches every pose of the joints that move the arm's keypoints (a grid
    of their limits) for the one nearest the dancer in the metric's view: no retargeter does better
    (to the grid's resolution), and on corpus both arms could meet the goal (median <= 5 deg: the
    SO-ARM100's shortfall is the retargeter's, not the arm's). Here on 6 s without the collision
    filter (fast); with it, 6 deg grid, on 24 s: WX250s 0.6 deg, SO-ARM100 1.8 deg (docs/robots.md)."""
    cfg = load_robot(name)
    rm = load_model(cfg)
    (poses,) = synthesize(0.1, 0)
    chor = retarget_poses(poses, cfg, model=rm, verify=False)
    back = forward_keypoints(cfg, chor.positions, poses.fps, model=rm)
    got = bone_angle_errors(poses, back, mirror=chor.source["mirrored"], upright=chor.source["upright"])
    best = best_reachable(poses, rm, mirror=chor.source["mirrored"], upright=chor.source["upright"],
                          step=np.radians(8.0), clear=False)  # fmt: skip
    pooled = float(np.median(np.concatenate(list(best.values()))))
    assert pooled <= float(np.median(np.concatenate([got[b] for b in best]))) + 1.0
    assert pooled <= 5.0
