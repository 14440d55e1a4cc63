"""Write the trio's parts: a short arm phrase for each robot kind, in joint space, on a 90 bpm beat.

    .venv/bin/python examples/trio/make_parts.py

The parts are deliberately simple (both arms rise and fall over four beats, the head turns on the
offbeat), so the ensemble's formations are easy to see: unison, mirror, canon and call and
response all act on these. Real parts come from ``robodance gen`` and ``robodance retarget``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import load_robot

HERE = Path(__file__).resolve().parent
BPM, BEATS, FPS = 90.0, 8, 30.0


def part(robot_name: str) -> Choreography:
    robot = load_robot(robot_name)
    t = np.arange(int(BEATS * 60 / BPM * FPS) + 1) / FPS
    beat = t * BPM / 60
    rise = 0.5 - 0.5 * np.cos(2 * np.pi * beat / 4)  # 0 -> 1 -> 0 every four beats
    q = np.repeat(robot.home[None], len(t), axis=0)
    # Each joint moves towards whichever of its limits is farther from home (so an arm lifts and
    # opens away from the body whatever the robot's sign conventions).
    up, down = robot.upper - robot.home, robot.lower - robot.home
    span = np.where(up >= -down, up, down)
    for k, name in enumerate(robot.joint_names):
        low = name.lower()
        if "shoulder" in low and ("pitch" in low or "roll" in low):
            q[:, k] = robot.home[k] + 0.45 * span[k] * rise * (0.6 if "roll" in low else 1.0)
        elif "elbow" in low:
            q[:, k] = robot.home[k] + 0.3 * span[k] * rise
        elif "pan" in low or ("yaw" in low and "head" in low):
            q[:, k] = robot.home[k] + 0.25 * span[k] * np.sin(np.pi * beat / 2)
    return Choreography(
        robot.name, robot.joint_names, q, FPS, source={"generator": "examples/trio/make_parts.py"}
    )


if __name__ == "__main__":
    for name in ("robodancer", "marionette"):
        out = HERE / f"{name}.chor.json"
        save_choreography(out, part(name))
        print(f"wrote {out}")
