"""Training loop: batches, Adam with clipping, atomic self-describing checkpoints, resume, DDP.

Determinism (CPU): every epoch draws its batch order from a generator seeded with ``(seed,
epoch)``, so an epoch's randomness does not depend on what ran before it; together with
``torch.use_deterministic_algorithms(True)`` and a fixed thread count, the same seed gives the same
weights, and ``--resume`` continues bit-identically to an uninterrupted run.

Learning-rate schedule: fixed when a run starts, as a cosine decay over that run's epochs
(``schedule_epochs`` in the checkpoint). Resuming with another ``epochs`` only moves the stopping
point: epochs beyond the schedule train at its final rate (extending a finished run continues at
the low rate it ended on instead of jumping back up), and a shorter run stops part-way down the
decay. Either way :func:`train` logs a warning saying so.

Distributed (``torchrun --nproc-per-node K -m robodance train ...``): the global batch of
``batch_size`` examples is drawn exactly as in a single process and split into K equal, contiguous
shards; DistributedDataParallel averages the K shard-mean gradients, which equals the gradient of
the full-batch mean. So K processes follow the single-process run up to float rounding (tested with
two gloo processes). gloo on CPU, nccl on CUDA. Only rank 0 writes files and logs progress (other
ranks log only warnings).

Ctrl-C (``KeyboardInterrupt``): rank 0 writes ``loss.csv`` and ``loss.png`` for the epochs in the
checkpoint, then the interrupt propagates; ``resume=True`` continues from there.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor, nn

from robodance import __version__
from robodance.errors import ModelError, UsageError
from robodance.generate.data import Codec, TrainingSet, prepare, sequences_of
from robodance.generate.model import FrameAE, GeneratorModel, build_model, count_parameters
from robodance.generate.presets import Preset, get_preset, kind_of, preset_from_dict
from robodance.io import PathLike, atomic_output, check_version, write_text
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES
from robodance.progress import progress

__all__ = [
    "BATCHERS",
    "CHECKPOINT",
    "CHECKPOINT_FORMAT",
    "Batches",
    "load_checkpoint",
    "model_from_checkpoint",
    "train",
]

log = logging.getLogger(__name__)

CHECKPOINT: Final[str] = "checkpoint.pt"
CHECKPOINT_FORMAT: Final[str] = "robodance.generate.checkpoint"
CHECKPOINT_VERSION: Final[str] = "1.0"  # older checkpoints hold the int 1, read as 1.x
SKELETON: Final[str] = "coco18"


# -- batches ----------------------------------------------------------------------------------------


@dataclass
class Batches:
    """Epoch-by-epoch batches of one training set, as tensors ready for ``model.loss``.

    Construct with :meth:`build`; iterate an epoch with :meth:`epoch`.
    """

    kind: str
    data: Tensor  # concatenated rows of all sequences (steps or frames), float32
    targets: Tensor | None  # frame_lstm: concatenated scaled velocities
    starts: npt.NDArray[np.int64]  # valid window / chunk starts into ``data`` (or frame indices)
    length: int  # window or chunk length (1 for frames)
    per_epoch: int  # examples drawn per epoch
    batch_size: int

    @classmethod
    def build(cls, preset: Preset, ts: TrainingSet) -> Batches:
        data = torch.from_numpy(np.concatenate(ts.arrays, axis=0))
        cut = BATCHERS[preset.spec.name](preset, ts)
        all_starts = np.concatenate(cut.starts)
        per_epoch = cut.per_epoch
        if per_epoch < 0 or per_epoch > len(all_starts):
            per_epoch = len(all_starts)
        return cls(
            kind=preset.kind,
            data=data,
            targets=cut.targets,
            starts=all_starts,
            length=cut.length,
            per_epoch=per_epoch,
            batch_size=preset.batch_size,
        )

    @property
    def per_epoch_batches(self) -> int:
        """Full batches per epoch (the incomplete last batch is dropped, so DDP shards stay equal)."""
        return max(1, self.per_epoch // self.batch_size)

    def epoch(self, seed: int, epoch: int, *, rank: int = 0, world: int = 1) -> Iterator[dict[str, Tensor]]:
        """This rank's shard of every global batch of ``epoch``."""
        rng = np.random.default_rng([seed, epoch])
        order = rng.permutation(len(self.starts))[: self.per_epoch]
        b = self.batch_size
        if len(order) < b:  # tiny data: repeat examples to fill one batch
            order = np.resize(order, b)
        shard = b // world
        lo, hi = rank * shard, (rank + 1) * shard
        for k in range(self.per_epoch_batches):
            s = torch.from_numpy(self.starts[order[k * b : (k + 1) * b]])
            batch = self._gather(s)
            yield {k2: v[lo:hi] for k2, v in batch.items()}

    def _gather(self, s: Tensor) -> dict[str, Tensor]:
        spec = kind_of(self.kind)
        if not (spec.windowed or spec.recurrent):  # single frames
            return {"x": self.data[s]}
        idx = s[:, None] + torch.arange(self.length)[None, :]
        if spec.recurrent:  # a chunk, with the targets of each of its steps
            assert self.targets is not None
            return {"x": self.data[idx], "y": self.targets[idx + 1]}
        return {"x": self.data[idx], "y": self.data[s + self.length]}  # a window and what follows it


@dataclass(frozen=True)
class _Cut:
    """How one kind cuts a training set into examples (see :data:`BATCHERS`)."""

    length: int  # window or chunk length (1 for frames)
    starts: list[npt.NDArray[np.int64]]  # per sequence, the example starts into the concatenated rows
    per_epoch: int  # examples drawn per epoch; -1: all of them
    targets: Tensor | None = None  # concatenated targets, for kinds that have their own


def _window_starts(ts: TrainingSet, length: int) -> list[npt.NDArray[np.int64]]:
    """Every start of a ``length``-step window (with one step after it) inside one sequence."""
    offsets = np.cumsum([0] + [len(a) for a in ts.arrays])
    return [offsets[i] + np.arange(len(a) - length, dtype=np.int64) for i, a in enumerate(ts.arrays)]


def _cut_joint_steps(p: Preset, ts: TrainingSet) -> _Cut:
    # The paper's epoch: one window per frame (498 frames gave "498/498" steps), here at a
    # random position in the joint stream so that every joint is a target in turn.
    return _Cut(p.lookback, _window_starts(ts, p.lookback), ts.frames)


def _cut_chunks(p: Preset, ts: TrainingSet) -> _Cut:
    targets = torch.from_numpy(np.concatenate(ts.targets, axis=0))
    return _Cut(p.chunk, _window_starts(ts, p.chunk), math.ceil(ts.frames / p.chunk), targets)


def _cut_windows(p: Preset, ts: TrainingSet) -> _Cut:
    return _Cut(p.lookback, _window_starts(ts, p.lookback), -1)


def _cut_frames(p: Preset, ts: TrainingSet) -> _Cut:
    rows = sum(len(a) for a in ts.arrays)
    return _Cut(1, [np.arange(rows, dtype=np.int64)], -1)


#: Kind name -> how a training set of that kind is cut into examples.
BATCHERS: Final[dict[str, Callable[[Preset, TrainingSet], _Cut]]] = {
    "joint_lstm": _cut_joint_steps,
    "frame_lstm": _cut_chunks,
    "frame_tf": _cut_chunks,
    "window_mlp": _cut_windows,
    "frame_ae": _cut_frames,
}


# -- checkpoints ------------------------------------------------------------------------------------


def _checkpoint_path(run: PathLike) -> Path:
    p = Path(run)
    return p / CHECKPOINT if p.is_dir() or not p.suffix else p


def load_checkpoint(run: PathLike) -> dict[str, Any]:
    """Read a run folder's (or a file's) checkpoint; :class:`ModelError` when absent or foreign."""
    path = _checkpoint_path(run)
    if not path.exists():
        raise ModelError(f"{run}: no checkpoint ({CHECKPOINT}) found; train first with `robodance train`")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a damaged file
        raise ModelError(f"{path}: not a readable checkpoint ({type(e).__name__})") from e
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ModelError(f"{path}: not a robodance generator checkpoint")
    check_version(ck, CHECKPOINT_VERSION, what="checkpoint", where=str(path), error=ModelError)
    return ck


def model_from_checkpoint(ck: dict[str, Any]) -> tuple[GeneratorModel, Preset, Codec]:
    """Rebuild the trained model (eval mode, CPU) from a checkpoint alone."""
    preset = preset_from_dict(ck["preset"])
    codec = Codec.from_dict(ck["codec"])
    model = build_model(preset, codec.mdn_dim, codec.input_dim)
    model.load_state_dict(ck["model_state"])
    model.eval()
    return model, preset, codec


def _save_checkpoint(path: Path, ck: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(ck, buf)
    with atomic_output(path) as tmp:
        tmp.write_bytes(buf.getvalue())


def _write_loss_files(run: Path, history: list[dict[str, float]], *, plot: bool) -> None:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["epoch", "loss", "lr", "seconds"])
    for h in history:
        w.writerow([int(h["epoch"]), f"{h['loss']:.6f}", f"{h['lr']:.6g}", f"{h['seconds']:.3f}"])
    write_text(run / "loss.csv", out.getvalue())
    if plot and history:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
        ax.plot([h["epoch"] for h in history], [h["loss"] for h in history], marker="o", ms=3)
        ax.set_xlabel("epoch")
        ax.set_ylabel("training loss (nats/step; AE: MSE)")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        with atomic_output(run / "loss.png") as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)


# -- training -----------------------------------------------------------------------------------------


def _resolve_device(device: str) -> torch.device:
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise UsageError("--device cuda: no CUDA device is available to torch (use --device cpu or auto)")
    if device not in ("cpu", "cuda"):
        raise UsageError(f"unknown device {device!r}; valid: auto, cpu, cuda")
    return torch.device(device)


def _lr_at(preset: Preset, epoch: int, epochs: int) -> float:
    """Cosine decay from ``lr`` at epoch 0 to ``lr * lr_final`` at epoch ``epochs - 1`` (0-based);
    epochs past the schedule stay at ``lr * lr_final``."""
    if epochs <= 1 or preset.lr_final == 1.0:
        return preset.lr
    epoch = min(epoch, epochs - 1)
    f = preset.lr_final + (1 - preset.lr_final) * 0.5 * (1 + math.cos(math.pi * epoch / (epochs - 1)))
    return preset.lr * f


class _LossModule(nn.Module):
    """Wraps ``model.loss`` as ``forward`` so DistributedDataParallel sees (and syncs) the call."""

    def __init__(self, model: GeneratorModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        return self.model.loss(batch)


def _schedule_warning(p: Preset, run: Path, schedule: int, old: int, new: int) -> str:
    """The one-line warning for ``--resume`` with an epoch count other than the run's."""
    if p.lr_final == 1.0:
        return f"{run}: changing the run from {old} to {new} epochs (constant learning rate {p.lr:g})"
    final = p.lr * p.lr_final
    decay = f"the learning-rate schedule stays the run's cosine decay over {schedule} epochs ({p.lr:g} to {final:g})"
    if new > schedule:
        return (
            f"{run}: extending the run from {old} to {new} epochs; {decay}, "
            f"so epochs {max(schedule, old) + 1}-{new} train at its final rate {final:g}"
        )
    return (
        f"{run}: stopping at epoch {new} instead of {old}; {decay}, "
        f"so training ends at rate {_lr_at(p, new - 1, schedule):g}"
    )


def _dist_info() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    return rank, world


def train(
    preset: Preset | str,
    data: PathLike | Sequence[PoseSequence],
    out: PathLike,
    *,
    epochs: int | None = None,
    seed: int = 0,
    resume: bool = False,
    device: str = "auto",
    threads: int | None = None,
    source: str | None = None,
    on_epoch: Callable[[int, float], None] | None = None,
) -> Path:
    """Train ``preset`` on ``data`` into the run folder ``out``; returns the checkpoint path.

    Args:
        preset: A :class:`Preset` or its name.
        data: A pose file / folder (anything :func:`robodance.generate.data.load_sequences` reads)
            or sequences already loaded.
        out: Run folder: ``checkpoint.pt`` (after every epoch, atomically), ``loss.csv``, ``loss.png``.
        epochs: Total epochs (default: the preset's). With ``resume`` the run continues up to it
            (default: the run's); the learning-rate schedule stays the one the run started with
            (see the module doc), and a changed count is logged as a warning.
        seed: Seeds initialisation and batch order.
        resume: Continue from ``out/checkpoint.pt``.
        device: ``auto`` (CUDA when available), ``cpu`` or ``cuda``.
        threads: torch CPU threads (default: 1 for the paper's batch-2 model, where more threads
            only add synchronisation, else torch's default). Results are reproducible for a fixed
            thread count.
        source: Name of the data in messages and metadata (default: the path).
        on_epoch: Called with ``(epoch, loss)`` after each epoch (tests use it to interrupt).
    """
    rank, world = _dist_info()
    info = log.info if rank == 0 else log.debug  # progress only from rank 0 under torchrun
    run = Path(out)
    ck_path = run / CHECKPOINT
    p, seed, resumed = _start_or_resume(preset, run, seed, resume)
    total_epochs, schedule = _epochs(p, resumed, epochs, world)
    dev = _resolve_device(device)
    if threads is None and p.spec.single_thread:
        threads = 1
    if threads is not None:
        torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True, warn_only=dev.type == "cuda")
    ts, source = _training_set(p, data, source, run, resumed)
    batches = Batches.build(p, ts)

    dev = _init_distributed(dev, world, info)
    torch.manual_seed(seed)
    model = build_model(p, ts.codec.mdn_dim, ts.codec.input_dim)
    model = model.to(dev)
    optim = torch.optim.Adam(model.parameters(), lr=p.lr, foreach=False)
    history: list[dict[str, float]] = []
    start = 0
    if resumed is not None:
        model.load_state_dict(resumed["model_state"])
        optim.load_state_dict(resumed["optimizer_state"])
        history = list(resumed["history"])
        start = int(resumed["epoch"])
        torch.set_rng_state(resumed["rng"]["torch"])
        if start >= total_epochs:
            info("%s: already trained for %d epochs", run, start)
            return ck_path
        if total_epochs != int(resumed["epochs"]) and rank == 0:
            log.warning(_schedule_warning(p, run, schedule, int(resumed["epochs"]), total_epochs))
    wrapped: nn.Module = _LossModule(model)
    if world > 1:
        wrapped = nn.parallel.DistributedDataParallel(
            wrapped, device_ids=[dev.index] if dev.type == "cuda" else None
        )
    if rank == 0:
        run.mkdir(parents=True, exist_ok=True)
    counts = count_parameters(model)
    info("training %s (%s params Keras-way, %s torch) on %d frames from %s, %d epochs",
         p.name, f"{counts['keras']:,}", f"{counts['torch']:,}", ts.frames, source, total_epochs)  # fmt: skip

    nb = batches.per_epoch_batches
    steps = range((total_epochs - start) * nb)
    bar = iter(
        progress(steps, total=len(steps), desc=f"train {p.name}", unit="batch") if rank == 0 else steps
    )
    last_plot = time.monotonic()
    n_saved = len(history)  # epochs in the checkpoint on disk
    epoch = start
    try:
        for epoch in range(start, total_epochs):
            t0 = time.perf_counter()
            lr = _lr_at(p, epoch, schedule)
            for g in optim.param_groups:
                g["lr"] = lr
            mean_loss = _train_epoch(wrapped, model, optim, batches, p, seed, epoch, rank, world, dev, bar)
            if not math.isfinite(mean_loss):
                raise ModelError(
                    f"training diverged at epoch {epoch + 1} (loss {mean_loss}); lower the learning rate"
                )
            model.eval()
            if isinstance(model, FrameAE):
                frames = [torch.from_numpy(a).to(dev) for a in ts.arrays]
                model.calibrate(frames)
            secs = time.perf_counter() - t0
            history.append({"epoch": epoch + 1, "loss": mean_loss, "lr": lr, "seconds": secs})
            info("epoch %d/%d: loss %.4f (%.1f s)", epoch + 1, total_epochs, mean_loss, secs)
            if rank == 0:
                ck = _checkpoint(p, ts, model, optim, counts, history, source,
                                 epoch=epoch + 1, epochs=total_epochs, schedule=schedule, seed=seed)  # fmt: skip
                _save_checkpoint(ck_path, ck)
                n_saved = len(history)
                now = time.monotonic()
                plot = epoch + 1 == total_epochs or now - last_plot > 10.0
                _write_loss_files(run, history, plot=plot)
                if plot:
                    last_plot = now
            if on_epoch is not None:
                on_epoch(epoch + 1, mean_loss)
    except KeyboardInterrupt:
        if rank == 0:
            if n_saved:
                _write_loss_files(run, history[:n_saved], plot=True)
            held = f"the checkpoint holds {n_saved} epoch{'s' if n_saved != 1 else ''}, plotted in loss.png"
            log.warning("%s: interrupted at epoch %d of %d; %s", run, epoch + 1, total_epochs,
                        held if n_saved else "no epoch finished, nothing saved")  # fmt: skip
        raise
    return ck_path


def _start_or_resume(
    preset: Preset | str, run: Path, seed: int, resume: bool
) -> tuple[Preset, int, dict[str, Any] | None]:
    """The preset and seed of the run, and its checkpoint when it is resumed (checked against ``preset``)."""
    resumed: dict[str, Any] | None = None
    if resume:
        resumed = load_checkpoint(run)
        saved = preset_from_dict(resumed["preset"])
        if isinstance(preset, str):
            if preset != saved.name:
                raise UsageError(f"{run}: the run was trained with preset {saved.name!r}, not {preset!r}")
        elif preset != saved:
            raise UsageError(f"{run}: the run was trained with preset {saved.name!r} and other settings")
        p = saved
        seed = int(resumed["seed"])
    else:
        p = get_preset(preset) if isinstance(preset, str) else preset
        if (run / CHECKPOINT).exists():
            raise UsageError(
                f"{run}: already holds a checkpoint; pass --resume to continue it or choose another --out"
            )
    if seed < 0:
        raise UsageError(f"seed must be a whole number >= 0, got {seed}")
    return p, seed, resumed


def _epochs(p: Preset, resumed: dict[str, Any] | None, epochs: int | None, world: int) -> tuple[int, int]:
    """``(total epochs, length of the learning-rate schedule)``; checks the batch splits over ``world``."""
    total_epochs = int(epochs if epochs is not None else (resumed["epochs"] if resumed else p.epochs))
    if total_epochs < 1:
        raise UsageError(f"epochs must be >= 1, got {total_epochs}")
    # The schedule's length is fixed by the run's first call; older checkpoints lack the key and
    # their "epochs" is the length they were scheduled for.
    schedule = int(resumed.get("schedule_epochs", resumed["epochs"])) if resumed else total_epochs
    if p.batch_size % world:
        raise UsageError(
            f"batch size {p.batch_size} of preset {p.name!r} does not split over {world} processes"
        )
    return total_epochs, schedule


def _training_set(
    p: Preset,
    data: PathLike | Sequence[PoseSequence],
    source: str | None,
    run: Path,
    resumed: dict[str, Any] | None,
) -> tuple[TrainingSet, str]:
    """Load and prepare the data (a resumed run must get the data it was trained on)."""
    seqs, source = sequences_of(data, source)
    ts = prepare(p, seqs, source=source)
    if resumed is not None and resumed["data"]["fingerprint"] != ts.fingerprint:
        raise UsageError(f"{run}: was trained on other data than {source}; resume needs the same data")
    return ts, source


def _init_distributed(dev: torch.device, world: int, info: Callable[..., None]) -> torch.device:
    """Join the process group under torchrun (NCCL on CUDA, else gloo); this rank's device."""
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        torch.distributed.init_process_group(backend=backend)
        if dev.type == "cuda":
            dev = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    if world > 1:
        info("distributed: %d processes, %s backend", world, torch.distributed.get_backend())
    return dev


def _train_epoch(
    wrapped: nn.Module,
    model: GeneratorModel,
    optim: torch.optim.Optimizer,
    batches: Batches,
    p: Preset,
    seed: int,
    epoch: int,
    rank: int,
    world: int,
    dev: torch.device,
    bar: Iterator[Any],
) -> float:
    """One epoch of this rank's batches; the mean loss over every rank."""
    model.train()
    total, n = 0.0, 0
    for batch in batches.epoch(seed, epoch, rank=rank, world=world):
        batch = {k: v.to(dev) for k, v in batch.items()}
        loss = wrapped(batch)
        optim.zero_grad(set_to_none=True)
        loss.backward()
        if p.clip > 0:
            nn.utils.clip_grad_norm_(model.parameters(), p.clip)
        optim.step()
        total += float(loss.detach())
        n += 1
        next(bar, None)
    mean_loss = total / max(n, 1)
    if world > 1:
        t = torch.tensor([mean_loss], device=dev)
        torch.distributed.all_reduce(t)
        mean_loss = float(t) / world
    return mean_loss


def _checkpoint(
    p: Preset,
    ts: TrainingSet,
    model: GeneratorModel,
    optim: torch.optim.Optimizer,
    counts: dict[str, int],
    history: list[dict[str, float]],
    source: str,
    *,
    epoch: int,
    epochs: int,
    schedule: int,
    seed: int,
) -> dict[str, Any]:
    """Everything a run needs to resume, export or be described, after ``epoch`` epochs."""
    return {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "robodance_version": __version__,
        "torch_version": torch.__version__,
        "preset": p.to_dict(),
        "codec": ts.codec.to_dict(),
        "fps": p.fps,
        "skeleton": SKELETON,
        "keypoint_names": list(KEYPOINT_NAMES),
        "parameters": counts,
        "model_state": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "optimizer_state": optim.state_dict(),
        "epoch": epoch,
        "epochs": epochs,
        "schedule_epochs": schedule,
        "seed": seed,
        "history": history,
        "rng": {"torch": torch.get_rng_state()},
        "primes": ts.primes,
        "prime_beats": ts.prime_beats,
        "data": {
            "source": source,
            "frames": ts.frames,
            "sequences": len(ts.arrays),
            "fingerprint": ts.fingerprint,
        },
        "threads": torch.get_num_threads(),
    }
