"""Several people per frame as OpenPose itself writes them (``--write_json`` with the BODY_25
model and ``--face --hand``): every person's face and hand arrays, ``person_id`` -1, six
significant digits, missing parts as 0, people ordered by OpenPose's score (not by identity), a
dancer split into two partial skeletons now and then, a bystander's fragment at the edge,
confidences a hair over 1 and frames with nobody. ``poses import --people`` keeps the dancers,
each as itself.

No public repository we could read holds real multi-person OpenPose output under a licence
that allows copying it, so these files are made here, in that exact format (the layout of
OpenPose's doc/02_output.md and of the single-person files the importer already reads)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from robodance.pose.multitrack import join_split_people
from robodance.pose.openpose import read_openpose_folder
from robodance.pose.sequence import load_poses
from robodance.pose.skeleton import BODY25_TO_COCO18

FRAMES = 150
# A standing figure in body-local units (neck at 0, torso 1), COCO-18.
_BODY = np.array([
    [0.0, -0.45], [0.0, 0.0], [-0.4, 0.0], [-0.55, 0.45], [-0.6, 0.9], [0.4, 0.0], [0.55, 0.45],
    [0.6, 0.9], [-0.22, 1.0], [-0.25, 1.55], [-0.25, 2.1], [0.22, 1.0], [0.25, 1.55], [0.25, 2.1],
    [-0.08, -0.52], [0.08, -0.52], [-0.17, -0.48], [0.17, -0.48],
])  # fmt: skip
_LEGS = [8, 9, 10, 11, 12, 13]  # COCO-18 hips, knees, ankles
_UPPER = [k for k in range(18) if k not in _LEGS]


def _dancer(t: int, who: int, rng: np.random.Generator) -> np.ndarray:
    """(18, 3) px: three dancers of different builds; 0 and 1 cross in the middle of the take."""
    x = {0: 150 + 5 * t, 1: 900 - 5 * t, 2: 520 + 40 * np.sin(t / 12)}[who]
    size, wide = {0: (70, 1.0), 1: (64, 1.35), 2: (58, 0.8)}[who]
    b = _BODY.copy()
    b[[2, 5, 8, 11], 0] *= wide
    b[[4, 7], 1] -= 0.5 * np.sin(t / 6 + who)  # arms dance
    kp = np.zeros((18, 3))
    kp[:, :2] = b * size + (x, 180 + 15 * who) + rng.normal(0, 1.5, (18, 2))
    kp[:, 2] = rng.uniform(0.55, 0.97, 18)
    kp[rng.random(18) < 0.05, 2] = 1.0008  # OpenPose's rounding over 1, seen in real files
    return kp


def _take(seed: int = 0) -> tuple[list[list[np.ndarray]], list[list[int]], list[dict[int, np.ndarray]]]:
    """Per frame the people as OpenPose lists them, who each one is (3: a dancer's split-off legs,
    4: a bystander's fragment), and each dancer's body as it was seen (whole, where OpenPose split it)."""
    rng = np.random.default_rng(seed)
    frames, truth, bodies = [], [], []
    for t in range(FRAMES):
        people: list[tuple[np.ndarray, int]] = []
        seen: dict[int, np.ndarray] = {}
        for who in range(3):
            kp = _dancer(t, who, rng)
            if who == 1 and 68 <= t < 82:  # behind dancer 0 while they cross: legs hidden
                kp[_LEGS] = 0.0
            if rng.random() < 0.08:  # a missed detection
                continue
            seen[who] = np.where(kp[:, 2:] > 1.0, np.concatenate([kp[:, :2], np.ones((18, 1))], 1), kp)
            if who == 2 and t % 23 == 5:  # OpenPose parses one body as two people
                legs = np.zeros((18, 3))
                legs[_LEGS] = kp[_LEGS]
                kp = kp.copy()
                kp[_LEGS] = 0.0
                people.append((legs, 3))
            people.append((kp, who))
        if t % 17 == 3:  # a hand and an elbow at the frame's edge, low confidence
            frag = np.zeros((18, 3))
            frag[[6, 7]] = [[1270, 400, 0.21], [1275, 450, 0.18]]
            people.append((frag, 4))
        if t in (40, 41):
            people, seen = [], {}  # nobody found in these frames
        # OpenPose lists people by their score: many confident keypoints first
        people.sort(key=lambda p: -float(np.sum(p[0][:, 2])))
        frames.append([p for p, _ in people])
        truth.append([w for _, w in people])
        bodies.append(seen)
    return frames, truth, bodies


def _num(v: float) -> str:
    return "0" if v == 0 else f"{v:.6g}"


def _write_take(folder: Path, frames: list[list[np.ndarray]]) -> Path:
    """One ``<video>_<12 digits>_keypoints.json`` a frame, byte for byte as OpenPose 1.7 writes
    them with ``--face --hand`` (BODY_25: the COCO-18 points plus MidHip and the feet)."""
    folder.mkdir(parents=True)
    rng = np.random.default_rng(9)
    for t, people in enumerate(frames):
        out = []
        for p in people:
            b = np.zeros((25, 3))
            b[BODY25_TO_COCO18] = p
            if p[8, 2] > 0 and p[11, 2] > 0:
                b[8] = [(p[8, 0] + p[11, 0]) / 2, (p[8, 1] + p[11, 1]) / 2, min(p[8, 2], p[11, 2])]
            if p[10, 2] > 0:  # feet near the ankles
                b[19:22] = p[10] + [[-8, 10, 0], [8, 10, 0], [0, 4, 0]]
            face = np.column_stack([rng.uniform(0, 1280, 70), rng.uniform(0, 720, 70), rng.uniform(0, 1, 70)])
            hands = [np.column_stack([rng.uniform(0, 1280, 21), rng.uniform(0, 720, 21), rng.uniform(0, 1, 21)])
                     for _ in range(2)]  # fmt: skip
            fields: list[tuple[str, Any]] = [
                ("person_id", "[-1]"),
                ("pose_keypoints_2d", b),
                ("face_keypoints_2d", face),
                ("hand_left_keypoints_2d", hands[0]),
                ("hand_right_keypoints_2d", hands[1]),
                *[(f"{k}_keypoints_3d", "[]") for k in ("pose", "face", "hand_left", "hand_right")],
            ]
            parts = [f'"{k}":' + (v if isinstance(v, str) else "[" + ",".join(_num(x) for x in v.ravel()) + "]")
                     for k, v in fields]  # fmt: skip
            out.append("{" + ",".join(parts) + "}")
        text = '{"version":1.3,"people":[' + ",".join(out) + "]}"
        json.loads(text)  # well-formed, as OpenPose's own writer is
        (folder / f"trio_take_{t:012d}_keypoints.json").write_text(text)
    return folder


def test_openpose_style_people_load_as_coco18_in_their_frames(tmp_path: Path) -> None:
    frames, _, _ = _take()
    src = _write_take(tmp_path / "op", frames)
    take = read_openpose_folder(src)
    assert len(take.frames) == FRAMES and take.model == "body25"
    for t in (0, 40, 77, 120):
        got = take.frames[t]
        assert got.shape == (len(frames[t]), 18, 3)
        for p, want in zip(got, frames[t], strict=True):
            np.testing.assert_allclose(p[:, :2], want[:, :2], rtol=1e-5, atol=1e-3)
            np.testing.assert_allclose(p[:, 2], np.minimum(want[:, 2], 1.0), atol=1e-5)


def test_split_bodies_are_joined_and_nothing_else_is() -> None:
    frames, truth, bodies = _take()
    joined = 0
    for t, people in enumerate(frames):
        arr = np.stack(people) if people else np.zeros((0, 18, 3))
        out, n = join_split_people(np.minimum(arr, [np.inf, np.inf, 1.0]))
        split = 3 in truth[t] and 2 in truth[t]
        assert n == int(split), t
        joined += n
        if split:  # dancer 2 is whole again, in one detection; the legs alone are gone
            assert len(out) == len(people) - 1
            assert any(np.allclose(p, bodies[t][2], atol=1e-9) for p in out)
        else:  # dancer 1 without legs (the crossing) and the bystander's fragment stay as they are
            np.testing.assert_array_equal(out, np.minimum(arr, [np.inf, np.inf, 1.0]))
    assert joined >= 4


def test_import_people_keeps_each_dancer_through_splits_fragments_and_a_crossing(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    frames, _, bodies = _take()
    src = _write_take(tmp_path / "op", frames)
    code, _, err = cli(
        "poses", "import", src, "--people", "3", "-o", tmp_path / "dancers", "--image-size", "1280x720"
    )
    assert code == 0, err
    files = sorted(p.name for p in (tmp_path / "dancers").iterdir())
    assert files == ["dancer-1.npz", "dancer-2.npz", "dancer-3.npz"]
    owners = []
    for f in files:
        seq = load_poses(tmp_path / "dancers" / f)
        assert seq.num_frames == FRAMES
        mine: set[int] = set()
        shown = 0
        for t in range(FRAMES):
            kp = seq.keypoints[t].astype(np.float64)
            if not kp[:, 2].any():
                continue
            shown += 1
            # wherever the file holds somebody, it is one dancer's body as seen, whole
            hits = [w for w, b in bodies[t].items() if np.allclose(kp, b, atol=2e-3)]
            assert len(hits) == 1, (f, t)
            mine.add(hits[0])
        assert len(mine) == 1, (f, mine)  # the same dancer all along: no identity switch
        who = next(iter(mine))
        seen = sum(who in b for b in bodies)
        assert shown >= seen - 3, (f, shown, seen)  # and nearly every frame that dancer was seen in
        owners.append(who)
    assert sorted(owners) == [0, 1, 2]  # the three dancers, one file each (not the legs, not the bystander)
