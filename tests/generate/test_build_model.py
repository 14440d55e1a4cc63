"""`make model` is reproducible: two builds give the same model file and the same figures."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("torch")

from robodance.generate.build_model import build
from robodance.generate.runtime import Generator
from robodance.pose.corpus import GENERATOR
from tests.generate.conftest import TINY


@pytest.mark.parametrize("name", ["default", "transformer"])
def test_two_builds_give_the_same_figures(tmp_path, name):
    preset = TINY[name].replace(epochs=1)
    # 18 s of held-out data in 1 s windows: 9 windows per half, enough for a floor (MIN_FLOOR_WINDOWS).
    kw = {"minutes": 0.3, "eval_minutes": 0.3, "preset": preset, "threads": 1, "samples": 2, "seconds": 1.0}
    a = build(tmp_path / "a.onnx", **kw)
    b = build(tmp_path / "b.onnx", **kw)
    for f in (a, b):
        f.pop("model")
        f["evaluation"]["models"][0].pop("name")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()
    written = json.loads((tmp_path / "a.json").read_text())
    assert written["training"]["corpus_options"]["noise_px"] == 0.0
    assert written["training"]["corpus_generator"] == GENERATOR  # which corpus make model trained on
    assert written["evaluation"]["floor"]["fid_k"] >= 0.0
    g = Generator.load(tmp_path / "a.onnx")
    assert g.preset == preset and "beat" in g.codec.condition  # the corpus carries beat labels
