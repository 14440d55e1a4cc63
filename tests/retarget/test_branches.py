"""Branch choice, limit avoidance and left-right symmetry of the retargeter.

The frozen input ``tests/golden/demo_seed0.poses.npz`` is the dance ``make demo`` generated
(shipped model, seed 0, 20 s): started from home, the IK followed robodancer's right arm into a
branch with the humeral twist pressed on its limit for most of the dance. These tests pin that
the branch atlas finds the better branch, and that nothing else changes where the IK was right.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.pose.corpus import synthesize
from robodance.pose.sequence import load_poses
from robodance.retarget import forward_keypoints, load_model, retarget_poses
from robodance.retarget.branches import (
    DISTINCT,
    atlas_costs,
    build_atlases,
    distinct_best,
    find_chains,
    travel_time,
)
from robodance.retarget.ik import BoneIK, robot_bones
from robodance.retarget.lifting import BONES
from robodance.retarget.metrics import bone_angle_errors, bone_angle_errors_3d, limit_proximity, mirror_errors
from robodance.retarget.posture import Prior, neutral_posture
from robodance.retarget.symmetry import mirror_map, mirror_poses, symmetrize_poses
from robodance.robot.config import load_robot
from robodance.robot.feasibility import check_feasibility
from tests.retarget.trajectories import in_front_dance

pytest.importorskip("mink")
pytestmark = pytest.mark.xdist_group("retarget")

DEMO = Path(__file__).parents[1] / "golden" / "demo_seed0.poses.npz"
ROBOTS = ["robodancer", "marionette"]
ARM_JOINTS = {
    "robodancer": {
        "r": ["r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow"],
        "l": ["l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"],
    },
    "marionette": {
        "r": ["RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll"],
        "l": ["LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll"],
    },
}


@pytest.fixture(scope="module")
def demo() -> object:
    return load_poses(DEMO)


# --- the prior ------------------------------------------------------------------------------


def _prior(robot: str = "robodancer", held: np.ndarray | None = None) -> Prior:
    return Prior.of(
        load_robot(robot), posture_cost=0.001, limit_cost=0.05, limit_band=0.15, length=0.2, held=held
    )


def test_neutral_posture_lies_in_the_middle_half() -> None:
    for name in ROBOTS:
        cfg = load_robot(name)
        n = neutral_posture(cfg)
        quarter = 0.25 * (cfg.upper - cfg.lower)
        assert np.all(n >= cfg.lower + quarter - 1e-12) and np.all(n <= cfg.upper - quarter + 1e-12)
        inside = (cfg.home >= cfg.lower + quarter) & (cfg.home <= cfg.upper - quarter)
        np.testing.assert_array_equal(n[inside], cfg.home[inside])  # a home well inside is kept


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 9), st.floats(0.0, 1.0))
def test_limit_residual_is_zero_inside_and_full_at_the_limit(j: int, frac: float) -> None:
    p = _prior()
    q = p.neutral.copy()
    q[j] = p.lower[j] + frac * (p.upper[j] - p.lower[j])
    lim = p.residuals(q)[q.size :]
    assert np.all(lim[np.arange(q.size) != j] == 0.0)
    gap = min(q[j] - p.lower[j], p.upper[j] - q[j])
    if gap >= p.band[j]:
        assert lim[j] == 0.0
    else:  # linear through the band: the weight at the hard limit, pushing back inward
        assert abs(lim[j]) == pytest.approx(p.limit_weight[j] * (p.band[j] - gap) / p.band[j], rel=1e-9)
        assert np.sign(lim[j]) == (1.0 if q[j] - p.lower[j] < p.upper[j] - q[j] else -1.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.02, 0.98), min_size=10, max_size=10))
def test_prior_jacobian_matches_finite_differences(fracs: list[float]) -> None:
    p = _prior()
    q = p.lower + np.array(fracs) * (p.upper - p.lower)
    edges = np.concatenate([p.lower + p.band, p.upper - p.band])
    if np.min(np.abs(np.concatenate([q, q]) - edges)) < 1e-5:
        return  # the kink at a band's edge has no derivative
    h = 1e-7
    jac = p.jacobian_diagonal(q)
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = h
        fd = (p.residuals(q + dq) - p.residuals(q - dq)) / (2 * h)
        assert fd[j] == pytest.approx(jac[j], rel=1e-5, abs=1e-6)
        assert fd[q.size + j] == pytest.approx(jac[q.size + j], rel=1e-5, abs=1e-6)


def test_held_joints_keep_home_and_no_limit_cost() -> None:
    cfg = load_robot("marionette")  # its elbows' home is at a limit
    held = np.zeros(cfg.num_joints, dtype=bool)
    held[[cfg.index(j) for j in ARM_JOINTS["marionette"]["l"]]] = True
    p = _prior("marionette", held)
    np.testing.assert_array_equal(p.neutral[held], cfg.home[held])
    assert np.all(p.residuals(cfg.home)[cfg.num_joints :][held] == 0.0)
    assert not np.array_equal(p.neutral[~held], cfg.home[~held])


# --- chains and the atlas -------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_chains_are_the_arms_and_the_neck(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    bones = robot_bones(rm, BONES, {"upper_arm": 1.0, "forearm": 1.0, "head": 0.5})
    chains = find_chains(rm, bones)
    got = sorted(sorted(cfg.joint_names[j] for j in c.joints) for c in chains)
    want = [sorted(v) for v in ARM_JOINTS[robot].values()]
    neck = sorted(n for n in cfg.joint_names if not any(n in v for v in ARM_JOINTS[robot].values()))
    if neck:
        want.append(neck)
    assert got == sorted(want)
    for c in chains:  # every bone belongs to exactly one chain
        assert all(0 <= k < len(bones) for k in c.bones)
    assert sorted(k for c in chains for k in c.bones) == list(range(len(bones)))


def test_atlas_costs_equal_the_ik_objective() -> None:
    """The atlas's batched float32 cost of a cell is the IK's own objective at that pose."""
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    bones = robot_bones(rm, BONES, {"upper_arm": 1.0, "forearm": 1.0, "head": 0.5})
    ik = BoneIK(rm, bones, depth_weight=0.3, posture_cost=0.001, collision=False, limit_cost=0.05)
    chains = find_chains(rm, bones)
    atlases = build_atlases(rm, bones, chains, ik.row_weights, ik.prior_model)
    rng = np.random.default_rng(1)
    u = rng.normal(size=(1, max(b.index for b in bones) + 1, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    active = np.ones(u.shape[1], dtype=bool)
    lengths = np.array([b.length for b in bones])
    idx = [b.index for b in bones]
    targets = u[:, idx] * lengths[None, :, None] * ik.row_weights[None]
    for a in atlases:
        k = list(a.chain.bones)
        costs = atlas_costs(a, targets[:, k], active[idx][k])[0]
        for i in rng.choice(len(a.samples), 5, replace=False):
            q = ik.prior_model.neutral.copy()
            q[a.chain.joints] = a.samples[i]
            want = ik.chain_costs(q, u[0], active, [a.chain])[0]
            assert costs[i] == pytest.approx(want, rel=2e-3, abs=1e-6)


def test_distinct_best_picks_cheapest_and_far_apart() -> None:
    rng = np.random.default_rng(2)
    samples = rng.uniform(-3, 3, size=(500, 3))
    costs = rng.uniform(size=500)
    picked = distinct_best(costs, samples, 4)
    assert picked[0] == int(np.argmin(costs))
    assert costs[picked].tolist() == sorted(costs[picked].tolist())
    for a in range(len(picked)):
        for b in range(a):
            assert np.max(np.abs(samples[picked[a]] - samples[picked[b]])) > DISTINCT
    ex = samples[picked[0]]
    assert all(
        np.max(np.abs(samples[i] - ex)) > DISTINCT for i in distinct_best(costs, samples, 4, exclude=ex)
    )


# --- the demo dance: branch choice ----------------------------------------------------------


def _right_arm_error(poses: object, cfg: object, positions: np.ndarray, rm: object) -> float:
    back = forward_keypoints(cfg, positions, poses.fps, model=rm)  # type: ignore[attr-defined]
    e = bone_angle_errors(poses, back)  # type: ignore[arg-type]
    return float(np.median(np.concatenate([e["r_upper_arm"], e["r_forearm"]])))


def test_demo_right_arm_leaves_the_limit(demo: object) -> None:
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    clip = demo.slice(0, 120)  # type: ignore[attr-defined]
    yaw = cfg.index("r_shoulder_yaw")
    local = retarget_poses(clip, cfg, model=rm, branches=False)
    chosen = retarget_poses(clip, cfg, model=rm)
    # the input still shows the failure it was frozen for ...
    assert limit_proximity(local.positions, cfg.lower, cfg.upper, 0.05)[yaw] > 0.2
    # ... and the atlas's seed avoids it, fitting the image better
    assert limit_proximity(chosen.positions, cfg.lower, cfg.upper, 0.05)[yaw] < 0.02
    assert chosen.source["branches"]["seeded_chains"] >= 1
    assert _right_arm_error(clip, cfg, chosen.positions, rm) < 0.7 * _right_arm_error(
        clip, cfg, local.positions, rm
    )
    assert check_feasibility(chosen, cfg).ok


def test_demo_tracking_loss_switches_branch(demo: object) -> None:
    """Over the whole dance the IK loses the best branch once and the selector moves it back;
    the switch is a motion inside every limit (the servo tracker makes it one)."""
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    chor = retarget_poses(demo, cfg, model=rm)  # type: ignore[arg-type]
    br = chor.source["branches"]
    assert (
        br["switches"] >= 1 and br["checks"] >= br["switches"] and len(br["switch_frames"]) == br["switches"]
    )
    assert check_feasibility(chor, cfg).ok
    prox = limit_proximity(chor.positions, cfg.lower, cfg.upper, 0.05)
    assert prox.max() < 0.05
    # a hold longer than the dance never decides: no switch, and the limit hugging comes back later
    held = retarget_poses(demo, cfg, model=rm, branch_hold=60.0)  # type: ignore[arg-type]
    assert held.source["branches"]["switches"] == 0
    yaw = cfg.index("r_shoulder_yaw")
    assert limit_proximity(held.positions, cfg.lower, cfg.upper, 0.05)[yaw] > 2 * prox[yaw]


@given(st.floats(0.0, 6.0), st.floats(0.5, 8.0), st.floats(5.0, 80.0))
def test_travel_time_is_the_bang_bang_profile(d: float, v: float, a: float) -> None:
    """Rest to rest within speed and acceleration limits: the time it gives covers ``d`` (the
    area under its speed profile) and no faster profile does (``d/v`` at full speed, and the
    triangle ``2·sqrt(d/a)`` at full acceleration, are both lower bounds)."""
    t = float(travel_time(np.array([d]), np.array([v]), np.array([a]))[0])
    assert t >= d / v - 1e-12 and t >= 2.0 * np.sqrt(d / a) - 1e-12
    peak = min(v, a * t / 2.0)  # the profile's top speed: accelerate for peak/a, cruise, brake
    assert peak * (t - peak / a) == pytest.approx(d, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_branch_changes_start_where_the_travel_costs_least(robot: str) -> None:
    """12 s of corpus: the IK changes branch twice. The servos take up to seconds to carry
    an arm from one branch to the other, pointing nowhere near the dancer meanwhile; started
    earlier, where the new branch is nearest the old one, the changes cost less: the dance
    follows the dancer at least as well (image and 3-D) and stays feasible."""
    cfg = load_robot(robot)
    rm = load_model(cfg)
    poses = synthesize(1.0, 0)[0].slice(1150, 1500)  # 11.7 s with two changes of branch on each robot
    arms = ("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm")

    def errors(chor: Any) -> tuple[np.ndarray, np.ndarray]:
        back = forward_keypoints(cfg, chor.positions, poses.fps, model=rm)
        e2 = bone_angle_errors(poses, back)
        e3 = bone_angle_errors_3d(poses, back)
        return np.concatenate([e2[k] for k in arms]), np.concatenate([e3[k] for k in arms])

    at_loss = retarget_poses(poses, cfg, model=rm, branch_travel=False)
    moved = retarget_poses(poses, cfg, model=rm)
    br, old = moved.source["branches"], at_loss.source["branches"]
    assert old["switches"] >= 1 and old["moved_back"] == 0
    assert br["moved_back"] >= 1 and br["moved_back"] <= br["switches"]
    # a switch is recorded where it starts: before the loss frame the old selector used
    assert min(br["switch_frames"]) < max(old["switch_frames"])
    (a2, a3), (b2, b3) = errors(at_loss), errors(moved)
    for a, b in ((a2, b2), (a3, b3)):
        assert np.median(b) <= np.median(a) + 0.05
        assert np.percentile(b, 90) <= np.percentile(a, 90) + 0.1
    assert np.percentile(b2, 90) + np.percentile(b3, 90) < np.percentile(a2, 90) + np.percentile(a3, 90)
    assert check_feasibility(moved, cfg).ok


@pytest.mark.parametrize("robot", ROBOTS)
def test_well_posed_dances_are_unchanged_by_branches(robot: str) -> None:
    """Where the IK from home already follows the dancer, the atlas changes nothing."""
    cfg = load_robot(robot)
    rm = load_model(cfg)
    q = in_front_dance(cfg, 1, frames=150)
    poses = forward_keypoints(cfg, q, 30.0, model=rm)
    a = retarget_poses(poses, cfg, model=rm, branches=False, min_cutoff=0.0).positions
    b = retarget_poses(poses, cfg, model=rm, min_cutoff=0.0).positions
    assert np.degrees(np.abs(a - b)).max() < 0.5
    assert np.degrees(np.abs(b - q)).max() < 2.0


# --- symmetry -------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_mirror_map_reflects_the_keypoints(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    mm = mirror_map(rm)
    assert mm is not None
    np.testing.assert_array_equal(mm.partner[mm.partner], np.arange(cfg.num_joints))
    for side_r, side_l in zip(ARM_JOINTS[robot]["r"], ARM_JOINTS[robot]["l"], strict=True):
        assert mm.partner[cfg.index(side_r)] == cfg.index(side_l)
    q = np.random.default_rng(3).uniform(cfg.lower, cfg.upper, size=(20, cfg.num_joints))
    np.testing.assert_allclose(mm.apply(mm.apply(q)), q)
    a = forward_keypoints(cfg, q, 30.0, model=rm)
    b = forward_keypoints(cfg, mm.apply(q), 30.0, model=rm)
    np.testing.assert_allclose(b.keypoints_3d, mirror_poses(a).keypoints_3d, atol=1e-5)


def test_an_asymmetric_robot_has_no_mirror_map() -> None:
    cfg = load_robot("robodancer")
    rm = load_model(cfg)
    m = copy.copy(rm.model)
    j = rm.joint_ids[cfg.index("l_elbow")]
    m.jnt_axis[j] = m.jnt_axis[j] @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert mirror_map(dataclasses.replace(rm, model=m)) is None


def test_mirror_poses_is_an_involution(demo: object) -> None:
    twice = mirror_poses(mirror_poses(demo))  # type: ignore[arg-type]
    np.testing.assert_array_equal(twice.keypoints, demo.keypoints)  # type: ignore[attr-defined]


def _mirrored_setup(robot: str, demo: object) -> tuple[Any, Any, Any, Any]:
    """(config, model, mirror map, the demo's first 5 s) of a mirror-symmetric robot."""
    cfg = load_robot(robot)
    rm = load_model(cfg)
    mm = mirror_map(rm)
    assert mm is not None
    return cfg, rm, mm, demo.slice(0, 150)  # type: ignore[attr-defined]


@pytest.mark.parametrize("robot", ROBOTS)
def test_retargeting_commutes_with_mirroring(robot: str, demo: object) -> None:
    """The mirrored dancer gives the mirror-image dance (branch choices included)."""
    cfg, rm, mm, clip = _mirrored_setup(robot, demo)
    a = retarget_poses(clip, cfg, model=rm).positions
    b = retarget_poses(mirror_poses(clip), cfg, model=rm).positions
    assert mirror_errors(a, b, mm.partner, mm.sign).max() < 1e-6


@pytest.mark.parametrize("robot", ROBOTS)
def test_symmetric_dancer_gives_symmetric_arms(robot: str, demo: object) -> None:
    """Both arms of a dancer whose sides are mirror images move alike (up to detector noise)."""
    cfg, rm, mm, clip = _mirrored_setup(robot, demo)
    exact = retarget_poses(symmetrize_poses(clip), cfg, model=rm).positions
    np.testing.assert_allclose(mm.apply(exact), exact, atol=1e-6)
    noisy = retarget_poses(symmetrize_poses(clip, noise=0.003, seed=4), cfg, model=rm).positions
    err = np.degrees(np.abs(mm.apply(noisy) - noisy))
    assert np.median(err) < 1.0
