"""The Chung & Ooi (2011) data file (validation/data/chung_ooi_2011.yaml): inputs, expected values, tolerances.

Apart from :mod:`validation.compare.chung_ooi` so that a reader of one constant (``dragbench collide
--plane`` needs ``rigid_plane_young_factor``) does not import the suite's analysis and pandas with it.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["DATA_FILE", "load_data"]

DATA_FILE = Path(__file__).resolve().parents[1] / "data" / "chung_ooi_2011.yaml"


def load_data(path: str | Path | None = None) -> dict:
    """The Chung & Ooi inputs, expected values and tolerances (YAML)."""
    import yaml

    with open(path or DATA_FILE) as fh:
        return yaml.safe_load(fh)
