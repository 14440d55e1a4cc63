"""Robots the simulation tests run on: every built-in robot, the third-party robots of
``tests/robots`` and the tests' own ``tinybot``.

Nothing here may assume a robot's joint names: tests pick joints by their properties (limits,
gravity load) and build dances from the config.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from robodance.robot.config import RobotConfig, load_robot
from tests.robots import ALL_ROBOTS
from tests.robots import robot_id as _robot_id

FIXTURES = Path(__file__).resolve().parent / "fixtures"
TINYBOT = FIXTURES / "tinybot" / "tinybot.toml"

#: Built-in robots by name, then the third-party and fixture robots by path.
ROBOTS = [*ALL_ROBOTS, str(TINYBOT)]


def robot_id(name: str) -> str:
    return _robot_id(name) if Path(name).parent.parent.name == "robots" else Path(name).stem


@pytest.fixture(params=ROBOTS, ids=robot_id)
def robot(request: pytest.FixtureRequest) -> RobotConfig:
    return load_robot(request.param)
