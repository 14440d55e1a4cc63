"""``robodance retarget`` and ``robodance robots`` through the CLI, bad input included."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robodance.pose.sequence import PoseSequence, save_poses
from robodance.pose.skeleton import index_of
from robodance.retarget import forward_keypoints
from robodance.robot.choreo import load_choreography
from robodance.robot.config import builtin_robot_dir, load_robot
from tests.conftest import assert_one_line_error
from tests.retarget.trajectories import in_front_dance
from tests.robots import ALL_ROBOTS, robot_id

pytest.importorskip("mink")

Cli = Callable[..., tuple[int, str, str]]


@pytest.fixture
def dance(tmp_path: Path) -> Path:
    cfg = load_robot("robodancer")
    return save_poses(tmp_path / "dance.npz", forward_keypoints(cfg, in_front_dance(cfg, 0, frames=60), 30.0))


def _robot_copy(tmp_path: Path, name: str = "robodancer") -> Path:
    dst = tmp_path / f"my_{name}"
    dst.mkdir()
    for f in (builtin_robot_dir() / name).iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst / f"{name}.toml"


@pytest.mark.parametrize("robot", ALL_ROBOTS, ids=robot_id)
def test_retarget_writes_a_choreography(cli: Cli, dance: Path, tmp_path: Path, robot: str) -> None:
    out = tmp_path / "d.chor.json"
    code, stdout, err = cli("retarget", dance, "--robot", robot, "-o", out, "-q")
    assert code == 0, err
    chor = load_choreography(out)
    robot = load_robot(robot).name
    assert chor.robot == robot and chor.num_frames == 60 and chor.fps == 30.0
    assert chor.source["file"] == str(dance)
    assert f"wrote {out}: 60 frames (2.0 s at 30 fps) for {robot}" in stdout
    assert "median arm bone error" in stdout


def test_retarget_options_from_the_command_line(cli: Cli, dance: Path, tmp_path: Path) -> None:
    out = tmp_path / "d.chor.json"
    code, _, err = cli("retarget", dance, "-o", out, "--mirror", "--no-collision", "--set", "depth_weight=0.5",
                       "--set", "zero_phase=false", "-q")  # fmt: skip
    assert code == 0, err
    opts = load_choreography(out).source["options"]
    assert opts["mirror"] is True and opts["collision"] is False
    assert opts["depth_weight"] == 0.5 and opts["zero_phase"] is False


def test_robots_lists_and_shows(cli: Cli) -> None:
    code, out, _ = cli("robots")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].split() == ["robot", "joints", "servos", "description"]
    assert any(ln.startswith("robodancer") and " 10 " in ln and "XL430-W250" in ln for ln in lines)
    assert any(ln.startswith("marionette") and " 8 " in ln and "XM430-W350" in ln for ln in lines)
    code, out, _ = cli("robots", "show", "robodancer")
    assert code == 0
    assert "head joints (found from the kinematics): neck_pan, neck_tilt" in out
    row = next(ln for ln in out.splitlines() if ln.startswith("l_elbow"))
    assert row.split()[:6] == ["l_elbow", "10", "XL430-W250", "-1", "-2.40", "+2.40"]
    code, out, _ = cli("robots", "show", "marionette")
    assert code == 0 and "head joints (found from the kinematics): none" in out


def _no_arms(tmp_path: Path) -> Path:
    kp = np.zeros((10, 18, 3), dtype=np.float32)
    kp[:, index_of("nose")] = (320, 100, 0.9)
    kp[:, index_of("r_wrist")] = (200, 300, 0.2)  # below the confidence gate
    return save_poses(tmp_path / "noarms.npz", PoseSequence(kp, fps=30.0, image_size=(640, 480)))


def test_bad_input_is_one_line_and_writes_nothing(cli: Cli, dance: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.chor.json"

    def refused(*args: object, needles: tuple[str, ...]) -> None:
        code, _, err = cli("retarget", *args)
        assert code == 2, err
        assert_one_line_error(err, *needles)
        assert not out.exists()
        assert not list(tmp_path.glob(".x.chor.json.tmp-*"))

    refused(dance, "--robot", "walle", "-o", out, needles=("unknown robot 'walle'", "marionette, robodancer"))

    toml = _robot_copy(tmp_path)
    text = toml.read_text()
    toml.write_text(text.replace('l_wrist = "l_wrist"', 'l_wrist = { body = "l_hand", pos = [0, 0, -0.1] }'))
    refused(dance, "--robot", toml, "-o", out,
            needles=(str(toml), "[keypoints] l_wrist = 'l_hand' is not a body of robodancer.xml (bodies: torso"))  # fmt: skip

    toml.write_text(text.replace("min = -1.2\nmax = 1.2", "min = 1.2\nmax = -1.2", 1))
    refused(dance, "--robot", toml, "-o", out, needles=("neck_pan", "limits reversed or empty"))

    toml.write_text(text)
    xml = toml.with_suffix(".xml")
    xml.write_text(xml.read_text().replace("</worldbody>", "", 1))
    refused(dance, "--robot", toml, "-o", out, needles=(str(xml), "MJCF does not load"))

    refused(_no_arms(tmp_path), "-o", out, needles=("noarms.npz", "no usable arm keypoints"))

    refused(dance, "-o", tmp_path / "missing" / "x.chor.json", needles=("does not exist",))
    refused(dance, "-o", tmp_path, needles=("is a folder",))
    refused(dance, "-o", dance, needles=("same as the input",))
    for wrong in ("x.npz", "x.chor", "x.mp4"):
        refused(
            dance, "-o", tmp_path / wrong, needles=(wrong, "written as .chor.json", ".chor.json or .json")
        )
        assert not (tmp_path / wrong).exists()
    refused(tmp_path / "nope.npz", "-o", out, needles=("nope.npz", "no such pose file"))
    refused(dance, "-o", out, "--set", "depth", needles=("--set takes KEY=VALUE",))
    refused(dance, "-o", out, "--set", "warp=9", needles=("unknown retarget option 'warp'",))
    assert dance.exists()


def test_robots_show_bad_robot(cli: Cli, tmp_path: Path) -> None:
    toml = _robot_copy(tmp_path, "marionette")
    toml.write_text(toml.read_text().replace('l_wrist = "LWristCentre"', 'l_wrist = "LWrist"'))
    code, _, err = cli("robots", "show", toml)
    assert code == 2
    assert_one_line_error(err, "[keypoints] l_wrist = 'LWrist' is not a site or body of marionette.xml")
