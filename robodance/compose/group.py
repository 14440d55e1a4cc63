"""A group dance whose parts are generated together: each dancer's phrase is conditioned on the
other dancers' keypoints, not generated alone.

The shipped generator is a one-dancer model, so the coupling is done at sampling time, phrase by
phrase (``phrase_beats`` beats at ``bpm``), with two relations:

``together``
    Every dancer dances every phrase. Dancer 0's phrase is coupled to the last dancer's previous
    phrase, each next dancer's to the phrase the dancer before it has just been given, so the
    accents travel round the group. Coupling: of ``candidates`` roll-outs of the model (each
    continuing the dancer's own dance, so it stays continuous), the one whose motion-energy
    envelope (mean keypoint speed over the phrase, smoothed) correlates best with the partner's.
``dialogue``
    Call and response: one dancer dances each phrase while the others hold their pose, in turn.
    The answer is conditioned twice on the call: the model's state is warmed up on the call
    (the partner's keypoints) and then on the answerer's own pose, so it starts where the
    answerer stands, and of the roll-outs the kept one whose moves (each keypoint's displacement
    from where it stood) are most like the call's: the answer echoes the call.

:class:`GroupDance` records, per phrase, the coupling score of the kept roll-out and that of a
part generated without regard to the partner (own dance as the only prime, no choice), so the
effect of generating together is measured on every dance (``robodance group`` prints both). numpy and onnxruntime
only (the torch-free generator runtime).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

from robodance._types import F32, F64
from robodance.errors import UsageError
from robodance.generate.runtime import Generator
from robodance.io import PathLike
from robodance.pose.sequence import PoseSequence
from robodance.robot.config import RobotConfig

__all__ = ["RELATIONS", "GroupDance", "GroupOptions", "coupling", "generate_group", "write_group"]

log = logging.getLogger(__name__)


#: How the parts relate (see the module docstring).
RELATIONS: Final[tuple[str, ...]] = ("together", "dialogue")
#: Frames of the answerer's own pose the model's state sees after the call (dialogue).
_OWN_TAIL: Final[int] = 8


@dataclass(frozen=True)
class GroupOptions:
    """How to generate a group dance.

    Attributes:
        dancers: How many parts, >= 2.
        seconds: Length of the dance, s (whole phrases: rounded up).
        relation: One of :data:`RELATIONS`.
        bpm: The beat the phrases count in.
        phrase_beats: Beats per phrase.
        seed: Seed of every draw (the same options and model give the same dance).
        temperature: The model's mixture temperature.
        candidates: Roll-outs per phrase the coupling chooses from (1: no coupling at all).
    """

    dancers: int = 3
    seconds: float = 20.0
    relation: str = "together"
    bpm: float = 90.0
    phrase_beats: int = 8
    seed: int = 0
    temperature: float = 1.0
    candidates: int = 6

    def check(self) -> None:
        """Raises :class:`UsageError` naming the first bad option."""
        if self.relation not in RELATIONS:
            raise UsageError(f"unknown relation {self.relation!r}; relations: {', '.join(RELATIONS)}")
        if not 2 <= self.dancers <= 12:
            raise UsageError(f"a group dance needs 2 to 12 dancers, got {self.dancers}")
        if not 20.0 <= self.bpm <= 300.0:
            raise UsageError(f"bpm must be 20-300, got {self.bpm:g}")
        if not 1 <= self.phrase_beats <= 64:
            raise UsageError(f"phrase_beats must be 1-64, got {self.phrase_beats}")
        if not 1 <= self.candidates <= 64:
            raise UsageError(f"candidates must be 1-64, got {self.candidates}")
        if not 0.0 < self.seconds <= 3600.0:
            raise UsageError(f"seconds must be > 0 and at most 3600, got {self.seconds:g}")


@dataclass
class GroupDance:
    """The parts and how strongly they were coupled.

    Attributes:
        parts: One pose sequence per dancer (``normalized`` frame, the model's fps), all the same
            length; each carries ``label__phrase`` (int16) and, for a dialogue, ``label__leads``
            (1 in the phrases the dancer dances, 0 where it holds).
        coupled: (phrases,) coupling score of the kept roll-out, per generated phrase.
        independent: (phrases,) the score of a part generated without regard to the partner
            (the dancer's own dance as the only prime, the first candidate's seed, no choice).
    """

    parts: list[PoseSequence]
    coupled: list[float] = field(default_factory=list)
    independent: list[float] = field(default_factory=list)


def _speed_envelope(kp: F32) -> F64:
    """(T,) mean speed of the present keypoints between frames, smoothed over 5 frames."""
    xy = kp[..., :2].astype(np.float64)
    ok = (kp[1:, :, 2] > 0) & (kp[:-1, :, 2] > 0)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=-1)
    speed = np.where(ok, step, 0.0).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
    if speed.size >= 5:
        speed = np.convolve(speed, np.ones(5) / 5.0, mode="same")
    return np.asarray(speed, dtype=np.float64)


def _moves(kp: F32) -> F64:
    """(T, 18, 2) each keypoint's displacement from where it was at the phrase's first frame."""
    xy = kp[..., :2].astype(np.float64)
    return np.asarray(xy - xy[:1], dtype=np.float64)


def coupling(relation: str, candidate: F32, partner: F32) -> float:
    """How well a phrase ``candidate`` ((T, 18, 3) keypoints) goes with the ``partner``'s: for
    ``together`` the correlation of their motion-energy envelopes over time, for ``dialogue`` the
    cosine similarity of their moves (each keypoint's displacement from the phrase's first frame,
    over the whole phrase). In [-1, 1]; 0 where either is still."""
    if relation == "together":
        a, b = _speed_envelope(candidate), _speed_envelope(partner)
        n = min(a.size, b.size)
        a, b = a[:n] - a[:n].mean(), b[:n] - b[:n].mean()
    else:  # the same moves from where each stands: displacements from the phrase's first frame
        a, b = _moves(candidate), _moves(partner)
        n = min(len(a), len(b))
        both = (candidate[:n, :, 2] > 0) & (partner[:n, :, 2] > 0)
        a, b = a[:n][both].ravel(), b[:n][both].ravel()
    den = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.dot(a, b) / den) if den > 1e-12 else 0.0


def _hold(last: F32, frames: int) -> F32:
    return np.repeat(last[None], frames, axis=0)


def _seq(gen: Generator, kp: F32) -> PoseSequence:
    return PoseSequence(keypoints=kp, fps=gen.fps, frame="normalized")


def generate_group(gen: Generator, options: GroupOptions) -> GroupDance:
    """Generate ``options.dancers`` parts of one dance together (see the module docstring).

    Raises:
        UsageError: a bad option.
    """
    opt = options
    opt.check()
    phrase = max(2, round(opt.phrase_beats * 60.0 / opt.bpm * gen.fps))  # frames
    phrases = max(1, int(np.ceil(opt.seconds * gen.fps / phrase)))
    rng = np.random.default_rng(opt.seed)
    # Each dancer starts from its own free opening (one of the model's primes): a first frame.
    starts = [gen.generate(1.0 / gen.fps, int(rng.integers(2**31))).keypoints for _ in range(opt.dancers)]
    danced: list[list[F32]] = [[s] for s in starts]  # per dancer: chunks of (T, 18, 3)
    result = GroupDance(parts=[])
    last_phrase: list[F32 | None] = [None] * opt.dancers
    leads = np.zeros((opt.dancers, phrases), dtype=bool)
    for p in range(phrases):
        order: Sequence[int] = range(opt.dancers) if opt.relation == "together" else [p % opt.dancers]
        for i in order:
            # together: the dancer before (its phrase just given, or the last dancer's previous
            # one); dialogue: the previous phrase's leader, whose call this phrase answers
            partner = last_phrase[(i - 1) % opt.dancers]
            own = np.concatenate(danced[i][-3:], axis=0)[-2 * phrase :]  # recent enough to prime
            prime = own
            if opt.relation == "dialogue" and partner is not None:
                # warm the state on the call, then on the answerer's own pose
                prime = np.concatenate([partner, _hold(own[-1], _OWN_TAIL)], axis=0)
            seeds = [int(rng.integers(2**31)) for _ in range(opt.candidates)]
            cands = [gen.generate(phrase / gen.fps, s, opt.temperature, prime=_seq(gen, prime)).keypoints
                     for s in seeds]  # fmt: skip
            if partner is not None:
                scores = [coupling(opt.relation, c, partner) for c in cands]
                best = int(np.argmax(scores))
                result.coupled.append(scores[best])
                # The baseline: a part made without regard to the partner (own dance as the only
                # prime, no choice), from the first candidate's seed.
                if prime is own:  # together: the first candidate is that part, already scored
                    result.independent.append(scores[0])
                else:
                    alone = gen.generate(phrase / gen.fps, seeds[0], opt.temperature, prime=_seq(gen, own))
                    result.independent.append(coupling(opt.relation, alone.keypoints, partner))
            else:
                best = 0
            chosen = cands[best]
            danced[i].append(chosen)
            last_phrase[i] = chosen
            leads[i, p] = True
        if opt.relation == "dialogue":  # the others hold where they are
            for j in range(opt.dancers):
                if not leads[j, p]:
                    danced[j].append(_hold(danced[j][-1][-1], phrase))
    for i in range(opt.dancers):
        kp = np.concatenate(danced[i], axis=0)[1:]  # the opening frame was a seed, not a phrase
        labels = {"phrase": (np.arange(len(kp)) // phrase).astype(np.int16)}
        if opt.relation == "dialogue":
            labels["leads"] = np.repeat(leads[i], phrase).astype(np.int16)[: len(kp)]
        meta = {
            "source": "robodance.compose.group",
            "relation": opt.relation,
            "dancer": i,
            "dancers": opt.dancers,
            "seed": opt.seed,
            "bpm": opt.bpm,
            "phrase_beats": opt.phrase_beats,
            "model": gen.info.name,
        }
        result.parts.append(PoseSequence(keypoints=kp, fps=gen.fps, frame="normalized", labels=labels,
                                         metadata=meta))  # fmt: skip
    log.debug("group dance: %d dancers, %d phrases of %d frames, coupling %.2f (independent %.2f)",
             opt.dancers, phrases, phrase, float(np.mean(result.coupled or [0.0])),
             float(np.mean(result.independent or [0.0])))  # fmt: skip
    return result


def write_group(dance: GroupDance, robots: Sequence[RobotConfig], out: PathLike, *, spacing: float = 1.0,
                name: str = "group", inputs: Sequence[PathLike] = (),
                verify: Callable[[Path], None] | None = None) -> Path:  # fmt: skip
    """Retarget each part to its robot (the servo tracker keeps it feasible; an infeasible part
    is fixed by ``check --fix``'s method) and write a folder that ``robodance check`` and
    ``robodance play`` take: ``<name>.ensemble.toml`` (the robots side by side, ``spacing`` m
    apart, facing the audience), ``<member>.chor.json`` and ``<member>.npz`` (its poses) per
    dancer. Written whole or not at all: ``verify`` (e.g. the ensemble's check for collisions
    between robots, which this layer cannot import) gets the finished ensemble file before the
    folder is put in place, and may raise to keep it from being written.

    Returns:
        The ensemble file's path.

    Raises:
        UsageError: not one robot per part.
        InfeasibleError: a part that no fix makes feasible on its robot.
    """
    from robodance.errors import InfeasibleError
    from robodance.io import atomic_dir
    from robodance.pose.sequence import save_poses
    from robodance.retarget import RobotModel, load_model, retarget_poses
    from robodance.robot.choreo import save_choreography
    from robodance.robot.feasibility import check_feasibility, fix_choreography

    if len(robots) != len(dance.parts):
        raise UsageError(f"{len(dance.parts)} parts need {len(dance.parts)} robots, got {len(robots)}")
    rel = dance.parts[0].metadata.get("relation", "together")
    names = [f"{i + 1}-{r.name}" for i, r in enumerate(robots)]
    x0 = -spacing * (len(robots) - 1) / 2.0
    lines = [
        f"# A group dance generated together ({rel}): robodance group; see docs/ensembles.md.",
        "[ensemble]",
        f'name = "{name}"',
        f"bpm = {float(dance.parts[0].metadata.get('bpm', 90.0)):g}",
        f"phrase_beats = {int(dance.parts[0].metadata.get('phrase_beats', 8))}",
        f'description = "{len(robots)} parts generated {rel}, coupling {np.mean(dance.coupled or [0.0]):.2f} '
        f'(independent parts {np.mean(dance.independent or [0.0]):.2f})"',
    ]
    out_dir = Path(out)
    models: dict[Path | str, RobotModel] = {}  # one compiled model per robot, however many dance
    with atomic_dir(out_dir, inputs=inputs) as tmp:
        for i, (part, robot, member) in enumerate(zip(dance.parts, robots, names, strict=True)):
            key = robot.path if robot.path is not None else robot.name
            if key not in models:
                models[key] = load_model(robot)
            chor = retarget_poses(part, robot, model=models[key], source_file=f"{member}.npz")
            report = check_feasibility(chor, robot)
            if not report.ok:
                chor, changes = fix_choreography(chor, robot)
                report = check_feasibility(chor, robot)
                log.info("part %s fixed: %s", member, "; ".join(changes))
                if not report.ok:
                    raise InfeasibleError(
                        f"part {member} is not feasible on {robot.name}: {report.summary()}"
                    )
            save_poses(tmp / f"{member}.npz", part)
            save_choreography(tmp / f"{member}.chor.json", chor)
            robot_ref = _robot_ref(robot)
            lines += ["", "[[members]]", f'name = "{member}"', f'robot = "{robot_ref}"',
                      f'choreography = "{member}.chor.json"', f"position = [{x0 + i * spacing:.3f}, 0.0]",
                      "facing = 0.0"]  # fmt: skip
        (tmp / f"{name}.ensemble.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
        if verify is not None:
            verify(tmp / f"{name}.ensemble.toml")
    return out_dir / f"{name}.ensemble.toml"


def _robot_ref(robot: RobotConfig) -> str:
    """How the ensemble file names ``robot``: a built-in by name, any other by its config's path."""
    from robodance.robot.config import builtin_robot_dir

    builtin = builtin_robot_dir().resolve() / robot.name / f"{robot.name}.toml"
    if robot.path is None or robot.path.resolve() == builtin:
        return robot.name
    return str(robot.path.resolve())
