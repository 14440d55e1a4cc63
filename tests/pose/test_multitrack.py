"""Multi-person tracking: crossings, occlusion, exits and re-entries, bystanders, the IDSW metric,
and ``poses import --people``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robodance.pose.crowd import Crowd, identity_metrics, synth_crowd
from robodance.pose.multitrack import Track, TrackSet, rank_people, track_people
from robodance.pose.sequence import load_poses
from tests.conftest import assert_one_line_error
from tests.pose import samples

# A standing figure in body-local units (neck at 0, torso 1), COCO-18.
_BODY = np.array([
    [0.0, -0.45], [0.0, 0.0], [-0.4, 0.0], [-0.55, 0.45], [-0.6, 0.9], [0.4, 0.0], [0.55, 0.45],
    [0.6, 0.9], [-0.22, 1.0], [-0.25, 1.55], [-0.25, 2.1], [0.22, 1.0], [0.25, 1.55], [0.25, 2.1],
    [-0.08, -0.52], [0.08, -0.52], [-0.17, -0.48], [0.17, -0.48],
])  # fmt: skip


def _person(x: float, y: float, size: float, *, wide: float = 1.0, arm: float = 0.0) -> np.ndarray:
    b = _BODY.copy()
    b[[2, 5, 8, 11], 0] *= wide  # shoulders, hips: another build
    b[[4, 7], 1] -= arm  # wrists up
    kp = np.zeros((18, 3))
    kp[:, :2] = b * size + (x, y)
    kp[:, 2] = 0.9
    return kp


def _crossing(frames: int = 90, hide: tuple[int, int] = (40, 50)) -> Crowd:
    """Two people walk towards each other and cross; the one behind is not detected while hidden."""
    out, truth = [], []
    for t in range(frames):
        a = _person(100 + 6 * t, 200, 60, wide=1.0)  # in front, left to right
        b = _person(640 - 6 * t, 190, 55, wide=1.3, arm=0.4 * np.sin(t / 5))  # behind, right to left
        dets = [(a, 0)]
        if not hide[0] <= t < hide[1]:
            dets.append((b, 1))
        if t % 2:
            dets.reverse()
        out.append(np.stack([d for d, _ in dets]))
        truth.append(np.array([p for _, p in dets]))
    present = np.ones((frames, 2), dtype=bool)
    return Crowd(out, truth, ["dancer", "dancer"], (800, 600), 30.0, present)


def test_a_crossing_with_occlusion_keeps_both_identities() -> None:
    crowd = _crossing()
    res = track_people(crowd.frames)
    m = identity_metrics(crowd, res)
    assert m.id_switches == 0, m.switches
    assert m.covered == m.dancer_frames  # every detection was taken by the right person's track
    assert len(res.tracks) == 2


def test_exit_and_reentry_through_the_same_wing_is_reidentified() -> None:
    frames, truth = [], []
    for t in range(200):
        a = _person(300, 200, 60)
        dets = [(a, 0)]
        x = 600 + 5 * t if t < 60 else (900 if t < 140 else 900 - 5 * (t - 140))
        if not 60 <= t < 140:
            dets.append((_person(x, 210, 58, wide=1.3), 1))
        frames.append(np.stack([d for d, _ in dets]))
        truth.append(np.array([p for _, p in dets]))
    crowd = Crowd(frames, truth, ["dancer", "dancer"], (1000, 600), 30.0, np.ones((200, 2), bool))
    res = track_people(frames)
    m = identity_metrics(crowd, res)
    assert m.id_switches == 0, m.switches
    assert res.reidentifications >= 1
    # A different person (another build) coming in there instead is not taken for them.
    frames2 = [f.copy() for f in frames]
    for t in range(140, 200):
        for k in range(len(frames2[t])):
            if truth[t][k] == 1:
                frames2[t][k] = _person(900 - 5 * (t - 140), 210, 58, wide=0.7)
    res2 = track_people(frames2)
    assert res2.reidentifications == 0
    assert len(res2.tracks) == 3


def test_a_single_spurious_detection_is_no_person() -> None:
    frames = [np.stack([_person(300, 200, 60)]) for _ in range(30)]
    frames[10] = np.stack([_person(300, 200, 60), _person(700, 100, 30)])
    res = track_people(frames)
    assert len(res.tracks) == 1 and res.tracks[0].frames == 30


def test_identity_metrics_count_a_swap() -> None:
    crowd = _crossing(hide=(1000, 1000))
    res = track_people(crowd.frames)
    assert identity_metrics(crowd, res).id_switches == 0
    # Swap the two tracks' detections from frame 60 on: both people change identity once.
    a, b = res.tracks
    for f in range(60, 90):
        a.choice[f], b.choice[f] = b.choice[f], a.choice[f]
    m = identity_metrics(crowd, res)
    assert m.id_switches == 2
    assert {(s[0], s[1]) for s in m.switches} == {(60, 0), (60, 1)}
    assert m.per_1000 == pytest.approx(1000 * 2 / crowd_frames(crowd))


def crowd_frames(crowd: Crowd) -> int:
    return sum(len(t) for t in crowd.truth)


def test_rank_people_puts_the_long_near_tracks_first() -> None:
    ts = TrackSet(
        [
            Track(1, {0: 0, 1: 0}),
            Track(2, dict.fromkeys(range(50), 1)),
            Track(3, dict.fromkeys(range(50), 2)),
        ],
        50,
        {1: 80.0, 2: 60.0, 3: 20.0},
    )
    assert [t.track_id for t in rank_people(ts)] == [2, 3, 1]


# The crowd of seed 1 made from the generator-2 corpus made the tracker swap two dancers (frames
# 244-245, a strict xfail then); on the generator-3 corpus it keeps them apart.
@pytest.mark.parametrize(("seed", "dancers"), [(0, 2), (1, 3)])
def test_small_synthetic_crowds_meet_the_identity_goal(seed: int, dancers: int) -> None:
    crowd = synth_crowd(seed, dancers=dancers, bystanders=1, seconds=10)
    # The generator did what it says: dropped detections, a bystander, somebody hidden at times.
    detected = sum(len(t) for t in crowd.truth)
    assert detected < crowd.present.sum() * 0.95
    assert crowd.roles.count("bystander") == 1
    res = track_people(crowd.frames)
    m = identity_metrics(crowd, res)
    assert m.per_1000 <= 1.0, m.switches
    assert m.coverage > 0.98
    assert m.dancers_first  # --people N (N dancers) keeps the dancers, not the bystander


def _write_crowd(crowd: Crowd, folder: Path) -> Path:
    return samples.write_openpose_frames(folder, [list(f) for f in crowd.frames])


def test_cli_import_people_writes_one_file_per_dancer(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    crowd = _crossing()
    src = _write_crowd(crowd, tmp_path / "op")
    code, _, err = cli(
        "poses", "import", src, "--people", "all", "-o", tmp_path / "dancers", "--image-size", "800x600"
    )
    assert code == 0, err
    files = sorted((tmp_path / "dancers").iterdir())
    assert [f.name for f in files] == ["dancer-1.npz", "dancer-2.npz"]
    # Each file is one person, frame for frame (the ranking puts the one always seen first).
    for rank, person in ((1, 0), (2, 1)):
        seq = load_poses(tmp_path / "dancers" / f"dancer-{rank}.npz")
        assert seq.num_frames == 90 and seq.image_size == (800, 600)
        for t in range(90):
            where = np.flatnonzero(crowd.truth[t] == person)
            if where.size:
                np.testing.assert_allclose(seq.keypoints[t], crowd.frames[t][where[0]], atol=1e-4)
            else:
                assert not seq.keypoints[t, :, 2].any()
        assert seq.metadata["openpose"]["person"]["rank"] == rank
    code, _out, err = cli("poses", "import", src, "--people", "1", "-o", tmp_path / "one")
    assert code == 0, err
    assert [f.name for f in (tmp_path / "one").iterdir()] == ["dancer-1.npz"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--people", "0"], "--people"),
        (["--people", "two"], "--people"),
        (["--people", "all", "-o", "x.npz"], "folder"),
    ],
)
def test_cli_import_people_mistakes(cli, tmp_path: Path, args: list[str], needle: str) -> None:  # type: ignore[no-untyped-def]
    src = _write_crowd(_crossing(frames=20), tmp_path / "op")
    if "-o" not in args:
        args = [*args, "-o", str(tmp_path / "out")]
    code, _, err = cli("poses", "import", src, *args)
    assert code == 2
    assert_one_line_error(err, needle)
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.npz").exists()
