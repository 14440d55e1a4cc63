"""``robodance calibrate``: record each joint's ``zero_offset`` (ticks at 0 rad) and ``direction``
(the sign from ticks to joint angle) into the robot config.

Two ways, torque off throughout (the servos are moved by hand):

* from the current pose: the robot stands in its home pose (the config's ``home`` angles);
  every joint's zero offset follows, directions are kept;
* interactive: each joint is moved to its zero, then a little in its positive direction; both
  offset and direction follow.

The config is rewritten with tomlkit, so the user's comments and layout stay, and atomically (a
temporary file moved into place); relative ``mjcf``/``scene`` paths are rewritten when the copy
lands in another folder.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from robodance.backends.dynamixel.units import zero_offset_for
from robodance.errors import ConfigError, UsageError
from robodance.io import PathLike, write_text
from robodance.robot.config import RobotConfig, parse_robot

__all__ = ["JointCalibration", "apply_calibration", "from_current_pose", "interactive"]

#: A joint moved by fewer ticks than this (≈1.8° on 4096 ticks/rev) did not visibly move.
MIN_MOVE_TICKS = 20


@dataclass(frozen=True)
class JointCalibration:
    """The calibration of one joint."""

    name: str
    zero_offset: int
    direction: int
    lower: float | None = None  # rad: new joint limits (jog calibration), None keeps the config's
    upper: float | None = None


def from_current_pose(
    robot: RobotConfig, ticks: Sequence[int], resolution: Sequence[float]
) -> list[JointCalibration]:
    """The robot is in its home pose: ``zero = ticks - direction · home · resolution / 2π``."""
    out = []
    for j, t, res in zip(robot.joints, ticks, resolution, strict=True):
        out.append(JointCalibration(j.name, zero_offset_for(t, j.home, j.direction, res), j.direction))
    return out


def interactive(
    robot: RobotConfig,
    read_ticks: Callable[[int], int],
    resolution: Sequence[float],
    *,
    prompt: Callable[[str], str],
    joints: Sequence[str] | None = None,
) -> list[JointCalibration]:
    """Ask for each joint's zero pose and a positive move; ``read_ticks(k)`` reads joint k now.

    Raises UsageError when a joint does not move between the two readings (three tries).
    """
    chosen = [j for j in robot.joints if joints is None or j.name in joints]
    out = []
    for n, j in enumerate(chosen, 1):
        k = robot.index(j.name)
        prompt(
            f"[{n}/{len(chosen)}] {j.name} (servo {j.servo_id}): move it to its ZERO (0 rad), then press Enter "
        )
        zero = read_ticks(k)
        for _ in range(3):
            prompt(f"      now move {j.name} a little in its POSITIVE direction (20-45°), then press Enter ")
            moved = read_ticks(k) - zero
            if abs(moved) >= MIN_MOVE_TICKS:
                break
            prompt(f"      {j.name} moved only {moved} ticks; press Enter to try again ")
        else:
            raise UsageError(f"joint {j.name} (servo {j.servo_id}) did not move: calibration not written")
        direction = 1 if moved > 0 else -1
        deg = abs(moved) * 360.0 / resolution[k]
        prompt(f"      zero_offset {zero}, direction {direction:+d} (moved {deg:.0f}°); press Enter ")
        out.append(JointCalibration(j.name, int(zero), direction))
    return out


def apply_calibration(robot: RobotConfig, cal: Sequence[JointCalibration], out: PathLike) -> Path:
    """Write ``robot``'s config with ``cal`` applied to ``out`` (may be the config itself)."""
    import tomlkit

    if robot.path is None:
        raise ConfigError(f"robot {robot.name!r} has no config file to update")
    src = Path(robot.path)
    dst = Path(out)
    doc = tomlkit.parse(src.read_text("utf-8"))
    tables = {str(t["name"]): t for t in doc["joints"]}
    for c in cal:
        t = tables[c.name]
        t["zero_offset"] = c.zero_offset
        t["direction"] = c.direction
        if c.lower is not None:  # 4 decimals, rounded inwards
            t["min"] = math.ceil(c.lower * 1e4) / 1e4
        if c.upper is not None:
            t["max"] = math.floor(c.upper * 1e4) / 1e4
    if dst.resolve().parent != src.resolve().parent:
        section = doc.get("robot", {})
        for key in ("mjcf", "scene"):
            if key in section:
                target = (src.parent / str(section[key])).resolve()
                section[key] = os.path.relpath(target, dst.resolve().parent)
    text = tomlkit.dumps(doc)
    try:
        parse_robot(tomllib.loads(text), path=dst.resolve())
    except (ConfigError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"{dst}: the calibrated config would not load ({e}); nothing written") from e
    return write_text(dst, text, inputs=[])
