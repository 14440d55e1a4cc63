"""Every built-in robot model: Menagerie-style checks plus "the MJCF matches its config".

Mirrors mujoco_menagerie's ``test/model_test.py`` (every ``scene*.xml`` loads and steps 1 s under
pseudorandom control with no ``data.warning``) and ``model_dir_test.py`` (each folder has README,
LICENSE, CHANGELOG, scene and config), and adds robodance's own contract: the MJCF and the TOML
agree on joints, actuators, ranges and keypoint sites (see ``robodance.robot.model``).
"""

from __future__ import annotations

import copy
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import ConfigError
from robodance.pose.skeleton import KEYPOINT_NAMES
from robodance.robot.config import builtin_robot_dir, list_builtin_robots, load_robot
from robodance.robot.model import load_model, measure_servo_lag

mujoco = pytest.importorskip("mujoco")

ROBOTS = list_builtin_robots()
SCENES = [(r, p.name) for r in ROBOTS for p in sorted((builtin_robot_dir() / r).glob("scene*.xml"))]


def test_at_least_two_differently_built_robots() -> None:
    assert {"robodancer", "marionette"} <= set(ROBOTS)
    a, b = (load_robot(n) for n in ("robodancer", "marionette"))
    assert set(a.joint_names).isdisjoint(b.joint_names)
    assert a.num_joints != b.num_joints


@pytest.mark.parametrize("robot", ROBOTS)
def test_folder_has_menagerie_files(robot: str) -> None:
    folder = builtin_robot_dir() / robot
    for name in ("README.md", "LICENSE", "CHANGELOG.md", "scene.xml", f"{robot}.toml", f"{robot}.xml"):
        assert (folder / name).is_file(), f"{folder} lacks {name}"
    # CHANGELOG entries are dated (Menagerie convention).
    assert re.search(r"^## \[?\d{4}-\d{2}-\d{2}", (folder / "CHANGELOG.md").read_text(), re.M)
    # The scene includes the robot file and adds a front camera.
    scene = (folder / "scene.xml").read_text()
    assert f'<include file="{robot}.xml"/>' in scene
    assert 'camera name="front"' in scene


@pytest.mark.parametrize(("robot", "scene"), SCENES)
def test_scene_steps_one_second_without_warnings(robot: str, scene: str) -> None:
    m = mujoco.MjModel.from_xml_path(str(builtin_robot_dir() / robot / scene))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T
    steps = round(1.0 / m.opt.timestep)
    for k in range(steps):
        if k % 25 == 0:  # a new random target every 50 ms, like a jerky dance
            d.ctrl[:] = lo + (hi - lo) * rng.random(m.nu)
        mujoco.mj_step(m, d)
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    assert np.all(np.isfinite(d.qpos))
    # Offscreen buffer large enough for 1280x720 recordings.
    assert m.vis.global_.offwidth >= 1280 and m.vis.global_.offheight >= 720


@pytest.mark.parametrize("robot", ROBOTS)
def test_mjcf_matches_config(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    m = rm.model
    # Joints and actuators named after them, in config order.
    assert [m.joint(int(i)).name for i in rm.joint_ids] == [j.model_joint for j in cfg.joints]
    assert [m.actuator(int(a)).name for a in rm.actuator_ids] == list(cfg.joint_names)
    assert list(rm.actuator_ids) == list(range(m.nu))
    assert list(rm.joint_ids) == sorted(rm.joint_ids)
    # Shipped robots: the MJCF range equals the config limits (the loader accepts containment).
    np.testing.assert_allclose(rm.mjcf_range, np.c_[cfg.lower, cfg.upper], atol=1e-9)
    # Actuators inherit the joint range as their control range.
    np.testing.assert_allclose(m.actuator_ctrlrange[rm.actuator_ids], rm.mjcf_range, atol=1e-9)
    # Every mapped keypoint is a site; the arm keypoints are all mapped.
    for kp in ("l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist", "neck", "nose"):
        assert kp in rm.sites
    assert set(rm.sites) <= set(KEYPOINT_NAMES)
    # The home keyframe is the config's home pose.
    np.testing.assert_allclose(m.key("home").qpos[rm.qpos_adr], cfg.home, atol=1e-9)
    np.testing.assert_allclose(m.key("home").ctrl[rm.actuator_ids], cfg.home, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_servo_force_range_matches_config_torque(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    fr = rm.model.actuator_forcerange[rm.actuator_ids]
    np.testing.assert_allclose(fr[:, 1], cfg.max_torque)
    np.testing.assert_allclose(fr[:, 0], -cfg.max_torque)


@pytest.mark.parametrize("robot", ROBOTS)
def test_home_pose_has_no_contacts_and_holds_against_gravity(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg, scene=True)
    m = rm.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert d.ncon == 0
    err = np.abs(d.qpos[rm.qpos_adr] - cfg.home)
    assert err.max() < 0.03, err  # kp·err balances gravity; research: 0.024 rad in T-pose at kp 5.2


@pytest.mark.parametrize("robot", ROBOTS)
def test_servo_lag_is_about_the_configured_lag(robot: str) -> None:
    """A 1 Hz sine command through the actuator lags by roughly the config's ``servo_lag``."""
    cfg = load_robot(robot)
    rm = load_model(cfg, scene=True)
    lag = measure_servo_lag(rm, seconds=3.0)
    assert 0.5 * cfg.servo_lag <= lag <= 1.6 * cfg.servo_lag, (lag, cfg.servo_lag)


def test_measured_lag_follows_the_actuator_gain() -> None:
    """The measurement sees the physics: a stiffer position servo lags less."""
    cfg = load_robot("robodancer")
    rm = load_model(cfg, scene=True)
    base = measure_servo_lag(rm, seconds=3.0)
    m = copy.copy(rm.model)
    j = int(np.argmax(cfg.upper - cfg.lower))
    a = int(rm.actuator_ids[j])
    m.actuator_gainprm[a, 0] *= 4.0
    m.actuator_biasprm[a, 1] *= 4.0
    stiff = measure_servo_lag(dataclasses.replace(rm, model=m), seconds=3.0)
    assert stiff < 0.7 * base, (stiff, base)


def _copy_robot(tmp_path: Path, robot: str) -> Path:
    src = builtin_robot_dir() / robot
    dst = tmp_path / robot
    dst.mkdir()
    for p in src.iterdir():
        if p.is_file():
            (dst / p.name).write_bytes(p.read_bytes())
    return dst / f"{robot}.toml"


@pytest.mark.parametrize(
    ("robot", "edit", "message"),
    [
        ("robodancer", ('name = "l_elbow"', 'name = "l_elbw"'), "joint 'l_elbw' is not in robodancer.xml"),
        ("marionette", ("min = -2.0\nmax = 0.0", "min = -2.5\nmax = 0.0"),
         "joint 'LElbowRoll' limits [-2.5, 0] exceed its MJCF range [-2, 0]"),
        ("robodancer", ('nose = "nose"', 'nose = "snout"'), "[keypoints] nose = 'snout' is not a site or body of"),
    ],
)  # fmt: skip
def test_mismatched_config_is_refused(
    tmp_path: Path, robot: str, edit: tuple[str, str], message: str
) -> None:
    toml = _copy_robot(tmp_path, robot)
    text = toml.read_text()
    assert edit[0] in text
    toml.write_text(text.replace(*edit, 1))
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_model(load_robot(toml))


def test_an_actuated_joint_the_config_leaves_out_is_held_at_the_reference_pose(tmp_path: Path) -> None:
    """A config may list only the joints it dances (an MJCF as published has legs, grippers):
    the others' actuators hold the reference keyframe, in the model and in simulation."""
    from robodance.backends.sim import SimBackend

    toml = _copy_robot(tmp_path, "marionette")
    text = toml.read_text()
    start = text.index('[[joints]]\nname = "RElbowYaw"')
    end = text.index("[[joints]]", start + 1)
    toml.write_text(text[:start] + text[end:])
    cfg = load_robot(toml)
    rm = load_model(cfg)
    m = rm.model
    held = m.actuator("RElbowYaw").id
    assert list(rm.held_actuators) == [held]
    ref = float(m.key("home").qpos[m.joint("RElbowYaw").qposadr[0]])
    np.testing.assert_allclose(rm.held_ctrl, [m.key("home").ctrl[held]])
    with SimBackend(cfg) as be:
        be.arm(cfg.home)
        swing = 0.0
        for k in range(50):  # the listed joints swing; the held one stays where the keyframe put it
            be.send(cfg.home + 0.3 * np.sin(k / 5.0))
            be.advance(0.02)
            swing = max(swing, float(np.abs(be.read_state().positions - cfg.home).max()))
            q = be.data.qpos[be.model.joint("RElbowYaw").qposadr[0]]
            assert abs(q - ref) < 0.05, (k, q, ref)  # a servo holding against the swinging arm
        assert swing > 0.2


def test_broken_mjcf_is_one_line_naming_the_file(tmp_path: Path) -> None:
    toml = _copy_robot(tmp_path, "robodancer")
    xml = toml.with_suffix(".xml")
    xml.write_text(xml.read_text().replace('range="-1.2 1.2"', 'range="-1.2"', 1))
    with pytest.raises(ConfigError) as e:
        load_model(load_robot(toml))
    msg = str(e.value)
    assert str(xml) in msg and "does not load" in msg and "\n" not in msg
    assert "range" in msg
