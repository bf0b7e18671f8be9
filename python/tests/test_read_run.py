"""read_run on a fresh run directory of the command line."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SEED, SHORT_STEPS

import biofilm_dpd as bd


def test_arrays(cli_run):
    run = bd.read_run(cli_run, pandas=False)
    assert not run.pandas
    assert run.path == cli_run
    assert run.config["seed"] == SEED and run.config["run.duration"] == 2.0
    assert run.manifest["seed"] == SEED and run.manifest["threads"] == 2
    assert run.steps == [100, 200, 300]
    assert np.allclose(run.times, [0.0, 1.0, 2.0])
    # observables: the initial row and one per output.
    assert list(run.observables) == list(bd.OBSERVABLES_COLUMNS)
    assert run.observables["step"].tolist() == [0, 100, 200, 300]
    assert run.observables["step"].dtype == np.int64 and run.observables["time"].dtype == np.float64
    # morphology: a row every time unit from inoculation.
    assert list(run.morphology) == list(bd.MORPHOLOGY_COLUMNS)
    assert run.morphology["time"].tolist() == [0.0, 1.0, 2.0]
    assert run.fragments is None and run.events is None
    nx, ny = run.config["output.bins"]
    fields = run.fields(200)
    assert set(fields) == set(bd.FIELDS_COLUMNS) - {"ix", "iy"}
    for name, values in fields.items():
        assert values.shape == {"x": (nx,), "y": (ny,)}.get(name, (ny, nx)), name
    assert np.all(np.diff(fields["x"]) > 0) and np.all(np.diff(fields["y"]) > 0)
    # The walls fill the bottom and top rows, the biofilm sits on the lower wall.
    assert fields["frac_wall"][0].mean() == pytest.approx(1.0) and fields["frac_wall"][ny // 2].max() == 0.0
    assert fields["frac_biofilm"][: ny // 4].sum() > 0 and fields["frac_biofilm"][ny // 2 :].sum() == 0
    assert run.fields()["c_s"].shape == (ny, nx)  # the last output by default


def test_particles_are_the_checkpoint_to_the_printed_digits(cli_run):
    run = bd.read_run(cli_run, pandas=False)
    p = run.particles(SHORT_STEPS)
    assert list(p) == ["id", "kind", "x", "y", "vx", "vy", *bd.FLOAT_FIELDS[6:]]
    exact = bd.Simulation.resume(cli_run).particles()
    assert np.array_equal(p["id"], exact["id"]) and np.array_equal(p["kind"], exact["kind"])
    for name in ["x", "y", "vx", "vy"]:
        assert np.allclose(p[name], exact[name], rtol=0, atol=5.01e-6), name
    for name in bd.FLOAT_FIELDS[6:]:
        assert np.allclose(p[name], exact[name], rtol=0, atol=5.01e-7), name
    t = run.thickness(SHORT_STEPS)
    assert list(t) == ["x", "thickness"] and t["thickness"].max() > 0


def test_pandas(cli_run):
    pd = pytest.importorskip("pandas")
    run = bd.read_run(cli_run)
    assert run.pandas
    assert isinstance(run.observables, pd.DataFrame) and list(run.observables.columns) == list(bd.OBSERVABLES_COLUMNS)
    assert isinstance(run.morphology, pd.DataFrame) and len(run.morphology) == 3
    p = run.particles()
    assert isinstance(p, pd.DataFrame) and len(p) == len(bd.Simulation.resume(cli_run))
    assert p["kind"].dtype == np.uint8
    assert isinstance(run.fields()["c_s"], np.ndarray)


def test_not_a_run_directory(tmp_path, cli_run):
    with pytest.raises(FileNotFoundError, match=f"{tmp_path} is not a run directory"):
        bd.read_run(tmp_path)
    with pytest.raises(FileNotFoundError, match="nope"):
        bd.read_run(tmp_path / "nope")
    with pytest.raises(KeyError, match="no output at step 7"):
        bd.read_run(cli_run, pandas=False).fields(7)
