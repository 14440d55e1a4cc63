"""The score: a versioned TOML description of a composed dance (``*.score.toml``).

A score is plain data: :func:`parse_score` turns a TOML document (a dict) into a frozen
:class:`Score`, checking every key (unknown keys are errors) and every value; :func:`load_score`
reads a file. Every mistake is one :class:`~robodance.errors.FormatError` line naming the file,
the section and the problem, e.g.::

    piece.score.toml: section 3 ("improv"): generate needs a length: beats, cycles or seconds

The schema is documented in ``docs/formats.md`` (section "Scores"); the worked example is in
``docs/compose.md``. Nothing here renders anything: :mod:`robodance.compose.compose` does.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

from robodance.errors import FormatError, UsageError
from robodance.io import PathLike, check_input_file, check_version
from robodance.music.thala import Thala, get_thala
from robodance.pose.corpus.adavus import ARM_POSES, FAMILIES, FAMILY_NAMES, REST

__all__ = [
    "FORMAT",
    "KINDS",
    "LAYA_STROKES",
    "POSE_NAMES",
    "VERSION",
    "AdavuPart",
    "ClipPart",
    "GeneratePart",
    "HoldPart",
    "Position",
    "Score",
    "Section",
    "dump_score",
    "load_score",
    "parse_position",
    "parse_score",
    "score_to_doc",
]

FORMAT: Final[str] = "robodance.score"
#: Major.minor; readers accept any minor of their major and refuse other majors.
VERSION: Final[str] = "1.0"

#: Section kinds, by the key that selects them.
KINDS: Final[tuple[str, ...]] = ("adavu", "generate", "clip", "pose", "hold", "rest")
#: Laya (speed) 1, 2, 3 -> strokes per beat (first, second and third speed).
LAYA_STROKES: Final[dict[int, int]] = {1: 1, 2: 2, 3: 4}
_LAYA_NAMES: Final[dict[str, int]] = {
    "vilambita": 1,
    "madhya": 2,
    "drut": 3,
    "first": 1,
    "second": 2,
    "third": 3,
}
#: Named positions a section can hold or a generated section can land in.
POSE_NAMES: Final[tuple[str, ...]] = (*ARM_POSES, "aramandi", REST)
_SIDES: Final[tuple[str, ...]] = ("both", "right", "left")
_VARIANTS: Final[dict[str, int]] = {f.name: f.variations for f in FAMILIES}

_TOP_KEYS: Final[tuple[str, ...]] = (
    "format", "version", "title", "tempo", "song", "thala", "fps", "dancer", "seed", "blend", "section",
)  # fmt: skip
_COMMON_KEYS: Final[tuple[str, ...]] = ("name", "at", "blend", "beats", "cycles", "seconds")
_KIND_KEYS: Final[dict[str, tuple[str, ...]]] = {
    "adavu": ("adavu", "variant", "laya", "side", "mirror", "amplitude"),
    "generate": ("generate",),
    "clip": ("clip",),
    "pose": ("pose",),
    "hold": ("hold",),
    "rest": ("rest",),
}
_GENERATE_KEYS: Final[tuple[str, ...]] = ("model", "seed", "temperature", "end", "candidates", "hold")
_CLIP_KEYS: Final[tuple[str, ...]] = ("file", "from", "to", "speed", "mirror")


@dataclass(frozen=True)
class Position:
    """A place on the thala grid, as musicians count it: bar (cycle) and beat, both from 1."""

    bar: int
    beat: int

    def beats(self, thala: Thala) -> int:
        """Beats since the first sam (bar 1, beat 1 is 0)."""
        return (self.bar - 1) * thala.beats + (self.beat - 1)

    def __str__(self) -> str:
        return f"{self.bar}:{self.beat}"


def parse_position(text: str, thala: Thala) -> Position:
    """``"BAR:BEAT"`` (both from 1) on ``thala``; raises :class:`UsageError` saying what is wrong."""
    bar_s, sep, beat_s = str(text).strip().partition(":")
    try:
        bar, beat = int(bar_s), int(beat_s)
    except ValueError:
        raise UsageError(f"{text!r} is not BAR:BEAT (e.g. 2:5, both counted from 1)") from None
    if not sep or bar < 1 or beat < 1:
        raise UsageError(f"{text!r} is not BAR:BEAT (e.g. 2:5, both counted from 1)")
    if beat > thala.beats:
        raise UsageError(f"{thala.name} thala has no beat {beat} (its beats are 1-{thala.beats})")
    return Position(bar, beat)


@dataclass(frozen=True)
class AdavuPart:
    """A named adavu of the corpus vocabulary.

    Attributes:
        adavu: Family name (:data:`~robodance.pose.corpus.adavus.FAMILY_NAMES`).
        variant: Variation of the family, from 0.
        laya: Speed 1, 2 or 3 (1, 2 or 4 strokes per beat).
        side: ``both`` (right then left, as taught), ``right`` or ``left`` (that side only).
        mirror: Mirror the whole section left-right.
        amplitude: Scale of the movement about the adavu's base posture (1: as taught).
    """

    adavu: str
    variant: int = 0
    laya: int = 1
    side: Literal["both", "right", "left"] = "both"
    mirror: bool = False
    amplitude: float = 1.0

    @property
    def strokes_per_beat(self) -> int:
        return LAYA_STROKES[self.laya]


@dataclass(frozen=True)
class GeneratePart:
    """Improvisation by a generator model (torch-free runtime).

    Attributes:
        model: ``.onnx`` file (relative to the score), None: the shipped model.
        seed: Seed of every draw.
        temperature: Mixture temperature, > 0.
        end: Land in a named pose (:data:`POSE_NAMES`), ``"next"`` (the next section's first
            frame), or None (free).
        candidates: Roll-outs to sample when landing; the best landing is kept.
        hold: Keypoint names held fixed at the previous section's last frame (e.g. ``["nose"]``).
    """

    model: Path | None = None
    seed: int = 0
    temperature: float = 1.0
    end: str | None = None
    candidates: int = 8
    hold: tuple[str, ...] = ()


@dataclass(frozen=True)
class ClipPart:
    """A stretch of a pose file or a choreography.

    Attributes:
        file: The file (relative paths are relative to the score).
        start, stop: Seconds into the file (None: its start / end).
        speed: Playback speed, > 0 (2: twice as fast, half as long).
        mirror: Mirror left-right.
    """

    file: Path
    start: float | None = None
    stop: float | None = None
    speed: float = 1.0
    mirror: bool = False


@dataclass(frozen=True)
class HoldPart:
    """Stillness: a named pose, or (``pose`` None) the previous section's last frame."""

    pose: str | None = None


Part = AdavuPart | GeneratePart | ClipPart | HoldPart


@dataclass(frozen=True)
class Section:
    """One section of a score.

    Attributes:
        index: Position in the score, from 1 (what error messages say).
        name: Its name (default: the kind and index, e.g. ``"natta 2"``).
        kind: One of :data:`KINDS`.
        part: The kind's settings.
        beats: Length in beats (``cycles`` are converted); None: from the clip, or from
            ``seconds``.
        seconds: Length in seconds (snapped to whole beats when composed); None if ``beats``.
        at: Where it starts (None: right after the previous section).
        blend: Beats over which the transition into it is blended (None: the score's).
    """

    index: int
    name: str
    kind: str
    part: Part
    beats: int | None = None
    seconds: float | None = None
    at: Position | None = None
    blend: float | None = None

    @property
    def label(self) -> str:
        """``section 3 ("improv")``: how error messages name it."""
        return f'section {self.index} ("{self.name}")'

    @property
    def adavu(self) -> str | None:
        """The adavu it dances (the family name), or None."""
        return self.part.adavu if isinstance(self.part, AdavuPart) else None


@dataclass(frozen=True)
class Score:
    """A parsed score.

    Attributes:
        path: The file it came from (None: built in memory); relative paths resolve against
            its folder.
        title: Free title.
        tempo: Beats per minute (required without a song; with a song, a hint for the tracker).
        song: An audio file the sections are set to (its beats replace the steady tempo).
        thala: The thala (beats per cycle and angas).
        fps: Output frame rate.
        dancer: Seed of the dancer's body proportions and style (the corpus' dancer 0 of it).
        seed: Seed of everything else random.
        blend: Default transition length, beats.
        sections: The sections, in order.
        version: The file's format version.
    """

    title: str
    thala: Thala
    sections: tuple[Section, ...]
    tempo: float | None = None
    song: Path | None = None
    fps: float = 30.0
    dancer: int = 0
    seed: int = 0
    blend: float = 1.0
    path: Path | None = None
    version: str = VERSION

    @property
    def where(self) -> str:
        return str(self.path) if self.path is not None else "score"

    def resolve(self, p: Path) -> Path:
        """A path from the score, relative to the score's folder."""
        if p.is_absolute() or self.path is None:
            return p
        return self.path.parent / p


# -- parsing ----------------------------------------------------------------------------------


class _Ctx:
    """Where a value came from, for error messages."""

    def __init__(self, where: str, section: str | None = None) -> None:
        self.where = where
        self.section = section

    def error(self, problem: str) -> FormatError:
        head = f"{self.where}: {self.section}: " if self.section else f"{self.where}: "
        return FormatError(head + problem)


def _keys(table: Mapping[str, Any], allowed: tuple[str, ...], ctx: _Ctx, what: str) -> None:
    for k in table:
        if k not in allowed:
            raise ctx.error(f"unknown key {k!r} in {what}; valid: {', '.join(allowed)}")


def _number(v: Any, name: str, ctx: _Ctx, lo: float, hi: float, *, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ctx.error(f"{name} must be a number, got {v!r}")
    if v < lo or v > hi or (lo_open and v == lo):
        rng = f"({lo:g}, {hi:g}]" if lo_open else f"[{lo:g}, {hi:g}]"
        raise ctx.error(f"{name} must lie in {rng}, got {v!r}")
    return float(v)


def _int(v: Any, name: str, ctx: _Ctx, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.error(f"{name} must be a whole number, got {v!r}")
    if not lo <= v <= hi:
        raise ctx.error(f"{name} must be from {lo} to {hi}, got {v}")
    return int(v)


def _str(v: Any, name: str, ctx: _Ctx) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(f"{name} must be a non-empty string, got {v!r}")
    return v.strip()


def _bool(v: Any, name: str, ctx: _Ctx) -> bool:
    if not isinstance(v, bool):
        raise ctx.error(f"{name} must be true or false, got {v!r}")
    return v


def _pose_name(v: Any, name: str, ctx: _Ctx, *, allow_next: bool = False) -> str:
    s = _str(v, name, ctx).lower().replace("-", "_")
    valid = (*POSE_NAMES, "next") if allow_next else POSE_NAMES
    if s not in valid:
        raise ctx.error(f"unknown pose {s!r} for {name}; valid: {', '.join(valid)}")
    return s


def _length(t: Mapping[str, Any], thala: Thala, ctx: _Ctx) -> tuple[int | None, float | None]:
    given = [k for k in ("beats", "cycles", "seconds") if k in t]
    if len(given) > 1:
        raise ctx.error(f"give one length, not {' and '.join(given)}")
    if "beats" in t:
        return _int(t["beats"], "beats", ctx, 1, 100_000), None
    if "cycles" in t:
        return _int(t["cycles"], "cycles", ctx, 1, 10_000) * thala.beats, None
    if "seconds" in t:
        return None, _number(t["seconds"], "seconds", ctx, 0.0, 36_000.0, lo_open=True)
    return None, None


def _laya(v: Any, ctx: _Ctx) -> int:
    if isinstance(v, str) and v.strip().lower() in _LAYA_NAMES:
        return _LAYA_NAMES[v.strip().lower()]
    if isinstance(v, bool) or not isinstance(v, int) or v not in LAYA_STROKES:
        raise ctx.error(f"laya must be 1, 2 or 3 (or vilambita, madhya, drut), got {v!r}")
    return int(v)


def _adavu(t: Mapping[str, Any], ctx: _Ctx) -> AdavuPart:
    name = _str(t["adavu"], "adavu", ctx).lower().replace("-", "_")
    if name not in FAMILY_NAMES:
        raise ctx.error(f"unknown adavu {name!r}; choose from {', '.join(FAMILY_NAMES)}")
    n = _VARIANTS[name]
    variant = t.get("variant", 0)
    if isinstance(variant, bool) or not isinstance(variant, int) or not 0 <= variant < n:
        raise ctx.error(f"adavu {name} has variants 0-{n - 1}, got {variant!r}")
    side = _str(t.get("side", "both"), "side", ctx).lower()
    if side not in _SIDES:
        raise ctx.error(f"side must be one of {', '.join(_SIDES)}, got {side!r}")
    return AdavuPart(
        adavu=name,
        variant=int(variant),
        laya=_laya(t.get("laya", 1), ctx),
        side=side,  # type: ignore[arg-type]
        mirror=_bool(t.get("mirror", False), "mirror", ctx),
        amplitude=_number(t.get("amplitude", 1.0), "amplitude", ctx, 0.0, 2.0),
    )


def _generate(v: Any, ctx: _Ctx) -> GeneratePart:
    if v is True:
        v = {}
    if not isinstance(v, dict):
        raise ctx.error(f"generate must be a table (e.g. {{ seed = 1 }}) or true, got {v!r}")
    _keys(v, _GENERATE_KEYS, ctx, "generate")
    from robodance.pose.skeleton import KEYPOINT_NAMES

    hold = v.get("hold", [])
    if not isinstance(hold, list) or not all(isinstance(h, str) for h in hold):
        raise ctx.error(f"generate.hold must be a list of keypoint names, got {hold!r}")
    for h in hold:
        if h not in KEYPOINT_NAMES:
            raise ctx.error(f"unknown keypoint {h!r} in generate.hold; valid: {', '.join(KEYPOINT_NAMES)}")
    return GeneratePart(
        model=Path(_str(v["model"], "generate.model", ctx)) if "model" in v else None,
        seed=_int(v.get("seed", 0), "generate.seed", ctx, 0, 2**31 - 1),
        temperature=_number(v.get("temperature", 1.0), "generate.temperature", ctx, 0.0, 10.0, lo_open=True),
        end=_pose_name(v["end"], "generate.end", ctx, allow_next=True) if "end" in v else None,
        candidates=_int(v.get("candidates", 8), "generate.candidates", ctx, 1, 256),
        hold=tuple(hold),
    )


def _clip(v: Any, ctx: _Ctx) -> ClipPart:
    if not isinstance(v, dict):
        raise ctx.error(f'clip must be a table (e.g. {{ file = "take.npz" }}), got {v!r}')
    _keys(v, _CLIP_KEYS, ctx, "clip")
    if "file" not in v:
        raise ctx.error("clip needs a file")
    start = _number(v["from"], "clip.from", ctx, 0.0, 1e6) if "from" in v else None
    stop = _number(v["to"], "clip.to", ctx, 0.0, 1e6) if "to" in v else None
    if start is not None and stop is not None and stop <= start:
        raise ctx.error(f"clip.to ({stop:g} s) must be after clip.from ({start:g} s)")
    return ClipPart(
        file=Path(_str(v["file"], "clip.file", ctx)),
        start=start,
        stop=stop,
        speed=_number(v.get("speed", 1.0), "clip.speed", ctx, 0.0, 10.0, lo_open=True),
        mirror=_bool(v.get("mirror", False), "clip.mirror", ctx),
    )


def _section(t: Any, index: int, thala: Thala, where: str) -> Section:
    ctx = _Ctx(where, f"section {index}")
    if not isinstance(t, dict):
        raise ctx.error(f"a section must be a table ([[section]]), got {t!r}")
    if "name" in t:
        ctx.section = f'section {index} ("{_str(t["name"], "name", ctx)}")'
    kinds = [k for k in KINDS if k in t]
    if len(kinds) != 1:
        what = " and ".join(kinds) if kinds else "none"
        raise ctx.error(f"a section is exactly one of {', '.join(KINDS)} (got {what})")
    kind = kinds[0]
    _keys(t, (*_COMMON_KEYS, *_KIND_KEYS[kind]), ctx, f"a {kind} section")
    beats, seconds = _length(t, thala, ctx)
    part: Part
    if kind == "adavu":
        part = _adavu(t, ctx)
    elif kind == "generate":
        part = _generate(t["generate"], ctx)
    elif kind == "clip":
        part = _clip(t["clip"], ctx)
    elif kind == "pose":
        part = HoldPart(_pose_name(t["pose"], "pose", ctx))
    elif kind == "rest":
        if t["rest"] is not True:
            raise ctx.error(f"rest must be true, got {t['rest']!r}")
        part = HoldPart(REST)
    else:
        if t["hold"] is not True:
            raise ctx.error(f"hold must be true (a named pose is pose = NAME), got {t['hold']!r}")
        part = HoldPart(None)
    if beats is None and seconds is None and kind != "clip":
        raise ctx.error(f"{kind} section has no length: give beats, cycles or seconds")
    at = None
    if "at" in t:
        try:
            at = parse_position(_str(t["at"], "at", ctx), thala)
        except UsageError as e:
            raise ctx.error(f"at: {e}") from None
    blend = _number(t["blend"], "blend", ctx, 0.0, 64.0) if "blend" in t else None
    default = f"{part.adavu if isinstance(part, AdavuPart) else kind} {index}"
    name = str(t.get("name", default)).strip()
    return Section(index, name, kind, part, beats, seconds, at, blend)


def parse_score(doc: Mapping[str, Any], *, path: PathLike | None = None) -> Score:
    """Validate a score document (the TOML as a dict) and build a :class:`Score`.

    Raises:
        FormatError: one line naming the file (``path``), the section and the problem.
    """
    where = str(path) if path is not None else "score"
    ctx = _Ctx(where)
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise ctx.error(f"not a robodance score (format {fmt!r}; expected format = {FORMAT!r})")
    version = check_version(doc, VERSION, what="score", where=where)
    _keys(doc, _TOP_KEYS, ctx, "the score")
    try:
        thala = get_thala(_str(doc.get("thala", "adi"), "thala", ctx))
    except UsageError as e:
        raise ctx.error(str(e)) from None
    tempo = _number(doc["tempo"], "tempo", ctx, 20.0, 300.0) if "tempo" in doc else None
    song = Path(_str(doc["song"], "song", ctx)) if "song" in doc else None
    if tempo is None and song is None:
        raise ctx.error("a score needs a tempo (beats per minute) or a song")
    sections_doc = doc.get("section", [])
    if not isinstance(sections_doc, list) or not sections_doc:
        raise ctx.error("a score needs at least one [[section]]")
    sections = tuple(_section(t, i + 1, thala, where) for i, t in enumerate(sections_doc))
    for s in sections:
        if isinstance(s.part, GeneratePart) and s.part.end == "next":
            nxt = sections[s.index] if s.index < len(sections) else None
            if nxt is None or nxt.kind in ("generate", "hold"):
                raise _Ctx(where, s.label).error(
                    "generate.end = 'next' needs a next section that is an adavu, pose, rest or clip"
                )
        if s.kind == "hold" and s.index == 1:
            raise _Ctx(where, s.label).error(
                "hold holds the previous section's last frame; the first section has none"
            )
        if isinstance(s.part, GeneratePart) and s.part.hold and s.index == 1:
            raise _Ctx(where, s.label).error(
                "generate.hold holds the previous section's pose; the first section has none"
            )
    return Score(
        title=str(doc.get("title", Path(where).name.removesuffix(".score.toml"))),
        thala=thala,
        sections=sections,
        tempo=tempo,
        song=song,
        fps=_number(doc.get("fps", 30.0), "fps", ctx, 5.0, 240.0),
        dancer=_int(doc.get("dancer", 0), "dancer", ctx, 0, 2**31 - 1),
        seed=_int(doc.get("seed", 0), "seed", ctx, 0, 2**31 - 1),
        blend=_number(doc.get("blend", 1.0), "blend", ctx, 0.0, 64.0),
        path=Path(path) if path is not None else None,
        version=version,
    )


def load_score(path: PathLike) -> Score:
    """Read and validate a ``*.score.toml`` file."""
    p = check_input_file(path, what="score file")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise FormatError(f"{p}: not a text file (a score is TOML)") from None
    except tomllib.TOMLDecodeError as e:
        raise FormatError(f"{p}: not valid TOML: {e}") from None
    return parse_score(doc, path=p)


# -- writing ----------------------------------------------------------------------------------


def _changed(
    part: object, *, skip: tuple[str, ...] = (), keys: dict[str, str] | None = None
) -> dict[str, Any]:
    """The fields of a part (a dataclass) that differ from their defaults (required fields always),
    in field order, under their score keys (``keys`` renames), as TOML values (paths as text,
    tuples as lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(part):  # type: ignore[arg-type]
        value = getattr(part, f.name)
        if f.name in skip or (f.default is not dataclasses.MISSING and value == f.default):
            continue
        out[(keys or {}).get(f.name, f.name)] = (
            str(value) if isinstance(value, Path) else list(value) if isinstance(value, tuple) else value
        )
    return out


def score_to_doc(score: Score) -> dict[str, Any]:
    """The score as a TOML-ready document (what :func:`parse_score` reads back to an equal
    :class:`Score`): defaults are left out, lengths are written as ``beats`` or ``seconds``."""
    doc: dict[str, Any] = {"format": FORMAT, "version": score.version, "title": score.title}
    if score.tempo is not None:
        doc["tempo"] = score.tempo
    if score.song is not None:
        doc["song"] = str(score.song)
    doc["thala"] = score.thala.name
    top: tuple[tuple[str, object], ...] = (("fps", 30.0), ("dancer", 0), ("seed", 0), ("blend", 1.0))
    for key, default in top:
        if getattr(score, key) != default:
            doc[key] = getattr(score, key)
    sections = []
    for s in score.sections:
        t: dict[str, Any] = {"name": s.name}
        part = s.part
        if isinstance(part, AdavuPart):
            t.update(_changed(part))
        elif isinstance(part, GeneratePart):
            t["generate"] = {"seed": part.seed, **_changed(part, skip=("seed",))}
        elif isinstance(part, ClipPart):
            t["clip"] = _changed(part, keys={"start": "from", "stop": "to"})
        elif s.kind == "pose":
            t["pose"] = part.pose
        else:
            t[s.kind] = True
        if s.beats is not None:
            t["beats"] = s.beats
        elif s.seconds is not None:
            t["seconds"] = s.seconds
        if s.at is not None:
            t["at"] = str(s.at)
        if s.blend is not None:
            t["blend"] = s.blend
        sections.append(t)
    doc["section"] = sections
    return doc


def dump_score(score: Score) -> str:
    """The score as ``*.score.toml`` text."""
    import tomlkit

    return tomlkit.dumps(score_to_doc(score))
