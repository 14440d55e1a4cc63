"""Export a trained run to ONNX: one generation step with every fact needed to use it in its metadata.

The graph is ``(x, state) -> (mdn_params, new_state)`` (see :mod:`robodance.generate.model` for
what "state" is per preset); it has no random ops: sampling happens in numpy
(:mod:`robodance.generate.mdn`), so temperature and sigma scale change at run time. The model's
``metadata_props`` carry (keys under ``robodance.``): format and version, preset (model args),
skeleton and keypoint names, fps, the codec's normalisation statistics, the graph's input/output
names and shapes, the conditioning inputs, prime windows and a training summary. See
``docs/generate.md`` ("ONNX model format").
"""

from __future__ import annotations

import json
import logging
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robodance.errors import ModelError
from robodance.generate.runtime import META_FORMAT, META_VERSION, encode_array
from robodance.generate.train import SKELETON, load_checkpoint, model_from_checkpoint
from robodance.io import PathLike, atomic_output, check_output_path

__all__ = ["OPSET", "export", "metadata_of"]

log = logging.getLogger(__name__)

#: ONNX opset; 17 is supported by every onnxruntime >= 1.13.
OPSET = 17


def metadata_of(ck: dict[str, Any], step_io: dict[str, Any]) -> dict[str, str]:
    """The ``robodance.*`` metadata strings for a checkpoint's model."""
    codec = ck["codec"]
    hist = ck.get("history", [])
    return {
        "robodance.format": META_FORMAT,
        "robodance.version": META_VERSION,
        "robodance.preset": json.dumps(ck["preset"]),
        "robodance.skeleton": SKELETON,
        "robodance.keypoints": json.dumps(ck["keypoint_names"]),
        "robodance.fps": repr(float(ck["fps"])),
        "robodance.codec": json.dumps(codec),
        "robodance.io": json.dumps(step_io),
        "robodance.conditioning": json.dumps(
            {
                "inputs": codec["condition"],
                "bpm": codec["bpm"],
                "features": "beat: sin/cos(2 pi beat), sin/cos(2 pi beat / 4) appended to x",
            }
        ),
        "robodance.primes": encode_array(np.asarray(ck["primes"], np.float32)),
        "robodance.prime_beats": encode_array(np.asarray(ck["prime_beats"], np.float32)),
        "robodance.training": json.dumps(
            {
                "data": ck["data"],
                "epochs": ck["epoch"],
                "seed": ck["seed"],
                "final_loss": hist[-1]["loss"] if hist else None,
                "parameters": ck["parameters"],
                "torch_version": ck["torch_version"],
                "robodance_version": ck["robodance_version"],
            }
        ),
    }


def export(run: PathLike, out: PathLike, *, check: bool = True) -> Path:
    """Write the run's latest checkpoint as an ONNX step graph to ``out`` (atomically).

    With ``check`` the file is loaded back in onnxruntime and its outputs compared with torch's on
    random inputs; a difference above 1e-4 raises :class:`ModelError`. ``out`` must end in
    ``.onnx`` (:class:`~robodance.errors.OutputError` otherwise, before any work).
    """
    check_output_path(out, inputs=[run], suffixes=(".onnx",))
    ck = load_checkpoint(run)
    model, _, _ = model_from_checkpoint(ck)
    step = model.step_module().eval()
    spec = model.step_io()
    in_names = list(spec["inputs"])
    out_names = list(spec["outputs"])
    gen = torch.Generator().manual_seed(0)
    example = tuple(torch.randn(*spec["inputs"][n], generator=gen) * 0.5 for n in in_names)
    with tempfile.TemporaryDirectory(prefix="robodance-export-") as tmp_dir:
        raw = Path(tmp_dir) / "step.onnx"
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(step, example, raw, input_names=in_names, output_names=out_names,
                              opset_version=OPSET, dynamo=False, do_constant_folding=True)  # fmt: skip
        import onnx

        proto = onnx.load(str(raw))
    for k, v in metadata_of(ck, spec).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    proto.producer_name = "robodance"
    proto.doc_string = f"robodance generator step graph, preset {ck['preset']['name']}"
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()
    if check:
        import onnxruntime as ort

        sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
        feeds = {n: t.numpy() for n, t in zip(in_names, example, strict=True)}
        got = sess.run(out_names, feeds)
        with torch.no_grad():
            want = step(*example)
        want = (want,) if isinstance(want, torch.Tensor) else want
        err = max(float(np.abs(g - w.numpy()).max()) for g, w in zip(got, want, strict=True))
        if err > 1e-4:
            raise ModelError(f"{out}: exported graph differs from torch by {err:.2e}")
        log.debug("onnxruntime vs torch max abs difference %.2e", err)
    with atomic_output(out) as tmp:
        tmp.write_bytes(data)
    log.info("%s: %s model, %.2f MB", out, ck["preset"]["name"], len(data) / 1e6)
    return Path(out)
