#!/usr/bin/env python3
"""Side-by-side timing of LAMMPS and biofilm-dpd on the same 2D DPD systems.

Runs each LAMMPS deck in this folder and the matching biofilm-dpd run alternately, R times, at
each thread count, and prints the medians: timesteps/s, particle-steps/s and the ratio
biofilm-dpd / LAMMPS (> 1: biofilm-dpd is faster). Standard library only.

  LMP=/path/to/lmp python3 benches/lammps/compare.py [--reps 3] [--steps 2000] [--threads 1,2]
      [--fig4]

LAMMPS time: the "Loop time of X on P procs for N steps with M atoms" line of the timed run
(set-up and the warm-up run excluded). biofilm-dpd time: wall clock of two processes that differ
only in run length, rate = (N_long - N_short) / (t_long - t_short), so start-up (set-up of the
relaxed box, config, output) cancels. See README.md in this folder.

With --fig4, each repetition also runs the whole fig4 preset on two threads (t = 500 after 50 of
equilibration, outputs and panels included: the issue's wall-time target) and prints its wall
time beside what LAMMPS, at the channel speed measured in the same repetition, takes for the
same number of steps of pure DPD (no substrate, no biofilm, no output): the host's speed and
the target measured together.
"""

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DT = 0.01
# Steps of the fig4 preset: 50 of equilibration and 500 of growth, dt = 0.01.
FIG4_STEPS = 55_000

# case -> (LAMMPS deck, biofilm-dpd arguments after `run`, particle count)
CASES = {
    "channel": (
        "channel_dpd.in",
        ["poiseuille"],
        4400,
    ),
    "box_tdpd": (
        "box_tdpd.in",
        [
            "equilibrium",
            "--set", "geometry.length=50",
            "--set", "geometry.width=22",
            "--set", "substrate.enabled=true",
        ],
        4400,
    ),
}

LOOP_RE = re.compile(
    r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms"
)

INSTALL_HINT = """LAMMPS not found at {path}.
Install it (with DPD-BASIC, DPD-MESO and OPENMP) outside git, e.g. from the repo root:
  python3 -m venv .venv-lammps && .venv-lammps/bin/pip install lammps mpich
or point LMP at an existing binary: LMP=/path/to/lmp python3 benches/lammps/compare.py"""


def find_lmp():
    path = Path(os.environ.get("LMP", ".venv-lammps/bin/lmp"))
    if not path.is_absolute():
        path = ROOT / path
    if not path.is_file() or not os.access(path, os.X_OK):
        sys.exit(INSTALL_HINT.format(path=path))
    return path


def find_ours(build):
    if os.environ.get("BIOFILM_DPD"):
        return Path(os.environ["BIOFILM_DPD"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    if not target.is_absolute():
        target = ROOT / target
    binary = target / "release" / "biofilm-dpd"
    if build or not binary.is_file():
        print(f"building {binary} (cargo build --release)", file=sys.stderr)
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return binary


def run_lammps(lmp, deck, threads, mode, steps, warm, seed, workdir):
    """One LAMMPS run; returns (seconds, steps, atoms) of the timed run."""
    log = workdir / "log.lammps"
    cmd = [str(lmp)]
    if mode == "omp" and threads > 1:
        cmd += ["-sf", "omp", "-pk", "omp", str(threads)]
    cmd += [
        "-in", str(HERE / deck), "-log", str(log), "-screen", "none", "-nocite",
        "-var", "seed", str(seed), "-var", "warm", str(warm), "-var", "nsteps", str(steps),
    ]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads if mode == "omp" else 1))
    if mode == "mpi":
        mpirun = lmp.parent / "mpirun"
        cmd = [str(mpirun if mpirun.exists() else "mpirun"), "-np", str(threads)] + cmd
    res = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True)
    text = log.read_text() if log.exists() else ""
    loops = LOOP_RE.findall(text)
    if res.returncode != 0 or not loops:
        sys.exit(f"LAMMPS failed ({' '.join(cmd)}):\n{res.stdout[-2000:]}{res.stderr[-2000:]}"
                 f"{text[-2000:]}")
    secs, _procs, nsteps, atoms = loops[-1]
    return float(secs), int(nsteps), int(atoms)


def run_ours_once(binary, args, threads, nsteps, seed, workdir):
    """One biofilm-dpd process of nsteps steps; returns (wall seconds, steps done)."""
    out = workdir / f"ours-{nsteps}"
    shutil.rmtree(out, ignore_errors=True)
    duration = f"{nsteps * DT:.6g}"
    cmd = [str(binary), "run", *args,
           "--set", f"run.duration={duration}",
           "--set", f"output.interval={duration}",
           "--set", "output.particles=false",
           "--seed", str(seed), "--threads", str(threads), "--out", str(out)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"biofilm-dpd failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
    rows = (out / "observables.csv").read_text().strip().splitlines()
    done = int(rows[-1].split(",")[0])
    shutil.rmtree(out, ignore_errors=True)
    return wall, done


def run_ours(binary, args, threads, steps, short, seed, workdir):
    """Steady-state seconds for `steps` steps: long run minus short run."""
    t_long, n_long = run_ours_once(binary, args, threads, short + steps, seed, workdir)
    t_short, n_short = run_ours_once(binary, args, threads, short, seed, workdir)
    if t_long <= t_short:
        sys.exit(f"biofilm-dpd: the {n_long}-step run ({t_long:.2f} s) was not slower than the "
                 f"{n_short}-step run ({t_short:.2f} s); machine too noisy, raise --steps")
    return t_long - t_short, n_long - n_short, n_long / t_long


def run_fig4(binary, workdir):
    """Wall seconds of `biofilm-dpd run fig4 --threads 2` (outputs and panels included)."""
    out = workdir / "fig4"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [str(binary), "run", "fig4", "--threads", "2", "--out", str(out)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"biofilm-dpd failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
    shutil.rmtree(out, ignore_errors=True)
    return wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3, help="repetitions per case (default 3)")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps (default 2000)")
    ap.add_argument("--warm", type=int, default=200,
                    help="LAMMPS warm-up steps, and biofilm-dpd's short run (default 200)")
    ap.add_argument("--threads", default="1,2", help="thread counts (default 1,2)")
    ap.add_argument("--cases", default=",".join(CASES), help=f"subset of {','.join(CASES)}")
    ap.add_argument("--mpi", action="store_true",
                    help="also time LAMMPS with mpirun -np T (1 thread each) for each T > 1")
    ap.add_argument("--build", action="store_true",
                    help="run cargo build --release first even if the binary exists")
    ap.add_argument("--seed", type=int, default=4928)
    ap.add_argument("--fig4", action="store_true",
                    help="also time the fig4 preset on two threads in each repetition")
    opt = ap.parse_args()

    lmp = find_lmp()
    ours = find_ours(opt.build)
    threads = [int(t) for t in opt.threads.split(",")]
    cases = [c.strip() for c in opt.cases.split(",")]
    for c in cases:
        if c not in CASES:
            sys.exit(f"unknown case {c!r}; known: {', '.join(CASES)}")
    configs = [(t, "serial" if t == 1 else "omp") for t in threads]
    if opt.mpi:
        configs += [(t, "mpi") for t in threads if t > 1]

    print(f"# LAMMPS: {lmp}\n# biofilm-dpd: {ours}\n# {opt.reps} reps, {opt.steps} timed "
          f"steps, dt = {DT}; load average at start {os.getloadavg()[0]:.2f}", flush=True)
    results = {}  # (case, threads, mode) -> {"lmp": [steps/s], "ours": [steps/s]}
    fig4 = []  # (fig4 wall s, LAMMPS channel steps/s on one thread in the same repetition)
    loads = []
    with tempfile.TemporaryDirectory(prefix="lammps-compare-") as tmp:
        work = Path(tmp)
        for rep in range(opt.reps):
            for case in cases:
                deck, args, particles = CASES[case]
                for t, mode in configs:
                    r = results.setdefault((case, t, mode), {"lmp": [], "ours": []})
                    seed = opt.seed + rep
                    order = ["lmp", "ours"] if rep % 2 == 0 else ["ours", "lmp"]
                    for who in order:
                        loads.append(os.getloadavg()[0])
                        if who == "lmp":
                            secs, n, atoms = run_lammps(lmp, deck, t, mode, opt.steps,
                                                        opt.warm, seed, work)
                            if atoms != particles:
                                sys.exit(f"{deck}: {atoms} atoms, expected {particles}")
                        else:
                            secs, n, gross = run_ours(ours, args, t, opt.steps, opt.warm,
                                                      seed, work)
                        r[who].append(n / secs)
                        extra = f", {gross:.1f} with start-up" if who == "ours" else ""
                        print(f"rep {rep + 1} {case:9s} {t} thr {mode:6s} {who:4s} "
                              f"{n / secs:8.1f} steps/s{extra}  (load {loads[-1]:.2f})",
                              file=sys.stderr, flush=True)
            if opt.fig4:
                wall = run_fig4(ours, work)
                lmp_channel = results.get(("channel", 1, "serial"), {"lmp": [None]})["lmp"][-1]
                fig4.append((wall, lmp_channel))
                print(f"rep {rep + 1} fig4 2 thr: {wall:.1f} s", file=sys.stderr, flush=True)

    print()
    head = ("| case | threads | LAMMPS steps/s | biofilm-dpd steps/s | LAMMPS particle-steps/s "
            "| biofilm-dpd particle-steps/s | ours/LAMMPS |")
    print(head)
    print("|" + "---|" * 7)
    for (case, t, mode), r in results.items():
        n = CASES[case][2]
        lm, om = statistics.median(r["lmp"]), statistics.median(r["ours"])
        label = {"serial": f"{t}", "omp": f"{t} (LAMMPS OpenMP)", "mpi": f"{t} (LAMMPS MPI)"}
        print(f"| {case} | {label[mode]} | {lm:.0f} | {om:.0f} | {lm * n / 1e6:.2f} M "
              f"| {om * n / 1e6:.2f} M | {om / lm:.2f} |")
    print(f"\nmedians of {opt.reps}; spread (min-max steps/s):")
    for (case, t, mode), r in results.items():
        print(f"  {case} {t} {mode}: LAMMPS {min(r['lmp']):.0f}-{max(r['lmp']):.0f}, "
              f"biofilm-dpd {min(r['ours']):.0f}-{max(r['ours']):.0f}")
    if fig4:
        walls = [w for w, _ in fig4]
        print(f"\nfig4 on two threads ({FIG4_STEPS} steps, outputs and panels): median "
              f"{statistics.median(walls):.1f} s ({min(walls):.1f}-{max(walls):.1f}); target < 30 s")
        paired = [(w, l) for w, l in fig4 if l]
        if paired:
            lammps = [FIG4_STEPS / l for _, l in paired]
            print(f"LAMMPS pair dpd, one thread, the same {FIG4_STEPS} steps of the channel without "
                  f"substrate (at its speed in the same repetition): median "
                  f"{statistics.median(lammps):.0f} s; LAMMPS / fig4: "
                  f"{statistics.median([a / w for a, (w, _) in zip(lammps, paired)]):.2f}")
        else:
            print("(run the channel case on one thread for the LAMMPS time of the same steps)")
    print(f"load average (1 min) during runs: {min(loads):.2f}-{max(loads):.2f}, "
          f"now {os.getloadavg()[0]:.2f}; {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
