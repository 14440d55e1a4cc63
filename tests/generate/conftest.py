"""Fixtures of the generator tests: tiny presets, synthetic data, and trained + exported tiny runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from robodance.generate.presets import Preset, get_preset
from robodance.pose.sequence import PoseSequence, save_poses
from tests.generate.synth import dancers

#: Small versions of the presets: same kinds and code paths, seconds to train.
TINY: dict[str, Preset] = {
    "paper": get_preset("paper").replace(epochs=1),
    "default": get_preset("default").replace(hidden=(32,), chunk=20, batch_size=4, epochs=2),
    "transformer": get_preset("transformer").replace(
        hidden=(32,), layers=2, lookback=8, chunk=20, batch_size=4, epochs=2
    ),
    "dnn": get_preset("dnn").replace(hidden=(32, 16), batch_size=16, epochs=2),
    "ae": get_preset("ae").replace(hidden=(16, 8), latent=4, batch_size=16, epochs=2),
}


@pytest.fixture(scope="session")
def tiny_data() -> list[PoseSequence]:
    """Three synthetic dancers of 4 s (beat-labelled, pixels)."""
    return dancers(3, 120, seed=0)


@pytest.fixture(scope="session")
def tiny_npz(tmp_path_factory: pytest.TempPathFactory, tiny_data: list[PoseSequence]) -> Path:
    """The tiny data as a folder of pose files."""
    d = tmp_path_factory.mktemp("data")
    for i, s in enumerate(tiny_data):
        save_poses(d / f"take{i}.npz", s)
    return d


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory: pytest.TempPathFactory, tiny_data: list[PoseSequence]) -> dict[str, Path]:
    """Each tiny preset trained (threads 1, seed 0) and exported: preset name -> .onnx path."""
    torch = pytest.importorskip("torch")
    from robodance.generate.export import export
    from robodance.generate.train import train

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("models")
    out = {}
    for name, preset in TINY.items():
        run = root / f"run_{name}"
        train(preset, tiny_data, run, seed=0, threads=1)
        out[name] = export(run, root / f"{name}.onnx")
    return out
