"""Errors: the same messages as the command line, and the Python exception types."""

from __future__ import annotations

import pickle
import re

import pytest
from conftest import cli_error, short_config

import biofilm_dpd as bd


def test_unknown_preset_names_the_presets(cli):
    names = [name for name, _ in bd.presets()]
    assert "fig2" in names and "fig7" in names
    with pytest.raises(ValueError) as e:
        bd.Config.load("nope")
    assert str(e.value) == cli_error(cli, "config", "nope")
    with pytest.raises(ValueError) as e:
        bd.Config.preset("nope")
    assert str(e.value) == cli_error(cli, "config", "nope")
    assert str(e.value).endswith("presets: " + ", ".join(names))


def test_out_of_range_is_the_cli_message(cli):
    cfg = bd.Config.preset("fig2")
    for key, value, text in [("dpd.dt", 5, "5"), ("dpd.dt", -0.5, "-0.5"), ("output.bins", [0, 30], "[0,30]")]:
        with pytest.raises(ValueError) as e:
            cfg[key] = value
        assert str(e.value) == cli_error(cli, "run", "fig2", "--out", "/nonexistent/x", "--set", f"{key}={text}")
    assert str(e.value).startswith("invalid config: output.bins")
    assert cfg == bd.Config.preset("fig2"), "a refused change changes nothing"
    with pytest.raises(ValueError, match=re.escape("invalid config: dpd.dt = 5 is out of range; allowed: (0, 0.1]")):
        cfg["dpd.dt"] = 5


def test_values_that_must_change_together():
    cfg = bd.Config.preset("fig2")
    # sigma^2 = 2 gamma kbt (fluctuation-dissipation): neither changes alone.
    with pytest.raises(ValueError, match="dpd.sigma"):
        cfg["dpd.gamma"] = 8.0
    cfg.update({"dpd.gamma": 8.0, "dpd.sigma": 4.0})
    assert cfg["dpd.gamma"] == 8.0 and cfg["dpd.sigma"] == 4.0
    cfg.update([("run.duration", 2), ("output.panel_times", [1.5])])
    assert cfg["run.duration"] == 2.0 and cfg["output.panel_times"] == [1.5]


def test_a_shorter_run_drops_late_panel_times_with_the_cli_warning(cli):
    cfg = bd.Config.preset("fig2")
    with pytest.warns(UserWarning) as caught:
        cfg["run.duration"] = 100
    assert cfg["output.panel_times"] == [40.0, 80.0]
    assert len(caught) == 1
    message = str(caught[0].message)
    assert message.startswith("output.panel_times 120.0, 160.0 lie past run.duration = 100"), message


def test_unknown_key(cli):
    cfg = bd.Config.preset("fig2")
    with pytest.raises(KeyError) as e:
        cfg["dpd.nope"] = 1
    assert e.value.args[0] == cli_error(cli, "run", "fig2", "--out", "/nonexistent/x", "--set", "dpd.nope=1")
    with pytest.raises(KeyError, match="dpd.nope"):
        cfg["dpd.nope"]
    with pytest.raises(KeyError, match="dpd.dt.x"):
        cfg["dpd.dt.x"]
    assert "dpd.dt" in cfg and "dpd.nope" not in cfg


def test_missing_and_invalid_toml_files_are_named(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(FileNotFoundError, match=re.escape(str(missing))):
        bd.Config.from_toml(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text("[dpd]\ndt = 5\n")
    with pytest.raises(ValueError, match=re.escape("invalid config: dpd.dt = 5 is out of range")):
        bd.Config.from_toml(bad)
    bad.write_text("[dpd]\ndt = \"fast\"\n")
    with pytest.raises(ValueError, match=re.escape(f"invalid config {bad} line 2 (key `dpd.dt`)")):
        bd.Config.from_toml(bad)
    bad.write_text("[dpd]\nnope = 1\n")
    with pytest.raises(ValueError, match="nope"):
        bd.Config.from_toml(bad)


def test_simulation_errors(tmp_path):
    with pytest.raises(ValueError, match="threads"):
        bd.Simulation(short_config(), threads=0)
    with pytest.raises(FileNotFoundError, match=re.escape(str(tmp_path))):
        bd.Simulation.resume(tmp_path)
    (tmp_path / "checkpoint.json").write_text("{}")
    with pytest.raises(ValueError, match="invalid checkpoint"):
        bd.Simulation.resume(tmp_path)
    sim = bd.Simulation(short_config())
    sim.advance(10)
    sim.checkpoint(tmp_path)
    with pytest.raises(ValueError, match="invalid resume"):
        bd.Simulation.resume(tmp_path, overrides=["dpd.dt=0.005"])
    longer = bd.Simulation.resume(tmp_path, overrides=["run.duration=3"])
    assert longer.config["run.duration"] == 3.0


def test_config_values_and_round_trip(tmp_path):
    cfg = bd.Config.preset("fig2")
    assert cfg["dpd.dt"] == 0.01 and isinstance(cfg["dpd.dt"], float)
    assert cfg["seed"] == 1 and isinstance(cfg["seed"], int)
    assert cfg["biofilm.enabled"] is True
    assert cfg["geometry.kind"] == "channel"
    assert cfg["output.bins"] == [60, 30]
    assert cfg["dpd"]["dt"] == 0.01
    assert "dpd.dt" in cfg.keys() and len(cfg.keys()) > 50
    other = cfg.copy()
    other["dpd.dt"] = 0.005
    other["geometry.kind"] = "channel"
    other["biofilm.spreading"] = "paper"
    assert other["dpd.dt"] == 0.005 and cfg["dpd.dt"] == 0.01 and other != cfg
    path = tmp_path / "c.toml"
    path.write_text(other.to_toml())
    assert bd.Config.from_toml(path) == other == bd.Config.from_str(other.to_toml())
    assert bd.Config.load(str(path)) == other
    assert "dpd.dt=0.01" in repr(cfg)
    assert pickle.loads(pickle.dumps(other)) == other
