"""The CLI: train -> export -> generate -> evaluate, and every bad input: exit 2, one line, nothing written."""

from __future__ import annotations

import json
import logging
import shlex
from pathlib import Path

import pytest

from robodance.pose.sequence import load_poses, save_poses
from tests.conftest import assert_one_line_error
from tests.generate.synth import dancer


def _files(d: Path) -> set[str]:
    return {p.name for p in d.iterdir()}


def test_train_export_generate_evaluate(cli, tmp_path, tiny_npz):
    pytest.importorskip("torch")
    code, out, err = cli("train", "--preset", "ae", "--data", tiny_npz, "--out", tmp_path / "run",
                         "--epochs", "2", "--seed", "1", "--threads", "1")  # fmt: skip
    assert code == 0, err
    assert {"checkpoint.pt", "loss.csv", "loss.png"} <= _files(tmp_path / "run")
    code, out, err = cli(
        "train", "--data", tiny_npz, "--out", tmp_path / "run", "--epochs", "3", "--resume", "-q"
    )
    assert code == 0, err
    assert (tmp_path / "run" / "loss.csv").read_text().count("\n") == 4
    code, out, err = cli("export", tmp_path / "run", "-o", tmp_path / "ae.onnx")
    assert code == 0, err
    code, out, err = cli("generate", "--model", tmp_path / "ae.onnx", "--seconds", "2", "--seed", "5",
                         "--temperature", "0.5", "-o", tmp_path / "dance.npz")  # fmt: skip
    assert code == 0, err
    d = load_poses(tmp_path / "dance.npz")
    assert d.num_frames == 60 and d.frame == "normalized"
    assert d.metadata["seed"] == 5 and d.metadata["model"] == "ae.onnx" and d.metadata["temperature"] == 0.5
    # 0.5 s windows: the halves of the 12 s of real data have 16 and 8 windows, enough for a floor.
    code, out, err = cli("evaluate", "--model", tmp_path / "ae.onnx", "--real", tiny_npz, "--samples", "2",
                         "--seconds", "2", "--window", "0.5", "-o", tmp_path / "report.json")  # fmt: skip
    assert code == 0, err
    assert "| ae.onnx |" in out and "real vs real (floor)" in out and "FID_k" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["format"] == "robodance.evaluation" and report["models"][0]["preset"] == "ae"
    for key in ("fid_k", "fid_g", "div_k", "div_g", "jerk", "bone_cv", "accuracy", "accuracy_copy_last"):
        assert isinstance(report["models"][0][key], float)
    assert report["floor"]["fid_k"] >= 0 and report["real_data"]["div_k"] > 0


def test_generate_with_prime_and_bpm(cli, tmp_path, tiny_models):
    save_poses(tmp_path / "prime.npz", dancer(60, seed=3))
    code, _, err = cli("generate", "--model", tiny_models["default"], "--seconds", "1", "--prime",
                       tmp_path / "prime.npz", "--bpm", "120", "-o", tmp_path / "d.npz")  # fmt: skip
    assert code == 0, err
    d = load_poses(tmp_path / "d.npz")
    assert d.metadata["prime"] == str(tmp_path / "prime.npz")
    assert d.labels["beat"][1] - d.labels["beat"][0] == pytest.approx(120 / 60 / 30)


def _bad_models(tmp_path: Path, tiny_models: dict[str, Path]) -> dict[str, Path]:
    onnx = pytest.importorskip("onnx")
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"\x08\x07garbage" * 10)
    # A valid ONNX graph that is not a robodance generator (no metadata).
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Relu", ["x"], ["y"])],
        "foreign",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 2])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 2])],
    )
    foreign = tmp_path / "foreign.onnx"
    onnx.save(helper.make_model(graph), str(foreign))
    proto = onnx.load(str(tiny_models["ae"]))
    for p in proto.metadata_props:
        if p.key == "robodance.skeleton":
            p.value = "body25"
    other = tmp_path / "body25.onnx"
    onnx.save(proto, str(other))
    return {"corrupt": corrupt, "foreign": foreign, "skeleton": other}


@pytest.mark.parametrize(
    ("which", "needle"),
    [("corrupt", "not a valid ONNX model"), ("foreign", "not a robodance generator model"),
     ("skeleton", "model is for skeleton 'body25'")],
)  # fmt: skip
def test_generate_rejects_bad_models(cli, tmp_path, tiny_models, which, needle):
    bad = _bad_models(tmp_path, tiny_models)[which]
    code, _, err = cli("generate", "--model", bad, "--seconds", "1", "-o", tmp_path / "out.npz")
    assert code == 2
    assert_one_line_error(err, needle, bad.name)
    assert not (tmp_path / "out.npz").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--seconds", "0"], "--seconds must be a number > 0"), (["--seconds", "-2"], "--seconds must be"),
     (["--seconds", "1", "--temperature", "0"], "--temperature must be a number > 0"),
     (["--seconds", "1", "--temperature", "-1"], "--temperature"),
     (["--seconds", "1", "--sigma-scale", "-1"], "--sigma-scale must be a number >= 0"),
     (["--seconds", "nan"], "--seconds"), (["--seconds", "1", "--seed", "-1"], "seed must be a whole number >= 0"),
     ([], "--seconds is required")],
)  # fmt: skip
def test_generate_rejects_bad_numbers(cli, tmp_path, tiny_models, args, needle):
    code, _, err = cli("generate", "--model", tiny_models["ae"], *args, "-o", tmp_path / "out.npz")
    assert code == 2
    assert_one_line_error(err, needle)
    assert _files(tmp_path) == set()


def test_generate_rejects_a_short_prime(cli, tmp_path, tiny_models):
    save_poses(tmp_path / "p.npz", dancer(5, seed=0))
    code, _, err = cli("generate", "--model", tiny_models["dnn"], "--seconds", "1", "--prime", tmp_path / "p.npz",
                       "-o", tmp_path / "out.npz")  # fmt: skip
    assert code == 2
    assert_one_line_error(err, "prime has 5 frames", "needs 25")
    assert not (tmp_path / "out.npz").exists()


def test_train_rejects_bad_input(cli, tmp_path, tiny_data):
    pytest.importorskip("torch")
    code, _, err = cli("train", "--preset", "gpt", "--data", tmp_path, "--out", tmp_path / "run")
    assert code == 2
    assert_one_line_error(err, "invalid choice: 'gpt'", "paper")
    short = tmp_path / "short"
    short.mkdir()
    save_poses(short / "a.npz", tiny_data[0].slice(0, 20))
    code, _, err = cli("train", "--preset", "dnn", "--data", short, "--out", tmp_path / "run")
    assert code == 2
    assert_one_line_error(err, str(short), "20 frames", "needs at least 26")
    assert not (tmp_path / "run").exists()
    (tmp_path / "empty").mkdir()
    code, _, err = cli("train", "--preset", "dnn", "--data", tmp_path / "empty", "--out", tmp_path / "run2")
    assert code == 2
    assert_one_line_error(err, "empty")
    assert not (tmp_path / "run2").exists()
    code, _, err = cli(
        "train", "--preset", "dnn", "--data", short, "--out", tmp_path / "run3", "--epochs", "0"
    )
    assert code == 2
    assert_one_line_error(err, "--epochs must be >= 1")


def test_run_folder_without_checkpoints(cli, tmp_path):
    pytest.importorskip("torch")
    run = tmp_path / "run"
    run.mkdir()
    code, _, err = cli("export", run, "-o", tmp_path / "m.onnx")
    assert code == 2
    assert_one_line_error(err, "no checkpoint", str(run))
    assert not (tmp_path / "m.onnx").exists()
    code, _, err = cli("train", "--data", tmp_path, "--out", run, "--resume")
    assert code == 2
    assert_one_line_error(err, "no checkpoint")
    assert _files(run) == set()


def test_evaluate_rejects_bad_input(cli, tmp_path, tiny_models, tiny_npz):
    bad = _bad_models(tmp_path, tiny_models)["corrupt"]
    out = tmp_path / "r.json"
    code, _, err = cli("evaluate", "--model", bad, "--real", tiny_npz, "-o", out)
    assert code == 2
    assert_one_line_error(err, "not a valid ONNX model")
    code, _, err = cli(
        "evaluate", "--model", tiny_models["ae"], "--real", tiny_npz, "--samples", "0", "-o", out
    )
    assert code == 2
    assert_one_line_error(err, "--samples must be >= 1")
    code, _, err = cli(
        "evaluate", "--model", tiny_models["ae"], "--real", tiny_npz, "--window", "10", "-o", out
    )
    assert code == 2
    assert_one_line_error(err, "no sequence is as long as one window")
    assert not out.exists()


# -- output names, report formats, interrupts, ranks, small real data ---------------------------------


@pytest.mark.parametrize("name", ["x.chor.json", "x.mp4", "x.npz.tmp", "newdir/", "existing_dir"])
def test_generate_refuses_output_names_that_are_not_npz(cli, tmp_path, tiny_models, name):
    (tmp_path / "existing_dir").mkdir()
    before = _files(tmp_path)
    code, _, err = cli("generate", "--model", tiny_models["ae"], "--seconds", "1", "-o", tmp_path / name)
    assert code == 2
    assert_one_line_error(err, name.rstrip("/"))
    if name != "existing_dir":
        assert ".npz" in err
    assert _files(tmp_path) == before


def test_generate_with_music_checks_the_output_name_first(cli, tmp_path, tiny_models):
    # The song does not exist: the output name is refused before the song is even looked for.
    code, _, err = cli("generate", "--model", tiny_models["ae"], "--music", tmp_path / "no.mp3",
                       "-o", tmp_path / "d.chor.json")  # fmt: skip
    assert code == 2
    assert_one_line_error(err, "d.chor.json", "ending in .npz")


@pytest.mark.parametrize("name", ["x.pt", "x.onnx.bak", "dir2/", "existing_dir"])
def test_export_refuses_output_names_that_are_not_onnx(cli, tmp_path, tiny_models, name):
    (tmp_path / "existing_dir").mkdir()
    before = _files(tmp_path)
    run = tiny_models["ae"].parent / "run_ae"
    code, _, err = cli("export", run, "-o", tmp_path / name)
    assert code == 2
    assert_one_line_error(err, name.rstrip("/"))
    if name != "existing_dir":
        assert "ending in .onnx" in err
    assert _files(tmp_path) == before


def test_evaluate_report_format_follows_the_suffix(cli, tmp_path, tiny_models, tiny_npz):
    args = ("evaluate", "--model", tiny_models["ae"], "--real", tiny_npz, "--samples", "1", "--seconds", "1",
            "--window", "0.5")  # fmt: skip
    code, out, err = cli(*args, "-o", tmp_path / "report.md")
    assert code == 0, err
    assert (tmp_path / "report.md").read_text() == out and out.startswith("| | FID_k")
    code, _, err = cli(*args, "-o", tmp_path / "report.JSON")
    assert code == 0, err
    assert json.loads((tmp_path / "report.JSON").read_text())["format"] == "robodance.evaluation"
    for bad in ("report.txt", "report", "report.md.gz"):
        code, _, err = cli(*args, "-o", tmp_path / bad)
        assert code == 2
        assert_one_line_error(err, bad, ".json (the JSON report)", ".md (the Markdown table)")
        assert not (tmp_path / bad).exists()


def test_evaluate_warns_when_the_real_data_is_too_small_for_a_floor(cli, tmp_path, tiny_models):
    save_poses(tmp_path / "take.npz", dancer(300, seed=2))  # one 10 s sequence: 2 windows of 4 s
    code, out, err = cli("evaluate", "--model", tiny_models["ae"], "--real", tmp_path / "take.npz", "--samples",
                         "1", "--seconds", "4", "-o", tmp_path / "r.json")  # fmt: skip
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if "floor" in ln]
    assert len(warnings) == 1
    assert "take.npz: real data too small for a floor" in warnings[0]
    assert "1 and 1 windows" in warnings[0] and "needs 8 windows of 4 s in each half" in warnings[0]
    row = next(ln for ln in out.splitlines() if "real vs real (floor)" in ln)
    assert row == "| *real vs real (floor)* | – | – | – | – | – | – | – | – |"
    assert "Floor: – (real data too small" in out
    floor = json.loads((tmp_path / "r.json").read_text())["floor"]
    assert all(floor[k] is None for k in ("fid_k", "fid_g", "div_k", "div_g", "jerk", "bone_cv", "speed"))


def _interrupting_train(monkeypatch: pytest.MonkeyPatch, after: int) -> None:
    """Make the CLI's ``train`` raise KeyboardInterrupt (as Ctrl-C does) after epoch ``after``."""
    import robodance.generate.train as train_mod

    real = train_mod.train

    def stop(epoch: int, loss: float) -> None:
        if epoch == after:
            raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "train", lambda *a, **k: real(*a, **k, on_epoch=stop))


def test_ctrl_c_in_train_says_how_to_resume_and_plots_the_epochs_done(cli, tmp_path, tiny_npz, monkeypatch):
    pytest.importorskip("torch")
    run = tmp_path / "my run"
    _interrupting_train(monkeypatch, after=1)
    code, _, err = cli("train", "--preset", "ae", "--data", tiny_npz, "--out", run, "--epochs", "3",
                       "--threads", "1")  # fmt: skip
    assert code == 130
    lines = err.splitlines()
    assert lines[-1] == "robodance: interrupted"
    assert f"robodance: {run}: interrupted at epoch 1 of 3; the checkpoint holds 1 epoch" in err
    resume = [ln for ln in lines if ln.startswith("robodance: resume with: ")]
    assert len(resume) == 1
    argv = shlex.split(resume[0].removeprefix("robodance: resume with: "))
    assert argv == ["robodance", "train", "--data", str(tiny_npz), "--out", str(run), "--resume",
                    "--epochs", "3", "--threads", "1"]  # fmt: skip
    assert (run / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (run / "loss.csv").read_text().count("\n") == 2  # header + the epoch done
    assert not any(p.name.startswith(".") for p in run.iterdir())  # no temporary files left
    monkeypatch.undo()
    code, _, err = cli(*argv[1:], "-q")  # the printed command finishes the run
    assert code == 0, err
    assert (run / "loss.csv").read_text().count("\n") == 4


def test_ctrl_c_before_the_first_epoch_says_there_is_nothing_to_resume(cli, tmp_path, tiny_npz, monkeypatch):
    pytest.importorskip("torch")
    import robodance.generate.train as train_mod

    def interrupted(*a: object, **k: object) -> Path:
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "train", interrupted)
    code, _, err = cli("train", "--preset", "ae", "--data", tiny_npz, "--out", tmp_path / "run")
    assert code == 130
    assert err.splitlines() == [
        "robodance: no epoch finished: nothing to resume; run the same command again",
        "robodance: interrupted",
    ]


@pytest.mark.parametrize("rank", ["0", "1"])
def test_only_rank_0_prints_progress_under_torchrun(cli, tmp_path, tiny_npz, monkeypatch, rank):
    pytest.importorskip("torch")
    import robodance.generate.train as train_mod

    def fake(*a: object, **k: object) -> Path:
        logging.getLogger("robodance.generate.data").info("loaded 3 sequences")
        logging.getLogger("robodance.generate.train").warning("a warning")
        return tmp_path / "run" / "checkpoint.pt"

    monkeypatch.setattr(train_mod, "train", fake)
    monkeypatch.setenv("RANK", rank)
    monkeypatch.setenv("WORLD_SIZE", "2")
    code, _, err = cli("train", "--preset", "ae", "--data", tiny_npz, "--out", tmp_path / "run")
    assert code == 0, err
    if rank == "0":
        assert err.splitlines() == ["robodance: loaded 3 sequences", "robodance: a warning",
                                    f"robodance: checkpoint: {tmp_path / 'run' / 'checkpoint.pt'}; "
                                    f"loss curve: {tmp_path / 'run' / 'loss.png'}"]  # fmt: skip
    else:
        assert err.splitlines() == ["robodance: a warning"]


def test_resume_with_other_epochs_warns_and_help_explains_the_schedule(cli, tmp_path, tiny_npz, capsys):
    pytest.importorskip("torch")
    run = tmp_path / "run"
    code, _, err = cli("train", "--preset", "ae", "--data", tiny_npz, "--out", run, "--epochs", "2",
                       "--threads", "1", "-q")  # fmt: skip
    assert code == 0, err
    code, _, err = cli("train", "--data", tiny_npz, "--out", run, "--resume", "--epochs", "3", "-q")
    assert code == 0, err
    assert err.splitlines() == [
        f"robodance: {run}: changing the run from 2 to 3 epochs (constant learning rate 0.001)"
    ]
    with pytest.raises(SystemExit):
        cli("train", "--help")
    help_text = " ".join(capsys.readouterr().out.split())
    assert (
        "--resume --epochs N with N above it trains the extra epochs at the schedule's final rate"
        in help_text
    )
