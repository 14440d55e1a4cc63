"""Training: determinism, bit-identical resume, files of a run, errors, and DDP == one process."""

from __future__ import annotations

import csv
import logging
import os
import socket
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from robodance.errors import FormatError, ModelError, UsageError  # noqa: E402
from robodance.generate.train import load_checkpoint, model_from_checkpoint, train  # noqa: E402
from tests.generate.conftest import TINY  # noqa: E402


def _weights(run: Path) -> dict[str, np.ndarray]:
    ck = load_checkpoint(run)
    return {k: v.numpy() for k, v in ck["model_state"].items()}


def _assert_identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("name", ["default", "transformer", "paper"])
def test_same_seed_same_weights_other_seed_other_weights(tmp_path, tiny_data, name):
    preset = TINY[name]
    for run in ("a", "b"):
        train(preset, tiny_data, tmp_path / run, seed=3, threads=1)
    train(preset, tiny_data, tmp_path / "c", seed=4, threads=1)
    _assert_identical(_weights(tmp_path / "a"), _weights(tmp_path / "b"))
    wa, wc = _weights(tmp_path / "a"), _weights(tmp_path / "c")
    assert any(not np.array_equal(wa[k], wc[k]) for k in wa)


class _Stop(KeyboardInterrupt):
    pass


def _stop_after(n: int):  # type: ignore[no-untyped-def]
    def cb(epoch: int, loss: float) -> None:
        if epoch == n:
            raise _Stop

    return cb


@pytest.mark.parametrize("name", ["default", "ae"])
def test_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path, tiny_data, name):
    preset = TINY[name].replace(epochs=3)
    train(preset, tiny_data, tmp_path / "full", seed=1, threads=1)
    with pytest.raises(_Stop):
        train(preset, tiny_data, tmp_path / "cut", seed=1, threads=1, on_epoch=_stop_after(1))
    assert load_checkpoint(tmp_path / "cut")["epoch"] == 1
    train(name, tiny_data, tmp_path / "cut", resume=True, threads=1)
    _assert_identical(_weights(tmp_path / "full"), _weights(tmp_path / "cut"))
    full, cut = load_checkpoint(tmp_path / "full"), load_checkpoint(tmp_path / "cut")
    assert [h["loss"] for h in full["history"]] == [h["loss"] for h in cut["history"]]
    assert (tmp_path / "cut" / "loss.csv").read_text().count("\n") == 4  # header + 3 epochs


def _lrs(run: Path) -> list[float]:
    with (run / "loss.csv").open() as f:
        return [float(r["lr"]) for r in csv.DictReader(f)]


@pytest.fixture
def logged_warnings(caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """``logged_warnings()``: the robodance warnings logged since the last call (CLI tests in the same
    worker may have left the ``robodance`` logger not propagating)."""
    monkeypatch.setattr(logging.getLogger("robodance"), "propagate", True)
    caplog.set_level(logging.INFO, logger="robodance")

    def get() -> list[str]:
        msgs = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
        caplog.clear()
        return msgs

    return get


def test_extending_a_finished_run_keeps_its_schedule(tmp_path, tiny_data, logged_warnings):
    """`train --epochs 3` then `--resume --epochs 6`: epochs 4-6 at the final rate, no jump back up."""
    preset = TINY["default"].replace(epochs=3)
    assert preset.lr_final < 1  # a decaying schedule, else there is nothing to keep
    train(preset, tiny_data, tmp_path / "three", seed=1, threads=1)
    train(preset, tiny_data, tmp_path / "run", seed=1, threads=1)
    logged_warnings()
    train("default", tiny_data, tmp_path / "run", resume=True, epochs=6, threads=1)
    final = preset.lr * preset.lr_final
    lrs = _lrs(tmp_path / "run")
    assert lrs[:3] == _lrs(tmp_path / "three") and lrs[0] == preset.lr
    assert lrs[2:] == pytest.approx([final] * 4)
    assert logged_warnings() == [
        f"{tmp_path / 'run'}: extending the run from 3 to 6 epochs; the learning-rate schedule stays the "
        f"run's cosine decay over 3 epochs ({preset.lr:g} to {final:g}), so epochs 4-6 train at its final "
        f"rate {final:g}"
    ]
    ck = load_checkpoint(tmp_path / "run")
    assert (ck["epoch"], ck["epochs"], ck["schedule_epochs"]) == (6, 6, 3)
    train("default", tiny_data, tmp_path / "run", resume=True, epochs=7, threads=1)  # extend again
    assert _lrs(tmp_path / "run")[6] == pytest.approx(final)


def test_resuming_an_interrupted_run_with_fewer_epochs_stops_part_way(tmp_path, tiny_data, logged_warnings):
    preset = TINY["default"].replace(epochs=4)
    train(preset, tiny_data, tmp_path / "full", seed=1, threads=1)
    with pytest.raises(_Stop):
        train(preset, tiny_data, tmp_path / "cut", seed=1, threads=1, on_epoch=_stop_after(1))
    logged_warnings()
    train("default", tiny_data, tmp_path / "cut", resume=True, epochs=2, threads=1)
    assert _lrs(tmp_path / "cut") == _lrs(tmp_path / "full")[:2]  # the 4-epoch schedule, not a 2-epoch one
    (msg,) = logged_warnings()
    assert "stopping at epoch 2 instead of 4" in msg and "cosine decay over 4 epochs" in msg


def test_an_interrupt_writes_the_loss_plot_of_the_epochs_done(tmp_path, tiny_data, logged_warnings):
    run = tmp_path / "run"
    with pytest.raises(_Stop):
        train(TINY["ae"].replace(epochs=3), tiny_data, run, threads=1, on_epoch=_stop_after(1))
    # Without the interrupt the plot is only written every 10 s or at the end: not after epoch 1.
    assert (run / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(_lrs(run)) == 1
    assert logged_warnings() == [
        f"{run}: interrupted at epoch 1 of 3; the checkpoint holds 1 epoch, plotted in loss.png"
    ]


def test_run_folder_is_self_describing(tmp_path, tiny_npz):
    run = tmp_path / "run"
    train(TINY["dnn"], tiny_npz, run, seed=0, threads=1)
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.pt", "loss.csv", "loss.png"]
    assert (run / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = (run / "loss.csv").read_text().splitlines()
    assert rows[0] == "epoch,loss,lr,seconds" and len(rows) == 1 + TINY["dnn"].epochs
    ck = load_checkpoint(run)
    for key in (
        "preset",
        "codec",
        "fps",
        "skeleton",
        "model_state",
        "optimizer_state",
        "rng",
        "seed",
        "data",
    ):
        assert key in ck
    assert ck["skeleton"] == "coco18" and ck["data"]["source"] == str(tiny_npz)
    _model, preset, codec = model_from_checkpoint(ck)
    assert preset == TINY["dnn"] and codec.kind == "window_mlp"
    assert not any(p.name.startswith(".") for p in run.iterdir())  # no temporary files left


def test_training_errors(tmp_path, tiny_data):
    with pytest.raises(ModelError, match="no checkpoint"):
        train("default", tiny_data, tmp_path / "none", resume=True)
    train(TINY["ae"], tiny_data, tmp_path / "run", threads=1)
    with pytest.raises(UsageError, match="already holds a checkpoint"):
        train(TINY["ae"], tiny_data, tmp_path / "run", threads=1)
    with pytest.raises(UsageError, match="preset 'ae', not 'dnn'"):
        train("dnn", tiny_data, tmp_path / "run", resume=True)
    with pytest.raises(UsageError, match="other data"):
        train("ae", tiny_data[:2], tmp_path / "run", resume=True, epochs=5)
    short = [s.slice(0, 20) for s in tiny_data]
    with pytest.raises(FormatError, match="needs at least 26"):
        train(TINY["dnn"], short, tmp_path / "short", threads=1)
    assert not (tmp_path / "short").exists()


# -- DDP ----------------------------------------------------------------------------------------


def _ddp_worker(rank: int, world: int, port: int, data: list, out: str, logs: str) -> None:  # type: ignore[type-arg]
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world))
    handler = logging.FileHandler(Path(logs) / f"rank{rank}.log")
    handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    root = logging.getLogger("robodance")
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    try:
        train(TINY["default"], data, out, seed=5, device="cpu", threads=1)
    finally:
        if torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.xdist_group("serial")
def test_two_gloo_processes_agree_with_one(tmp_path, tiny_data):
    """Global batch split over 2 ranks with gradient averaging == the full batch in one process.

    Each rank computes the mean loss of its half of every global batch; DDP averages the two
    gradients, which is the gradient of the full-batch mean. The weights agree to float rounding.
    """
    import torch.multiprocessing as mp

    train(TINY["default"], tiny_data, tmp_path / "one", seed=5, device="cpu", threads=1)
    logs = tmp_path / "logs"
    logs.mkdir()
    mp.spawn(
        _ddp_worker, args=(2, _free_port(), tiny_data, str(tmp_path / "two"), str(logs)), nprocs=2, join=True
    )
    one, two = _weights(tmp_path / "one"), _weights(tmp_path / "two")
    # Float rounding: the 2-rank all-reduce adds in another order than one process does (last bits of
    # float32), and Adam divides by sqrt(v), so for a weight whose gradient is near zero those bits grow to
    # ~3e-5 after 2 epochs (seen with the locked versions). A real split bug (a rank on the wrong half, no
    # averaging of different gradients) moves weights by ~lr = 1e-3 per step, 10x past this bound.
    for k in one:
        np.testing.assert_allclose(two[k], one[k], rtol=1e-4, atol=1e-4, err_msg=k)
    h1 = load_checkpoint(tmp_path / "one")["history"]
    h2 = load_checkpoint(tmp_path / "two")["history"]
    np.testing.assert_allclose([h["loss"] for h in h2], [h["loss"] for h in h1], rtol=1e-4)
    # Only rank 0 logs progress, and it names the process count and backend once.
    log0 = (logs / "rank0.log").read_text().splitlines()
    assert log0.count("INFO distributed: 2 processes, gloo backend") == 1
    assert "INFO epoch 2/2" in " ".join(log0)
    assert (logs / "rank1.log").read_text() == ""


@pytest.mark.parametrize("name", ["default", "paper", "dnn", "ae"])
def test_rank_shards_make_up_the_global_batch(tiny_data, name):
    from robodance.generate.data import prepare
    from robodance.generate.train import Batches

    preset = TINY[name].replace(batch_size=4)
    b = Batches.build(preset, prepare(preset, tiny_data))
    whole = list(b.epoch(7, 2))
    halves = [list(b.epoch(7, 2, rank=r, world=2)) for r in (0, 1)]
    assert len(whole) == len(halves[0]) == len(halves[1]) == b.per_epoch_batches
    for full, h0, h1 in zip(whole, *halves, strict=True):
        for key in full:
            assert h0[key].shape[0] == h1[key].shape[0] == full[key].shape[0] // 2
            torch.testing.assert_close(torch.cat([h0[key], h1[key]]), full[key], rtol=0, atol=0)
