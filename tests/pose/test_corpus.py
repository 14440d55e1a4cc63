"""The procedural corpus: determinism, the pose contract, the adavu families' characteristic
movement, the beat grid, and the detector model's rates."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.errors import FormatError, UsageError
from robodance.pose.corpus import (
    ADAVU_NAMES,
    FAMILIES,
    LAYAS,
    THALAS,
    CorpusOptions,
    load_corpus,
    synthesize,
    write_corpus,
)
from robodance.pose.corpus.adavus import REST
from robodance.pose.corpus.camera import camera_from_metadata
from robodance.pose.corpus.motion import Key, jump_lift, render_track
from robodance.pose.corpus.synth import render_adavu
from robodance.pose.skeleton import (
    L_ANKLE,
    L_EAR,
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    NECK,
    NOSE,
    R_ANKLE,
    R_EAR,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
)

FAMILY_NAMES = [f.name for f in FAMILIES]


@pytest.fixture(scope="module")
def corpus() -> list:  # type: ignore[type-arg]
    """Six minutes with every option at its default (one synthesis shared by several tests)."""
    return synthesize(6.0, 11)


def _mid_hip(p: np.ndarray) -> np.ndarray:
    return (p[:, R_HIP] + p[:, L_HIP]) / 2


def _dominant_period(x: np.ndarray, fps: float, lo_s: float, hi_s: float) -> float:
    """Lag (s) of the highest autocorrelation peak of ``x`` (T,) or (T, D) in [lo_s, hi_s]."""
    x = x.reshape(len(x), -1) - x.reshape(len(x), -1).mean(0)
    n = len(x)
    ac = np.array([np.sum(x[k:] * x[: n - k]) / (n - k) for k in range(int(hi_s * fps) + 2)])
    lo = int(lo_s * fps)
    seg = ac[lo:]
    peaks = [i for i in range(1, len(seg) - 1) if seg[i] >= seg[i - 1] and seg[i] >= seg[i + 1]]
    assert peaks, "no periodicity at all"
    return (lo + max(peaks, key=lambda i: seg[i])) / fps


# ---------------------------------------------------------------------------------------------
# Determinism and the contract
# ---------------------------------------------------------------------------------------------


def test_same_seed_same_bytes_other_seed_other_dance() -> None:
    a = synthesize(0.6, 5)
    b = synthesize(0.6, 5)
    c = synthesize(0.6, 6)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keypoints.tobytes() == y.keypoints.tobytes()
        assert x.keypoints_3d is not None and y.keypoints_3d is not None
        assert x.keypoints_3d.tobytes() == y.keypoints_3d.tobytes()
        assert {k: v.tobytes() for k, v in x.labels.items()} == {k: v.tobytes() for k, v in y.labels.items()}
        assert x.metadata == y.metadata
    assert a[0].keypoints.shape != c[0].keypoints.shape or not np.array_equal(a[0].keypoints, c[0].keypoints)


def test_written_corpus_reloads_identically(tmp_path) -> None:  # type: ignore[no-untyped-def]
    paths = write_corpus(tmp_path / "c", 0.5, 3, thala="rupaka")
    assert [p.name for p in paths] == [f"take_{i:03d}.npz" for i in range(len(paths))]
    back = load_corpus(tmp_path / "c")
    again = synthesize(0.5, 3, thala="rupaka")
    assert len(back) == len(again)
    for x, y in zip(back, again, strict=True):
        assert x.keypoints.tobytes() == y.keypoints.tobytes()
        assert x.metadata == y.metadata
    readme = (tmp_path / "c" / "README.md").read_text()
    assert "CC0-1.0" in readme and "redistribute" in readme


def test_contract(corpus) -> None:  # type: ignore[no-untyped-def]
    assert sum(s.num_frames for s in corpus) == round(6.0 * 60 * 30)
    dancers = set()
    for s in corpus:
        md = s.metadata
        assert s.frame == "pixels" and s.fps == 30.0
        w, h = s.image_size
        assert (w, h) == tuple(md["camera"]["image_size"])
        kp, k3 = s.keypoints, s.keypoints_3d
        assert kp.dtype == np.float32 and kp.shape[1:] == (18, 3)
        assert k3 is not None and k3.dtype == np.float32 and k3.shape == kp.shape
        missing = kp[..., 2] == 0
        assert np.all(kp[missing][:, :2] == 0)  # OpenPose writes 0, 0 for a missed point
        seen = ~missing
        assert np.all(
            (kp[seen][:, 0] >= 0) & (kp[seen][:, 0] < w) & (kp[seen][:, 1] >= 0) & (kp[seen][:, 1] < h)
        )
        assert np.all(k3[..., 2] < 0)  # in front of the camera (z toward the camera)
        a = s.labels["adavu"]
        assert a.dtype == np.int16 and a.min() >= 0 and a.max() < len(md["adavu_names"])
        assert md["adavu_names"] == list(ADAVU_NAMES)
        beat = s.labels["beat"]
        assert beat.dtype == np.float32 and beat[0] == 0 and np.all(np.diff(beat) > 0)
        cb = s.labels["cycle_beat"]
        assert cb.dtype == np.int16 and set(np.unique(cb)) <= set(range(md["beats_per_cycle"]))
        assert md["thala"] in THALAS and THALAS[md["thala"]].beats == md["beats_per_cycle"]
        assert md["laya"] in LAYAS and md["strokes_per_beat"] == LAYAS[md["laya"]]
        assert 60 <= md["bpm"] <= 100
        assert md["source"] == "robodance procedural corpus" and md["licence"].startswith("CC0-1.0")
        assert md["seed"] == 11
        assert {"height", "shoulder_half", "upper_arm", "forearm"} <= set(md["dancer"])
        assert {"focal_px", "yaw_deg", "pitch_deg", "distance_m"} <= set(md["camera"])
        assert md["adavus"] == [seg["adavu"] for seg in md["segments"]]
        dancers.add(md["dancer"]["id"])
    assert len(dancers) >= 3  # several dancers with their own proportions


def test_every_family_thala_and_laya_occur(corpus) -> None:  # type: ignore[no-untyped-def]
    names = {ADAVU_NAMES[i] for s in corpus for i in np.unique(s.labels["adavu"])}
    assert names == set(ADAVU_NAMES)
    assert {s.metadata["laya"] for s in corpus} == set(LAYAS)
    assert len({s.metadata["thala"] for s in corpus}) >= 3
    heights = {s.metadata["dancer"]["height"] for s in corpus}
    assert max(heights) - min(heights) > 0.05


def test_options_restrict_the_corpus() -> None:
    seqs = synthesize(1.0, 2, thala="misra_chapu", laya=["drut"], adavus="natta,sarika", bpm=(70, 72))
    for s in seqs:
        assert s.metadata["thala"] == "misra_chapu" and s.metadata["beats_per_cycle"] == 7
        assert s.metadata["laya"] == "drut"
        assert 70 <= s.metadata["bpm"] <= 72
        assert set(s.metadata["adavus"]) <= {"natta", "sarika"}


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"thala": "jhampa"}, "unknown thala 'jhampa'; choose from adi, rupaka"),
        ({"laya": "presto"}, "unknown laya 'presto'; choose from vilambita"),
        ({"adavus": "twist"}, "unknown adavu 'twist'"),
        ({"bpm": "100-60"}, "bpm range 100-60 has its minimum above its maximum"),
        ({"dancers": 0}, "dancers must be a whole number from 1 to 1000"),
        ({"dropout": 0.9}, "dropout must lie in [0, 0.5]"),
        ({"colour": "red"}, "unknown corpus option 'colour'; valid: thala, laya"),
    ],
)
def test_bad_options(options: dict[str, object], message: str) -> None:
    with pytest.raises(UsageError) as e:
        CorpusOptions.from_options(**options)
    assert message in str(e.value)


@pytest.mark.parametrize(
    ("args", "message"),
    [((0.0, 1), "minutes must be > 0"), ((-1.0, 1), "minutes must be > 0"),
     ((math.nan, 1), "minutes must be a finite number"), ((1.0, -3), "seed must be a whole number >= 0")],
)  # fmt: skip
def test_bad_arguments(args: tuple[float, int], message: str) -> None:
    with pytest.raises(UsageError, match=message):
        synthesize(*args)
    with pytest.raises(UsageError, match="fps must be"):
        synthesize(1.0, 1, fps=0)


def test_load_corpus_errors(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FormatError, match="no such corpus folder"):
        load_corpus(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FormatError, match="no such corpus index"):
        load_corpus(tmp_path / "empty")
    (tmp_path / "empty" / "index.json").write_text('{"format": "something else"}')
    with pytest.raises(FormatError, match="not a robodance corpus index"):
        load_corpus(tmp_path / "empty")


# ---------------------------------------------------------------------------------------------
# The beat grid
# ---------------------------------------------------------------------------------------------


def test_beats_agree_with_bpm_and_segments_start_on_the_sam(corpus) -> None:  # type: ignore[no-untyped-def]
    for s in corpus:
        md = s.metadata
        beat = s.labels["beat"].astype(np.float64)
        # The tempo drifts a little but the take's mean tempo is the stated bpm.
        t = np.arange(s.num_frames) / s.fps
        slope = np.polyfit(t, beat, 1)[0] * 60
        assert slope == pytest.approx(md["bpm"], rel=0.01)
        n = md["beats_per_cycle"]
        np.testing.assert_array_equal(s.labels["cycle_beat"], (np.floor(beat) - md["sam_beat"]) % n)
        for seg in md["segments"]:
            if seg["start_frame"] >= s.num_frames:
                continue
            b = beat[seg["start_frame"]]
            per_frame = md["bpm"] / 60 / s.fps * 1.5
            assert abs((b - md["sam_beat"]) / n - round((b - md["sam_beat"]) / n)) * n < per_frame, seg
        a = s.labels["adavu"]
        first = int(np.argmax(a != ADAVU_NAMES.index(REST)))
        assert first == md["segments"][0]["start_frame"]  # standing before the first sam


def test_stamps_fall_on_the_strokes() -> None:
    """The body's recoil dips (stamps) lie on the stroke grid: tatta stamps on every stroke."""
    bpm = 75.0
    perf = render_adavu("tatta", 1, laya="madhya", bpm=bpm, passes=4, seed=3)
    y = _mid_hip(perf.body)[:, 1]
    seg = perf.segments[0]
    lo, hi = seg["start_frame"] + 10, seg["end_frame"] - 10
    dy = np.diff(y)
    minima = [i for i in range(lo, hi) if dy[i - 1] < 0 <= dy[i] and y[i] < np.median(y[lo:hi])]
    assert len(minima) > 20
    strokes = perf.beat[minima] * 2  # two strokes per beat in madhya
    # The dip bottoms out ~0.1 s (the knees' recoil, 0.09 s, plus the dancer's lag) after the strike.
    offset = strokes - np.floor(strokes)
    assert np.median(offset) < 0.45 and np.percentile(offset, 90) < 0.6
    assert np.std(offset) < 0.12


# ---------------------------------------------------------------------------------------------
# Every family's characteristic movement, measured on its noise-free 3-D body points
# ---------------------------------------------------------------------------------------------


def _dance(name: str, variation: int = 0, skip: int = 15, **kw: object):  # type: ignore[no-untyped-def]
    """The noise-free performance and its body points from ``skip`` frames after the sam (past
    the move out of the standing start) to the end of the adavu."""
    perf = render_adavu(name, variation, **kw)  # type: ignore[arg-type]
    seg = perf.segments[0]
    return perf, perf.body[seg["start_frame"] + skip : seg["end_frame"]]


def test_natyarambhe_wrists_at_shoulder_height_and_far_out() -> None:
    _, p = _dance("tatta", 1)  # tatta in natyarambhe
    for sh, wr in ((R_SHOULDER, R_WRIST), (L_SHOULDER, L_WRIST)):
        height = p[:, wr, 1] - p[:, sh, 1]
        # Arms out at shoulder height, the soft elbow carrying the hand a little above it, as the
        # recorded dancers do (Kinect D1, upper arm 80-105° up, elbow under 70°: the wrist 0.04-0.12 m
        # above the shoulder at the median, 0.15-0.23 m at the 95th percentile, take by take).
        assert np.all((height > -0.12) & (height < 0.22))
        assert abs(float(np.median(height))) < 0.15
        reach = np.abs(p[:, wr, 0] - p[:, NECK, 0])
        arm = np.linalg.norm(p[:, wr] - p[:, sh], axis=-1)
        assert np.all(reach > 0.6) and np.median(arm) > 0.45
    # The head is still in tatta.
    assert np.std(p[:, NOSE, 0] - p[:, NECK, 0]) < 0.02  # natta's head turns move it ~0.06 m


def test_tatta_hands_on_the_waist() -> None:
    _, p = _dance("tatta", 0)
    hip, neck = _mid_hip(p), p[:, NECK]
    for wr in (R_WRIST, L_WRIST):
        assert np.all(p[:, wr, 1] < neck[:, 1] - 0.15) and np.all(p[:, wr, 1] > hip[:, 1])
        assert np.all(np.abs(p[:, wr, 0] - hip[:, 0]) < 0.3)


def test_natta_alternates_sides_with_the_phrase_and_the_head_follows() -> None:
    bpm = 80.0
    _, p = _dance("natta", 3, bpm=bpm, passes=4)
    diff = p[:, R_WRIST, 1] - p[:, L_WRIST, 1]  # which hand is up
    assert diff.max() > 0.5 and diff.min() < -0.5
    phrase_s = 8 * 60 / bpm
    assert _dominant_period(diff, 30.0, 0.5 * phrase_s, 1.5 * phrase_s) == pytest.approx(phrase_s, rel=0.1)
    # The head turns toward the raised (stretched) hand: to the dancer's right is -x.
    head = p[:, NOSE, 0] - p[:, NECK, 0]
    strong = np.abs(diff) > 0.5
    assert np.mean(np.sign(head[strong]) == -np.sign(diff[strong])) > 0.8


def test_visharu_sweeps_the_arm_in_a_circle() -> None:
    _, p = _dance("visharu", 0)
    for sh, wr in ((R_SHOULDER, R_WRIST), (L_SHOULDER, L_WRIST)):
        rel = p[:, wr] - p[:, sh]
        y, z = rel[:, 1], rel[:, 2]
        area = 0.5 * abs(np.sum(y[:-1] * z[1:] - y[1:] * z[:-1]))  # shoelace, the loop in y-z
        assert area > 0.2  # summed over the passes' circles (m²)
        assert np.ptp(y) > 0.6  # up above the shoulder and down below it


def test_tatti_mettu_rises_and_drops_every_two_strokes() -> None:
    bpm = 70.0
    _, p = _dance("tatti_mettu", 0, bpm=bpm, passes=3)
    y = _mid_hip(p)[:, 1]
    assert np.ptp(y) > 0.012
    stroke = 60 / bpm
    assert _dominant_period(y, 30.0, 1.5 * stroke, 2.5 * stroke) == pytest.approx(2 * stroke, rel=0.15)


def test_kuditta_mettu_jumps_off_the_floor() -> None:
    _, p = _dance("kuditta_mettu", 0, bpm=65.0)
    feet = np.minimum(p[:, R_ANKLE, 1], p[:, L_ANKLE, 1])
    stance = np.median(feet)
    assert feet.max() > stance + 0.04  # both feet in the air
    assert np.ptp(_mid_hip(p)[:, 1]) > 0.05


def test_kuditta_nattal_jumps_into_the_side_stretch_and_travels() -> None:
    _, p = _dance("kuditta_nattal", 0, bpm=65.0)
    hip = _mid_hip(p)
    out = np.maximum(np.abs(p[:, R_ANKLE, 0] - hip[:, 0]), np.abs(p[:, L_ANKLE, 0] - hip[:, 0]))
    assert out.max() > 0.5
    assert np.ptp(hip[:, 0]) > 0.2
    assert np.minimum(p[:, R_ANKLE, 1], p[:, L_ANKLE, 1]).max() > np.median(p[:, R_ANKLE, 1]) + 0.03


def test_mandi_sits_deep_with_arms_extended() -> None:
    perf, p = _dance("mandi", 0)
    standing = _mid_hip(perf.body[:10])[:, 1].mean()
    hip = _mid_hip(p)[:, 1]
    assert hip.min() < standing - 0.35
    deep = hip < np.percentile(hip, 10)
    reach = np.linalg.norm(p[deep, R_WRIST] - p[deep, R_SHOULDER], axis=-1)
    assert np.median(reach) > 0.45


def test_sarika_slides_sideways_and_back() -> None:
    bpm = 80.0
    perf, p = _dance("sarika", 0, bpm=bpm, passes=4)
    x = p[:, NECK, 0]
    assert np.ptp(x) > 0.3
    phrase_s = 8 * 60 / bpm
    assert _dominant_period(x, 30.0, 0.5 * phrase_s, 1.5 * phrase_s) == pytest.approx(phrase_s, rel=0.1)
    # Out to the right during the first half of a phrase, back by its end (beats from the sam).
    neck = perf.body[:, NECK, 0]
    at = [int(np.searchsorted(perf.beat, 2 + b)) for b in (8, 12, 16)]
    assert neck[at[1]] - neck[at[0]] < -0.25  # the dancer's right is -x
    assert abs(neck[at[2]] - neck[at[0]]) < 0.1


def test_tei_tei_dhatta_rises_and_stretches_an_arm() -> None:
    _, p = _dance("tei_tei_dhatta", 0)
    hip = _mid_hip(p)[:, 1]
    assert np.ptp(hip) > 0.15
    high = hip > np.percentile(hip, 90)
    reach = np.maximum(
        np.abs(p[high, R_WRIST, 0] - p[high, NECK, 0]), np.abs(p[high, L_WRIST, 0] - p[high, NECK, 0])
    )
    assert np.median(reach) > 0.6


def test_tirmana_raises_the_hands_overhead_three_times() -> None:
    _, p = _dance("tirmana", 0, skip=-15, passes=1)  # the first rise arrives on the sam
    above = (p[:, R_WRIST, 1] > p[:, NOSE, 1]) & (p[:, L_WRIST, 1] > p[:, NOSE, 1])
    rises = np.sum(above[1:] & ~above[:-1]) + int(above[0])
    assert rises == 3


def test_joining_steps_forward_with_the_hands_together() -> None:
    _, p = _dance("joining", 0)
    assert np.ptp(_mid_hip(p)[:, 2]) > 0.15
    assert np.linalg.norm(p[:, R_WRIST] - p[:, L_WRIST], axis=-1).min() < 0.3


def test_kuditta_tattal_rises_and_strikes_with_the_fists_on_the_hips() -> None:
    bpm = 70.0
    perf, p = _dance("kuditta_tattal", 0, bpm=bpm)
    hip = _mid_hip(p)
    h = float(perf.body[0, NECK, 1] - _mid_hip(perf.body[:1])[0, 1]) / 0.288  # the dancer's height
    for sh, el, wr, hp in ((R_SHOULDER, 3, R_WRIST, R_HIP), (L_SHOULDER, 6, L_WRIST, L_HIP)):
        # The wrist rests at the side of the hips: from the hip joint's height to a hand's width
        # above it, outside the hip joint, the elbow bent about a right angle and out to the side.
        up = p[:, wr, 1] - p[:, hp, 1]
        assert np.all((up > 0.0) & (up < 0.12 * h))
        assert np.all(np.abs(p[:, wr, 0] - hip[:, 0]) > np.abs(p[:, hp, 0] - hip[:, 0]))
        u, v = p[:, el] - p[:, sh], p[:, wr] - p[:, el]
        flex = np.degrees(
            np.arccos(np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1))
        )
        assert 85.0 < np.median(flex) < 115.0  # about a right angle (the waist bends it ~120°)
        assert np.all(np.abs(p[:, el, 0] - hip[:, 0]) > np.abs(p[:, wr, 0] - hip[:, 0]))  # elbows out
    # The body rises on the balls of the feet and drops with the heel strike: once every two strokes.
    assert np.ptp(hip[:, 1]) > 0.02
    assert _dominant_period(hip[:, 1], 30.0, 0.5, 3.0) == pytest.approx(2 * 60 / bpm, rel=0.1)


def test_families_are_all_tested() -> None:
    """Every family has a characteristic test above (this list must grow with FAMILIES)."""
    assert FAMILY_NAMES == [
        "tatta", "natta", "visharu", "tatti_mettu", "kuditta_mettu", "kuditta_nattal",
        "mandi", "sarika", "tei_tei_dhatta", "tirmana", "joining", "kuditta_tattal",
    ]  # fmt: skip


# ---------------------------------------------------------------------------------------------
# The camera and the detector model
# ---------------------------------------------------------------------------------------------


def test_keypoints_are_the_noisy_projection_of_the_3d_points() -> None:
    seqs = synthesize(1.0, 4, noise_px=2.0, dropout=0.05, low_conf=0.02)
    resid, dropped, low, total = [], 0, 0, 0
    for s in seqs:
        cam = camera_from_metadata(s.metadata["camera"])
        assert s.keypoints_3d is not None
        uv = cam.project(s.keypoints_3d.astype(np.float64))
        kp = s.keypoints.astype(np.float64)
        conf = kp[..., 2]
        normal = conf >= 0.35
        sigma = s.metadata["sensor"]["noise_px"]
        resid.append(((kp[..., :2] - uv)[normal] / sigma).ravel())
        w, h = s.image_size
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < w) & (uv[..., 1] >= 0) & (uv[..., 1] < h)
        body = inside[:, :14]  # face points are also hidden when turned away
        dropped += int(np.sum(conf[:, :14][body] == 0))
        low += int(np.sum((conf[:, :14][body] > 0) & (conf[:, :14][body] < 0.3)))
        total += int(body.sum())
        # The body frame is the camera frame turned back.
        back = cam.to_camera(cam.to_body(s.keypoints_3d.astype(np.float64)))
        np.testing.assert_allclose(back, s.keypoints_3d, atol=1e-5)
    r = np.concatenate(resid)
    assert np.std(r) == pytest.approx(1.0, rel=0.1)  # jitter SD = the take's noise_px
    assert abs(np.mean(r)) < 0.05
    assert dropped / total == pytest.approx(0.05, rel=0.3)
    assert low / total == pytest.approx(0.02 * 0.95, rel=0.3)


def test_no_noise_no_misses_when_switched_off() -> None:
    seqs = synthesize(0.5, 4, noise_px=0, dropout=0, low_conf=0, occlusion=False)
    for s in seqs:
        assert s.keypoints[..., 2].min() >= 0.35
        uv = camera_from_metadata(s.metadata["camera"]).project(s.keypoints_3d.astype(np.float64))  # type: ignore[union-attr]
        np.testing.assert_allclose(s.keypoints[..., :2], uv, atol=1e-3)


def test_turned_away_ear_is_missed() -> None:
    seqs = synthesize(2.0, 8, dropout=0, low_conf=0, adavus="natta")  # natta turns the head
    ears = np.concatenate([s.keypoints[:, [R_EAR, L_EAR], 2].ravel() for s in seqs])
    assert 0.01 < np.mean(ears == 0) < 0.5


# ---------------------------------------------------------------------------------------------
# Keyframe interpolation
# ---------------------------------------------------------------------------------------------


def test_minimum_jerk_keys_hold_and_arrive() -> None:
    t = np.linspace(0, 3, 3001)
    keys = [Key(1.0, 10.0, 0.4), Key(2.0, -5.0, 0.5)]
    x = render_track(keys, t, 0.0)
    assert np.all(x[t <= 0.6] == 0.0)  # holds until the move starts
    assert x[np.searchsorted(t, 1.0)] == pytest.approx(10.0)
    assert np.all(x[(t >= 1.0) & (t <= 1.5)] == pytest.approx(10.0))
    assert x[-1] == pytest.approx(-5.0)
    v = np.diff(x) / np.diff(t)
    # Minimum jerk peaks at 1.875 times the mean speed, in the middle of the move.
    assert np.max(np.abs(v[(t[1:] > 0.6) & (t[1:] < 1.0)])) == pytest.approx(1.875 * 10 / 0.4, rel=0.01)


def test_speed_limit_stops_a_move_short() -> None:
    t = np.linspace(0, 2, 2001)
    x = render_track([Key(1.0, 100.0, 0.2)], t, 0.0, vmax=50.0)
    # 0.2 s is too short at 50/s, and the key comes 2 s after the start knot: the move stretches.
    assert x[-1] == pytest.approx(100.0)
    assert np.max(np.diff(x) / np.diff(t)) <= 1.875 * 50.0 * 1.01
    short = render_track([Key(0.0, 0.0), Key(0.5, 100.0)], np.linspace(0.0, 1.0, 1001), 0.0, vmax=50.0)
    assert short[-1] == pytest.approx(25.0)  # only as far as 50/s for 0.5 s gets it


def test_jump_is_ballistic() -> None:
    t = np.linspace(0, 1, 10001)
    h = jump_lift(t, np.array([0.8]), np.array([0.3]))
    assert h.max() == pytest.approx(9.81 * 0.3**2 / 8, rel=1e-3)
    assert np.all(h[t < 0.5 - 1e-9] == 0) and np.all(h[t > 0.8] == 0)


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.floats(-180, 180), min_size=1, max_size=8),
    gaps=st.lists(st.floats(0.05, 2.0), min_size=8, max_size=8),
    initial=st.floats(-180, 180),
)
def test_held_keys_never_overshoot_and_are_reached(
    values: list[float], gaps: list[float], initial: float
) -> None:
    times = np.cumsum(gaps[: len(values)])
    keys = [Key(float(t), v) for t, v in zip(times, values, strict=True)]
    grid = np.sort(np.r_[np.linspace(-1.0, times[-1] + 1.0, 2000), times])
    x = render_track(keys, grid, initial)
    lo, hi = min([*values, initial]), max([*values, initial])
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)  # minimum jerk is monotone per move
    for t, v in zip(times, values, strict=True):
        assert x[np.searchsorted(grid, t)] == pytest.approx(v, abs=1e-9)
