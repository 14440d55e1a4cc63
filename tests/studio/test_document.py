"""Score edits of the studio: done on the score's document and read back by the compose library."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.compose import compose, load_score, parse_score, score_to_doc
from robodance.compose.compose import layout
from robodance.errors import FormatError, UsageError
from robodance.studio.document import ScoreDocument, apply_edit, rebase_score, timeline_of
from robodance.studio.files import Folder, PathRefused
from tests.studio.conftest import EXAMPLES

PRACTICE = EXAMPLES / "adavu_practice.score.toml"


def _names(score) -> list[str]:  # type: ignore[no-untyped-def]
    return [s.name for s in score.sections]


def test_layout_places_sections_exactly_where_compose_does() -> None:
    score = load_score(PRACTICE)
    lay = layout(score)
    comp = compose(score)
    assert [dataclasses.replace(s, info={}) for s in comp.spans] == list(lay.spans)
    assert lay.frames == comp.poses.num_frames


def test_move_duplicate_delete() -> None:
    score = load_score(PRACTICE)
    names = _names(score)
    moved, what = apply_edit(score, "move", {"from": 0, "to": 2})
    assert _names(moved) == [names[1], names[2], names[0], *names[3:]] and "moved" in what
    dup, _ = apply_edit(score, "duplicate", {"index": 1})
    assert _names(dup) == [*names[:2], f"{names[1]} (copy)", *names[2:]]
    assert dup.sections[2].part == score.sections[1].part and dup.sections[2].index == 3
    gone, _ = apply_edit(score, "delete", {"index": 0})
    assert _names(gone) == names[1:]


def test_set_laya_side_cycles_and_trim() -> None:
    score = load_score(PRACTICE)
    s, _ = apply_edit(score, "set", {"index": 1, "laya": 3, "side": "left"})
    assert s.sections[1].part.laya == 3 and s.sections[1].part.side == "left"  # type: ignore[union-attr]
    s, _ = apply_edit(score, "set", {"index": 1, "cycles": 2})
    assert s.sections[1].beats == 2 * score.thala.beats
    s, _ = apply_edit(s, "set", {"index": 1, "beats": 5})
    assert s.sections[1].beats == 5
    with pytest.raises(UsageError, match="laya is for adavu sections"):
        apply_edit(score, "set", {"index": 0, "laya": 2})
    with pytest.raises(FormatError, match="side must be one of"):
        apply_edit(score, "set", {"index": 1, "side": "up"})
    with pytest.raises(UsageError, match="cannot be changed here"):
        apply_edit(score, "set", {"index": 1, "adavu": "natta"})


def test_mirror_twice_is_the_score_again() -> None:
    score = load_score(EXAMPLES / "piece.score.toml")
    for i in (1, 3):  # an adavu and a clip
        once, _ = apply_edit(score, "mirror", {"index": i})
        assert once.sections[i].part != score.sections[i].part
        twice, _ = apply_edit(once, "mirror", {"index": i})
        assert twice == score
    with pytest.raises(UsageError, match="only adavu and clip"):
        apply_edit(score, "mirror", {"index": 2})


def test_improvise_and_try_another() -> None:
    score = load_score(PRACTICE)
    s, _ = apply_edit(score, "improvise", {"at": 2, "beats": 4})
    g = s.sections[2]
    assert g.kind == "generate" and g.beats == 4 and g.part.seed == 1  # type: ignore[union-attr]
    s2, _ = apply_edit(s, "reseed", {"index": 2})
    assert s2.sections[2].part.seed == 2 and s2.sections[2].name == "improvisation (seed 2)"  # type: ignore[union-attr]
    s3, _ = apply_edit(s2, "improvise", {"at": 0, "seed": 41})
    assert s3.sections[0].part.seed == 41 and s3.sections[0].beats == score.thala.beats  # type: ignore[union-attr]
    with pytest.raises(UsageError, match="only an improvisation"):
        apply_edit(score, "reseed", {"index": 1})


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["move", "duplicate", "delete", "mirror", "set"]),
                          st.integers(0, 9), st.integers(0, 9)), max_size=8))  # fmt: skip
def test_any_sequence_of_edits_undoes_to_the_original(ops: list[tuple[str, int, int]]) -> None:
    """Property: whatever edits are done (or refused), undoing them all gives the opened score back,
    and every score along the way is one the library reads back unchanged."""
    doc = ScoreDocument(PRACTICE, load_score(PRACTICE))
    original = doc.score
    done = 0
    for op, a, b in ops:
        args = {"move": {"from": a, "to": b}, "set": {"index": a, "beats": b + 1}}.get(op, {"index": a})
        before = doc.score
        try:
            doc.edit(op, args)
            done += 1
        except (UsageError, FormatError):
            assert doc.score == before
        assert parse_score(score_to_doc(doc.score), path=doc.score.path) == doc.score
    for _ in range(done):
        doc.undo()
    assert doc.score == original
    with pytest.raises(UsageError, match="nothing to undo"):
        doc.undo()


def test_timeline_lists_every_section_with_its_beats() -> None:
    score = load_score(PRACTICE)
    t = timeline_of(score, layout(score))
    assert [s["name"] for s in t["sections"]] == _names(score)
    assert sum(s["beats"] for s in t["sections"]) == t["beats"] == len(t["beat_times"]) - 1
    assert t["beats_per_cycle"] == 8 and sum(t["angas"]) == 8


def test_rebase_keeps_naming_the_same_files(tmp_path: Path) -> None:
    score = load_score(EXAMPLES / "piece.score.toml")
    moved = rebase_score(score, tmp_path)
    clip = next(s for s in moved.sections if s.kind == "clip").part
    assert (tmp_path / clip.file).resolve() == (EXAMPLES / "clips" / "visharu_take.npz").resolve()  # type: ignore[union-attr]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.sampled_from(["a", "b", ".", "/", "\\", ":", "~", " ", "..", "%2e", "clips"]), max_size=12
    ).map("".join)
)
def test_folder_never_resolves_outside_itself(rel: str) -> None:
    """Property: any path string either is refused or lands inside the folder."""
    root = EXAMPLES
    folder = Folder.at(root)
    try:
        p = folder.resolve(rel, must_exist=False)
    except PathRefused:
        return
    assert p == root.resolve() or root.resolve() in p.parents
