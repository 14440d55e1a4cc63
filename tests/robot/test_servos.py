"""Servo physics from the datasheet (``robodance/robot/servo_models.toml``), not from the MJCF's
generic values: the table, the config keys that pick an entry, and what the torque check and
budget load a joint with."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import ConfigError
from robodance.robot.choreo import Choreography
from robodance.robot.config import load_robot, parse_robot
from robodance.robot.datasheet import datasheet_models, datasheet_table
from robodance.robot.feasibility import _Dynamics, check_feasibility
from robodance.robot.model import load_model
from robodance.robot.servos import servo_physics, servo_spec
from robodance.robot.torque import TorqueBudget
from tests.robots import ALL_ROBOTS, HERE, robot_id

mujoco = pytest.importorskip("mujoco")

#: Models the issue names, and the hobby servos the project already knows (firmware/README.md).
WANTED = ("XL330-M288", "XL430-W250", "XM430-W350", "XM540-W270", "AX-12A", "MX-28", "MX-64", "MX-106",
          "SG90", "MG90S", "MG996R", "STS3215")  # fmt: skip
SO100 = HERE / "trs_so_arm100" / "so_arm100.toml"


def test_the_table_has_every_model_with_its_source() -> None:
    assert set(WANTED) <= set(datasheet_models())
    for spec in datasheet_table().values():
        assert spec.stall_torque > 0 and spec.no_load_speed > 0 and spec.source
        # An assumed figure says so in its source.
        assert ("assumed" in spec.source) == spec.assumed, spec.name


def test_datasheet_figures_match_the_control_tables() -> None:
    """The hardware side transcribed the same e-Manual pages (stall torque, no-load speed)."""
    root = Path(__file__).resolve().parents[2] / "robodance" / "backends" / "dynamixel" / "control_tables"
    checked = 0
    for f in root.glob("*.toml"):
        model = tomllib.loads(f.read_text())["model"]
        if model["name"] in datasheet_table():
            spec = datasheet_table()[model["name"]]
            assert spec.stall_torque == pytest.approx(model["stall_torque"])
            assert spec.no_load_speed == pytest.approx(model["no_load_speed_rpm"] * 2 * math.pi / 60)
            checked += 1
    assert checked >= 8


def test_back_emf_damping_is_stall_torque_over_no_load_speed() -> None:
    xl = servo_spec("xl430-w250")  # case-insensitive
    assert xl.damping == pytest.approx(1.4 / (57 * 2 * math.pi / 60))
    # robodancer's MJCF was derived from the same datasheet: the two agree
    rm = load_model(load_robot("robodancer"))
    assert servo_physics(rm).damping == pytest.approx(rm.model.dof_damping[rm.dof_adr], rel=0.01)
    assert xl.torque_constant == pytest.approx(1.4 / 1.3)


@pytest.mark.parametrize("robot", ALL_ROBOTS, ids=robot_id)
def test_the_checker_and_the_budget_load_the_datasheet_physics(robot: str) -> None:
    cfg = load_robot(robot)
    rm = load_model(cfg)
    phys = servo_physics(rm)
    dyn = _Dynamics.load(cfg)
    budget = TorqueBudget(rm, 0.9)
    for m in (dyn.model, budget.model):
        np.testing.assert_allclose(m.dof_damping[rm.dof_adr], phys.damping)
        np.testing.assert_allclose(m.dof_armature[rm.dof_adr], phys.armature)
    np.testing.assert_allclose(budget.damping, phys.damping)
    np.testing.assert_allclose(budget.friction, phys.friction)
    np.testing.assert_allclose(dyn.friction, phys.friction)
    assert np.all(phys.damping > 0) and phys.source == "datasheet"


def _doc(path: Path) -> dict:  # type: ignore[type-arg]
    return tomllib.loads(path.read_text())


def test_doubled_servos_add_up_and_a_torque_above_the_datasheet_is_refused() -> None:
    path = HERE / "trossen_wx250s" / "wx250s.toml"
    doc = _doc(path)
    cfg = parse_robot(doc, path=path)
    phys = servo_physics(load_model(cfg))
    one = servo_spec("XM430-W350")
    i = cfg.index("shoulder")
    assert cfg.joint("shoulder").servos == 2
    assert phys.damping[i] == pytest.approx(2 * one.damping)
    assert phys.friction[i] == pytest.approx(2 * one.friction)
    del doc["joints"][i]["servos"]
    with pytest.raises(ConfigError, match=r"joint 'shoulder': max_torque 8.2 N·m exceeds 1 × XM430-W350 "
                                          r"stall torque 4.1 N·m \(datasheet\); .*servos = 2"):  # fmt: skip
        servo_physics(load_model(parse_robot(doc, path=path)))


def test_an_unknown_servo_model_is_one_line_naming_the_way_out() -> None:
    doc = _doc(SO100)
    for j in doc["joints"]:
        j["servo_model"] = "NoSuchServo"
    cfg = parse_robot(doc, path=SO100)
    chor = Choreography(cfg.name, cfg.joint_names, np.tile(cfg.home, (3, 1)), 10.0)
    with pytest.raises(
        ConfigError, match=r"no datasheet for servo model 'NoSuchServo'.*\[servo_models.NoSuchServo\]"
    ) as e:
        check_feasibility(chor, cfg)
    assert "\n" not in str(e.value)
    # ... and a config can bring the datasheet itself, or name the servo behind a board
    doc["servo_models"] = {
        "NoSuchServo": {"stall_torque": 2.0, "no_load_speed": 50.0, "source": "its datasheet"}
    }
    assert check_feasibility(chor, parse_robot(doc, path=SO100)).ok
    del doc["servo_models"]
    for j in doc["joints"]:
        j["datasheet"] = "STS3215"
    assert check_feasibility(chor, parse_robot(doc, path=SO100)).ok


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"stall_torque": 1.0, "no_load_speed": 50.0}, "missing 'source'"),
        ({"stall_torque": 0.0, "no_load_speed": 50.0, "source": "x"}, "stall_torque must be > 0"),
        ({"stall_torque": 1.0, "no_load_speed": 50.0, "source": "x", "kv": 3}, "unknown key 'kv'"),
        ({"stall_torque": "1", "no_load_speed": 50.0, "source": "x"}, "stall_torque has the wrong type"),
    ],
)
def test_bad_servo_model_tables_are_config_errors(table: dict, message: str) -> None:  # type: ignore[type-arg]
    doc = _doc(SO100)
    doc["servo_models"] = {"X": table}
    with pytest.raises(ConfigError, match=message):
        parse_robot(doc, path=SO100)


def _sweep(cfg, seconds: float = 4.0, fps: float = 30.0, freq: float = 0.5, amp: float = 0.4) -> Choreography:  # type: ignore[no-untyped-def]
    """Every joint swinging ±``amp`` rad (inside its limits) about home at ``freq`` Hz."""
    t = np.arange(0.0, seconds, 1.0 / fps)[:, None]
    ramp = np.minimum(1.0, t / 1.0) * np.minimum(1.0, (seconds - t) / 1.0)
    q = cfg.home + amp * ramp * np.sin(2 * np.pi * freq * t)
    q = np.clip(q, cfg.lower + 0.02, cfg.upper - 0.02)
    return Choreography(cfg.name, cfg.joint_names, q, fps)


def test_an_xl430_xl330_arm_danced_at_moderate_speed_is_feasible() -> None:
    """The low-cost desk arm design: XL430-W250 at the base, shoulder and elbow, XL330-M288 at the
    wrist, on the SO-ARM100's MJCF (whose armature 0.1 kg·m² and friction loss 0.1 N·m are generic
    values). Swinging every joint 0.4 rad at 0.5 Hz (peak 1.3 rad/s) fits the datasheet physics; the
    MJCF's generic values, read as servo physics, call it infeasible on torque."""
    doc = _doc(SO100)
    for k, j in enumerate(doc["joints"]):
        model = "XL430-W250" if k < 3 else "XL330-M288"
        spec = servo_spec(model)
        j.update(servo_model=model, max_torque=spec.stall_torque, max_speed=0.85 * spec.no_load_speed,
                 max_accel=60.0)  # fmt: skip
    cfg = parse_robot(doc, path=SO100)
    chor = _sweep(cfg)
    report = check_feasibility(chor, cfg)
    assert report.ok, report.table()
    generic = dataclasses.replace(cfg, servo_physics="mjcf")
    assert check_feasibility(chor, generic).counts()["torque"] > 0
