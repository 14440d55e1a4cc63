"""Train the 2-D → 3-D lifter (:mod:`robodance.retarget.lifter`) and export it as ONNX (needs torch).

    python -m robodance.retarget.lifter_train [--minutes 24] [--steps 400] [--seed 0] [-o PATH]

``make lifter`` runs it with the defaults and writes the shipped model. The data is the
procedural corpus only (:func:`robodance.pose.corpus.synthesize`, seeds from ``--seed``): each
take's noise-free 3-D body is filmed again by :data:`CAMERAS_PER_TAKE` random pinhole cameras
(yaw ±75° from the dancer's front, pitch −10..30°, roll, 35-70° field of view, 1.2-2.2 times the
distance that fits the dancer in the frame), half of them of the mirrored dancer; the 2-D gets
detector jitter (0.2-3 px at 720 px), runs of dropped keypoints and random confidences, then goes
through the retargeter's own gating, gap filling and One-Euro filter
(:func:`~robodance.retarget.lifting.prepare_keypoints` with the retarget defaults) so that the
network sees what it will see at run time. The target is the camera-frame 3-D arm-bone
directions. Training is seeded and single-threaded by default (``--threads``), so the same
command gives the same model on the same machine.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from robodance._types import F32, F64
from robodance.io import atomic_output
from robodance.pose.corpus import synthesize
from robodance.pose.corpus.camera import CorpusCamera, camera_from_metadata
from robodance.pose.rotation import axis_rotation
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import MIRROR, index_of
from robodance.retarget.lifter import (
    DEFAULT_LIFTER,
    FORMAT,
    INPUT_KEYPOINTS,
    NUM_FEATURES,
    OUTPUT_BONES,
    RECEPTIVE_FIELD,
    VERSION,
    features,
    target_directions,
)
from robodance.retarget.lifting import prepare_keypoints

__all__ = ["LifterNet", "TrainOptions", "export", "make_data", "train"]

log = logging.getLogger(__name__)


#: Random cameras per corpus take.
CAMERAS_PER_TAKE: Final[int] = 4
#: ONNX opset (every onnxruntime >= 1.13 runs 17).
OPSET: Final[int] = 17
#: The retarget defaults the features go through (see robodance.retarget.pipeline.DEFAULT_OPTIONS).
_PREPARE: Final[dict[str, Any]] = {
    "confidence": 0.3, "max_gap_s": 0.2, "min_cutoff": 2.0, "beta": 0.5, "d_cutoff": 1.0, "zero_phase": True,
}  # fmt: skip


@dataclass(frozen=True)
class TrainOptions:
    """What ``make lifter`` trains (the defaults are the shipped model's)."""

    minutes: float = 24.0
    seed: int = 0
    steps: int = 400
    batch: int = 48
    outputs_per_window: int = 128
    channels: int = 128
    dropout: float = 0.1
    lr: float = 2e-3
    threads: int = 1


# -- data ------------------------------------------------------------------------------------------


def _random_camera(rng: np.random.Generator, body: F64) -> CorpusCamera:
    """A pinhole camera somewhere in front of (or beside) the dancer that sees the whole take."""
    pts = body.reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2.0
    w, h = ((1920, 1080), (1280, 720), (640, 480), (1080, 1920))[int(rng.integers(4))]
    vfov = math.radians(rng.uniform(35.0, 70.0))
    focal = (min(w, h) / 2) / math.tan(vfov / 2)
    half = np.maximum((hi - lo) / 2.0, 0.3)
    fit = 1.1 * max(half[1] * focal / (h / 2), max(half[0], half[2]) * focal / (w / 2))
    return CorpusCamera(
        image_size=(w, h),
        focal=float(focal),
        principal=(w / 2 + float(rng.normal(0, 0.01 * w)), h / 2 + float(rng.normal(0, 0.01 * h))),
        yaw=float(rng.uniform(-75.0, 75.0)),
        pitch=float(rng.uniform(-10.0, 30.0)),
        roll=float(rng.normal(0.0, 2.0)),
        distance=float(max(fit, 1.5) * rng.uniform(1.2, 2.2)),
        target=(float(centre[0]), float(centre[1]), float(centre[2])),
    )


def _swing(rng: np.random.Generator, t_count: int, fps: float, lo: float, hi: float, amp: float) -> F64:
    """(T,) rad: a slowly varying angle, a constant in [lo, hi] degrees plus a sine of up to ``amp``."""
    t = np.arange(t_count) / fps
    base = rng.uniform(lo, hi)
    wave = rng.uniform(0.0, amp) * np.sin(2 * np.pi * t / rng.uniform(2.0, 8.0) + rng.uniform(0, 2 * np.pi))
    return np.asarray(np.radians(base + wave), dtype=np.float64)


def _augment(rng: np.random.Generator, body: F64, fps: float) -> F64:
    """Another dancer from a corpus body (body frame: x the dancer's left, y up, z forward).

    Other proportions (upper arm 0.8-1.2, forearm 0.85-1.25, shoulder width 0.85-1.15, hip width
    0.9-1.5, legs 0.9-1.2 times the corpus dancer's) and, in 70 % of the filmings, the arms swung
    forward or back about the vertical at the shoulder (−20..40° plus a slow sway of up to 20°)
    and the forearms at the elbow (−15..30°, up to 15°): the corpus' adavus hold the arms in
    the body plane more than a real dancer does, and a network should not learn that as a rule.
    """
    b = body.copy()
    t_count = b.shape[0]
    neck = b[:, index_of("neck")].copy()
    s_sw, s_ua, s_fa = rng.uniform(0.85, 1.15), rng.uniform(0.8, 1.2), rng.uniform(0.85, 1.25)
    s_hw, s_leg = rng.uniform(0.9, 1.5), rng.uniform(0.9, 1.2)
    swing = rng.random() < 0.7
    for side, sign in (("r", 1.0), ("l", -1.0)):
        sh, el, wr = (index_of(f"{side}_{k}") for k in ("shoulder", "elbow", "wrist"))
        shift = (b[:, sh] - neck) * (s_sw - 1.0)
        shift[:, 1] = 0.0
        ua = (b[:, el] - b[:, sh]) * s_ua
        fa = (b[:, wr] - b[:, el]) * s_fa
        if swing:  # + swings the right arm forward; the left arm's forward is the other way round
            arm = axis_rotation(1, sign * _swing(rng, t_count, fps, -20.0, 40.0, 20.0))
            fore = axis_rotation(1, sign * _swing(rng, t_count, fps, -15.0, 30.0, 15.0))
            ua = np.einsum("tij,tj->ti", arm, ua)
            fa = np.einsum("tij,tj->ti", fore @ arm, fa)
        b[:, sh] += shift
        b[:, el] = b[:, sh] + ua
        b[:, wr] = b[:, el] + fa
    hips = [index_of(f"{s}_hip") for s in "rl"]
    mid = b[:, hips].mean(axis=1)
    for side in "rl":
        hp, kn, an = (index_of(f"{side}_{k}") for k in ("hip", "knee", "ankle"))
        thigh, shank = (b[:, kn] - b[:, hp]) * s_leg, (b[:, an] - b[:, kn]) * s_leg
        b[:, hp] = mid + (b[:, hp] - mid) * s_hw
        b[:, kn] = b[:, hp] + thigh
        b[:, an] = b[:, kn] + shank
    return b


def _film(rng: np.random.Generator, body: F64, fps: float) -> tuple[F32, F64, npt.NDArray[np.bool_]] | None:
    """Film a body-frame take with a random camera: (features, target directions, target mask)."""
    body = _augment(rng, body, fps)
    if rng.random() < 0.5:  # the mirrored dancer: left and right swapped, x reflected
        body = body[:, MIRROR].copy()
        body[..., 0] = -body[..., 0]
    cam = _random_camera(rng, body)
    pts = cam.to_camera(body)
    if not np.all(pts[..., 2] < -0.1):
        return None
    px = cam.project(pts)
    w, h = cam.image_size
    px = px + rng.normal(0.0, rng.uniform(0.2, 3.0) * h / 720.0, px.shape)
    t_count = px.shape[0]
    conf = rng.uniform(0.4, 1.0, (t_count, px.shape[1]))
    rate = rng.uniform(0.0, 0.06)
    for k in range(px.shape[1]):  # runs of dropped keypoints, 1-15 frames long
        starts = np.flatnonzero(rng.random(t_count) < rate / 6.0)
        for s in starts:
            conf[s : s + int(rng.integers(1, 16)), k] = 0.0
    kp = np.concatenate([px, conf[..., None]], axis=-1).astype(np.float32)
    kp[conf == 0.0, :2] = 0.0
    seq = PoseSequence(keypoints=kp, fps=fps, frame="pixels", image_size=(w, h))
    o = _PREPARE
    points, good, _, scale = prepare_keypoints(
        seq, confidence=o["confidence"], max_gap=round(o["max_gap_s"] * fps), min_cutoff=o["min_cutoff"],
        beta=o["beta"], d_cutoff=o["d_cutoff"], zero_phase=o["zero_phase"],
    )  # fmt: skip
    robot = np.stack([pts[..., 2], pts[..., 0], pts[..., 1]], axis=-1)
    target, ok = target_directions(robot)
    return features(points, good, scale), target, ok


def make_data(minutes: float, seed: int, cameras: int = CAMERAS_PER_TAKE) -> list[tuple[F32, F32, F32]]:
    """Corpus takes of ``minutes`` from ``seed``, each filmed by ``cameras`` random cameras:
    a list of (features (T, F), targets (T, 4·3), weights (T, 4)) float32 arrays."""
    rng = np.random.default_rng([seed, 7])
    out: list[tuple[F32, F32, F32]] = []
    for take in synthesize(minutes, seed):
        if take.keypoints_3d is None:
            continue
        body = camera_from_metadata(take.metadata["camera"]).to_body(take.keypoints_3d.astype(np.float64))
        for _ in range(cameras):
            got = _film(rng, body, take.fps)
            if got is None:
                continue
            f, t, ok = got
            out.append((f, t.reshape(len(t), -1).astype(np.float32), ok.astype(np.float32)))
    return out


# -- the network -----------------------------------------------------------------------------------


class LifterNet(nn.Module):
    """VideoPose3D-style dilated temporal convolutions: (N, T + 80, F) features → (N, T, 4·3)."""

    def __init__(self, channels: int = 128, dropout: float = 0.1) -> None:
        super().__init__()
        self.dilations = (3, 9, 27)
        self.expand = nn.Conv1d(NUM_FEATURES, channels, 3, bias=False)
        self.expand_bn = nn.BatchNorm1d(channels)
        self.convs = nn.ModuleList(
            nn.Conv1d(channels, channels, 3, dilation=d, bias=False) for d in self.dilations
        )
        self.bns = nn.ModuleList(nn.BatchNorm1d(channels) for _ in self.dilations)
        self.mix = nn.ModuleList(nn.Conv1d(channels, channels, 1, bias=False) for _ in self.dilations)
        self.mix_bns = nn.ModuleList(nn.BatchNorm1d(channels) for _ in self.dilations)
        self.drop = nn.Dropout(dropout)
        self.head = nn.Conv1d(channels, 3 * len(OUTPUT_BONES), 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.drop(torch.relu(self.expand_bn(self.expand(x.transpose(1, 2)))))
        for d, conv, bn, mix, mbn in zip(
            self.dilations, self.convs, self.bns, self.mix, self.mix_bns, strict=True
        ):
            res = h[:, :, d:-d]
            h = self.drop(torch.relu(bn(conv(h))))
            h = res + self.drop(torch.relu(mbn(mix(h))))
        out: torch.Tensor = self.head(h).transpose(1, 2)
        return out


def _windows(data: list[tuple[F32, F32, F32]], rng: np.random.Generator, batch: int, outputs: int,
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:  # fmt: skip
    half = RECEPTIVE_FIELD // 2
    lengths = np.array([len(d[0]) for d in data], dtype=np.float64)
    picks = rng.choice(len(data), size=batch, p=lengths / lengths.sum())
    xs, ts, ws = [], [], []
    for i in picks:
        f, t, w = data[i]
        start = int(rng.integers(0, max(1, len(f) - outputs + 1)))
        idx = np.clip(np.arange(start - half, start + outputs + half), 0, len(f) - 1)
        xs.append(f[idx])
        out_idx = idx[half : half + outputs]
        ts.append(t[out_idx])
        ws.append(w[out_idx])
    return torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ts)), torch.from_numpy(np.stack(ws))


def loss_fn(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """1 − cos between predicted and true bone directions, plus the depth part's squared error
    (the image shows the rest), averaged over known bones."""
    p = pred.reshape(*pred.shape[:-1], -1, 3)
    t = target.reshape(*target.shape[:-1], -1, 3)
    pn = p / p.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    per = (1.0 - (pn * t).sum(-1)) + (pn[..., 0] - t[..., 0]) ** 2
    out: torch.Tensor = (per * weight).sum() / weight.sum().clamp_min(1.0)
    return out


def train(opts: TrainOptions) -> tuple[LifterNet, dict[str, Any]]:
    """Train a lifter from scratch (seeded); returns the model (eval mode) and a summary."""
    torch.manual_seed(opts.seed)
    torch.set_num_threads(opts.threads)
    t0 = time.perf_counter()
    data = make_data(opts.minutes, opts.seed)
    frames = sum(len(d[0]) for d in data)
    t_data = time.perf_counter() - t0
    log.info("lifter data: %d filmed takes, %d frames in %.0f s", len(data), frames, t_data)
    model = LifterNet(opts.channels, opts.dropout)
    optim = torch.optim.AdamW(model.parameters(), lr=opts.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(optim, max_lr=opts.lr, total_steps=opts.steps, pct_start=0.1)
    rng = np.random.default_rng([opts.seed, 11])
    model.train()
    losses: list[float] = []
    for step in range(opts.steps):
        x, t, w = _windows(data, rng, opts.batch, opts.outputs_per_window)
        loss = loss_fn(model(x), t, w)
        optim.zero_grad()
        loss.backward()  # type: ignore[no-untyped-call]
        optim.step()
        sched.step()
        losses.append(loss.item())
        if step % 50 == 0 or step == opts.steps - 1:
            log.info(
                "step %d/%d loss %.4f (%.0f s)",
                step,
                opts.steps,
                np.mean(losses[-50:]),
                time.perf_counter() - t0,
            )
    model.eval()
    summary = {
        "train_frames": frames,
        "train_takes_filmed": len(data),
        "final_loss": float(np.mean(losses[-50:])),
        "seconds": round(time.perf_counter() - t0, 1),
        "parameters": sum(p.numel() for p in model.parameters()),
    }
    return model, summary


# -- export ----------------------------------------------------------------------------------------


def export(model: LifterNet, out: Path, meta: dict[str, Any], *, check: bool = True) -> Path:
    """Write ``model`` as ONNX (dynamic frame count) with its metadata, atomically; with ``check``
    compare onnxruntime's output with torch's on random input (max difference 1e-4)."""
    import onnx

    model = model.eval()
    example = torch.randn(1, RECEPTIVE_FIELD + 40, NUM_FEATURES, generator=torch.Generator().manual_seed(0))
    with tempfile.TemporaryDirectory(prefix="robodance-lifter-") as tmp:
        raw = Path(tmp) / "lifter.onnx"
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(model, (example,), raw, input_names=["keypoints"], output_names=["directions"],
                              dynamic_axes={"keypoints": {1: "frames_padded"}, "directions": {1: "frames"}},
                              opset_version=OPSET, dynamo=False, do_constant_folding=True)  # fmt: skip
        proto = onnx.load(str(raw))
    full = {"receptive_field": RECEPTIVE_FIELD, "inputs": list(INPUT_KEYPOINTS),
            "outputs": ["-".join(b) for b in OUTPUT_BONES], **meta}  # fmt: skip
    for k, v in (
        ("robodance.format", FORMAT),
        ("robodance.version", VERSION),
        ("robodance.meta", json.dumps(full)),
    ):
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    proto.producer_name = "robodance"
    proto.doc_string = "robodance 2-D to 3-D arm-bone lifter (dilated temporal convolutions)"
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()
    if check:
        import onnxruntime as ort

        sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
        got = sess.run(["directions"], {"keypoints": example.numpy()})[0]
        with torch.no_grad():
            want = model(example).numpy()
        diff = float(np.abs(got - want).max())
        if not diff <= 1e-4:
            raise RuntimeError(f"ONNX export differs from torch by {diff:.3g}")
    with atomic_output(out) as tmp_out:
        tmp_out.write_bytes(data)
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    d = TrainOptions()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--minutes", type=float, default=d.minutes, help=f"corpus minutes (default {d.minutes:g})"
    )
    ap.add_argument("--steps", type=int, default=d.steps, help=f"training steps (default {d.steps})")
    ap.add_argument("--seed", type=int, default=d.seed, help=f"corpus and training seed (default {d.seed})")
    ap.add_argument("--threads", type=int, default=d.threads, help=f"torch threads (default {d.threads})")
    ap.add_argument(
        "-o", "--output", type=Path, default=DEFAULT_LIFTER, help="ONNX file (default: the shipped one)"
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from robodance import progress

    progress.set_enabled(False)
    opts = TrainOptions(minutes=args.minutes, steps=args.steps, seed=args.seed, threads=args.threads)
    model, summary = train(opts)
    meta = {"train": {**summary, "minutes": opts.minutes, "seed": opts.seed, "steps": opts.steps,
                      "data": "procedural corpus (robodance.pose.corpus.synthesize), random cameras",
                      "torch_version": torch.__version__}}  # fmt: skip
    path = export(model, args.output, meta)
    print(f"lifter: {path} ({path.stat().st_size / 1e6:.2f} MB), {json.dumps(summary)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
