"""Every example score composes for robodancer, passes check, and plays in simulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robodance.compose import load_score
from robodance.compose.labels import labels_of
from robodance.robot.choreo import load_choreography
from tests.conftest import REPO

EXAMPLES = REPO / "examples"
SCORES = sorted(EXAMPLES.glob("*.score.toml"))


def test_there_are_the_three_kinds_of_example() -> None:
    kinds = {p.name: {s.kind for s in load_score(p).sections} for p in SCORES}
    assert len(SCORES) >= 3
    practice = load_score(EXAMPLES / "adavu_practice.score.toml")
    assert practice.thala.name == "adi"
    assert {s.part.laya for s in practice.sections if s.kind == "adavu"} == {1, 2, 3}  # type: ignore[union-attr]
    assert {"adavu", "generate", "clip"} <= kinds["piece.score.toml"]
    piece = load_score(EXAMPLES / "piece.score.toml")
    assert any(s.kind == "generate" and s.part.end == "natyarambhe" for s in piece.sections)  # type: ignore[union-attr]
    assert load_score(EXAMPLES / "song.score.toml").song is not None


@pytest.mark.parametrize("score", SCORES, ids=lambda p: p.name)
def test_example_composes_checks_and_plays(score: Path, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "x.chor.json"
    code, text, err = cli("compose", score, "--robot", "robodancer", "-o", out, "--plot", tmp_path / "t.png")
    assert code == 0, err
    assert (tmp_path / "t.png").stat().st_size > 10_000
    code, text, err = cli("check", out)
    assert code == 0 and "no violations" in text, text
    chor = load_choreography(out)
    labels, names = labels_of(chor)
    parsed = load_score(score)
    assert names["section"][1:] == [s.name for s in parsed.sections]
    assert set(np.unique(labels["section"])) >= {s.index for s in parsed.sections}
    args = ["play", out, "--sim", "--record", tmp_path / "v.mp4", "--size", "160x120", "--no-viewer"]
    if parsed.song is not None:
        args += ["--music", parsed.resolve(parsed.song)]
    code, text, err = cli(*args)
    assert code == 0, err
    assert (tmp_path / "v.mp4").stat().st_size > 1000
