"""The learned 2-D → 3-D lifter: the shipped ONNX runs without torch, has the right shapes and units,
beats the "in front" prior on held-out corpus seeds, and its export round-trips."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import ModelError
from robodance.pose.corpus import synthesize
from robodance.pose.skeleton import index_of
from robodance.retarget import retarget_poses
from robodance.retarget.lifter import (
    DEFAULT_LIFTER,
    NUM_FEATURES,
    OUTPUT_BONES,
    RECEPTIVE_FIELD,
    Lifter,
    default_lifter,
    features,
)
from robodance.retarget.lifting import AUTO_WITHOUT_3D, BONES, lift, prepare_keypoints, robot_frame_3d
from robodance.retarget.pipeline import DEFAULT_OPTIONS
from robodance.robot.config import load_robot

REPO = Path(__file__).resolve().parents[2]
OPT = {k: DEFAULT_OPTIONS[k] for k in ("confidence", "min_cutoff", "beta", "d_cutoff", "zero_phase")}


@pytest.fixture(scope="module")
def held_out() -> list:
    """Corpus takes of a seed the shipped lifter was not trained on (training uses seed 0)."""
    return synthesize(0.5, 4242, take_seconds=(10.0, 15.0))


def _prepared(seq):  # type: ignore[no-untyped-def]
    return prepare_keypoints(seq, max_gap=round(DEFAULT_OPTIONS["max_gap"] * seq.fps), mirror=False, **OPT)


def test_shipped_model_is_small_and_runs_without_torch(tmp_path: Path) -> None:
    assert DEFAULT_LIFTER.is_file() and DEFAULT_LIFTER.stat().st_size < 5e6
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "torch.py").write_text("raise ImportError('torch is not installed (test stub)')\n")
    code = (
        "import sys\n"
        "from robodance.pose.corpus import synthesize\n"
        "from robodance.retarget.lifting import lift\n"
        "s = synthesize(0.1, 5)[0]\n"
        "s = type(s)(keypoints=s.keypoints, fps=s.fps, frame=s.frame, image_size=s.image_size)\n"
        "got = lift(s, confidence=0.3, max_gap=6, min_cutoff=2.0, beta=0.5, d_cutoff=1.0, zero_phase=True,"
        " mirror=False, depth='lifter')\n"
        "assert got.depth == 'lifter', got.depth\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "print(got.directions.shape)\n"
    )
    env = {**os.environ, "PYTHONPATH": f"{fake}{os.pathsep}{REPO}"}
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=REPO
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"(180, {len(BONES)}, 3)"  # 0.1 min at 30 fps


def test_shapes_units_and_padding(held_out: list) -> None:
    seq = held_out[0]
    points, good, _, scale = _prepared(seq)
    f = features(points, good, scale)
    assert f.shape == (seq.num_frames, NUM_FEATURES) and f.dtype == np.float32
    # Features are in shoulder widths about the neck: scaling the image does not change them.
    f2 = features(points * 3.7 + 11.0, good, scale * 3.7)
    assert np.allclose(f, f2, atol=1e-4)
    lifter = default_lifter()
    d = lifter.directions(points, good, scale)
    assert d.shape == (seq.num_frames, len(OUTPUT_BONES), 3)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-6)
    # Short sequences (shorter than the receptive field) are padded, one output per frame.
    short = lifter.directions(points[:5], good[:5], scale)
    assert short.shape == (5, len(OUTPUT_BONES), 3)
    assert lifter.directions(points[:0], good[:0], scale).shape == (0, len(OUTPUT_BONES), 3)
    with pytest.raises(ValueError, match="features must have shape"):
        lifter.run(f[:, :-1])


def _errors(seqs: list, depth: str) -> tuple[np.ndarray, float]:
    """Arm-bone 3-D angle errors (deg) of what lift() asks for, and the depth-sign share right
    where the true bone is more than 20° out of the image plane."""
    errs, right, judged = [], 0, 0
    for s in seqs:
        flat = type(s)(keypoints=s.keypoints, fps=s.fps, frame=s.frame, image_size=s.image_size)
        got = lift(flat, max_gap=round(DEFAULT_OPTIONS["max_gap"] * s.fps), mirror=False, depth=depth, **OPT)
        truth = robot_frame_3d(s)
        assert truth is not None
        for k, b in enumerate(BONES[:4]):
            v = truth[:, index_of(b.child)] - truth[:, index_of(b.parent)]
            v /= np.linalg.norm(v, axis=-1, keepdims=True)
            u = got.directions[:, k]
            errs.append(np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1.0, 1.0))))
            out = np.abs(v[:, 0]) > np.sin(np.radians(20.0))
            judged += int(out.sum())
            right += int((np.sign(u[out, 0]) == np.sign(v[out, 0])).sum())
    return np.concatenate(errs), right / max(judged, 1)


def test_lifter_beats_the_prior_on_held_out_corpus(held_out: list) -> None:
    e_lift, sign_lift = _errors(held_out, "lifter")
    e_prior, sign_prior = _errors(held_out, "prior")
    assert np.median(e_lift) < np.median(e_prior) - 2.0, (np.median(e_lift), np.median(e_prior))
    assert np.percentile(e_lift, 90) < np.percentile(e_prior, 90), (
        np.percentile(e_lift, 90),
        np.percentile(e_prior, 90),
    )
    assert sign_lift > sign_prior + 0.05, (sign_lift, sign_prior)


def test_retarget_depth_choices_for_2d_input(held_out: list) -> None:
    cfg = load_robot("robodancer")
    s = held_out[0]
    flat = type(s)(keypoints=s.keypoints[:60], fps=s.fps, frame=s.frame, image_size=s.image_size)
    lifted = retarget_poses(flat, cfg, verify=False, depth="lifter")
    # The four arm bones are lifted; the head (neck to nose) keeps the prior.
    assert lifted.source["depth"]["source"] == "lifter" and lifted.source["depth"]["share_3d"] == 0.8
    prior = retarget_poses(flat, cfg, verify=False, depth="prior")
    assert prior.source["depth"]["source"] == "prior"
    assert not np.allclose(lifted.positions, prior.positions)
    auto = retarget_poses(flat, cfg, verify=False)
    assert auto.source["depth"]["source"] == AUTO_WITHOUT_3D
    assert np.array_equal(auto.positions, (lifted if AUTO_WITHOUT_3D == "lifter" else prior).positions)
    # With 3-D points "auto" takes them; "lifter" lifts the 2-D anyway.
    with3d = type(s)(keypoints=s.keypoints[:60], fps=s.fps, frame=s.frame, image_size=s.image_size,
                     keypoints_3d=s.keypoints_3d[:60])  # fmt: skip
    assert retarget_poses(with3d, cfg, verify=False).source["depth"]["source"] == "3d"
    assert retarget_poses(with3d, cfg, verify=False, depth="lifter").source["depth"]["source"] == "lifter"


def test_bad_model_files_are_one_line_errors(tmp_path: Path) -> None:
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not an onnx file")
    with pytest.raises(ModelError, match="not a valid ONNX model"):
        Lifter.load(junk)
    with pytest.raises(ModelError, match="missing"):
        Lifter.load(tmp_path / "nope.onnx")
    generator = REPO / "robodance" / "generate" / "models" / "default.onnx"
    with pytest.raises(ModelError, match="not a robodance lifter"):
        Lifter.load(generator)


def test_lift_refuses_unknown_depth(held_out: list) -> None:
    with pytest.raises(ValueError, match="depth must be one of"):
        lift(held_out[0], max_gap=6, mirror=False, depth="sonar", **OPT)


def test_export_round_trip_and_training_data(tmp_path: Path) -> None:
    import torch

    from robodance.retarget.lifter_train import LifterNet, export, loss_fn, make_data

    data = make_data(0.1, 3, cameras=1)
    assert data
    f, t, w = data[0]
    assert (
        f.shape[1] == NUM_FEATURES and t.shape == (len(f), 3 * len(OUTPUT_BONES)) and w.shape == (len(f), 4)
    )
    assert np.allclose(np.linalg.norm(t.reshape(len(t), -1, 3), axis=-1)[w > 0], 1.0, atol=1e-5)
    torch.manual_seed(0)
    net = LifterNet(channels=16, dropout=0.0).eval()
    x = torch.from_numpy(np.pad(f, ((RECEPTIVE_FIELD // 2, RECEPTIVE_FIELD // 2), (0, 0)), mode="edge")[None])
    with torch.no_grad():
        want = net(x).numpy()[0]
        # A perfect prediction has zero loss; the untrained one does not.
        assert (
            float(loss_fn(torch.from_numpy(t[None]), torch.from_numpy(t[None]), torch.from_numpy(w[None])))
            < 1e-6
        )
        assert float(loss_fn(net(x), torch.from_numpy(t[None]), torch.from_numpy(w[None]))) > 0.05
    path = export(net, tmp_path / "tiny.onnx", {"train": {"test": True}})
    got = Lifter.load(path).run(f)
    assert got.shape == want.shape == (len(f), 12)
    assert np.abs(got - want).max() < 1e-4
