"""The corpus stays anatomically sane whatever the seed, adavu, speed or motion parameters.

Property tests (hypothesis) over the adavu families and variations, thalas, speeds, tempi and
seeds, for the calibrated parameters (the default) and the hand-tuned ones: bones keep their
length, elbows and knees bend only the way they bend and no further than 150°, the hands stay
within the arm's reach and outside the torso, above the floor, and the same seed dances the same
way. Plus the calibration's own guarantees: the fitted parameters lie inside their bounds and
keep the fist on the waist, and a parameter file out of bounds is refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robodance.errors import UsageError
from robodance.pose.corpus import FAMILIES, synthesize
from robodance.pose.corpus.adavus import (
    CONTACT_BOXES,
    WAIST_BOX,
    _pose_style,
    _wrist_offset,
    carriage,
    on_the_body,
    waist_fist,
    waist_ok,
)
from robodance.pose.corpus.body import sample_dancer
from robodance.pose.corpus.camera import camera_from_metadata
from robodance.pose.corpus.params import BOUNDS, CALIBRATED, HAND_TUNED, MOTION_PARAMS, MotionParams, resolve
from robodance.pose.corpus.synth import render_adavu

NECK, R_SH, R_EL, R_WR, L_SH, L_EL, L_WR = 1, 2, 3, 4, 5, 6, 7
R_HIP, R_KNEE, R_ANK, L_HIP, L_KNEE, L_ANK = 8, 9, 10, 11, 12, 13
ARMS = ((R_SH, R_EL, R_WR), (L_SH, L_EL, L_WR))
LEGS = ((R_HIP, R_KNEE, R_ANK), (L_HIP, L_KNEE, L_ANK))


def _len(p: np.ndarray, a: int, b: int) -> np.ndarray:
    return np.linalg.norm(p[:, a] - p[:, b], axis=-1)


def _flexion(p: np.ndarray, a: int, b: int, c: int) -> np.ndarray:
    u, v = p[:, b] - p[:, a], p[:, c] - p[:, b]
    cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _torso_distance(p: np.ndarray, i: int) -> np.ndarray:
    """Distance of point ``i`` from the torso's axis (the segment mid-hip -> neck), per frame."""
    a = (p[:, R_HIP] + p[:, L_HIP]) / 2
    ab = p[:, NECK] - a
    t = np.clip(np.sum((p[:, i] - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
    return np.linalg.norm(p[:, i] - (a + t[:, None] * ab), axis=-1)


def assert_sane(p: np.ndarray, height: float) -> None:
    """Anatomy of (T, 18, 3) body-frame points (y up, floor y = 0) of a dancer ``height`` tall."""
    for a, b, c in (*ARMS, *LEGS):
        for i, j in ((a, b), (b, c)):
            length = _len(p, i, j)
            np.testing.assert_allclose(length, length[0], rtol=1e-6)  # bones are rigid
        assert np.all(_flexion(p, a, b, c) <= 150.0 + 1e-6)
    torso = np.linalg.norm(p[:, NECK] - (p[:, R_HIP] + p[:, L_HIP]) / 2, axis=-1)  # mid-hip to neck
    np.testing.assert_allclose(torso, torso[0], rtol=1e-6)
    np.testing.assert_allclose(_len(p, R_HIP, L_HIP), _len(p, R_HIP, L_HIP)[0], rtol=1e-6)
    for sh, el, wr in ARMS:
        reach = _len(p, sh, wr)
        assert np.all(reach <= _len(p, sh, el) + _len(p, el, wr) + 1e-9)
        # The hand never passes through the body: a torso is ~0.2 m deep and 0.3 m wide at the
        # waist; the wrist stays farther than 0.05 H (8 cm at 1.63 m) from its axis.
        assert np.min(_torso_distance(p, wr)) > 0.05 * height
        assert np.all(p[:, wr, 1] > 0.05 * height)  # above the floor
    assert np.all(p[:, [R_ANK, L_ANK], 1] > -1e-6)  # feet never below the floor


ADAVUS = st.sampled_from([(f.name, v) for f in FAMILIES for v in range(f.variations)])
#: Derandomized: the same 30 examples in every run, so CI is reproducible; a counterexample found by
#: a random run is kept below as its own test.
SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


@SETTINGS
@given(
    adavu=ADAVUS,
    thala=st.sampled_from(["adi", "rupaka", "misra_chapu", "khanda_chapu"]),
    laya=st.sampled_from(["vilambita", "madhya", "drut"]),
    bpm=st.floats(50.0, 110.0),
    seed=st.integers(0, 2**16),
    motion=st.sampled_from(["calibrated", "hand_tuned"]),
)
def test_every_adavu_is_anatomically_sane(
    adavu: tuple[str, int], thala: str, laya: str, bpm: float, seed: int, motion: str
) -> None:
    name, variation = adavu
    perf = render_adavu(name, variation, thala=thala, laya=laya, bpm=bpm, passes=1, seed=seed, motion=motion)
    height = sample_dancer(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, 0))), 0).height
    assert_sane(perf.body, height)
    q = perf.channels
    for s in "lr":
        # Elbows and knees flex one way only (a negative flexion would bend them backwards).
        assert np.all((q[f"{s}_elbow"] >= 0) & (q[f"{s}_elbow"] <= 150)), name
        assert np.all((q[f"{s}_knee"] >= 0) & (q[f"{s}_knee"] <= 150)), name
        assert np.all((q[f"{s}_elev"] >= 0) & (q[f"{s}_elev"] <= 180)), name
    # Deterministic for a seed.
    again = render_adavu(name, variation, thala=thala, laya=laya, bpm=bpm, passes=1, seed=seed, motion=motion)
    assert again.body.tobytes() == perf.body.tobytes()


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**20))
def test_corpus_takes_are_anatomically_sane(seed: int) -> None:
    for take in synthesize(0.5, seed, take_seconds=(10, 20)):
        assert take.keypoints_3d is not None
        body = camera_from_metadata(take.metadata["camera"]).to_body(take.keypoints_3d.astype(np.float64))
        # float32 storage: bone lengths hold to ~1e-6 m per coordinate.
        for a, b, c in (*ARMS, *LEGS):
            for i, j in ((a, b), (b, c)):
                length = _len(body, i, j)
                assert np.ptp(length) < 1e-4 * max(float(length[0]), 1.0)
            assert np.all(_flexion(body, a, b, c) <= 150.0 + 0.01)
        for _, _, wr in ARMS:
            assert np.min(_torso_distance(body, wr)) > 0.05 * take.metadata["dancer"]["height"]


def test_calibrated_parameters_are_in_bounds_and_keep_the_fist_on_the_waist() -> None:
    for name, p in MOTION_PARAMS.items():
        for k, v in p.as_dict().items():
            lo, hi = BOUNDS[k]
            assert lo <= v <= hi, (name, k, v)
        assert waist_ok(p), (name, waist_fist(p))
    out, up, _fwd = waist_fist(CALIBRATED)
    assert WAIST_BOX[0][0] <= out <= WAIST_BOX[0][1] and WAIST_BOX[1][0] <= up <= WAIST_BOX[1][1]
    # A forearm turned out of the waist carriage takes the fist off the waist: the check can fail.
    assert not waist_ok(HAND_TUNED.replaced(waist_rot=-80.0))
    assert not waist_ok(HAND_TUNED.replaced(waist_elev=30.0))


def test_calibration_moved_the_carriage_toward_the_dancers() -> None:
    # The recorded dancers hold their "straight" arms softer than the hand-written corpus did
    # (docs/corpus.md, "Calibration"): the calibrated natyarambhe bends more at the elbow.
    assert carriage("natyarambhe", CALIBRATED)[3] > carriage("natyarambhe", HAND_TUNED)[3]
    assert CALIBRATED != HAND_TUNED


def test_motion_option_is_recorded_and_checked() -> None:
    a = synthesize(0.2, 3, motion="hand-tuned")
    b = synthesize(0.2, 3)
    assert a[0].metadata["motion"] == "hand_tuned" and b[0].metadata["motion"] == "calibrated"
    assert a[0].keypoints_3d is not None and b[0].keypoints_3d is not None
    assert not np.array_equal(a[0].keypoints_3d, b[0].keypoints_3d)
    custom = synthesize(0.2, 3, motion=CALIBRATED.replaced(sway=0.0))
    assert custom[0].metadata["motion"] == "custom"
    with pytest.raises(UsageError, match="unknown motion parameters"):
        synthesize(0.2, 3, motion="wild")
    assert resolve("calibrated") is CALIBRATED and resolve(HAND_TUNED) is HAND_TUNED


def test_a_parameter_file_out_of_bounds_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from robodance.pose.corpus.params import format_toml, load

    bad = MotionParams().replaced(stretched_elbow=-30.0)
    path = tmp_path / "params.toml"
    path.write_text(format_toml({"calibrated": ("", bad)}))
    with pytest.raises(UsageError, match="stretched_elbow"):
        load(path)
    good = MotionParams().replaced(sway=0.5)
    path.write_text(format_toml({"calibrated": ("a comment\nover two lines", good)}))
    assert load(path) == {"calibrated": good}  # the file round-trips


def test_found_wrist_in_the_torso_hand_tuned_tatta_seed_168() -> None:
    """Found by a random run of the property test (2026-12-20): with the hand-tuned waist carriage
    the wrist of dancer seed 168 (narrow shoulders) came 0.046 H from the torso axis while
    standing, hands on the waist. Since generator 3 a resting hand is held by the contact
    (:func:`~robodance.pose.corpus.adavus.on_the_body`, ``CONTACT_SCALE``)."""
    test_every_adavu_is_anatomically_sane.hypothesis.inner_test(  # type: ignore[attr-defined]
        adavu=("tatta", 0), thala="adi", laya="vilambita", bpm=67.0, seed=168, motion="hand_tuned"
    )


def test_found_wrist_in_the_torso_hand_tuned_tatta_seed_186() -> None:
    """Another of the same kind, found by a sweep over 200 dancer seeds (0.048 H)."""
    test_every_adavu_is_anatomically_sane.hypothesis.inner_test(  # type: ignore[attr-defined]
        adavu=("tatta", 0), thala="adi", laya="vilambita", bpm=67.0, seed=186, motion="hand_tuned"
    )


def test_without_the_contact_the_fist_sinks_into_the_waist(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fault injection: the dancer's own proportions and style, uncorrected, take this dancer's
    wrist into the torso; the anatomy check catches it."""
    from robodance.pose.corpus import adavus

    monkeypatch.setattr(adavus, "on_the_body", lambda d, pose, angles: angles)
    with pytest.raises(AssertionError):
        test_found_wrist_in_the_torso_hand_tuned_tatta_seed_186()


@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**20), pose=st.sampled_from(sorted(CONTACT_BOXES)),
       motion=st.sampled_from(["calibrated", "hand_tuned"]))  # fmt: skip
def test_every_dancer_rests_the_hand_inside_its_box(seed: int, pose: str, motion: str) -> None:
    """Whatever a dancer's proportions and style, the resting wrist lands in its box (measured
    with the dancer's own body), and a carriage already inside is left as the dancer holds it."""
    d = sample_dancer(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, 0))), 0)
    held = tuple(
        float(x) for x in np.asarray(carriage(pose, resolve(motion))) + _pose_style(d.style_seed, pose)
    )
    fixed = on_the_body(d, pose, held)  # type: ignore[arg-type]
    off = _wrist_offset(d, fixed)
    for v, (lo, hi) in zip(off, CONTACT_BOXES[pose], strict=True):
        assert lo - 1e-6 <= v <= hi + 1e-6
    if all(lo <= v <= hi for v, (lo, hi) in zip(_wrist_offset(d, held), CONTACT_BOXES[pose], strict=True)):  # type: ignore[arg-type]
        assert fixed == held


@settings(max_examples=24, deadline=None, derandomize=True)
@given(
    adavu=st.sampled_from([("kuditta_tattal", 0), ("kuditta_tattal", 1), ("tatta", 0)]),
    laya=st.sampled_from(["vilambita", "madhya", "drut"]),
    seed=st.integers(0, 2**16),
    motion=st.sampled_from(["calibrated", "hand_tuned"]),
)
def test_hands_on_the_hips_and_waist_rest_on_the_body_surface(
    adavu: tuple[str, int], laya: str, seed: int, motion: str
) -> None:
    """Hands on the hips (kuditta tattal) and on the waist are ON the body, not in it and not off
    it: the wrist stays 0.07-0.17 H from the torso's axis (a waist is ~0.08 H, hips ~0.11 H half
    wide, and the wrist sits a fist's thickness outside) and from the hip joint's height to
    0.16 H above it, in every frame of the adavu."""
    name, variation = adavu
    perf = render_adavu(name, variation, laya=laya, bpm=80.0, passes=1, seed=seed, motion=motion)
    height = sample_dancer(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, 0))), 0).height
    seg = perf.segments[0]
    p = perf.body[seg["start_frame"] + 15 : seg["end_frame"]]  # past the move out of standing
    for wr, hip in ((R_WR, R_HIP), (L_WR, L_HIP)):
        dist = _torso_distance(p, wr) / height
        assert np.all((dist > 0.07) & (dist < 0.17)), (dist.min(), dist.max())
        up = (p[:, wr, 1] - p[:, hip, 1]) / height
        assert np.all((up > 0.0) & (up < 0.16)), (up.min(), up.max())
