#!/usr/bin/env python3
"""Step cost of biofilm-dpd against system size and thread count.

Runs the `poiseuille` channel (pure DPD, walls, body force) at sizes from the paper channel
(50 x 20, 4,400 particles) to 1250 x 198 (1,000,000 particles), with 1 and 2 threads, and prints
nanoseconds per particle-step (medians of R repetitions), the cost relative to the smallest
channel, and the speed-up of 2 threads over 1 (of the medians, and of each repetition: the
thread counts alternate within a repetition). Standard library only; uses the timing of
compare.py (two runs that differ only in length, so start-up cancels).

  python3 benches/lammps/scaling.py [--reps 3] [--threads 1,2] [--sizes 50x20,1250x198]

The wall layers are relaxed for 0.2 instead of 2 time units (`geometry.wall_relaxation`), which
shortens the set-up of the large boxes and does not change the cost of a step; the body force is
0.02 (20 / W)^2, so that every channel flows at the paper channel's speed.
"""

import argparse
import statistics
import tempfile
from pathlib import Path

from compare import find_ours, run_ours

SIZES = ["50x20", "250x40", "500x98", "1250x198"]
# Particle-steps per timed run: enough for a few seconds at ~200 ns per particle-step.
WORK = 2.0e7
# At least this many steps per run (a fifth of them in the short run): in the largest channel
# the set-up (about 5 s at 10^6 particles) varies by about 0.5 s from run to run, which 15 timed
# steps (the old minimum) could not outweigh; 80 timed steps, about 10 s, can.
MIN_STEPS = 100


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3, help="repetitions per row (default 3)")
    ap.add_argument("--threads", default="1,2", help="thread counts (default 1,2)")
    ap.add_argument("--sizes", default=",".join(SIZES), help="channels LxW (default: all)")
    ap.add_argument("--build", action="store_true", help="run cargo build --release first")
    ap.add_argument("--seed", type=int, default=4928)
    args = ap.parse_args()
    binary = find_ours(args.build)
    threads = [int(t) for t in args.threads.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for size in args.sizes.split(","):
            length, width = (float(v) for v in size.split("x"))
            particles = round(4 * length * (width + 2))
            steps = max(MIN_STEPS, round(WORK / particles))
            short = max(MIN_STEPS // 5, steps // 5)
            # The body force scales as 1/W^2 so that the centre-line speed stays that of the
            # paper channel (g = 0.02 at W = 20, about 4 r_c / time).
            run_args = ["poiseuille",
                        "--set", f"geometry.length={length:g}",
                        "--set", f"geometry.width={width:g}",
                        "--set", f"dpd.body_force={0.02 * (20.0 / width) ** 2:.6g}",
                        "--set", "geometry.wall_relaxation=0.2"]
            # The thread counts alternate within each repetition, so that the machine's drift
            # (several per cent within minutes on a shared VM) falls on all of them alike.
            costs = {t: [] for t in threads}
            for rep in range(args.reps):
                for t in threads:
                    secs, n, _ = run_ours(binary, run_args, t, steps, short, args.seed, work)
                    costs[t].append(secs / n / particles * 1e9)
                    print(f"rep {rep + 1} {size:>9} {particles:>9} particles {t} thr "
                          f"{costs[t][-1]:7.1f} ns/particle-step", flush=True)
            for t in threads:
                c = costs[t]
                # Speed-up of each repetition against the one-thread run of the same repetition.
                pairs = [a / b for a, b in zip(costs[1], c)] if 1 in costs and t != 1 else []
                rows.append((size, particles, t, statistics.median(c), min(c), max(c), pairs))
    base = {t: next(r[3] for r in rows if r[2] == t) for t in threads}
    print()
    print("| channel | particles | threads | ns / particle-step | vs smallest | speed-up | spread | "
          "speed-up per repetition |")
    print("|---|---|---|---|---|---|---|---|")
    for size, particles, t, cost, lo, hi, pairs in rows:
        one = next((r[3] for r in rows if r[0] == size and r[2] == 1), None)
        speedup = f"{one / cost:.2f}" if one and t != 1 else ""
        each = ", ".join(f"{q:.2f}" for q in pairs)
        print(f"| {size} | {particles:,} | {t} | {cost:.1f} | {cost / base[t]:.2f} | {speedup} | "
              f"{lo:.1f}-{hi:.1f} | {each} |")


if __name__ == "__main__":
    main()
