"""Fixtures of the live tests: the virtual bus of the hardware tests, and one robot."""

from __future__ import annotations

import pytest

from robodance.robot.config import RobotConfig, load_robot
from tests.hardware.conftest import _fresh_logging, make_vbus

__all__ = ["_fresh_logging", "make_vbus"]


@pytest.fixture(scope="session")
def robot() -> RobotConfig:
    return load_robot("robodancer")


@pytest.fixture
def loose_robot(tmp_path_factory: pytest.TempPathFactory, robot: RobotConfig) -> RobotConfig:
    """robodancer with a 2 s Bus Watchdog instead of 0.1 s: these tests play seconds of dance
    in real time on a shared 2-core host, where a plain ``play --port`` also stalls past 0.1 s now
    and then (the watchdog itself is tested in tests/hardware)."""
    from pathlib import Path

    src = Path(str(robot.path))
    text = src.read_text(encoding="utf-8")
    text = text.replace("watchdog = 0.1 ", "watchdog = 2.0 ")
    text = text.replace('mjcf = "robodancer.xml"', f'mjcf = "{src.parent / "robodancer.xml"}"')
    text = text.replace('scene = "scene.xml"', f'scene = "{src.parent / "scene.xml"}"')
    path = tmp_path_factory.mktemp("robot") / "robodancer.toml"
    path.write_text(text, encoding="utf-8")
    loose = load_robot(path)
    assert loose.bus.watchdog == 2.0
    return loose
