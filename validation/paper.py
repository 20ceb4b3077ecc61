"""The paper's grain material and set-up, read once from validation/data/paper_table1.yaml.

Hilton & Tordesillas, Phys. Rev. E 88, 062203 (2013), Table I (E, ν, e, ρ, intruder depth and radii, grain
radius, friction angles) and the text beside it (g, the ±10 % diameter spread, speeds, 1 s transient, 10 s
total).  Code that needs the paper's material uses :data:`PAPER` instead of writing the numbers out again.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DATA_FILE", "PaperSetup", "load_paper", "PAPER"]

DATA_FILE = Path(__file__).resolve().parent / "data" / "paper_table1.yaml"


@dataclass(frozen=True)
class PaperSetup:
    """Table I of Hilton & Tordesillas (2013) plus the set-up stated in its text (SI units, angles in deg)."""
    young: float
    poisson: float
    restitution: float
    density: float
    intruder_depth: float
    intruder_radii: tuple[float, ...]
    grain_radius: float
    friction_angles: tuple[float, ...]
    gravity: float
    radius_spread: float
    speeds: tuple[float, float]
    transient: float
    total_time: float

    @property
    def highest_speed(self) -> float:
        """The fastest intruder speed the paper ran [m/s]."""
        return max(self.speeds)

    def elastic(self) -> dict[str, float]:
        """young, poisson and density as keyword arguments (e.g. for CollisionSpec or Material)."""
        return {"young": self.young, "poisson": self.poisson, "density": self.density}


@functools.lru_cache(maxsize=4)
def load_paper(path: str | Path | None = None) -> PaperSetup:
    """Read the paper's parameters from ``path`` (default :data:`DATA_FILE`)."""
    import yaml

    with open(path or DATA_FILE) as fh:
        raw = yaml.safe_load(fh)
    fields = PaperSetup.__dataclass_fields__
    missing = [k for k in fields if k not in raw]
    if missing:
        raise ValueError(f"{path or DATA_FILE}: missing {', '.join(missing)}")
    values = {k: (tuple(float(x) for x in raw[k]) if isinstance(raw[k], list) else float(raw[k])) for k in fields}
    return PaperSetup(**values)


#: the paper's parameters (Table I)
PAPER = load_paper()
