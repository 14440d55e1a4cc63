"""Section labels drawn in the video of a composed dance (``play --sim --record``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robodance.compose.labels import LABELS_FORMAT, LABELS_VERSION, caption_track
from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import load_robot
from robodance.session import VIDEO_FPS, SimOptions, simulate
from robodance.telemetry import PHASES
from robodance.video import read_video_frames

FPS = 30.0


def _labelled(robot_name: str = "robodancer", frames: int = 30) -> Choreography:
    """A still dance of ``frames`` at home with three sections (lead-in, then two named ones)."""
    robot = load_robot(robot_name)
    section = np.array([0] * 6 + [1] * 12 + [2] * (frames - 18), dtype=int)
    labels = {
        "format": LABELS_FORMAT,
        "version": LABELS_VERSION,
        "names": {"section": ["lead-in", "opening", "natta left"], "adavu": ["tatta", "natta", "none"]},
        "section": section.tolist(),
        "adavu": [2] * 6 + [2] * 12 + [1] * (frames - 18),
        "beat": (np.arange(frames) / 10.0).tolist(),
        "cycle_beat": [0] * 6 + [2] * 12 + [6] * (frames - 18),
    }
    return Choreography(robot=robot.name, joints=tuple(robot.joint_names),
                        positions=np.tile(robot.home, (frames, 1)), fps=FPS,
                        metadata={"labels": labels, "compose": {"thala": "adi"}})  # fmt: skip


def test_caption_names_section_adavu_and_beat_at_each_time() -> None:
    cap = caption_track(_labelled())
    assert cap is not None
    assert cap(0.0) == "lead-in"
    assert cap(-1.0) == "lead-in"  # before the dance: its first frame
    assert cap(6 / FPS) == "1/2 opening · beat 3 of adi"  # cycle beat 2 -> "beat 3"
    assert cap(20 / FPS) == "2/2 natta left · beat 7 of adi"  # "natta" is in the name: not repeated
    assert cap(100.0) == cap(29 / FPS)  # after the end: the last frame


def test_adavu_shown_when_the_section_name_does_not_say_it() -> None:
    chor = _labelled()
    chor.metadata["labels"]["names"]["section"][2] = "second"
    cap = caption_track(chor)
    assert cap is not None and cap(20 / FPS) == "2/2 second (natta) · beat 7 of adi"


def test_no_caption_without_section_labels() -> None:
    chor = _labelled()
    assert caption_track(Choreography(chor.robot, chor.joints, chor.positions, chor.fps)) is None


def test_recorded_video_shows_the_caption_and_only_there(tmp_path: Path) -> None:
    chor = _labelled()
    robot = load_robot("robodancer")
    videos, runs = {}, {}
    for name, caption in (("plain", None), ("captioned", caption_track(chor))):
        path = tmp_path / f"{name}.mp4"
        runs[name] = simulate(chor, robot, SimOptions(record=path, size=(320, 240), from_first_pose=True,
                                                      caption=caption))  # fmt: skip
        videos[name] = read_video_frames(path).astype(np.int16)
    plain, captioned = videos["plain"], videos["captioned"]
    assert plain.shape == captioned.shape
    diff = np.abs(plain - captioned).max(axis=(0, 3))  # (H, W): where any frame differs
    rows = np.flatnonzero(diff.max(axis=1) > 60)
    assert rows.size and rows.max() < 240 // 8, rows  # text in the top band, the robot untouched
    # the text follows the dance: video frames at dance frames 12 (section 1) and 24 (section 2)
    tel = runs["captioned"].telemetry
    t_dance = float(np.asarray(tel.t)[np.asarray(tel.phase) == PHASES.index("dance")][0]) - float(tel.t[0])
    band = captioned[:, : 240 // 8]
    at = {k: round((t_dance + k / FPS) * VIDEO_FPS) for k in (10, 14, 24)}
    assert np.abs(band[at[10]] - band[at[24]]).max() > 60
    assert np.abs(band[at[10]] - band[at[14]]).max() < 30  # same section, same beat: same text


def test_play_sim_record_draws_the_labels(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    chor = _labelled()
    bare = Choreography(chor.robot, chor.joints, chor.positions, chor.fps)
    tops = []
    for name, c in (("labelled", chor), ("bare", bare)):
        save_choreography(tmp_path / f"{name}.chor.json", c)
        video = tmp_path / f"{name}.mp4"
        code, _, err = cli("play", tmp_path / f"{name}.chor.json", "--sim", "--record", video, "--size", "320x240",
                           "--no-viewer")  # fmt: skip
        assert code == 0, err
        tops.append(read_video_frames(video)[:, : 240 // 8].astype(np.int16))
    assert np.abs(tops[0] - tops[1]).max() > 60  # only the labelled dance has a caption
