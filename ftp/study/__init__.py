"""Studies: where is a task fault tolerant? Sweeps of task placement and arm design.

``ftp sweep SWEEP.toml --out DIR`` plans and certifies every point of a grid
of tasks on Dask and draws the answer:

- :mod:`ftp.study.spec`: the sweep file (template task, ``[set]``,
  ``[[vary]]``), validated; the grid's points as tasks.
- :mod:`ftp.study.point`: one point, planned on a worker.
- :mod:`ftp.study.store`: the resume store (points done, by content hash).
- :mod:`ftp.study.engine`: the Dask engine (cluster, retries, as completed).
- :mod:`ftp.study.run`: a sweep run and ``sweep.csv``.
- :mod:`ftp.study.maps`: ``map.png``.

The names below are imported on first use, so that ``import ftp.study``
loads neither Dask nor the planner.
"""

import typing as _typing
from importlib import import_module as _import_module

if _typing.TYPE_CHECKING:
    from .run import SweepResult, run_sweep
    from .spec import Axis, Sweep, SweepPoint, load_sweep, parse_sweep

_LAZY = {
    "Axis": ".spec",
    "Sweep": ".spec",
    "SweepPoint": ".spec",
    "load_sweep": ".spec",
    "parse_sweep": ".spec",
    "SweepResult": ".run",
    "run_sweep": ".run",
}

__all__ = ["Axis", "Sweep", "SweepPoint", "SweepResult", "load_sweep", "parse_sweep", "run_sweep"]


def __getattr__(name: str) -> _typing.Any:
    """A public name, imported from its submodule on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(_import_module(module, __name__), name)
