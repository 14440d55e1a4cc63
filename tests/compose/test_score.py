"""The score format: what parses, and every mistake as one line naming file, section and problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.compose import AdavuPart, GeneratePart, HoldPart, load_score, parse_position
from robodance.errors import FormatError, UsageError
from robodance.music.thala import get_thala
from robodance.pose.corpus.adavus import FAMILIES
from robodance.pose.sequence import PoseSequence, save_poses
from tests.compose.conftest import write_score
from tests.conftest import assert_one_line_error

GOOD = """
[[section]]
name = "warm up"
adavu = "tatta"
variant = 1
laya = 2
cycles = 2
side = "right"
mirror = true
amplitude = 0.8

[[section]]
generate = { seed = 3, temperature = 0.7, end = "natyarambhe", candidates = 4, hold = ["nose"] }
seconds = 3.0

[[section]]
pose = "natyarambhe"
beats = 2
at = "4:1"

[[section]]
hold = true
beats = 1
"""


def test_a_good_score_parses_to_typed_sections(tmp_path: Path) -> None:
    score = load_score(write_score(tmp_path / "p.score.toml", GOOD))
    assert score.thala.beats == 8 and score.tempo == 90
    a, g, p, h = score.sections
    assert isinstance(a.part, AdavuPart) and a.name == "warm up"
    assert (a.part.adavu, a.part.variant, a.part.laya, a.part.strokes_per_beat) == ("tatta", 1, 2, 2)
    assert (a.part.side, a.part.mirror, a.part.amplitude, a.beats) == ("right", True, 0.8, 16)
    assert isinstance(g.part, GeneratePart) and g.seconds == 3.0 and g.beats is None
    assert (g.part.seed, g.part.end, g.part.candidates, g.part.hold) == (3, "natyarambhe", 4, ("nose",))
    assert isinstance(p.part, HoldPart) and p.part.pose == "natyarambhe" and str(p.at) == "4:1"
    assert p.at is not None and p.at.beats(score.thala) == 24
    assert isinstance(h.part, HoldPart) and h.part.pose is None and h.name == "hold 4"


def test_positions_count_bars_and_beats_from_one() -> None:
    adi = get_thala("adi")
    assert parse_position("1:1", adi).beats(adi) == 0
    assert parse_position("3:8", adi).beats(adi) == 23
    with pytest.raises(UsageError, match="adi thala has no beat 9"):
        parse_position("2:9", adi)
    with pytest.raises(UsageError, match="BAR:BEAT"):
        parse_position("0:1", adi)


def _clip(tmp_path: Path, seconds: float = 2.0) -> Path:
    n = round(seconds * 30)
    kp = np.zeros((n, 18, 3), np.float32)
    kp[..., 2] = 1.0
    kp[:, 2, 0], kp[:, 5, 0] = -0.4, 0.4
    kp[:, 8, 1] = kp[:, 11, 1] = -1.0
    kp[:, 4, 0] = np.linspace(-0.9, -0.5, n)
    path = tmp_path / "clip.npz"
    save_poses(path, PoseSequence(keypoints=kp, fps=30.0, frame="normalized"))
    return path


# (score body, the section it names, words of the problem). Each is one of the bad scores
# or another mistake a choreographer makes.
BAD = {
    "unknown adavu": ('[[section]]\nadavu = "tango"\ncycles = 1\n', "section 1", "unknown adavu 'tango'"),
    "no length": ('[[section]]\nadavu = "tatta"\ncycles = 1\n[[section]]\nname = "sway"\nadavu = "natta"\n',
                  'section 2 ("sway")', "has no length"),
    "missing clip": ('[[section]]\nclip = { file = "nowhere.npz" }\n', "section 1", "does not exist"),
    "range outside clip": ('[[section]]\nclip = { file = "clip.npz", from = 1.0, to = 5.0 }\n',
                           "section 1", "outside clip.npz"),
    "no such beat": ('[[section]]\nadavu = "tatta"\ncycles = 1\nat = "2:9"\n', "section 1", "no beat 9"),
    "unknown key": ('[[section]]\nadavu = "tatta"\ncycles = 1\nspeeed = 2\n', "section 1", "unknown key 'speeed'"),
    "bad variant": ('[[section]]\nadavu = "tatta"\nvariant = 7\ncycles = 1\n', "section 1", "variants 0-2"),
    "two kinds": ('[[section]]\nadavu = "tatta"\nhold = true\nbeats = 1\n', "section 1", "exactly one of"),
    "bad laya": ('[[section]]\nadavu = "tatta"\nlaya = 5\nbeats = 4\n', "section 1", "laya must be 1, 2 or 3"),
    "first hold": ('[[section]]\nhold = true\nbeats = 4\n', "section 1", "previous section"),
    "bad end": ('[[section]]\ngenerate = { end = "split" }\nbeats = 4\n', "section 1", "unknown pose 'split'"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scores_exit_2_with_one_line_and_no_output(case: str, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    body, section, problem = BAD[case]
    _clip(tmp_path)
    path = write_score(tmp_path / "bad.score.toml", body)
    out = tmp_path / "out.npz"
    code, _, err = cli("compose", path, "-o", out)
    assert code == 2
    assert_one_line_error(err, str(path), section, problem)
    assert not out.exists()
    assert not list(tmp_path.glob(".out.npz*")), "a partial output was left behind"


@pytest.mark.parametrize(
    ("header", "problem"),
    [
        ('format = "robodance.score"\nversion = "2.0"\ntempo = 80\n', "score version 2.0 is not supported"),
        ('format = "robodance.score"\nversion = "1.0"\n', "needs a tempo"),
        (
            'format = "robodance.score"\nversion = "1.0"\ntempo = 80\nthala = "waltz"\n',
            "unknown thala 'waltz'",
        ),
        ('format = "robodance.score"\nversion = "1.0"\ntempo = 80\ncolour = "red"\n', "unknown key 'colour'"),
        ('format = "something.else"\nversion = "1.0"\ntempo = 80\n', "not a robodance score"),
    ],
)
def test_bad_score_headers(header: str, problem: str, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    path = write_score(tmp_path / "bad.score.toml", '[[section]]\nadavu = "tatta"\ncycles = 1\n', header)
    code, _, err = cli("compose", path, "-o", tmp_path / "out.npz")
    assert code == 2
    assert_one_line_error(err, str(path), problem)
    assert not (tmp_path / "out.npz").exists()


def test_not_toml_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "x.score.toml"
    path.write_text("[[section]\nadavu = ", encoding="utf-8")
    with pytest.raises(FormatError, match="not valid TOML"):
        load_score(path)


_adavu = st.sampled_from([f.name for f in FAMILIES]).flatmap(
    lambda name: st.fixed_dictionaries(
        {"adavu": st.just(name)},
        optional={
            "variant": st.integers(0, {f.name: f.variations for f in FAMILIES}[name] - 1),
            "laya": st.sampled_from([1, 2, 3]),
            "side": st.sampled_from(["both", "left", "right"]),
            "mirror": st.booleans(),
            "amplitude": st.floats(0.0, 2.0),
        },
    )
)
_generate = st.fixed_dictionaries(
    {},
    optional={
        "seed": st.integers(0, 1000),
        "temperature": st.floats(0.1, 3.0),
        "end": st.sampled_from(["natyarambhe", "samapada", "overhead"]),
        "candidates": st.integers(1, 16),
        "hold": st.lists(st.sampled_from(["nose", "neck", "r_wrist"]), max_size=2, unique=True),
    },
).map(lambda g: {"generate": g})
_clip_part = st.fixed_dictionaries(
    {"file": st.just("take.npz")}, optional={"from": st.floats(0.0, 1.0), "speed": st.floats(0.2, 3.0)}
).map(lambda c: {"clip": c})
_pose = st.sampled_from(["natyarambhe", "chest", "samapada"]).map(lambda p: {"pose": p})
_section = st.tuples(
    st.one_of(_adavu, _generate, _clip_part, _pose, st.just({"rest": True})),
    st.one_of(st.builds(lambda b: {"beats": b}, st.integers(1, 64)), st.builds(lambda c: {"cycles": c}, st.integers(1, 4)),
              st.builds(lambda s: {"seconds": s}, st.floats(0.5, 30.0))),
    st.fixed_dictionaries({}, optional={"name": st.text("abc xyz", min_size=1, max_size=8).filter(str.strip),
                                        "blend": st.floats(0.0, 4.0)}),
).map(lambda t: {**t[0], **t[1], **t[2]})  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(
    sections=st.lists(_section, min_size=1, max_size=5),
    tempo=st.floats(40, 200),
    thala=st.sampled_from(["adi", "rupaka", "khanda_chapu"]),
)
def test_a_score_written_back_reads_the_same(
    sections: list[dict[str, object]], tempo: float, thala: str
) -> None:
    import tomllib

    from robodance.compose import dump_score, parse_score, score_to_doc

    first = {"adavu": "tatta", "cycles": 1}  # a hold or generate.hold needs a section before it
    doc = {
        "format": "robodance.score",
        "version": "1.0",
        "tempo": tempo,
        "thala": thala,
        "section": [first, *sections],
    }
    score = parse_score(doc, path="x.score.toml")
    assert parse_score(score_to_doc(score), path="x.score.toml") == score
    assert parse_score(tomllib.loads(dump_score(score)), path="x.score.toml") == score
