"""The torch-free runtime: generation contract, determinism, priming, model checks, the shipped model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import ModelError, UsageError
from robodance.generate import metrics
from robodance.generate.runtime import DEFAULT_MODEL, Generator
from robodance.pose.skeleton import L_WRIST, NECK, R_WRIST
from tests.conftest import REPO
from tests.generate.synth import dancer


@pytest.mark.parametrize("name", ["paper", "default", "transformer", "dnn", "ae"])
def test_generate_follows_the_pose_contract(tiny_models, name):
    g = Generator.load(tiny_models[name])
    d = g.generate(1.5, seed=3)
    assert d.keypoints.shape == (45, 18, 3) and d.fps == g.fps == 30.0
    assert d.frame == "normalized"
    np.testing.assert_allclose(d.xy[:, NECK], 0.0, atol=1e-6)
    assert np.isfinite(d.keypoints).all()
    assert d.metadata["model"] == tiny_models[name].name and d.metadata["seed"] == 3
    assert d.metadata["preset"] == name and d.metadata["prime"].startswith("builtin:")
    again = g.generate(1.5, seed=3)
    np.testing.assert_array_equal(d.keypoints, again.keypoints)
    other = g.generate(1.5, seed=4)
    assert not np.array_equal(d.keypoints, other.keypoints)


def test_frame_models_mark_the_joints_they_generate(tiny_models):
    g = Generator.load(tiny_models["default"])
    d = g.generate(0.5, seed=0)
    have = set(np.flatnonzero(d.confidence[0] > 0))
    assert have == set(g.codec.joints) | {NECK}
    assert {9, 10, 12, 13}.isdisjoint(have)  # knees and ankles are not upper body
    assert "beat" in d.labels and d.labels["beat"].shape == (15,)


def test_priming_from_a_real_sequence(tiny_models):
    prime = dancer(90, seed=11)  # pixels: the runtime normalises it
    g = Generator.load(tiny_models["default"])
    a = g.generate(1.0, seed=0, prime=prime)
    b = g.generate(1.0, seed=0, prime=dancer(90, seed=12))
    assert not np.array_equal(a.keypoints, b.keypoints)
    assert a.metadata["prime"] == "sequence"
    # The dance continues from the prime: its first frame is near the prime's last (normalised) frame.
    from robodance.generate.data import to_normalized

    last = to_normalized(prime).xy[-1, list(g.codec.joints)]
    assert np.abs(a.xy[0, list(g.codec.joints)] - last).max() < 0.5
    with pytest.raises(UsageError, match="needs 25"):
        Generator.load(tiny_models["dnn"]).generate(1.0, seed=0, prime=dancer(10, seed=1))


def test_transformer_streams_past_its_cache_as_generate_does(tiny_models):
    g = Generator.load(tiny_models["transformer"])
    assert g.codec.spec.recurrent and g.preset.lookback == 8  # the cache rolls 7 times in 2 s
    whole = g.generate(seconds=2.0, seed=5)
    stream = g.stream(5)
    step = g.codec.bpm / 60.0 / g.fps
    beats = stream.beat + step * np.arange(1, whole.num_frames + 1)
    parts = [stream.step(beats[i : i + 7]) for i in range(0, whole.num_frames, 7)]
    np.testing.assert_array_equal(g.codec.to_keypoints(np.concatenate(parts)), whole.keypoints)


def test_beat_grid_input(tiny_models):
    g = Generator.load(tiny_models["default"])
    beats = np.arange(30) * 0.05
    d = g.generate(1.0, seed=0, beats=beats)
    np.testing.assert_allclose(d.labels["beat"], beats, rtol=1e-6)
    assert not np.array_equal(d.keypoints, g.generate(1.0, seed=0, beats=beats * 2).keypoints)
    with pytest.raises(UsageError, match="30 finite beat positions"):
        g.generate(1.0, seed=0, beats=beats[:10])


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [({"seconds": 0.0}, "seconds"), ({"seconds": -1.0}, "seconds"), ({"temperature": 0.0}, "temperature"),
     ({"sigma_scale": -1.0}, "sigma scale")],
)  # fmt: skip
def test_bad_generation_arguments(tiny_models, kwargs, needle):
    g = Generator.load(tiny_models["ae"])
    args = {"seconds": 1.0, "seed": 0, **kwargs}
    with pytest.raises(UsageError, match=needle):
        g.generate(**args)


@pytest.mark.parametrize("name", ["paper", "default", "transformer", "dnn", "ae"])
def test_teacher_forced_prediction(tiny_models, tiny_data, name):
    g = Generator.load(tiny_models[name])
    pred, valid = g.predict_next(tiny_data[0].slice(0, 40))
    assert pred.shape == (40, 18, 3) and valid.shape == (40,)
    assert not valid[0] and valid[-1]
    assert valid.sum() == (40 - 25 if name == "dnn" else 39)


def _rewrite(src: Path, dst: Path, **meta: str) -> Path:
    onnx = pytest.importorskip("onnx")
    proto = onnx.load(str(src))
    for p in proto.metadata_props:
        if p.key in meta:
            p.value = meta[p.key]
    onnx.save(proto, str(dst))
    return dst


def test_loading_rejects_bad_files(tmp_path, tiny_models):
    bad = tmp_path / "corrupt.onnx"
    bad.write_bytes(tiny_models["ae"].read_bytes()[:200])
    with pytest.raises(ModelError, match="not a valid ONNX model"):
        Generator.load(bad)
    with pytest.raises(Exception, match="no such model file"):
        Generator.load(tmp_path / "missing.onnx")
    other = _rewrite(tiny_models["ae"], tmp_path / "body25.onnx", **{"robodance.skeleton": "body25"})
    with pytest.raises(ModelError, match="skeleton 'body25'"):
        Generator.load(other)
    v2 = _rewrite(tiny_models["ae"], tmp_path / "v2.onnx", **{"robodance.version": "2.0"})
    with pytest.raises(ModelError, match="version 2.0 is not supported"):
        Generator.load(v2)
    foreign = _rewrite(tiny_models["ae"], tmp_path / "foreign.onnx", **{"robodance.format": "something.else"})
    with pytest.raises(ModelError, match="not a robodance generator model"):
        Generator.load(foreign)


# -- the shipped model --------------------------------------------------------------------------


def test_shipped_model_is_small_and_described():
    assert DEFAULT_MODEL.exists(), "the shipped model is missing: run `make model`"
    assert DEFAULT_MODEL.stat().st_size < 5 * 2**20
    g = Generator.load()
    assert g.preset.name == "default" and g.info.path == DEFAULT_MODEL
    figures = json.loads(DEFAULT_MODEL.with_suffix(".json").read_text())
    assert figures["model"] == "default.onnx" and "fid_k" in figures["evaluation"]["models"][0]
    assert "Kinect" not in json.dumps(figures["training"])  # never trained on the shared data


@pytest.mark.xfail(
    strict=True,
    reason="issue 19: the shipped default.onnx was trained on the corpus of generator 1 (hand-tuned, before "
    "default.json recorded the generator); `make model` now trains on generator 3, so it does not rebuild the "
    "shipped file; the rebuild (120 epochs, ~3 min on a quiet 2-core host) did not fit the session of 2026-12-20 "
    "(82-93 s per epoch niced under a load of 10)",
)
def test_shipped_model_was_trained_on_the_corpus_make_model_makes():
    from robodance.pose.corpus import GENERATOR

    figures = json.loads(DEFAULT_MODEL.with_suffix(".json").read_text())
    assert figures["training"].get("corpus_generator") == GENERATOR


def test_shipped_model_is_stable_for_a_minute():
    """60 s of dance: coordinates stay bounded, the safety clip never fires, and the arms keep moving."""
    g = Generator.load()
    for seed in (0, 1):
        d = g.generate(60.0, seed=seed)
        assert d.num_frames == 1800
        assert np.abs(d.xy).max() < 3.0  # within three torso lengths of the neck
        assert d.metadata["clipped_frames"] == 0
        wrists = d.xy[:, [R_WRIST, L_WRIST]]
        speed = np.linalg.norm(np.diff(wrists, axis=0), axis=-1).mean(-1) * d.fps  # torso/s
        per_10s = speed[: 1799 // 300 * 300].reshape(-1, 300).mean(-1)
        assert per_10s.min() > 0.1, per_10s  # no collapse to a still pose in any 10 s
        assert np.ptp(wrists[-600:], axis=0).max() > 0.3  # still covering space in the last 20 s
        # Anatomically sane: in every 10 s each upper-body bone's mean 2-D length stays within half
        # and one and a half times the training data's (the model's stored primes); 2-D limbs
        # foreshorten, so this is a bound on proportions, not a rigid skeleton.
        joints = list(metrics.FEATURE_JOINTS)
        primes = g.info.primes.reshape(-1, *g.info.primes.shape[2:])
        _, ref = metrics.bone_profile(primes, g.fps, len(primes) / g.fps, joints)
        _, lengths = metrics.bone_profile(d.keypoints, d.fps, 10.0, joints)
        ratio = lengths / ref[0]
        assert ratio.shape == (6, ref.shape[1]) and (ratio > 0.5).all() and (ratio < 1.5).all(), ratio


def test_generate_runs_without_torch(tmp_path, tiny_models):
    """`robodance generate` in a subprocess where `import torch` fails."""
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "torch.py").write_text("raise ImportError('torch is not installed (test stub)')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(fake), str(REPO)])}
    out = tmp_path / "dance.npz"
    code = textwrap.dedent(
        f"""
        import sys
        from robodance.cli import main
        rc = main(["generate", "--model", {str(tiny_models["default"])!r}, "--seconds", "2", "--seed", "1",
                   "-o", {str(out)!r}])
        assert rc == 0, rc
        rc = main(["generate", "--seconds", "1", "--seed", "2", "-o", {str(tmp_path / "shipped.npz")!r}])
        assert rc == 0, rc
        assert "torch" not in sys.modules, "torch was imported"
        """
    )
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from robodance.pose.sequence import load_poses

    d = load_poses(out)
    assert d.num_frames == 60 and d.frame == "normalized" and d.metadata["seed"] == 1
    assert load_poses(tmp_path / "shipped.npz").metadata["model"] == "default.onnx"


def test_torch_free_modules_do_not_import_torch():
    code = (
        "import sys; import robodance.generate.runtime, robodance.generate.mdn, robodance.generate.metrics, "
        "robodance.generate.evaluate, robodance.generate.data, robodance.cli.gen; "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0, r.stderr
