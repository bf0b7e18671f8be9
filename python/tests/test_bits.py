"""The bits: a Python Simulation against the command line, across thread counts, and through
checkpoints (in both directions)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import SEED, SHORT_SET, SHORT_STEPS, assert_same_particles, run_cli, short_config

import biofilm_dpd as bd


@pytest.fixture(scope="module")
def straight() -> bd.Simulation:
    """The short fig2 of seed SEED advanced to its end in one call."""
    sim = bd.Simulation(short_config(), seed=SEED)
    sim.advance(SHORT_STEPS)
    return sim


def test_same_bits_as_the_cli(cli_run, straight):
    cli = bd.Simulation.resume(cli_run)
    assert cli.step == straight.step == SHORT_STEPS
    assert cli.config == straight.config
    assert cli.inoculated and straight.inoculated
    p = straight.particles()
    assert_same_particles(p, cli.particles())
    assert straight.observables() == cli.observables()
    assert straight.time == pytest.approx(2.0)
    # The biofilm was inoculated and grew, so growth and spreading ran.
    assert 8 < int((p["kind"] == bd.KINDS.index("biofilm")).sum()) == straight.observables()["biofilm_count"]


def test_the_cli_run_matches_its_own_observables(cli_run, straight):
    last = bd.read_run(cli_run, pandas=False).observables
    assert int(last["step"][-1]) == SHORT_STEPS
    assert int(last["biofilm_count"][-1]) == straight.observables()["biofilm_count"]
    assert last["biomass_total"][-1] == pytest.approx(straight.observables()["biomass_total"], abs=1e-6)


def test_fields_are_the_cli_fields(cli_run):
    """The fields averaged over an output interval equal those of fields/<step>.csv."""
    sim = bd.Simulation(short_config(), seed=SEED)
    sim.advance(200)
    first = sim.fields()
    assert first["samples"] == 20
    sim.advance(100)
    mine = sim.fields()
    assert mine["samples"] == 10
    theirs = bd.read_run(cli_run, pandas=False).fields(SHORT_STEPS)
    assert set(theirs) == set(mine) - {"samples"}
    nx, ny = sim.config["output.bins"]
    for name, values in theirs.items():
        assert mine[name].shape == values.shape == ((ny, nx) if values.ndim == 2 else values.shape)
        assert np.allclose(mine[name], values, rtol=0, atol=1e-4), name
    # Cleared by the call: with no sample since, the current state is sampled once.
    assert sim.fields()["samples"] == 1


def test_threads_give_the_same_bits(straight):
    two = bd.Simulation(short_config(), seed=SEED, threads=2)
    two.advance(SHORT_STEPS)
    assert two.threads == 2
    assert_same_particles(two.particles(), straight.particles())


def test_chunks_give_the_same_bits(straight):
    sim = bd.Simulation(short_config(), seed=SEED)
    for steps in [1, 7, 92, 0, 130, 70]:
        sim.advance(steps)
    assert sim.step == SHORT_STEPS
    assert_same_particles(sim.particles(), straight.particles())


def test_checkpoint_resume_advance_equals_straight(tmp_path, straight):
    sim = bd.Simulation(short_config(), seed=SEED)
    sim.advance(130)
    written = sim.checkpoint(tmp_path / "at130.json")
    assert written == tmp_path / "at130.json"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    resumed = bd.Simulation.resume(written, threads=2)
    assert resumed.step == 130
    assert_same_particles(resumed.particles(), sim.particles())
    resumed.advance(SHORT_STEPS - 130)
    assert_same_particles(resumed.particles(), straight.particles())
    assert resumed.observables() == straight.observables()


def test_the_cli_resumes_a_python_checkpoint(cli, cli_run, tmp_path, straight):
    """A checkpoint written from Python into a copy of the CLI's run directory, at step 200: the
    CLI's --resume goes on to step 300 with the same bits as Python straight."""
    run = tmp_path / "run"
    shutil.copytree(cli_run, run)
    sim = bd.Simulation(short_config(), seed=SEED)
    sim.advance(200)
    assert sim.checkpoint(run) == run / "checkpoint.json"
    assert json.loads((run / "checkpoint.json").read_text())["step"] == 200
    run_cli(cli, "run", "--resume", str(run), "--threads", "1")
    assert_same_particles(bd.Simulation.resume(run).particles(), straight.particles())


def test_particles_are_a_snapshot(straight):
    sim = bd.Simulation(short_config(), seed=SEED)
    p = sim.particles()
    x0 = p["x"].copy()
    sim.advance(5)
    assert np.array_equal(p["x"], x0)
    p["x"][:] = 0.0
    assert not np.array_equal(sim.particles()["x"], p["x"])
    # The Vec copied out of the state is handed to numpy as the array's buffer, not copied again.
    assert p["x"].base is not None and not p["x"].flags.owndata
    assert list(p) == ["id", "kind", *bd.FLOAT_FIELDS]
    assert np.array_equal(p["id"], np.arange(len(sim), dtype=np.uint32))
    assert p["kind"].dtype == np.uint8 and p["id"].dtype == np.uint32


def test_observables_are_the_csv_columns(straight):
    obs = straight.observables()
    assert list(obs) == list(bd.OBSERVABLES_COLUMNS)
    assert obs["step"] == straight.step and obs["time"] == straight.time
    assert isinstance(obs["biofilm_count"], int) and isinstance(obs["temperature"], float)
