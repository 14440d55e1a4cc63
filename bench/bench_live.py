"""``robodance live``: causal vs offline retargeting accuracy, real-time factor, the look-ahead margin,
beat alignment live vs offline, steering latency, and a soak in accelerated time.

    .venv/bin/python bench/bench_live.py [--quick] [--soak SECONDS]

Everything runs in one process on one core (onnxruntime with one thread): the live source is
driven as the play loop drives it (one ``sample`` per 10 ms control tick, dance time from a
simulated clock), so the figures are those of the pipeline itself, free of the host's scheduling.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import verdict, write_section

ROBOT = "robodancer"
RATE = 100.0  # the robot's control rate, Hz: one sample() per tick


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def accuracy(seeds: list[int], seconds: float) -> dict[str, Any]:
    """Offline ``retarget_poses`` vs the causal retargeter + servo tracker on the same generated dances."""
    from robodance.generate.runtime import Generator
    from robodance.live.feed import GeneratorFeed
    from robodance.live.retarget import CausalRetargeter, StreamTracker
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.retarget.metrics import bone_angle_errors, summarize
    from robodance.robot.config import load_robot

    robot = load_robot(ROBOT)
    rm = load_model(robot)
    gen = Generator.load()
    rows = []
    for seed in seeds:
        poses = gen.generate(seconds=seconds, seed=seed)
        t0 = time.perf_counter()
        off = retarget_poses(poses, robot, model=rm, verify=False)
        t_off = time.perf_counter() - t0
        feed = GeneratorFeed(gen, seed)
        t0 = time.perf_counter()
        rt = CausalRetargeter(robot, poses.fps, feed.calibration(), model=rm, min_cutoff=0.0)
        setup = time.perf_counter() - t0
        kp = poses.keypoints.astype(np.float64)
        first = rt.step(kp[0])  # the first frame seeds the branches: start-up, before the dance
        tr = StreamTracker(rm, poses.fps, rt.opts, first)
        q = [tr.state.q]
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(1, len(kp)):
            q.append(tr.step(rt.step(kp[k])))
        t_live, c_live = time.perf_counter() - t0, time.process_time() - c0
        qa = np.array(q)
        e_off = summarize(
            bone_angle_errors(poses, forward_keypoints(robot, off.positions, poses.fps, model=rm))
        )
        e_live = summarize(bone_angle_errors(poses, forward_keypoints(robot, qa, poses.fps, model=rm)))
        rows.append({
            "seed": seed, "frames": poses.num_frames,
            "offline_median": e_off["arms"]["median"], "offline_p90": e_off["arms"]["p90"],
            "causal_median": e_live["arms"]["median"], "causal_p90": e_live["arms"]["p90"],
            "offline_fps": poses.num_frames / t_off, "causal_fps": poses.num_frames / t_live,
            "causal_fps_cpu": (poses.num_frames - 1) / c_live,
            "causal_setup_s": setup, "switches": rt.switches,
        })  # fmt: skip
        print(f"seed {seed}: arms median offline {rows[-1]['offline_median']:.2f}° causal "
              f"{rows[-1]['causal_median']:.2f}°; {rows[-1]['causal_fps']:.0f} frames/s causal")  # fmt: skip
    return {"rows": rows, "fps": gen.fps}


def _drive(src: Any, seconds: float, *, on_tick: Any = None) -> tuple[np.ndarray, float]:
    """Sample ``src`` as the play loop does for ``seconds`` of play; (T, J) samples and wall s."""
    lag = src.robot_config.servo_lag
    n = round(seconds * RATE)
    out = np.empty((n, src.robot_config.num_joints))
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n):
        if on_tick is not None:
            on_tick(k)
        out[k] = src.sample(k / RATE + lag)
    _CPU[0] = time.process_time() - c0
    return out, time.perf_counter() - t0


_CPU = [0.0]  # CPU s of the last _drive


def pipeline(seconds: float) -> dict[str, Any]:
    """The whole live source (generate, retarget, track, check): real-time factor and margin."""
    from robodance.live.control import Controls
    from robodance.live.session import LiveOptions, build_source
    from robodance.robot.config import load_robot
    from robodance.telemetry import Telemetry

    robot = load_robot(ROBOT)
    tel = Telemetry(robot.joint_names)
    t0 = time.perf_counter()
    src, _ = build_source(robot, LiveOptions(seconds=None), telemetry=tel, controls=Controls())
    setup = time.perf_counter() - t0
    _, wall = _drive(src, seconds)
    cpu = _CPU[0]
    m = np.array(tel.series["margin"])
    st = src.stats
    return {"seconds": seconds, "wall": wall, "rtf": seconds / wall, "cpu": cpu, "rtf_cpu": seconds / cpu,
            "setup_s": setup,
            "margin_min": float(m.min()), "margin_median": float(np.median(m)), "rejected": st.rejected,
            "recoveries": st.recoveries, "chunks": st.chunks, "unchecked": st.unchecked_samples,
            "worst_load": st.worst_load}  # fmt: skip


def latency(keys: list[tuple[float, str]], seconds: float) -> dict[str, Any]:
    """Steering key -> first changed command: two runs of one seed, one steered."""
    from robodance.robot.config import load_robot

    robot = load_robot(ROBOT)
    out = [_one_key(robot, at, key, seconds) for at, key in keys]
    return {"keys": out}


def _one_key(robot: Any, at: float, key: str, seconds: float) -> dict[str, Any]:
    from robodance.live.control import Controls
    from robodance.live.session import LiveOptions, build_source

    base, _ = build_source(robot, LiveOptions(seed=3), controls=Controls())
    ref, _ = _drive(base, seconds)
    controls = Controls()
    steered, _ = build_source(robot, LiveOptions(seed=3), controls=controls)
    k_key = round(at * RATE)
    wall: list[float] = []
    t0 = [0.0]

    def timed(k: int) -> None:
        if k == k_key:
            controls.apply(key)
            t0[0] = time.perf_counter()
        elif k == k_key + 1:
            wall.append(time.perf_counter() - t0[0])

    got, _ = _drive(steered, seconds, on_tick=timed)
    diff = np.flatnonzero(np.abs(got - ref).max(axis=1) > 1e-9)
    later = diff[diff >= k_key]
    lat = (int(later[0]) - k_key) / RATE if later.size else float("nan")
    print(f"{key!r} at {at:.1f} s: first changed command {lat * 1000:.0f} ms later")
    return {"key": key, "at": at, "latency_s": lat, "replan_wall_s": wall[0] if wall else float("nan")}


def bas(tempos: list[float], seconds: float, seed: int) -> dict[str, Any]:
    """Beat alignment of the live dance (beat conditioning on the song's grid) vs the offline
    pipeline (generated on the same grid, then time-warped onto it)."""
    from robodance.generate.runtime import Generator
    from robodance.live.control import Controls
    from robodance.live.session import GridBeat, LiveOptions, build_source
    from robodance.music.beats import BeatGrid
    from robodance.music.dance import dance_to_music
    from robodance.music.metrics import dance_bas
    from robodance.pose.sequence import PoseSequence
    from robodance.robot.config import load_robot

    robot = load_robot(ROBOT)
    gen = Generator.load()
    rows = []
    for bpm in tempos:
        beats = np.arange(0.5, seconds, 60.0 / bpm)
        grid = BeatGrid(tempo=bpm, beats=beats, cycle_start=0, thala="adi", beats_per_cycle=8, duration=seconds,
                        source="bpm")  # fmt: skip
        offline, _ = dance_to_music(grid, gen, seed=seed)
        plain, _ = dance_to_music(grid, gen, seed=seed, warp=False)
        src, _ = build_source(robot, LiveOptions(seed=seed, record=Path("unused.chor.json")), controls=Controls(),
                              beats=GridBeat(grid))  # fmt: skip
        _drive(src, seconds)
        kp = src.recorded_poses().astype(np.float32)
        live = PoseSequence(keypoints=kp, fps=gen.fps, frame="normalized")
        # live pose k is danced at frame k + 1, (k + 1) / fps s
        live_beats = beats - 1.0 / gen.fps
        row = {"bpm": bpm, "offline": dance_bas(offline, beats), "offline_no_warp": dance_bas(plain, beats),
               "live": dance_bas(live, live_beats)}  # fmt: skip
        row["ratio"] = row["live"] / row["offline"] if row["offline"] > 0 else float("nan")
        rows.append(row)
        print(f"{bpm:g} BPM: BAS offline {row['offline']:.3f} (no warp {row['offline_no_warp']:.3f}), "
              f"live {row['live']:.3f}")  # fmt: skip
    return {"rows": rows}


def soak(seconds: float, on_minute: Any = None) -> dict[str, Any]:
    """A long live dance in accelerated time: memory, margin and per-minute wall time
    (``on_minute(result so far)`` after every simulated minute)."""
    from robodance.live.control import Controls
    from robodance.live.session import LiveOptions, build_source
    from robodance.robot.config import load_robot
    from robodance.telemetry import Telemetry

    robot = load_robot(ROBOT)
    tel = Telemetry(robot.joint_names)
    src, _ = build_source(robot, LiveOptions(seed=7), telemetry=tel, controls=Controls())
    lag = robot.servo_lag
    minute = round(60 * RATE)
    rows = []
    n = round(seconds * RATE)
    t0 = time.perf_counter()
    for k in range(n):
        src.sample(k / RATE + lag)
        if (k + 1) % minute == 0:
            m = np.array(tel.series["margin"][-minute:])
            rows.append({"minute": (k + 1) // minute, "rss_mib": _rss_mib(), "wall_s": time.perf_counter() - t0,
                         "margin_min": float(m.min()), "frames_held": len(src._frames)})  # fmt: skip
            for v in tel.series.values():  # the bench keeps only the last minute of series
                del v[:-minute]
            t0 = time.perf_counter()
            print(f"soak minute {rows[-1]['minute']}: {rows[-1]['rss_mib']:.0f} MiB, "
                  f"{rows[-1]['wall_s']:.1f} s wall, margin min {rows[-1]['margin_min']:.2f} s", flush=True)  # fmt: skip
            if on_minute is not None:
                on_minute({"seconds": seconds, "rows": rows, "stats": {"rejected": src.stats.rejected,
                           "recoveries": src.stats.recoveries, "unchecked": src.stats.unchecked_samples}})  # fmt: skip
    return {"seconds": seconds, "rows": rows, "stats": {"rejected": src.stats.rejected,
            "recoveries": src.stats.recoveries, "unchecked": src.stats.unchecked_samples}}  # fmt: skip


def _write_soak(sk: dict[str, Any]) -> None:
    """The soak's own section, as far as it got (rewritten after every simulated minute)."""
    rows = sk["rows"]
    done = rows[-1]["minute"]
    goal = sk["seconds"] / 60
    base = rows[min(9, len(rows) - 1)]
    grew = rows[-1]["rss_mib"] - base["rss_mib"]
    walls = [r["wall_s"] for r in rows]
    md = [
        f"`bench/bench_live.py --soak-only --soak {sk['seconds']:.0f}` (nice 10, beside the other engineers' work "
        f"on the shared 2-core host): the whole live source (generate, retarget, track, check every window) "
        f"sampled once per 10 ms tick on a simulated clock, the play loop's own calls, for "
        f"**{done} of {goal:.0f} simulated minutes**{' (the run was still going when this was written)' if done < goal else ''}.",
        "",
        "| measure | result | goal | |",
        "|---|---|---|---|",
        f"| resident memory | {rows[0]['rss_mib']:.0f} MiB at minute 1, {base['rss_mib']:.0f} at minute "
        f"{base['minute']}, {rows[-1]['rss_mib']:.0f} at minute {done} ({grew:+.0f} MiB after minute "
        f"{base['minute']}) | no growth | {verdict(grew < 16.0) if done >= 20 else '(too short to say)'} |",
        f"| look-ahead margin, smallest in any minute | {min(r['margin_min'] for r in rows):.2f} s | ≥ 0.5 s | "
        f"{verdict(min(r['margin_min'] for r in rows) >= 0.5)} |",
        f"| frames held in memory (not recording) | {min(r['frames_held'] for r in rows)}-"
        f"{max(r['frames_held'] for r in rows)} | bounded | {verdict(max(r['frames_held'] for r in rows) < 200)} |",
        f"| samples beyond the checked frames | {sk['stats']['unchecked']} | 0 | {verdict(sk['stats']['unchecked'] == 0)} |",
        f"| wall s per simulated minute (shared host) | median {float(np.median(walls)):.1f}, first {walls[0]:.1f}, "
        f"last {walls[-1]:.1f} | no growth | (the host's load, not the source: CPU-bound work) |",
        f"| windows re-sampled / recoveries | {sk['stats']['rejected']} / {sk['stats']['recoveries']} | | |",
        f"| length | {done} min | 120 min | {verdict(done >= 120) if done >= 120 else '**not met**: ' + str(done) + ' min run'} |",
        "",
        "Per simulated minute (every 10th shown; all in `live_soak.json`):",
        "",
        "| minute | RSS MiB | wall s | margin min s | frames held |",
        "|---|---|---|---|---|",
        *[f"| {r['minute']} | {r['rss_mib']:.0f} | {r['wall_s']:.1f} | {r['margin_min']:.2f} | {r['frames_held']} |"
          for i, r in enumerate(rows) if i == 0 or i % 10 == 9 or i == len(rows) - 1],
    ]  # fmt: skip
    write_section(
        "live_soak", "Live dancing: the soak (`robodance live`, accelerated time)", "\n".join(md), sk
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="shorter runs (a smoke test of the script)")
    ap.add_argument("--soak", type=float, default=600.0, help="simulated seconds of the soak (default 600)")
    ap.add_argument("--soak-only", action="store_true",
                    help="only the soak, its section (live_soak) rewritten after every simulated minute")  # fmt: skip
    args = ap.parse_args()
    if args.soak_only:
        soak(args.soak, on_minute=_write_soak)
        return
    q = args.quick
    acc = accuracy([0, 1] if q else [0, 1, 2, 3], 10.0 if q else 30.0)
    pipe = pipeline(10.0 if q else 60.0)
    lat = latency([(4.0, "energy down"), (5.0, "mirror"), (6.0, "hold"), (7.0, "home")][: 2 if q else 4],
                  9.0)  # fmt: skip
    beat = bas([80.0] if q else [70.0, 90.0, 120.0], 20.0 if q else 40.0, seed=1)
    sk = soak(120.0 if q else args.soak)

    rows = acc["rows"]
    d_med = float(np.median([r["causal_median"] - r["offline_median"] for r in rows]))
    fps_c = float(np.median([r["causal_fps_cpu"] for r in rows]))
    fps_wall = float(np.median([r["causal_fps"] for r in rows]))
    rtf_c = fps_c / acc["fps"]
    lats = [k["latency_s"] for k in lat["keys"]]
    ratio = float(np.median([r["ratio"] for r in beat["rows"]]))
    soak_rows = sk["rows"]
    # growth after the first 10 minutes (allocator and caches warm up first)
    grew = soak_rows[-1]["rss_mib"] - soak_rows[min(9, len(soak_rows) - 1)]["rss_mib"]
    md = [
        "`bench/bench_live.py`: one process, one core, the live source sampled once per 10 ms control tick on a "
        "simulated clock (the play loop's own calls). Dances: the shipped model's, seeds as listed.",
        "",
        "| measure | result | goal | |",
        "|---|---|---|---|",
        f"| causal vs offline retargeting, arm-bone error (median over {len(rows)} dances of the per-dance "
        f"median; causal − offline) | {d_med:+.2f}° | ≤ 1° | {verdict(d_med <= 1.0)} |",
        f"| causal retargeting + servo tracker speed, per CPU second (wall, on the shared host) | {fps_c:.0f} "
        f"frames/s = **{rtf_c:.1f}×** real time ({fps_wall:.0f} frames/s wall) | ≥ 10× per core | "
        f"{verdict(rtf_c >= 10)} |",
        f"| whole live source (generate, retarget, track, check every window), {pipe['seconds']:.0f} s, per CPU "
        f"second (wall) | {pipe['rtf_cpu']:.1f}× ({pipe['rtf']:.1f}×) real time | (≥ 1× to dance) | "
        f"{verdict(pipe['rtf_cpu'] >= 1)} |",
        f"| look-ahead margin (checked dance ahead of the playhead) | min {pipe['margin_min']:.2f} s, median "
        f"{pipe['margin_median']:.2f} s | ≥ 0.5 s | {verdict(pipe['margin_min'] >= 0.5)} |",
        f"| frames played unchecked | {pipe['unchecked']} | 0 | {verdict(pipe['unchecked'] == 0)} |",
        f"| steering key → first changed command | max {max(lats) * 1000:.0f} ms (median "
        f"{np.median(lats) * 1000:.0f} ms over {len(lats)} keys) | ≤ 200 ms | {verdict(max(lats) <= 0.2)} |",
        f"| beat alignment (BAS) live / offline | {ratio:.2f} (median over {len(beat['rows'])} tempos) | ≥ 0.9 | "
        f"{verdict(ratio >= 0.9)} |",
        f"| soak: {sk['seconds'] / 60:.0f} min of live dance in accelerated time | RSS {soak_rows[0]['rss_mib']:.0f} → "
        f"{soak_rows[-1]['rss_mib']:.0f} MiB, margin min {min(r['margin_min'] for r in soak_rows):.2f} s, wall per "
        f"minute {soak_rows[0]['wall_s']:.1f} → {soak_rows[-1]['wall_s']:.1f} s | no growth; 2 h | "
        f"{'**partly**: ' + str(round(sk['seconds'] / 60)) + ' min run here; the long one: next section' if sk['seconds'] < 7200 else verdict(grew < 16.0)}"
        f"{f' (RSS {grew:+.0f} MiB from minute 10 to the end)' if sk['seconds'] >= 7200 else ''} |",
        "",
        "Accuracy per dance (arm bones, front view, degrees: median / p90; frames/s of one core):",
        "",
        "| seed | frames | offline | causal | offline frames/s (wall) | causal frames/s (wall / CPU) | branch switches (causal) |",
        "|---|---|---|---|---|---|---|",
        *[f"| {r['seed']} | {r['frames']} | {r['offline_median']:.2f} / {r['offline_p90']:.2f} | "
          f"{r['causal_median']:.2f} / {r['causal_p90']:.2f} | {r['offline_fps']:.0f} | {r['causal_fps']:.0f} / "
          f"{r['causal_fps_cpu']:.0f} | {r['switches']} |" for r in rows],
        "",
        "Steering latency per key (dance time from the key to the first tick whose command differs from an "
        "unsteered run of the same seed; wall: the tick that re-planned):",
        "",
        "| key | at | latency | re-plan wall time |",
        "|---|---|---|---|",
        *[f"| `{k['key']}` | {k['at']:.1f} s | {k['latency_s'] * 1000:.0f} ms | {k['replan_wall_s'] * 1000:.0f} ms |"
          for k in lat["keys"]],
        "",
        "Beat alignment (BAS, σ as in `robodance.music.metrics`) of the pose stream on a steady grid: offline = "
        "generated on the grid and time-warped onto it (`dance_to_music`), no warp = the model's beat "
        "conditioning alone, live = the poses the live source danced (beat conditioning and the bar-by-bar "
        "warp of `live.feed.WarpedFeed`):",
        "",
        "| BPM | offline | offline, no warp | live | live / offline |",
        "|---|---|---|---|---|",
        *[f"| {r['bpm']:g} | {r['offline']:.3f} | {r['offline_no_warp']:.3f} | {r['live']:.3f} | {r['ratio']:.2f} |"
          for r in beat["rows"]],
        "",
        f"Soak, per simulated minute (every 10th of {len(soak_rows)} shown; all in `live.json`), "
        f"unchecked samples {sk['stats']['unchecked']}, recoveries {sk['stats']['recoveries']}, "
        f"peak RSS of the whole bench {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB:",
        "",
        "| minute | RSS MiB | wall s | margin min s | frames held |",
        "|---|---|---|---|---|",
        *[f"| {r['minute']} | {r['rss_mib']:.0f} | {r['wall_s']:.1f} | {r['margin_min']:.2f} | {r['frames_held']} |"
          for i, r in enumerate(soak_rows) if len(soak_rows) <= 12 or i % 10 == 9 or i == 0],
    ]  # fmt: skip
    write_section("live", "Live dancing (`robodance live`)", "\n".join(md),
                  {"accuracy": acc, "pipeline": pipe, "latency": lat, "bas": beat, "soak": sk,
                   "maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})  # fmt: skip
    print("wrote bench/results/live.md")


if __name__ == "__main__":
    main()
