"""Synthetic crowds with ground truth, and MOT-style identity metrics, for the multi-person tracker.

:func:`synth_crowd` films 2-6 dancers of the procedural corpus (:mod:`robodance.pose.corpus`,
each with their own body, style and camera yaw) on one stage, as a 2-D detector would report
them:

* **Stage.** The dancers are spread across the stage, each sweeping 30-55 % of its width about
  their place, so neighbours' paths cross. Each dancer has a depth lane (a stage depth from 0, the front, to 1, the back): a
  lane further back is smaller (perspective: body size ∝ 1 / distance, 5 to 9 m from the camera)
  and higher in the image. Dancers travel side to side between the wings at 0.3-1.2 m/s with the
  dance on top, so their paths cross, often between lanes a few tens of cm apart (the hardest
  case: nearly the same size, overlapping).
* **Occlusion.** Where a nearer person's body box covers a farther one's keypoints, those
  keypoints are not detected; a person left with fewer than 4 keypoints is not detected at all.
* **Entries and exits.** With ``exits=True`` one dancer walks off into a wing and comes back
  through it after 1-4 s (out of the frame in between).
* **Detector.** Keypoint noise and per-keypoint drop-outs from the corpus, plus ``drop`` (default
  10 %) of the whole detections dropped at random, and detections listed in random order.
* **Bystanders.** ``bystanders`` people who do not dance: standing at the back by the side, or
  walking once across the back, smaller than the dancers and detected only ``bystander_seen`` of
  the time.

:func:`identity_metrics` compares a :class:`~robodance.pose.multitrack.TrackSet` with the truth
the way MOT's CLEAR metrics count identity switches (IDSW): for every true person, the sequence
of track IDs that took their detections; each change of that ID (also after a gap) is one
switch. Here the correspondence of a detection to a person is known exactly (the generator made
it), so there is no distance threshold to choose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from robodance._types import F64, I64
from robodance.pose.multitrack import TrackSet
from robodance.pose.skeleton import L_HIP, NECK, R_HIP

__all__ = ["Crowd", "IdentityMetrics", "identity_metrics", "synth_crowd"]


@dataclass
class Crowd:
    """A synthetic crowd.

    Attributes:
        frames: Per frame the (P_t, 18, 3) detections, px, in random order.
        truth: Per frame the (P_t,) person index of each detection.
        roles: Per person ``"dancer"`` or ``"bystander"``.
        image_size: (width, height) px.
        fps: Frame rate.
        present: (T, persons) the person is in the frame (detected or not).
    """

    frames: list[F64]
    truth: list[I64]
    roles: list[str]
    image_size: tuple[int, int]
    fps: float
    present: npt.NDArray[np.bool_]

    @property
    def dancers(self) -> list[int]:
        return [i for i, r in enumerate(self.roles) if r == "dancer"]


def _local_motion(kp: F64) -> F64:
    """(T, 18, 3) px -> body-local (T, 18, 3): neck at 0, torso length 1, confidence kept."""
    xy, c = kp[..., :2], kp[..., 2]
    ok = (c[:, NECK] > 0) & (c[:, R_HIP] > 0) & (c[:, L_HIP] > 0)
    torso = np.linalg.norm(xy[:, NECK] - (xy[:, R_HIP] + xy[:, L_HIP]) / 2, axis=-1)
    scale = float(np.median(torso[ok])) if ok.any() else 100.0
    neck = xy[:, NECK].copy()
    # Frames without a neck: carry the last one (keeps the body together).
    for t in range(len(neck)):
        if c[t, NECK] <= 0:
            neck[t] = neck[t - 1] if t else np.nanmean(np.where(c[..., None] > 0, xy, np.nan), axis=(0, 1))
    local = (xy - neck[:, None]) / scale
    # The corpus dancer travels a little in the frame too; the stage path replaces that.
    out = np.concatenate([local, c[..., None]], axis=-1)
    return out


def _take(seed: int, frames: int, fps: float, k: int) -> F64:
    from robodance.pose.corpus import synthesize

    seqs = synthesize(frames / fps / 60.0 + 1e-9, seed * 131 + k, fps=fps, dancers=6,
                      take_seconds=(frames / fps, frames / fps + 1))  # fmt: skip
    kp = np.concatenate([s.keypoints for s in seqs]).astype(np.float64)[:frames]
    if len(kp) < frames:
        kp = np.concatenate([kp, np.repeat(kp[-1:], frames - len(kp), axis=0)])
    return _local_motion(kp)


def _box(kp: F64, pad: float) -> tuple[float, float, float, float] | None:
    seen = kp[:, 2] > 0
    if seen.sum() < 2:
        return None
    xy = kp[seen, :2]
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    return x0 - pad, y0 - pad, x1 + pad, y1 + pad


def synth_crowd(
    seed: int,
    *,
    dancers: int = 3,
    bystanders: int = 1,
    seconds: float = 20.0,
    fps: float = 30.0,
    image_size: tuple[int, int] = (1280, 720),
    drop: float = 0.10,
    exits: bool = True,
    bystander_seen: float = 0.6,
) -> Crowd:
    """A crowd of ``dancers`` dancers and ``bystanders`` bystanders (module doc); deterministic
    in ``seed``."""
    rng = np.random.default_rng([seed, 18])
    n_t = max(2, round(seconds * fps))
    w, h = image_size
    people = dancers + bystanders
    roles = ["dancer"] * dancers + ["bystander"] * bystanders
    t = np.arange(n_t) / fps
    # Depth lanes: dancers spread over the stage, some pairs close together.
    lanes = np.sort(rng.uniform(0.0, 0.8, dancers))
    if dancers >= 2 and rng.random() < 0.7:
        k = int(rng.integers(0, dancers - 1))
        lanes[k + 1] = min(lanes[k] + rng.uniform(0.04, 0.1), 1.0)
    motions = [_take(seed, n_t, fps, k) for k in range(dancers)]
    dist = 5.0 + 4.0 * lanes  # m from the camera
    focal = h * 1.1  # px: a torso (0.5 m) at 5 m is about 0.11 h... scaled below
    torso_px = focal * 0.5 / dist
    floor_y = h * 0.62 + (h * 0.3) * (1 - lanes)  # ankle line: nearer is lower in the image
    neck_y = floor_y - torso_px * 3.0
    # Side-to-side travel: wing to wing with a random phase and speed (crossings).
    x_all = np.zeros((people, n_t))
    y_all = np.zeros((people, n_t))
    s_all = np.zeros((people, n_t))
    local = np.zeros((people, n_t, 18, 3))
    visible_rate = np.ones(people)
    order = rng.permutation(dancers)  # left-to-right place of each dancer (lanes are by depth)
    for d in range(dancers):
        speed = rng.uniform(0.3, 1.2) * focal / dist[d]  # px/s
        # Spread over the stage as a choreographer places them, each sweeping far enough to
        # cross its neighbours' paths.
        span = w * rng.uniform(0.3, 0.55)
        centre = w * (0.2 + 0.6 * (order[d] + 0.5) / dancers + rng.uniform(-0.05, 0.05))
        phase = rng.uniform(0, 2 * math.pi)
        omega = speed / (span / 2)
        x = centre + span / 2 * np.sin(omega * t + phase)
        if exits and d == 0 and n_t > 6 * fps:
            # Off through the nearer wing and back after 1-4 s.
            t0 = int(rng.integers(int(1 * fps), n_t - int(5 * fps)))
            away = int(rng.uniform(1, 4) * fps)
            wing = -0.15 * w if x[t0] < w / 2 else 1.15 * w
            walk = int(1.0 * fps)
            ramp = np.clip(np.arange(n_t - t0) / walk, 0, 1)
            out_ = x[t0] + (wing - x[t0]) * ramp
            back_start = t0 + walk + away
            if back_start < n_t:
                ramp2 = np.clip(np.arange(n_t - back_start) / walk, 0, 1)
                out_[back_start - t0 :] = wing + (x[back_start:] - wing) * ramp2
            x = x.copy()
            x[t0:] = out_
        x_all[d], y_all[d], s_all[d] = x, neck_y[d], torso_px[d]
        local[d] = motions[d]
    for b in range(bystanders):
        p = dancers + b
        depth = rng.uniform(0.9, 1.0)
        dist_b = 5.0 + 4.0 * depth + rng.uniform(1, 3)
        size = focal * 0.5 / dist_b
        yb = h * 0.62 + (h * 0.3) * (1 - depth) - size * 3.0
        if rng.random() < 0.5:  # standing by the side, swaying a little
            xb = np.full(n_t, w * rng.choice([0.06, 0.94])) + 3 * np.sin(t * rng.uniform(0.2, 0.6))
        else:  # walking once across the back
            v = rng.uniform(0.6, 1.2) * focal / dist_b * rng.choice([-1, 1])
            xb = (w / 2 - v * t[-1] / 2) + v * t
        x_all[p], y_all[p], s_all[p] = xb, yb, size
        # A standing figure: a still frame of some dancer's motion, barely moving.
        src = motions[b % max(dancers, 1)] if dancers else _take(seed, n_t, fps, 99)
        k0 = int(rng.integers(0, n_t))
        local[p] = np.repeat(src[k0 : k0 + 1], n_t, axis=0)
        visible_rate[p] = bystander_seen
    # Image keypoints of everyone.
    kp = np.zeros((people, n_t, 18, 3))
    kp[..., :2] = local[..., :2] * s_all[..., None, None] + np.stack([x_all, y_all], -1)[:, :, None]
    kp[..., 2] = local[..., 2]
    inside = (kp[..., 0] >= 0) & (kp[..., 0] < w) & (kp[..., 1] >= 0) & (kp[..., 1] < h)
    kp[..., 2] = np.where(inside, kp[..., 2], 0.0)
    present = (kp[..., 2] > 0).sum(axis=-1) >= 4  # (people, T)
    frames: list[F64] = []
    truth: list[I64] = []
    for f in range(n_t):
        dets, ids = [], []
        near_first = sorted(range(people), key=lambda p: -s_all[p, f])
        boxes: list[tuple[float, float, float, float]] = []
        for p in near_first:
            k = kp[p, f].copy()
            for x0, y0, x1, y1 in boxes:
                hidden = (k[:, 0] > x0) & (k[:, 0] < x1) & (k[:, 1] > y0) & (k[:, 1] < y1)
                k[hidden] = 0.0
            box = _box(kp[p, f], pad=0.1 * s_all[p, f]) if present[p, f] else None
            if box is not None:
                # Only the body's core hides what is behind it (arms are thin).
                x0, y0, x1, y1 = box
                cx = (x0 + x1) / 2
                half = min((x1 - x0) / 2, 0.35 * s_all[p, f])
                boxes.append((cx - half, y0, cx + half, y1))
            k[k[:, 2] <= 0] = 0.0
            if (k[:, 2] > 0).sum() < 4 or rng.random() < drop or rng.random() > visible_rate[p]:
                continue
            dets.append(k)
            ids.append(p)
        perm = rng.permutation(len(dets))
        frames.append(np.stack([dets[i] for i in perm]) if dets else np.zeros((0, 18, 3)))
        truth.append(np.array([ids[i] for i in perm], dtype=np.int64))
    return Crowd(frames, truth, roles, image_size, fps, present.T.copy())


@dataclass
class IdentityMetrics:
    """MOT-style identity figures over the dancers (bystanders are reported apart).

    Attributes:
        dancer_frames: Frames × dancers where the dancer was detected.
        covered: Of those, how many a track took.
        id_switches: Identity switches of the dancers (MOT IDSW).
        per_1000: ``id_switches`` per 1,000 dancer-frames.
        bystander_switches: Identity switches of the bystanders.
        impure: Track frames that took a detection of another person than the track's main one.
        dancers_first: The top ``len(dancers)`` tracks by :func:`rank_people` are the dancers'.
        switches: ``(frame, person, old track, new track)`` for each dancer switch.
    """

    dancer_frames: int
    covered: int
    id_switches: int
    per_1000: float
    bystander_switches: int
    impure: int
    dancers_first: bool
    switches: list[tuple[int, int, int, int]] = field(default_factory=list)

    @property
    def coverage(self) -> float:
        return self.covered / self.dancer_frames if self.dancer_frames else 1.0


def identity_metrics(crowd: Crowd, result: TrackSet) -> IdentityMetrics:
    """Compare ``result`` with ``crowd``'s truth (module doc)."""
    from robodance.pose.multitrack import rank_people

    people = len(crowd.roles)
    owner: list[dict[int, int]] = [{} for _ in crowd.frames]  # frame -> {det index: track}
    for tr in result.tracks:
        for f, j in tr.choice.items():
            owner[f][j] = tr.track_id
    last = [-1] * people
    switches: list[tuple[int, int, int, int]] = []
    by_switch = 0
    frames_of = [0] * people
    covered = [0] * people
    track_people_count: dict[int, dict[int, int]] = {}
    for f, ids in enumerate(crowd.truth):
        for j, p in enumerate(ids):
            p = int(p)
            frames_of[p] += 1
            tid = owner[f].get(j)
            if tid is None:
                continue
            covered[p] += 1
            track_people_count.setdefault(tid, {}).setdefault(p, 0)
            track_people_count[tid][p] += 1
            if last[p] != -1 and last[p] != tid:
                if crowd.roles[p] == "dancer":
                    switches.append((f, p, last[p], tid))
                else:
                    by_switch += 1
            last[p] = tid
    impure = sum(sum(c.values()) - max(c.values()) for c in track_people_count.values())
    dancers = crowd.dancers
    ranked = rank_people(result)[: len(dancers)]
    main = {tid: max(c, key=lambda k: c[k]) for tid, c in track_people_count.items()}
    first = {main.get(tr.track_id, -1) for tr in ranked} == set(dancers) and len(ranked) == len(dancers)
    df = sum(frames_of[p] for p in dancers)
    n = len(switches)
    return IdentityMetrics(
        dancer_frames=df,
        covered=sum(covered[p] for p in dancers),
        id_switches=n,
        per_1000=1000.0 * n / df if df else 0.0,
        bystander_switches=by_switch,
        impure=impure,
        dancers_first=first,
        switches=switches,
    )
