"""``robodance check`` through the CLI: exit 0 / 1 / 2, the report, --fix and --json, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robodance.robot.choreo import Choreography, load_choreography, save_choreography
from robodance.robot.config import RobotConfig, load_robot
from tests.conftest import assert_one_line_error
from tests.sim.conftest import TINYBOT
from tests.sim.dances import FPS, hold, sway

pytest.importorskip("mujoco")


def _too_fast(robot: RobotConfig) -> Choreography:
    """One joint jumps at 1.5× its speed limit, along a path clear of the body: the widest-range
    joint whose path (either way) is contact-free."""
    from tests.sim.dances import _contact_free

    q = hold(robot, 1.0).positions.copy()
    for j in np.argsort(robot.lower - robot.upper):
        v = 1.5 * robot.max_speed[j]
        for sign in (1.0, -1.0):
            if sign > 0:
                start = max(robot.lower[j], min(robot.home[j], robot.upper[j] - 5 * v / FPS))
            else:
                start = min(robot.upper[j], max(robot.home[j], robot.lower[j] + 5 * v / FPS))
            path = start + sign * v * np.arange(6) / FPS
            poses = [robot.home.copy() for _ in range(3)]
            for p, x in zip(poses, (start, path[3], path[5]), strict=True):
                p[j] = x
            if all(_contact_free(robot, p) for p in poses):
                q[:, j] = start
                q[10:16, j] = path
                q[16:, j] = q[15, j]
                return Choreography(robot.name, robot.joint_names, q, FPS)
    raise AssertionError(f"no clear fast move on {robot.name}")


def _robot_arg(robot: RobotConfig) -> str:
    return robot.name if robot.path is None or robot.path.parent.parent.name == "sim" else str(robot.path)


def test_feasible_exit_0(cli, robot: RobotConfig) -> None:  # type: ignore[no-untyped-def]
    path = save_choreography("ok.chor.json", sway(robot))
    code, out, err = cli("check", path, "--robot", _robot_arg(robot))
    assert code == 0, err
    assert out.splitlines()[-1].endswith("feasible: no violations of limits, speed, accel, torque, collision")


def test_violations_exit_1_with_time_and_joint(cli, robot: RobotConfig) -> None:  # type: ignore[no-untyped-def]
    chor = _too_fast(robot)
    path = save_choreography("fast.chor.json", chor)
    code, out, _ = cli("check", path, "--robot", _robot_arg(robot), "--json", "report.json")
    assert code == 1
    j = robot.joint_names[int(np.argmax(robot.upper - robot.lower))]
    speed_rows = [ln.split() for ln in out.splitlines() if ln.startswith("speed")]
    assert speed_rows and speed_rows[0][:4] == ["speed", j, "0.333-0.467", "10"]
    doc = json.loads(Path("report.json").read_text())
    assert doc["ok"] is False and doc["counts"]["speed"] == 1 and doc["file"] == "fast.chor.json"


def test_fix_writes_a_file_that_passes(cli, robot: RobotConfig) -> None:  # type: ignore[no-untyped-def]
    path = save_choreography("fast.chor.json", _too_fast(robot))
    code, out, err = cli("check", path, "--robot", _robot_arg(robot), "--fix", "-o", "fixed.chor.json")
    assert code == 0, out + err
    assert "slowed" in out and "wrote fixed.chor.json" in out
    fixed = load_choreography("fixed.chor.json")
    assert fixed.times is not None and "feasibility_fix" in fixed.metadata
    code, out, _ = cli("check", "fixed.chor.json", "--robot", _robot_arg(robot))
    assert code == 0, out


def test_fix_moves_a_pose_out_of_a_collision(cli) -> None:  # type: ignore[no-untyped-def]
    """Retiming cannot fix a self-collision; --fix pulls the pose toward home until it is clear."""
    robot = load_robot(TINYBOT)
    pose = np.zeros(robot.num_joints)
    pose[robot.index("right_roll")] = -0.9  # upper arm through the torso
    q = np.tile(pose, (30, 1))
    save_choreography("hit.chor.json", Choreography(robot.name, robot.joint_names, q, FPS))
    code, out, _ = cli("check", "hit.chor.json", "--robot", TINYBOT)
    assert code == 1 and "collision" in out.splitlines()[-1]
    code, out, _ = cli("check", "hit.chor.json", "--robot", TINYBOT, "--fix", "-o", "f.chor.json")
    assert code == 0, out
    assert "pulled 30 of 30 frames toward home" in out
    code, out, _ = cli("check", "f.chor.json", "--robot", TINYBOT)
    assert code == 0, out
    roll = load_choreography("f.chor.json").positions[:, robot.index("right_roll")]
    assert np.all((roll < 0) & (roll > -0.9))  # toward home (0), not all the way


def test_checks_subset(cli) -> None:  # type: ignore[no-untyped-def]
    robot = load_robot(TINYBOT)
    save_choreography("fast.chor.json", _too_fast(robot))
    code, out, _ = cli("check", "fast.chor.json", "--robot", TINYBOT, "--checks", "limits,collision")
    assert code == 0 and "no violations of limits, collision" in out


def _write_doc(path: str, **changes: object) -> str:
    robot = load_robot(TINYBOT)
    doc = hold(robot, 0.5).to_json()
    doc.update(changes)
    Path(path).write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"positions": [[0.0] * 5] * 3}, "positions have 5 columns but 6 joints are named"),
        ({"fps": 0}, "fps"),
        ({"fps": -30}, "fps"),
        ({"times": [0.0, 0.2, 0.1] + [0.3 + 0.1 * k for k in range(12)]}, "times must increase strictly"),
    ],
)
def test_bad_choreography_exit_2(cli, changes: dict[str, object], needle: str) -> None:  # type: ignore[no-untyped-def]
    path = _write_doc("bad.chor.json", **changes)
    code, out, err = cli("check", path, "--robot", TINYBOT, "--fix", "-o", "out.chor.json")
    assert code == 2
    assert_one_line_error(err, "bad.chor.json", needle)
    assert not Path("out.chor.json").exists() and out == ""


def test_nan_in_positions_exit_2(cli) -> None:  # type: ignore[no-untyped-def]
    path = _write_doc("nan.chor.json")
    Path(path).write_text(Path(path).read_text().replace("[0.0, 0.0", "[NaN, 0.0", 1))
    code, _, err = cli("check", path, "--robot", TINYBOT)
    assert code == 2
    assert_one_line_error(err, "nan.chor.json")


def test_wrong_joint_names_exit_2(cli) -> None:  # type: ignore[no-untyped-def]
    robot = load_robot("robodancer")
    save_choreography("other.chor.json", hold(robot, 0.5))
    code, _, err = cli("check", "other.chor.json", "--robot", TINYBOT)
    assert code == 2
    assert_one_line_error(err, "other.chor.json", "'robodancer'", "'tinybot'")


def test_unknown_robot_exit_2(cli) -> None:  # type: ignore[no-untyped-def]
    save_choreography("a.chor.json", hold(load_robot(TINYBOT), 0.5))
    code, _, err = cli("check", "a.chor.json", "--robot", "nosuchbot")
    assert code == 2
    assert_one_line_error(err, "unknown robot 'nosuchbot'", "robodancer")


def test_mjcf_that_does_not_load_exit_2(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody><geom type='sphere'/></worldbody>")
    toml = TINYBOT.read_text().replace('mjcf = "tinybot.xml"', 'mjcf = "broken.xml"')
    (tmp_path / "broken.toml").write_text(toml.replace('scene = "scene.xml"\n', ""))
    save_choreography("a.chor.json", hold(load_robot(TINYBOT), 0.5))
    code, _, err = cli("check", "a.chor.json", "--robot", tmp_path / "broken.toml")
    assert code == 2
    assert_one_line_error(err, "broken.xml", "MJCF does not load")


def test_fix_output_problems_exit_2(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    save_choreography("a.chor.json", _too_fast(load_robot(TINYBOT)))
    code, _, err = cli("check", "a.chor.json", "--fix")
    assert code == 2
    assert_one_line_error(err, "--fix needs -o")
    code, _, err = cli("check", "a.chor.json", "--fix", "-o", tmp_path / "missing" / "f.chor.json")
    assert code == 2
    assert_one_line_error(err, "does not exist")
    code, _, err = cli("check", "a.chor.json", "--fix", "-o", "a.chor.json")
    assert code == 2
    assert_one_line_error(err, "same as the input")
    code, _, err = cli("check", "missing.chor.json")
    assert code == 2
    assert_one_line_error(err, "missing.chor.json", "no such choreography file")


def test_fix_output_names_say_their_format(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """-o is a choreography (.chor.json/.json), --json a report (.json): other names are refused
    before anything is checked or written."""
    save_choreography("a.chor.json", _too_fast(load_robot(TINYBOT)))
    for args, needle in (
        (("--fix", "-o", "f.npz"), "f.npz: this output is written as .chor.json"),
        (("--json", "r.md"), "r.md: this output is written as .json"),
    ):
        code, _, err = cli("check", "a.chor.json", *args)
        assert code == 2
        assert_one_line_error(err, needle)
    assert not Path("f.npz").exists() and not Path("r.md").exists()
