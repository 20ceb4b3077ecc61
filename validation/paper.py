"""The paper's grain material and set-up, read once from validation/data/paper_table1.yaml.

Hilton & Tordesillas, Phys. Rev. E 88, 062203 (2013), Table I (E, ν, e, ρ, intruder depth and radii, grain
radius, friction angles) and the text beside it (g, the ±10 % diameter spread, speeds, 1 s transient, 10 s
total).  Code that needs the paper's material uses :data:`PAPER` instead of writing the numbers out again.

The results the paper states (Figs. 4–7: R² > 0.99 above Fr = 1, κ = 1 + Fr/5, the forms of Eqs. 6–7) come from
validation/data/paper_figures.yaml through :data:`PAPER_CLAIMS`, each with where it is printed and how it is compared.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DATA_FILE", "PaperSetup", "load_paper", "PAPER", "CLAIMS_FILE", "NOT_GIVEN", "PaperClaim",
           "load_paper_claims", "PAPER_CLAIMS"]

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


# ------------------------------------------------------------------------------------------- results (Figs. 4–7)
CLAIMS_FILE = Path(__file__).resolve().parent / "data" / "paper_figures.yaml"
NOT_GIVEN = "the paper gives no number"


@dataclass(frozen=True)
class PaperClaim:
    """What the paper states about one of its results: where (section / figure / equation), its words, the
    numbers it prints (``values``), the quantities it gives no number for (``not_given``) and how a measured
    value is compared with the printed one (``tolerance``)."""
    name: str
    where: str
    stated: str
    quote: str
    values: dict
    not_given: tuple[str, ...]
    tolerance: str
    note: str = ""
    applies_to: str = ""

    def summary(self) -> str:
        """One line for a report's "paper" column: the claim as stated, what it gives no number for, the place."""
        missing = f"{', '.join(self.not_given)}: {NOT_GIVEN}" if self.not_given else ""
        return "; ".join(p for p in (self.stated, missing) if p) + f" ({self.where})"


@functools.lru_cache(maxsize=4)
def load_paper_claims(path: str | Path | None = None) -> dict[str, PaperClaim]:
    """Read the paper's stated results from ``path`` (default :data:`CLAIMS_FILE`), checking that every claim
    says where in the paper it comes from, quotes it, and states how it is compared (ValueError otherwise)."""
    import yaml

    where = path or CLAIMS_FILE
    with open(where, encoding="utf-8") as fh:
        raw = yaml.safe_load(fh)
    if not isinstance(raw, dict) or not isinstance(raw.get("claims"), dict) or not raw["claims"]:
        raise ValueError(f"{where}: claims = {raw.get('claims') if isinstance(raw, dict) else raw!r}: "
                         "must be a mapping of claim name to entry")
    out = {}
    for name, entry in raw["claims"].items():
        for key in ("where", "stated", "quote", "tolerance"):
            if not isinstance(entry.get(key), str) or not entry[key].strip():
                raise ValueError(f"{where}: claims.{name}.{key} = {entry.get(key)!r}: must be a non-empty text")
        values = entry.get("values") or {}
        bad = {k: v for k, v in values.items() if isinstance(v, bool) or not isinstance(v, (int, float))}
        if bad:
            k = next(iter(bad))
            raise ValueError(f"{where}: claims.{name}.values.{k} = {bad[k]!r}: must be a number as printed "
                             f"(list a quantity the paper gives no number for under not_given)")
        out[name] = PaperClaim(name=name, where=entry["where"], stated=entry["stated"], quote=entry["quote"],
                               values={k: float(v) for k, v in values.items()},
                               not_given=tuple(str(x) for x in entry.get("not_given") or ()),
                               tolerance=entry["tolerance"], note=str(entry.get("note") or ""),
                               applies_to=str(entry.get("applies_to") or ""))
    return out


#: the paper's stated results (Figs. 4–7, Eqs. 6–7), by claim name
PAPER_CLAIMS = load_paper_claims()
