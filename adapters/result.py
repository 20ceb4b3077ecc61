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

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["Result", "body_columns"]


def body_columns(body: int, states: bool) -> list[str]:
    cols = [f"fx_{body}", f"fy_{body}", f"fz_{body}", f"contacts_{body}"]
    if states:
        cols += [f"{q}_{body}" for q in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")]
    return cols


@dataclass
class Result:
    """One finished engine run.

    metadata keys (all engines, written by :meth:`adapters.base.Engine.run_metadata`): engine, version,
    precision, options and source_fingerprint (the engine's identity), wall_time (s), steps,
    particle_count, scene_hash, scene_name, contact_model (the options the engine actually realized),
    effects, deviations (list of differences from the requested scene when the closest realizable option
    was run), complete, input_files.
    """
    timeseries: pd.DataFrame
    metadata: dict
    snapshots: dict[str, np.ndarray] = field(default_factory=dict)  #: e.g. "positions" (S, N, 3), "times" (S,)

    @property
    def engine(self) -> str:
        return self.metadata.get("engine", "?")

    def body_force(self, body: int) -> np.ndarray:
        """(S, 3) force samples on one recorded body."""
        return self.timeseries[[f"fx_{body}", f"fy_{body}", f"fz_{body}"]].to_numpy()

    def save(self, directory: str | os.PathLike) -> Path:
        """Write the result's files atomically (see :func:`adapters.io.save_result`)."""
        from .io import save_result

        return save_result(self, directory)

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "Result":
        """The Result saved in ``directory`` by :meth:`save` (see :func:`adapters.io.load_result`)."""
        from .io import load_result

        return load_result(directory)
