"""Shared fixtures: the command-line binary, a short fig2 and a fresh CLI run directory of it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import biofilm_dpd as bd

REPO = Path(__file__).resolve().parents[2]

#: A short fig2 (1 time unit of equilibration, 2 of growth: 300 steps, inoculated at step 100,
#: the biofilm grows from 8 to about 30 particles), with an output every time unit.
SHORT = {
    "run.equilibration": 1,
    "run.duration": 2,
    "output.panel_times": [],
    "output.interval": 1,
}
SHORT_SET = ["run.equilibration=1", "run.duration=2", "output.panel_times=[]", "output.interval=1"]
SHORT_STEPS = 300
SEED = 3


def cli_path() -> Path | None:
    """The biofilm-dpd binary: $BIOFILM_DPD_BIN, else <repo>/target/release, else
    $CARGO_TARGET_DIR/release."""
    candidates = []
    if os.environ.get("BIOFILM_DPD_BIN"):
        candidates.append(Path(os.environ["BIOFILM_DPD_BIN"]))
    candidates.append(REPO / "target" / "release" / "biofilm-dpd")
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "biofilm-dpd")
    return next((c for c in candidates if c.is_file() and os.access(c, os.X_OK)), None)


@pytest.fixture(scope="session")
def cli() -> Path:
    path = cli_path()
    if path is None:
        pytest.skip(
            "no biofilm-dpd binary: build it with `cargo build --release` (or set BIOFILM_DPD_BIN)"
        )
    return path


def run_cli(cli: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Runs the binary with `args`; its stdout and stderr as text."""
    done = subprocess.run([str(cli), *args], capture_output=True, text=True, timeout=300)
    if check and done.returncode != 0:
        raise AssertionError(f"biofilm-dpd {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return done


def cli_error(cli: Path, *args: str) -> str:
    """The one-line error the binary prints for `args` (without its "error: " prefix)."""
    done = run_cli(cli, *args, check=False)
    assert done.returncode == 2, done
    line = done.stderr.strip()
    assert line.startswith("error: "), line
    return line[len("error: ") :]


@pytest.fixture(scope="session")
def cli_run(cli: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh run directory of the short fig2 written by the command line (seed SEED, 2 threads)."""
    out = tmp_path_factory.mktemp("cli") / "fig2"
    sets = [a for s in SHORT_SET for a in ("--set", s)]
    run_cli(cli, "run", "fig2", "--out", str(out), "--seed", str(SEED), "--threads", "2", *sets)
    return out


def short_config() -> bd.Config:
    cfg = bd.Config.preset("fig2")
    cfg.update(SHORT)
    return cfg


def assert_same_particles(a: dict, b: dict) -> None:
    """Every array of two particle snapshots equal bit for bit."""
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        assert a[name].shape == b[name].shape, name
        # The bytes: NaN-safe, and tells -0.0 from 0.0.
        assert a[name].tobytes() == b[name].tobytes(), name
        assert np.array_equal(a[name], b[name]), name
