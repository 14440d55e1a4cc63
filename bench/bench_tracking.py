"""Multi-person tracking on synthetic crowds: identity switches per 1,000 dancer-frames (MOT IDSW).

Crowds of 2-6 dancers (each crossing their neighbours, one leaving through a wing and coming
back), one or two bystanders, 10 % of the detections dropped and occlusion by the nearer body
(:func:`robodance.pose.crowd.synth_crowd`), tracked by :func:`robodance.pose.multitrack.track_people`.
Goal (issue 18): at most 1 identity switch per 1,000 dancer-frames. Also: how often ``--people N``
(N = the number of dancers) keeps exactly the dancers, and the tracker's speed.

    nice -n 10 .venv/bin/python bench/bench_tracking.py [--seeds 4] [--seconds 30]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import itertools

from _common import verdict, write_section

from robodance.pose.crowd import identity_metrics, synth_crowd
from robodance.pose.multitrack import track_people
from robodance.pose.tracking import track_main_person


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=4, help="crowds per dancer count")
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each crowd")
    args = ap.parse_args()
    rows = []
    tot_sw = tot_df = tot_by = 0
    first_ok = runs = 0
    t_track = 0.0
    frames_tracked = 0
    for dancers in range(2, 7):
        sw = df = cov = n_cov = 0
        for seed in range(args.seeds):
            crowd = synth_crowd(seed, dancers=dancers, bystanders=1 + seed % 2, seconds=args.seconds)
            t0 = time.perf_counter()
            res = track_people(crowd.frames)
            t_track += time.perf_counter() - t0
            frames_tracked += len(crowd.frames)
            m = identity_metrics(crowd, res)
            sw += m.id_switches
            df += m.dancer_frames
            cov += m.covered
            n_cov += m.dancer_frames
            tot_by += m.bystander_switches
            first_ok += m.dancers_first
            runs += 1
            print(f"{dancers} dancers, seed {seed}: {m.id_switches} switches in {m.dancer_frames} dancer-frames "
                  f"{m.switches[:3]}", flush=True)  # fmt: skip
        rows.append({"dancers": dancers, "crowds": args.seeds, "dancer_frames": df, "id_switches": sw,
                     "per_1000": 1000 * sw / df, "coverage": cov / n_cov})  # fmt: skip
        tot_sw += sw
        tot_df += df
    per_1000 = 1000 * tot_sw / tot_df
    load = os.getloadavg()[0]
    # The single-dancer tracker (what `poses import` does without --people) on the same kind of crowd,
    # for scale: how often the main dancer it follows changes person.
    crowd = synth_crowd(0, dancers=3, bystanders=1, seconds=args.seconds)
    main_choice = track_main_person(crowd.frames, crowd.image_size).choice
    who = [int(crowd.truth[t][j]) for t, j in enumerate(main_choice) if j >= 0]
    main_changes = sum(1 for a, b in itertools.pairwise(who) if a != b)
    ok = per_1000 <= 1.0
    table = "\n".join(
        f"| {r['dancers']} | {r['crowds']} | {r['dancer_frames']} | {r['id_switches']} | {r['per_1000']:.2f} | "
        f"{100 * r['coverage']:.1f} % |"
        for r in rows
    )
    md = f"""
Synthetic crowds (`robodance.pose.crowd.synth_crowd`, {args.seeds} crowds of {args.seconds:g} s at 30 fps per
dancer count; dancers crossing their neighbours at 0.3-1.2 m/s between depth lanes, one leaving through a wing
for 1-4 s and coming back, 1-2 bystanders, 10 % of the detections dropped, keypoints hidden by nearer bodies),
tracked by `robodance.pose.multitrack.track_people` (Hungarian assignment on a motion-predicted cost,
re-identification by body proportions). Identity switches counted as MOT's IDSW over the dancers.

| dancers | crowds | dancer-frames | identity switches | per 1,000 | detections tracked |
|---|---|---|---|---|---|
{table}

- **All crowds: {tot_sw} identity switches in {tot_df} dancer-frames = {per_1000:.2f} per 1,000**; goal
  <= 1 per 1,000: {verdict(ok)}.
- Bystander identity switches: {tot_by}. `--people N` with N = the number of dancers kept exactly the dancers in
  {first_ok} of {runs} crowds.
- Speed: {1000 * t_track / frames_tracked:.2f} ms per frame (2-7 people), wall time on this shared host (load average
  {load:.1f} on {os.cpu_count()} cores at the end of the run).
- For scale, the single-dancer tracker (`track_main_person`, what `poses import` does without `--people`) on a
  3-dancer crowd changes the person it follows {main_changes} times: it keeps one dancer, not each.
"""
    data = {"rows": rows, "id_switches": tot_sw, "dancer_frames": tot_df, "per_1000": per_1000,
            "bystander_switches": tot_by, "dancers_first": first_ok, "crowds": runs,
            "ms_per_frame": 1000 * t_track / frames_tracked, "main_tracker_changes": main_changes,
            "goal_met": ok}  # fmt: skip
    print(write_section("tracking", "Multi-person tracking (issue 18)", md, data))


if __name__ == "__main__":
    main()
