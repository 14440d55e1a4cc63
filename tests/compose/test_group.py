"""Group dances generated together (`robodance group`, robodance.compose.group): the parts are
coupled, deterministic, continuous, take turns in a dialogue, and make an ensemble that `check`
passes and `play --sim` plays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.compose.group import GroupOptions, coupling, generate_group
from robodance.errors import UsageError
from robodance.generate.runtime import Generator
from tests.conftest import assert_one_line_error

SHORT = {"seconds": 6.0, "phrase_beats": 4, "bpm": 90.0, "candidates": 4}


@pytest.fixture(scope="module")
def gen() -> Generator:
    return Generator.load()


phrase = arrays(np.float32, (12, 18, 3), elements=st.floats(0.0, 1.0, width=32))


@settings(max_examples=30, deadline=None)
@given(phrase, phrase, st.sampled_from(["together", "dialogue"]))
def test_coupling_is_a_symmetric_score_in_minus_one_to_one(a: np.ndarray, b: np.ndarray, rel: str) -> None:
    a[..., 2] = b[..., 2] = 1.0
    c = coupling(rel, a, b)
    assert -1.0 - 1e-9 <= c <= 1.0 + 1e-9
    assert c == pytest.approx(coupling(rel, b, a), abs=1e-9)
    moving = np.abs(np.diff(a[..., :2], axis=0)).max() > 1e-3
    if moving:
        assert coupling(rel, a, a) == pytest.approx(1.0, abs=1e-6)


def test_still_phrase_couples_with_nothing() -> None:
    rng = np.random.default_rng(0)
    a = rng.random((12, 18, 3)).astype(np.float32)
    a[..., 2] = 1
    still = np.repeat(a[:1], 12, axis=0)
    for rel in ("together", "dialogue"):
        assert coupling(rel, a, still) == 0.0


@pytest.mark.parametrize("relation", ["together", "dialogue"])
def test_same_options_same_dance_and_the_parts_fit_together(gen: Generator, relation: str) -> None:
    opt = GroupOptions(dancers=3, relation=relation, seed=4, **SHORT)  # type: ignore[arg-type]
    a, b = generate_group(gen, opt), generate_group(gen, opt)
    for pa, pb in zip(a.parts, b.parts, strict=True):
        np.testing.assert_array_equal(pa.keypoints, pb.keypoints)
    assert len({p.num_frames for p in a.parts}) == 1
    phrase_frames = round(4 * 60 / 90 * gen.fps)
    assert a.parts[0].num_frames % phrase_frames == 0 and a.parts[0].num_frames >= 6 * gen.fps
    for p in a.parts:  # continuous: no jump where one phrase follows another
        xy = p.keypoints[..., :2]
        ok = p.keypoints[..., 2] > 0
        step = np.where(ok[1:] & ok[:-1], np.linalg.norm(np.diff(xy, axis=0), axis=-1), 0).max(axis=1)
        joins = step[phrase_frames - 1 :: phrase_frames]
        assert joins.max() <= 4 * np.percentile(step, 99) + 1e-6, (joins, np.percentile(step, 99))


def test_dialogue_takes_turns_and_the_others_hold(gen: Generator) -> None:
    opt = GroupOptions(dancers=2, relation="dialogue", seed=1, **SHORT)  # type: ignore[arg-type]
    dance = generate_group(gen, opt)
    leads = np.stack([p.labels["leads"] for p in dance.parts])  # (dancers, T)
    assert np.all(leads.sum(axis=0) == 1)  # one dancer at a time
    phrases = dance.parts[0].labels["phrase"]
    for i, p in enumerate(dance.parts):
        for k in np.unique(phrases):
            frames = p.keypoints[phrases == k]
            moved = float(np.abs(frames[..., :2] - frames[:1, :, :2]).max())
            if leads[i, phrases == k][0]:
                assert moved > 0.05  # it dances its phrase
            else:
                assert moved == 0.0  # it holds where it is


def test_generating_together_couples_the_parts_more_than_independent_parts(gen: Generator) -> None:
    for relation in ("together", "dialogue"):
        opt = GroupOptions(dancers=3, relation=relation, seed=2, seconds=12.0, phrase_beats=4, candidates=6)
        dance = generate_group(gen, opt)
        assert len(dance.coupled) == len(dance.independent) > 0
        if relation == "together":  # the independent part is one of the candidates: the kept one is no worse
            assert all(c >= i for c, i in zip(dance.coupled, dance.independent, strict=True))
        assert np.mean(dance.coupled) > np.mean(dance.independent) + 0.1, relation
    one = generate_group(gen, GroupOptions(dancers=2, candidates=1, seed=2, seconds=6.0, phrase_beats=4))
    assert one.coupled == one.independent  # one roll-out: nothing to choose, no coupling


@pytest.mark.parametrize(
    ("change", "needle"),
    [({"relation": "waltz"}, "unknown relation 'waltz'"), ({"dancers": 1}, "2 to 12 dancers"),
     ({"candidates": 0}, "candidates"), ({"phrase_beats": 0}, "phrase_beats")],
)  # fmt: skip
def test_bad_options_name_the_option(gen: Generator, change: dict[str, object], needle: str) -> None:
    opt = GroupOptions(**{**SHORT, **change})  # type: ignore[arg-type]
    with pytest.raises(UsageError, match=needle):
        generate_group(gen, opt)


def test_group_command_writes_an_ensemble_that_checks_and_plays(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "duo"
    code, text, err = cli("group", "--robots", "robodancer,marionette", "-o", out, "--seconds", "5",
                          "--phrase-beats", "4", "--candidates", "3", "--relation", "dialogue")  # fmt: skip
    assert code == 0, err
    assert "coupling" in text and "independently generated parts" in text
    ens = out / "group.ensemble.toml"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["group.ensemble.toml", "1-robodancer.chor.json", "1-robodancer.npz", "2-marionette.chor.json",
         "2-marionette.npz"]
    )  # fmt: skip
    code, text, err = cli("check", ens)
    assert code == 0, text + err
    assert "between robots: no collision" in text
    code, text, err = cli("play", ens, "--sim")
    assert code == 0, err
    assert "completed" in text


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--robots", "robodancer"], "2 to 12 dancers"), (["--robots", "robodancer,nosuchbot"], "nosuchbot"),
     (["--robots", "robodancer,robodancer", "--relation", "tango"], "unknown relation"),
     (["--robots", "robodancer,robodancer", "--spacing", "0"], "--spacing")],
)  # fmt: skip
def test_group_command_mistakes_are_one_line_and_write_nothing(tmp_path: Path, cli, args: list[str],  # type: ignore[no-untyped-def]
                                                              needle: str) -> None:  # fmt: skip
    code, _, err = cli("group", *args, "-o", tmp_path / "out", "--seconds", "3")
    assert code == 2
    assert_one_line_error(err, needle)
    assert not (tmp_path / "out").exists()


def test_robots_too_close_are_refused_and_nothing_is_written(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    code, _, err = cli("group", "--robots", "robodancer,robodancer", "-o", tmp_path / "out", "--seconds", "3",
                       "--phrase-beats", "4", "--candidates", "1", "--spacing", "0.05")  # fmt: skip
    assert code != 0
    assert "collide" in err and "--spacing" in err
    assert not (tmp_path / "out").exists() and not [
        p for p in tmp_path.iterdir() if p.name.startswith(".out")
    ]
