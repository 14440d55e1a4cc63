"""ONNX export: onnxruntime == torch, self-describing metadata, no random ops in the graph."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
import onnxruntime as ort  # noqa: E402

from robodance.errors import ModelError  # noqa: E402
from robodance.generate.export import export  # noqa: E402
from robodance.generate.runtime import Generator, decode_array  # noqa: E402
from robodance.generate.train import load_checkpoint, model_from_checkpoint  # noqa: E402
from tests.generate.conftest import TINY  # noqa: E402

RANDOM_OPS = {
    "RandomNormal",
    "RandomUniform",
    "RandomNormalLike",
    "RandomUniformLike",
    "Multinomial",
    "Bernoulli",
}


@pytest.mark.parametrize("name", list(TINY))
def test_onnxruntime_matches_torch(tiny_models, name):
    path = tiny_models[name]
    ck = load_checkpoint(path.parent / f"run_{name}")
    model, _, _ = model_from_checkpoint(ck)
    step = model.step_module().eval()
    io = model.step_io()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    gen = torch.Generator().manual_seed(42)
    for _ in range(5):
        feeds = {n: torch.randn(*shape, generator=gen) for n, shape in io["inputs"].items()}
        with torch.no_grad():
            want = step(*feeds.values())
        want = (want,) if isinstance(want, torch.Tensor) else want
        got = sess.run(list(io["outputs"]), {k: v.numpy() for k, v in feeds.items()})
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w.numpy(), rtol=0, atol=1e-5)


@pytest.mark.parametrize("name", list(TINY))
def test_metadata_describes_the_model(tiny_models, name):
    proto = onnx.load(str(tiny_models[name]))
    meta = {p.key: p.value for p in proto.metadata_props}
    ck = load_checkpoint(tiny_models[name].parent / f"run_{name}")
    assert meta["robodance.format"] == "robodance.generator"
    assert meta["robodance.version"] == "1.0"
    assert meta["robodance.skeleton"] == "coco18"
    assert json.loads(meta["robodance.preset"]) == ck["preset"]
    assert json.loads(meta["robodance.codec"]) == ck["codec"]
    assert float(meta["robodance.fps"]) == ck["fps"]
    np.testing.assert_array_equal(decode_array(meta["robodance.primes"]), ck["primes"])
    cond = json.loads(meta["robodance.conditioning"])
    assert cond["inputs"] == ck["codec"]["condition"]
    ops = {n.op_type for n in proto.graph.node}
    assert not ops & RANDOM_OPS
    info = Generator.load(tiny_models[name]).info
    assert info.preset == TINY[name]


def test_beat_conditioning_is_recorded(tiny_models):
    meta = {p.key: p.value for p in onnx.load(str(tiny_models["default"])).metadata_props}
    assert json.loads(meta["robodance.conditioning"])["inputs"] == ["beat"]  # the synthetic data has beats
    assert (
        json.loads(meta["robodance.io"])["inputs"]["x"][1]
        == 2 * json.loads(meta["robodance.codec"])["offset"].__len__() + 4
    )


def test_export_needs_a_checkpoint(tmp_path):
    (tmp_path / "run").mkdir()
    with pytest.raises(ModelError, match="no checkpoint"):
        export(tmp_path / "run", tmp_path / "m.onnx")
    assert not (tmp_path / "m.onnx").exists()
