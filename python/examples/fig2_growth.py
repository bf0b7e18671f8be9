# %% [markdown]
# # Fig. 2: growth of a non-deformable biofilm (k4 = 2, g = 0.02)
#
# Runs the `fig2` preset from Python for a while, records the number of biofilm particles as
# it grows, and plots that count against time beside the binned substrate field c_s at the
# end. Run it as a script (`python fig2_growth.py --duration 40 --out fig2_growth.png`) or cell
# by cell in an editor that knows `# %%` cells.

# %%
import argparse
import sys

import matplotlib

matplotlib.use("Agg")  # write files; no display needed
import matplotlib.pyplot as plt
import numpy as np

import biofilm_dpd as bd

parser = argparse.ArgumentParser(description="Grow the fig2 biofilm and plot its count and c_s.")
parser.add_argument("--duration", type=float, default=40.0, help="time to run after inoculation [time]")
parser.add_argument(
    "--equilibration", type=float, default=None, help="time before inoculation (default: the preset's 50)"
)
parser.add_argument("--every", type=float, default=1.0, help="time between records of the count [time]")
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--out", default="fig2_growth.png", help="the PNG to write")
# Inside a notebook sys.argv holds the kernel's arguments: use the defaults there.
args = parser.parse_args([] if "ipykernel" in sys.modules else None)

# %% The configuration: the preset, shortened to the time asked for.
cfg = bd.Config.preset("fig2")
changes = {"run.duration": args.duration, "output.panel_times": []}
if args.equilibration is not None:
    changes["run.equilibration"] = args.equilibration
cfg.update(changes)  # checked as `biofilm-dpd run fig2 --set ...` checks them
print(cfg)

# %% Equilibrate, then grow, recording the biofilm count every `--every` time units.
sim = bd.Simulation(cfg, seed=args.seed, threads=args.threads)
dt = cfg["dpd.dt"]
sim.advance(round(cfg["run.equilibration"] / dt))
chunk = max(1, round(args.every / dt))
end = round((cfg["run.equilibration"] + cfg["run.duration"]) / dt)
times, counts = [sim.time], [sim.observables()["biofilm_count"]]
while sim.step < end:
    if sim.step + chunk >= end:
        sim.fields()  # forget the samples so far: the field plotted averages the last chunk
    sim.advance(min(chunk, end - sim.step))
    obs = sim.observables()
    times.append(sim.time)
    counts.append(obs["biofilm_count"])
print(f"t = {sim.time:.1f}: {counts[-1]} biofilm particles, biomass {obs['biomass_total']:.2f}")

# %% The substrate field, averaged over the last chunk, and the count against time.
field = sim.fields()
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.6), gridspec_kw={"width_ratios": [1, 1.6]})
left.plot(times, counts, marker=".")
left.set_xlabel("time from inoculation")
left.set_ylabel("biofilm particles")
left.set_title("growth")
x, y = field["x"], field["y"]
image = right.pcolormesh(x, y, field["c_s"], shading="nearest", cmap="viridis", vmin=0, vmax=1)
biofilm = field["frac_biofilm"] > 0.5
if biofilm.any():  # the biofilm's outline
    right.contour(x, y, biofilm.astype(float), levels=[0.5], colors="white", linewidths=0.8)
right.set_aspect("equal")
right.set_xlabel("x")
right.set_ylabel("y")
right.set_title(f"substrate c_s at t = {sim.time:.0f} ({field['samples']} samples)")
fig.colorbar(image, ax=right, label="c_s")
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print(f"wrote {args.out}; biofilm bins: {int(np.count_nonzero(biofilm))}")
