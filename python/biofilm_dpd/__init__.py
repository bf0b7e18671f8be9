"""Python interface of biofilm-dpd: 2D dissipative particle dynamics of biofilm growth in channel
flow (Xu et al., PRE 83, 066702, 2011).

- ``Config``: a validated configuration (``Config.preset("fig2")``, ``Config.from_toml(path)``),
  read and changed by dotted key (``cfg["dpd.dt"] = 0.005``) with the command line's checks.
- ``Simulation``: steps a configuration bit for bit as ``biofilm-dpd run`` does; snapshots of
  particles, binned fields and observables as numpy arrays; checkpoints the command line resumes.
- ``read_run(dir)``: a run directory written by ``biofilm-dpd run`` as numpy arrays (or pandas
  DataFrames when pandas is installed).

Units are the reduced DPD units of the crate (r_c = m = k_B T = 1); times are measured from
inoculation (negative during equilibration).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from ._biofilm_dpd import (
    FIELDS_COLUMNS,
    FLOAT_FIELDS,
    KINDS,
    MORPHOLOGY_COLUMNS,
    OBSERVABLES_COLUMNS,
    Config,
    Simulation,
    __version__,
    presets,
)

__all__ = [
    "Config",
    "Simulation",
    "Run",
    "read_run",
    "presets",
    "KINDS",
    "FLOAT_FIELDS",
    "FIELDS_COLUMNS",
    "OBSERVABLES_COLUMNS",
    "MORPHOLOGY_COLUMNS",
    "__version__",
]

PathLike = Union[str, "Path"]

#: The value columns of ``fields/<step>.csv`` (those after ix, iy, x, y).
_FIELD_VALUES = tuple(c for c in FIELDS_COLUMNS if c not in ("ix", "iy", "x", "y"))


def _pandas(wanted: Optional[bool]) -> Any:
    """The pandas module when it is wanted (None: when installed), else None."""
    if wanted is False:
        return None
    try:
        import pandas  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        if wanted:
            raise
        return None
    return pandas


def _column(values: List[str]) -> np.ndarray:
    """A CSV column as int64 when every value is an integer, else float64, else str."""
    try:
        return np.array([int(v) for v in values], dtype=np.int64)
    except ValueError:
        pass
    try:
        return np.array([float(v) for v in values], dtype=np.float64)
    except ValueError:
        return np.array(values, dtype=str)


def _read_csv(path: Path) -> Dict[str, np.ndarray]:
    """A CSV file with a header as a dict of column name -> 1-D numpy array."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path}: empty file, expected a header line")
        rows = [row for row in reader if row]
    for n, row in enumerate(rows):
        if len(row) != len(header):
            raise ValueError(f"{path}: malformed line {n + 2}: {len(row)} fields, header has {len(header)}")
    columns = list(zip(*rows)) if rows else [() for _ in header]
    return {name: _column(list(values)) for name, values in zip(header, columns)}


@dataclass
class Run:
    """A run directory written by ``biofilm-dpd run`` (see ``read_run``).

    Attributes:
        path: the directory.
        config: its configuration (``config.toml``).
        manifest: ``manifest.json`` (version, git commit, seed, threads, times), or {}.
        observables: ``observables.csv``, one row per output (and the initial state).
        morphology: ``morphology.csv`` of a growth run, else None.
        fragments, events: ``fragments.csv`` and ``events.csv`` of a deformable-biofilm run,
            else None.
        steps: the output steps (the names of ``fields/<step>.csv``), sorted.
        pandas: whether tables are pandas DataFrames (else dicts of numpy arrays).
    """

    path: Path
    config: Config
    manifest: Dict[str, Any]
    observables: Any
    morphology: Any
    fragments: Any
    events: Any
    steps: List[int]
    pandas: bool = False
    _pd: Any = field(default=None, repr=False, compare=False)

    @property
    def times(self) -> np.ndarray:
        """The times of the output steps from inoculation [time]."""
        dt, eq = self.config["dpd.dt"], self.config["run.equilibration"]
        return np.array(self.steps, dtype=np.int64) * dt - eq

    def _step(self, step: Optional[int]) -> int:
        if not self.steps:
            raise FileNotFoundError(f"{self.path / 'fields'}: no outputs")
        if step is None:
            return self.steps[-1]
        if step not in self.steps:
            raise KeyError(f"no output at step {step} in {self.path}; steps: {self.steps}")
        return step

    def _file(self, folder: str, step: Optional[int]) -> Path:
        path = self.path / folder / f"{self._step(step):09d}.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file")
        return path

    def fields(self, step: Optional[int] = None) -> Dict[str, np.ndarray]:
        """The binned fields of output ``step`` (default: the last) as 2-D float64 arrays of
        shape (ny, nx) (``output.bins`` = [nx, ny]; row iy, column ix), with ``x`` (nx,) and
        ``y`` (ny,) the bin centres, as ``Simulation.fields()`` returns them (without
        ``samples``). The CSV holds 4 to 6 decimals."""
        path = self._file("fields", step)
        table = _read_csv(path)
        nx, ny = self.config["output.bins"]
        if len(table["ix"]) != nx * ny:
            raise ValueError(f"{path}: {len(table['ix'])} bins, expected {nx} x {ny} (output.bins)")
        out = {name: table[name].astype(np.float64).reshape(ny, nx) for name in _FIELD_VALUES}
        out["x"] = table["x"][:nx].astype(np.float64)
        out["y"] = table["y"][::nx].astype(np.float64)
        return out

    def particles(self, step: Optional[int] = None) -> Any:
        """The particle snapshot of output ``step`` (default: the last), in id order: ``id``,
        ``kind`` (uint8 codes, 0 fluid, 1 biofilm, 2 wall: ``KINDS[code]``), ``x``, ``y``,
        ``vx``, ``vy`` and the carried scalars, as a DataFrame or a dict of numpy arrays. The
        CSV holds 5 decimals for positions and velocities, 6 for the scalars."""
        path = self._file("particles", step)
        table = _read_csv(path)
        codes = {name: code for code, name in enumerate(KINDS)}
        table["id"] = table["id"].astype(np.uint32)
        table["kind"] = np.array([codes[k] for k in table["kind"]], dtype=np.uint8)
        return self._pd.DataFrame(table) if self.pandas else table

    def thickness(self, step: Optional[int] = None) -> Any:
        """COMSTAT's thickness distribution of output ``step`` (growth runs): per image column
        its centre ``x`` and ``thickness`` [r_c]."""
        table = _read_csv(self._file("thickness", step))
        return self._pd.DataFrame(table) if self.pandas else table


def read_run(dir: PathLike, pandas: Optional[bool] = None) -> Run:
    """Reads the run directory ``dir`` (written by ``biofilm-dpd run``).

    Tables (observables, morphology, particles, ...) are pandas DataFrames when pandas is
    installed and ``pandas`` is not False (True requires it), else dicts of column name ->
    1-D numpy array. Fields are always dicts of 2-D numpy arrays. Raises FileNotFoundError
    naming the path when ``dir`` is not a run directory (no ``config.toml``).
    """
    path = Path(dir)
    config_file = path / "config.toml"
    if not config_file.is_file():
        what = "no config.toml" if path.is_dir() else "no such directory"
        raise FileNotFoundError(f"{path} is not a run directory: {what}")
    pd = _pandas(pandas)

    def table(name: str, required: bool = False) -> Any:
        file = path / name
        if not file.is_file():
            if required:
                raise FileNotFoundError(f"{file}: no such file")
            return None
        return pd.read_csv(file) if pd is not None else _read_csv(file)

    manifest_file = path / "manifest.json"
    manifest = json.loads(manifest_file.read_text()) if manifest_file.is_file() else {}
    fields_dir = path / "fields"
    steps = sorted(int(p.stem) for p in fields_dir.glob("*.csv") if p.stem.isdigit()) if fields_dir.is_dir() else []
    return Run(
        path=path,
        config=Config.from_toml(config_file),
        manifest=manifest,
        observables=table("observables.csv", required=True),
        morphology=table("morphology.csv"),
        fragments=table("fragments.csv"),
        events=table("events.csv"),
        steps=steps,
        pandas=pd is not None,
        _pd=pd,
    )
