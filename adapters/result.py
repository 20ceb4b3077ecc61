"""Result: what every engine returns — a time-series DataFrame plus metadata.

Time-series columns (one row per sample):
  ``time`` [s]; ``kinetic_energy`` [J] (free grains, translational + rotational) when recorded;
  ``coordination`` (mean contacts per free grain) when recorded; and for each recorded body ``b``:
  ``fx_b, fy_b, fz_b`` [N] (sum of contact forces on it, gravity excluded), ``contacts_b``, and with
  ``body_states`` ``x_b, y_b, z_b, vx_b, vy_b, vz_b, wx_b, wy_b, wz_b``.
  Positions are unwrapped (continuous across periodic boundaries); velocities are at t = s·dt (YADE's
  leap-frog half-step velocities are synchronised by its driver); ``contacts_b`` and ``coordination``
  count plane contacts too.  Snapshot positions are unwrapped as well.  Engines may add metadata keys
  (YADE: ``realized_contacts``, ``known_differences``; LIGGGHTS: ``notes``).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .formats import read_result, write_result

if TYPE_CHECKING:                 # pandas costs ≈ 0.25 s to import: only a run that reads the DataFrame pays it
    import pandas as pd

__all__ = ["Result", "body_columns"]


def body_columns(body: int, states: bool) -> list[str]:
    cols = [f"fx_{body}", f"fy_{body}", f"fz_{body}", f"contacts_{body}"]
    if states:
        cols += [f"{q}_{body}" for q in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")]
    return cols


class Result:
    """One finished engine run: ``timeseries`` (a pandas DataFrame, one row per sample), ``metadata`` and
    ``snapshots`` (e.g. "positions" (S, N, 3), "times" (S,)).

    metadata keys (all engines, written by :meth:`adapters.base.Engine.run_metadata`): engine, version,
    precision, options and source_fingerprint (the engine's identity), wall_time (s), steps,
    particle_count, scene_hash, scene_name, contact_model (the options the engine actually realized),
    effects, deviations (list of differences from the requested scene when the closest realizable option
    was run), complete, input_files.

    A Result made :meth:`from_rows` (the in-process reference engine) builds its DataFrame on first access
    of ``timeseries``; :attr:`series` reads single columns as arrays without building it (nor importing
    pandas), which is all a short run such as ``dragbench collide`` needs.
    """

    def __init__(self, timeseries: "pd.DataFrame", metadata: dict, snapshots: dict[str, np.ndarray] | None = None):
        self._frame = timeseries
        self._rows: list[dict] | None = None
        self._columns: list[str] | None = None
        self.metadata = metadata
        self.snapshots = {} if snapshots is None else snapshots

    @classmethod
    def from_rows(cls, rows: list[dict], columns: list[str], metadata: dict,
                  snapshots: dict[str, np.ndarray] | None = None) -> "Result":
        """The Result whose ``timeseries`` is ``pd.DataFrame(rows, columns=columns)`` (one dict per sample),
        built when first read."""
        result = cls(None, metadata, snapshots)
        result._rows, result._columns = rows, list(columns)
        return result

    @property
    def timeseries(self) -> "pd.DataFrame":
        if self._frame is None:
            import pandas as pd

            self._frame = pd.DataFrame(self._rows, columns=self._columns)
            self._rows = None           # the frame holds the data now; keep one copy
        return self._frame

    @timeseries.setter
    def timeseries(self, frame: "pd.DataFrame") -> None:
        self._frame, self._rows = frame, None

    @property
    def series(self) -> Mapping[str, np.ndarray]:
        """The time series as a read-only mapping column name → 1-D array (the DataFrame's columns, in order)."""
        return _Series(self)

    def _column(self, name: str) -> np.ndarray:
        if self._frame is not None or self._rows is None:
            return self.timeseries[name].to_numpy()
        if name not in self._columns:
            raise KeyError(name)
        return np.array([row.get(name, math.nan) for row in self._rows]) if self._rows else np.array([], float)

    def _column_names(self) -> list[str]:
        return list(self._columns) if self._frame is None and self._rows is not None else list(self.timeseries.columns)

    @property
    def engine(self) -> str:
        return self.metadata.get("engine", "?")

    def body_force(self, body: int) -> np.ndarray:
        """(S, 3) force samples on one recorded body."""
        cols = self.series
        return np.column_stack([cols[f"fx_{body}"], cols[f"fy_{body}"], cols[f"fz_{body}"]])

    def __repr__(self) -> str:
        rows = len(self._rows) if self._frame is None and self._rows is not None else len(self.timeseries)
        return (f"Result(engine={self.engine!r}, samples={rows}, columns={self._column_names()!r}, "
                f"snapshots={sorted(self.snapshots)!r})")

    def save(self, directory: str | os.PathLike) -> Path:
        """Write the result's files atomically (:func:`adapters.formats.write_result`)."""
        return write_result(directory, self.timeseries.to_csv(index=False), self.metadata, self.snapshots)

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "Result":
        """The Result saved in ``directory`` by :meth:`save` (:func:`adapters.formats.read_result`)."""
        return cls(*read_result(directory))


class _Series(Mapping):
    """:attr:`Result.series`: columns as arrays, read on demand."""

    def __init__(self, result: Result):
        self._result = result

    def __getitem__(self, name: str) -> np.ndarray:
        return self._result._column(name)

    def __iter__(self):
        return iter(self._result._column_names())

    def __len__(self) -> int:
        return len(self._result._column_names())
