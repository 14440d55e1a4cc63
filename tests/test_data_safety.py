"""Never replace a file the user did not name as the output (issue 10, section 2): default output
names, calibrated configs, the shipped robot configs and ``vbus --link``."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest

from robodance.pose.sequence import save_poses
from robodance.robot.config import builtin_robot_dir
from tests.conftest import assert_one_line_error
from tests.pose.samples import wave_sequence

Cli = Callable[..., tuple[int, str, str]]


def test_poses_show_never_replaces_its_default_output(cli: Cli, tmp_path: Path) -> None:
    save_poses(tmp_path / "dance.npz", wave_sequence(8))
    video = tmp_path / "dance.mp4"
    video.write_bytes(b"the source video of the dance")
    code, out, err = cli("poses", "show", "dance.npz")
    assert code == 2, out
    assert_one_line_error(err, "dance.mp4: exists", "--overwrite", "-o")
    assert video.read_bytes() == b"the source video of the dance"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dance.mp4", "dance.npz"]
    code, out, err = cli("poses", "show", "dance.npz", "--overwrite")
    assert code == 0, err
    assert video.read_bytes()[4:8] == b"ftyp"  # now an MP4 of the poses
    # A name the user gave is theirs to replace (as for every other -o).
    code, _, err = cli("poses", "show", "dance.npz", "-o", "dance.mp4")
    assert code == 0, err


def _calibrate(cli: Cli, *args: object) -> tuple[int, str, str]:
    return cli("calibrate", "--port", "/dev/null", "--from-current-pose", *args)


def test_calibrate_refuses_to_replace_another_file(cli: Cli, tmp_path: Path) -> None:
    other = tmp_path / "existing.toml"
    other.write_text("# an unrelated config\n")
    code, _, err = _calibrate(cli, "--robot", "robodancer", "-o", other)
    assert code == 2
    assert_one_line_error(err, "existing.toml: exists and is not the config being calibrated", "--overwrite")
    assert other.read_text() == "# an unrelated config\n"
    # With --overwrite the refusal is gone: the run goes on to the port (/dev/null is no bus).
    code, _, err = _calibrate(cli, "--robot", "robodancer", "-o", other, "--overwrite")
    assert code == 2 and "exists" not in err
    assert other.read_text() == "# an unrelated config\n"


@pytest.mark.parametrize("how", ["path", "link", "dotted", "-o"])
def test_calibrate_never_writes_a_shipped_config(cli: Cli, tmp_path: Path, how: str) -> None:
    shipped = builtin_robot_dir() / "robodancer" / "robodancer.toml"
    before = shipped.read_bytes()
    if how == "path":
        args: list[object] = ["--robot", shipped]
    elif how == "link":  # the guard looks at the resolved path, not the name
        link = tmp_path / "mine.toml"
        link.symlink_to(shipped)
        args = ["--robot", link]
    elif how == "dotted":
        args = ["--robot", f"{shipped.parent}/../robodancer/./robodancer.toml"]
    else:
        args = ["--robot", "robodancer", "-o", shipped, "--overwrite"]
    code, _, err = _calibrate(cli, *args)
    assert code == 2
    assert_one_line_error(err, "is a built-in robot config shipped with robodance", "-o my_robot.toml")
    assert shipped.read_bytes() == before


def test_calibrate_in_place_of_the_users_own_config_is_allowed(cli: Cli, tmp_path: Path) -> None:
    """Writing back into the config being calibrated (the documented default) needs no flag."""
    shipped = builtin_robot_dir() / "robodancer"
    text = (shipped / "robodancer.toml").read_text()
    text = text.replace('mjcf = "robodancer.xml"', f'mjcf = "{shipped / "robodancer.xml"}"')
    text = text.replace('scene = "scene.xml"', f'scene = "{shipped / "scene.xml"}"')
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    code, _, err = _calibrate(cli, "--robot", mine)
    assert code == 2 and "exists" not in err and "built-in" not in err  # refused only by /dev/null
    code, _, err = _calibrate(cli, "--robot", mine, "-o", mine)
    assert code == 2 and "exists" not in err


def test_vbus_link_refuses_what_is_already_there(cli: Cli, tmp_path: Path) -> None:
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    link = tmp_path / "ttyDXL"
    link.symlink_to(target)
    plain = tmp_path / "notes.txt"
    plain.write_text("mine")
    for path, what in ((link, f"a link to {target}"), (plain, "a file")):
        code, _, err = cli("vbus", "--link", path, "--seconds", "0.1", "--no-timing")
        assert code == 2
        assert_one_line_error(err, f"{path}: exists ({what})", "--overwrite")
    assert (
        os.readlink(link) == str(target) and plain.read_text() == "mine" and target.read_text() == "keep me"
    )
    code, _, err = cli("vbus", "--overwrite", "--seconds", "0.1")
    assert code == 2
    assert_one_line_error(err, "--overwrite applies to --link")


def test_vbus_link_with_overwrite_and_only_its_own_link_removed(cli: Cli, tmp_path: Path) -> None:
    from robodance.backends.vbus import VBus
    from robodance.robot.config import load_robot

    link = tmp_path / "ttyDXL"
    link.symlink_to(tmp_path / "old-target")
    code, out, err = cli("vbus", "--link", link, "--overwrite", "--seconds", "0.1", "--no-timing")
    assert code == 0, err
    assert f"vbus: {link}" in out and not link.is_symlink()  # replaced, then removed at exit
    # Someone replaces the link while the bus runs: stop() leaves theirs alone.
    vb = VBus(load_robot("robodancer"), link=link, timing=False).start()
    try:
        assert os.readlink(link) != str(tmp_path / "theirs")
        link.unlink()
        link.symlink_to(tmp_path / "theirs")
    finally:
        vb.stop()
    assert link.is_symlink() and os.readlink(link) == str(tmp_path / "theirs")
