"""Fixtures of the hardware tests: a virtual bus (pty) per test and short dances for it."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robodance.backends.vbus import VBus
from robodance.backends.vbus.protocol1 import VBus1
from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import RobotConfig, load_robot
from tests.stopping import stopping


@pytest.fixture(autouse=True)
def _fresh_logging() -> Iterator[None]:
    """The CLI points robodance's log handler at the stderr of its call; a later log line (the
    virtual bus thread) must not write to a stream pytest has closed since."""
    yield
    root = logging.getLogger("robodance")
    root.handlers.clear()
    root.propagate = True
    root.setLevel(logging.NOTSET)


@pytest.fixture(scope="session")
def robot() -> RobotConfig:
    return load_robot("robodancer")


@pytest.fixture
def make_vbus() -> Iterator[Callable[..., VBus]]:
    """``make_vbus(robot, **kw)`` starts a virtual Protocol 2.0 bus (no wire timing unless asked),
    stopped at the end of the test."""
    yield from stopping(lambda robot, **kw: VBus(robot, **{"timing": False, **kw}).start())


@pytest.fixture
def make_vbus1() -> Iterator[Callable[..., VBus1]]:
    """``make_vbus1(robot, **kw)``: the same for Protocol 1.0 (:class:`VBus1`)."""
    yield from stopping(lambda robot, **kw: VBus1(robot, **{"timing": False, **kw}).start())


def dance(robot: RobotConfig, seconds: float = 0.6, amp: float = 0.2, fps: float = 30.0) -> Choreography:
    """A gentle sway from the home pose, starting at rest (so the ramp is one tick and the dance
    is feasible: about 0.6 rad/s and 2 rad/s² at most)."""
    t = np.arange(max(2, int(seconds * fps) + 1)) / fps
    a = np.minimum(amp, 0.8 * (robot.upper - robot.home))
    q = robot.home + a * (0.5 - 0.5 * np.cos(2 * np.pi * t / 2.0))[:, None]
    return Choreography(robot.name, robot.joint_names, q, fps, source={"test": "hardware"})


@pytest.fixture
def dance_file(tmp_path: Path, robot: RobotConfig) -> Callable[..., Path]:
    def make(seconds: float = 0.6, name: str = "sway", **kw: Any) -> Path:
        path = tmp_path / f"{name}.chor.json"
        save_choreography(path, dance(kw.pop("robot", robot), seconds, **kw))
        return path

    return make
