"""Group dances generated together: how much more the parts are coupled than independent parts.

`robodance.compose.group.generate_group` with the shipped model, 3 dancers, 16 s (3 phrases of 8
beats at 90 bpm), 6 roll-outs per phrase, seeds 0-4, both relations. Per phrase the coupling
score (together: correlation of motion-energy envelopes with the neighbour's phrase; dialogue:
cosine similarity of the moves with the call's) of the kept roll-out and of a part generated
without regard to the partner (own dance as the only prime, no choice). Also the time per dance.

    nice -n 10 .venv/bin/python bench/bench_group.py [--seeds 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
import numpy as np
from _common import write_section

from robodance.compose.group import RELATIONS, GroupOptions, generate_group
from robodance.generate.runtime import Generator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    args = ap.parse_args()
    gen = Generator.load()
    load0 = os.getloadavg()[0]
    rows, data = [], {}
    for rel in RELATIONS:
        coupled, alone, secs = [], [], []
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            d = generate_group(
                gen, GroupOptions(dancers=3, seconds=16.0, relation=rel, seed=seed, candidates=6)
            )
            secs.append(time.perf_counter() - t0)
            coupled += d.coupled
            alone += d.independent
        c, a = np.array(coupled), np.array(alone)
        data[rel] = {"coupled": c.tolist(), "independent": a.tolist(), "seconds": secs}
        rows.append(f"| {rel} | {len(c)} | {c.mean():.2f} ({np.median(c):.2f}) | {a.mean():.2f} ({np.median(a):.2f}) "
                    f"| {np.mean(c > a + 1e-12):.0%} | {np.mean(secs):.1f} s |")  # fmt: skip
    load = (load0 + os.getloadavg()[0]) / 2
    data["load_average"] = load
    md = f"""`bench/bench_group.py`: 3 dancers, 16 s, 6 roll-outs per phrase, seeds 0-{args.seeds - 1}, the shipped
model. Coupling: mean (median) over the coupled phrases; "independent" is a part generated without
regard to the partner (its own dance as the only prime, no choice among roll-outs). Time: wall time per dance (generation only, no retargeting), with a load
average of about {load:.0f} on the machine's cores.

| relation | phrases scored | coupling, generated together | coupling, independent parts | phrases improved | time per dance |
|---|---|---|---|---|---|
{chr(10).join(rows)}

The coupling is a choice among the one-dancer model's roll-outs (and, for a dialogue, a state
warmed up on the call), not a model trained on duets: there is no duet data to train one on.
"""
    write_section("group", "Group dances generated together (issue 18)", md, data)
    print(md)


if __name__ == "__main__":
    main()
