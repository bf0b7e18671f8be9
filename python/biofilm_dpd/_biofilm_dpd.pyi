"""Type stubs of the extension module biofilm_dpd._biofilm_dpd (built from python/src)."""

from __future__ import annotations

import os
import pathlib
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy.typing as npt
from typing_extensions import final

_Value = Union[bool, int, float, str, Sequence[Union[bool, int, float, str]]]
_Path = Union[str, os.PathLike[str]]

__all__ = [
    "Config",
    "Simulation",
    "presets",
    "KINDS",
    "FLOAT_FIELDS",
    "OBSERVABLES_COLUMNS",
    "MORPHOLOGY_COLUMNS",
    "FIELDS_COLUMNS",
    "__version__",
]

__version__: str
#: Names of the particle kinds by code: ("fluid", "biofilm", "wall").
KINDS: Tuple[str, ...]
#: The float64 particle arrays, in order: x, y, vx, vy, fx, fy, then the carried scalars.
FLOAT_FIELDS: Tuple[str, ...]
#: Columns of observables.csv (the keys of Simulation.observables()).
OBSERVABLES_COLUMNS: Tuple[str, ...]
#: Columns of morphology.csv.
MORPHOLOGY_COLUMNS: Tuple[str, ...]
#: Columns of fields/<step>.csv.
FIELDS_COLUMNS: Tuple[str, ...]

def presets() -> List[Tuple[str, str]]:
    """The presets: (name, one-line description) pairs, as `biofilm-dpd presets` lists them."""

@final
class Config:
    """A resolved and validated run configuration (what `biofilm-dpd config` prints).

    Read and change a parameter by dotted key: ``cfg["dpd.dt"]``, ``cfg["dpd.dt"] = 0.005``.
    A change goes through the command line's ``--set key=value`` path: the same range checks,
    ``ValueError`` with the same message, nothing changed after an error. A str value is passed
    as written (TOML where it parses as TOML, else a string), as ``--set`` takes it. An unknown
    key raises ``KeyError``.
    """

    def __new__(cls) -> Config:
        """The default configuration (the paper's parameters, a channel without biofilm)."""
    @staticmethod
    def preset(name: str) -> Config:
        """The preset called ``name``; ``ValueError`` naming the presets otherwise."""
    @staticmethod
    def load(spec: str) -> Config:
        """A preset by name, or else a TOML file by path (the command line's CONFIG argument)."""
    @staticmethod
    def from_toml(path: _Path) -> Config:
        """The TOML file at ``path``, validated. ``FileNotFoundError`` naming the path when it is
        missing; ``ValueError`` naming the path, line and key for invalid contents."""
    @staticmethod
    def from_str(text: str, source: str = "<string>") -> Config:
        """A TOML document given as text; ``source`` names it in error messages."""
    def to_toml(self) -> str:
        """The fully resolved TOML (every key)."""
    def copy(self) -> Config:
        """An independent copy."""
    def keys(self) -> List[str]:
        """Every dotted key that holds a value, in the order of ``to_toml()``."""
    def update(self, items: Union[Mapping[str, _Value], Iterable[Tuple[str, _Value]]]) -> None:
        """Sets several dotted keys at once (like several ``--set``); ranges are checked on the
        result, so keys that must change together can. On error nothing changes."""
    def __getitem__(self, key: str, /) -> Any:
        """The value at a dotted key: float, int, bool, str or list (a section as a dict)."""
    def __setitem__(self, key: str, value: _Value, /) -> None:
        """Sets a dotted key as ``--set key=value`` does (``ValueError`` with the command line's
        message when out of range, ``KeyError`` when unknown); a key fitted to it (panel times
        past a shorter ``run.duration``) is told in a ``UserWarning``."""
    def __contains__(self, key: str, /) -> bool: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str]]:
        """Pickles as its TOML."""
    def __copy__(self) -> Config: ...
    def __deepcopy__(self, memo: Any, /) -> Config: ...

@final
class Simulation:
    """A running simulation: the same bits as ``biofilm-dpd run`` for the same configuration
    and seed, for any number of threads.

    ``seed`` replaces ``config["seed"]`` when given; ``advance`` runs on ``threads`` threads
    with the GIL released.
    """

    def __new__(cls, config: Config, seed: Optional[int] = None, threads: int = 1) -> Simulation: ...
    @staticmethod
    def resume(path: _Path, threads: int = 1, overrides: Optional[Sequence[str]] = None) -> Simulation:
        """The simulation of a checkpoint file, or of a run directory's checkpoint.json;
        ``overrides`` are ``key=value`` strings as ``--set`` takes on resume (only run.duration
        and output.* may change)."""
    def advance(self, steps: int) -> None:
        """Advances by ``steps`` time steps, sampling the binned fields every
        ``output.sample_every`` steps (counted from the start). ``RuntimeError`` when a step
        fails the health test."""
    @property
    def time(self) -> float:
        """Time from inoculation (negative during equilibration)."""
    @property
    def step(self) -> int:
        """Steps taken since the start."""
    @property
    def threads(self) -> int:
        """Worker threads of ``advance`` (settable; results do not depend on it)."""
    @threads.setter
    def threads(self, threads: int) -> None: ...
    @property
    def config(self) -> Config:
        """A copy of the configuration being run."""
    @property
    def inoculated(self) -> bool:
        """Whether the biofilm has been inoculated."""
    def domain(self) -> Dict[str, Tuple[Any, Any]]:
        """The box: origin, length and periodic per axis."""
    def __len__(self) -> int:
        """Number of particles."""
    def particles(self) -> Dict[str, npt.NDArray[Any]]:
        """A snapshot (a copy, owned by numpy) of the particles in id order: ``id`` (uint32),
        ``kind`` (uint8 codes into ``KINDS``), then float64 arrays named by ``FLOAT_FIELDS``."""
    def fields(self) -> Dict[str, Any]:
        """The binned fields averaged over the samples since the last call (the current state
        when there are none), then forgotten: 2-D float64 arrays (ny, nx) named by the value
        columns of ``FIELDS_COLUMNS``, ``x`` (nx,) and ``y`` (ny,) bin centres, and ``samples``."""
    def observables(self) -> Dict[str, Union[int, float]]:
        """The observables of the current state, keyed by ``OBSERVABLES_COLUMNS``."""
    def checkpoint(self, path: _Path) -> pathlib.Path:
        """Writes the state atomically to ``path`` (or ``path/checkpoint.json`` for a
        directory) in the format ``biofilm-dpd run --resume`` reads; returns the file."""
