"""Runs and sweeps of slidefric-gpu (README.md, "Python")."""

from os import PathLike
from typing import Any, Mapping, Sequence, Union

__version__: str

Overrides = Union[Mapping[str, Any], Sequence[str], None]
Path = Union[str, PathLike]

class SlidefricError(Exception):
    """A config, keyword, file or run that slidefric refuses; the message
    names the key, the value and the fix."""

def resolve(config: Path | None = None, *, text: str | None = None,
            set: Overrides = None) -> dict[str, Any]:
    """The resolved parameters of a config (reduced units)."""

def run(config: Path | None = None, *, text: str | None = None,
        set: Overrides = None, backend: str = "cpu",
        precision: str | None = None, adapter: str | None = None,
        threads: int | None = None, out: Path | None = None,
        overwrite: bool = False, resume: bool = False,
        checkpoint_every: float | None = None) -> dict[str, Any]:
    """Runs one slider: status, steps_done, wall_time, warnings, summary
    (summary.json) and timeseries (timeseries.csv's columns as numpy
    arrays: float64, but junctions int64 and collecting bool)."""

def sweep(config: Path, *, out: Path, set: Overrides = None,
          backend: str = "cpu", threads: int | None = None,
          resume: bool = False, overwrite: bool = False,
          shard: tuple[int, int] | None = None) -> dict[str, Any]:
    """Runs a sweep into out: completed, failed, skipped, runs (runs.csv's
    columns: index, point, replica, seed, mu_d_windows and steps as int64
    arrays, the other numbers float64, numpy masked arrays where a failed
    run has none; id, status and error as lists of str, None where empty)
    and sweep (sweep.json)."""
