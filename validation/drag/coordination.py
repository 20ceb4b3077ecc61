"""Coordination where it matters: Z in shells around the intruder and in the bulk, from particle states.

The engines record one coordination number per sample, Z = mean contacts per free grain over the whole bed
(adapters/result.py), which mixes the sheared grains beside the intruder with the surface layer and with
rattlers.  Here contacts are counted again from a state (the settled bed a run starts from, the run's final
state, its snapshots): grains i, j touch when |x_i − x_j| < r_i + r_j (minimum image along the periodic
axes), each grain counting its contacts with every other particle (free grains, the frozen base, the
intruder).  With d = 2⟨r⟩ the mean free-grain diameter and s = |x_i − X| − R a free grain's centre
distance from the intruder's surface (R its radius):

* **shells** k = 1, 2, 3: the free grains with (k − 1) d ≤ s < k d; ``z_shell_k`` their mean contacts (the
  first shell holds the grains touching the intruder, whose centres lie at s = r);
* **bulk**: the free grains beyond the shells (s ≥ 3d) whose centres lie more than 2d below the free surface
  (:func:`validation.drag.bed.free_surface_height`), rattlers left out: ``z_bulk``;
* **rattlers**: grains with fewer than 2 contacts.  A rattler is a grain that carries no force, left out of
  the force-carrying backbone whose coordination is quoted (Agnolin & Roux, "Internal states of model
  isotropic granular packings. I", PRE 76, 061302 (2007): z* = z/(1 − x₀), x₀ the rattler fraction).  Contacts
  are counted here from positions alone, without forces, so the rule is by count: a frictional grain with
  one contact cannot be in stable equilibrium (its one force must balance its weight), while two contacts
  can hold it (each blocks three degrees of freedom).  ``rattler_fraction`` is their share of the bulk region.

Per run (:func:`run_coordination`) these are given for the state the run starts from (``_start``), for its
final state (``_end``) and, when it recorded snapshots, averaged over those inside the averaging window
(``_window``): a bed that still compacts shows z_bulk rising from start to end.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from adapters.scene import Role

__all__ = ["contact_counts", "coordination_profile", "run_coordination", "SHELLS", "SURFACE_LAYER",
           "RATTLER_CONTACTS", "PROFILE_FIELDS"]

SHELLS = 3                 #: shells of one mean grain diameter each, from the intruder's surface
SURFACE_LAYER = 2.0        #: grains within this many mean diameters of the free surface are not bulk
RATTLER_CONTACTS = 2       #: a grain with fewer contacts is a rattler
PROFILE_FIELDS = ("z_all", *(f"z_shell_{k}" for k in range(1, SHELLS + 1)), "z_bulk", "rattler_fraction")


def contact_counts(positions, radii, lower, upper, periodic) -> np.ndarray:
    """Contacts per particle: pairs with |x_i − x_j| < r_i + r_j, the minimum image along ``periodic`` axes.

    ValueError for arrays of mismatched length or a periodic box no wider than two of the largest grains."""
    p = np.array(positions, float)
    r = np.asarray(radii, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) != len(r):
        raise ValueError(f"positions {p.shape} and radii {r.shape}: need (N, 3) and (N,)")
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    reach = 2.0 * float(r.max()) if len(r) else 0.0
    box = np.empty(3)
    for a in range(3):
        if periodic[a]:
            box[a] = hi[a] - lo[a]
            if box[a] <= 2 * reach:
                raise ValueError(f"periodic length {box[a]:g} m along axis {a}: must exceed 4 largest radii ({2 * reach:g} m)")
            p[:, a] = np.mod(p[:, a] - lo[a], box[a])
        else:                   # not periodic: a box far larger than the particles' spread never wraps a pair
            p[:, a] -= p[:, a].min()
            box[a] = 4.0 * (float(p[:, a].max()) + reach) + 1.0
    counts = np.zeros(len(p), dtype=int)
    if len(p) < 2:
        return counts
    tree = cKDTree(p, boxsize=box)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return counts
    d = p[pairs[:, 1]] - p[pairs[:, 0]]
    for a in range(3):
        if periodic[a]:
            d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    touch = pairs[np.linalg.norm(d, axis=1) < r[pairs[:, 0]] + r[pairs[:, 1]]]
    np.add.at(counts, touch[:, 0], 1)
    np.add.at(counts, touch[:, 1], 1)
    return counts


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def coordination_profile(positions, radii, role, intruder: int, lower, upper, periodic,
                         surface: float | None = None) -> dict:
    """{z_all, z_shell_1 … z_shell_3, z_bulk, rattler_fraction, grains_shell_k, grains_bulk} of one state (rules:
    module doc); ``surface`` the free-surface height [m] (default: :func:`validation.drag.bed.free_surface_height`
    over columns of 4⟨r⟩)."""
    from .bed import free_surface_height

    p, r, role = np.asarray(positions, float), np.asarray(radii, float), np.asarray(role)
    counts = contact_counts(p, r, lower, upper, periodic)
    free = role == Role.FREE
    if not np.any(free):
        raise ValueError("coordination: the state has no free grains")
    d = 2.0 * float(np.mean(r[free]))
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    sep = p - p[intruder]
    for a in range(3):
        if periodic[a]:
            box = hi[a] - lo[a]
            sep[:, a] -= box * np.round(sep[:, a] / box)
    s = np.linalg.norm(sep, axis=1) - r[intruder]
    if surface is None:
        surface = free_surface_height(p, r, role, hi[0] - lo[0], hi[1] - lo[1], 2.0 * d)
    out = {"z_all": _mean(counts[free])}
    for k in range(1, SHELLS + 1):
        shell = free & (s >= (k - 1) * d) & (s < k * d)
        out[f"z_shell_{k}"], out[f"grains_shell_{k}"] = _mean(counts[shell]), int(np.sum(shell))
    region = free & (s >= SHELLS * d) & (p[:, 2] < surface - SURFACE_LAYER * d)
    rattler = counts < RATTLER_CONTACTS
    out["z_bulk"] = _mean(counts[region & ~rattler])
    out["grains_bulk"] = int(np.sum(region & ~rattler))
    out["rattler_fraction"] = float(np.sum(region & rattler) / np.sum(region)) if np.any(region) else float("nan")
    return out


def run_coordination(scene, intruder: int, result, t_start: float) -> dict:
    """The coordination profile of a drag run (``scene`` its start, ``result`` its Result) as row fields:
    ``<field>_start`` from the scene's particles, ``<field>_end`` from ``result.snapshots["final_positions"]``
    and ``<field>_window`` averaged over the snapshots (``positions``, ``times``) after ``t_start`` (NaN
    without any), for each field of :data:`PROFILE_FIELDS`."""
    dom = scene.domain
    p = scene.particles
    geometry = (dom.lower, dom.upper, dom.periodic)
    states = {"start": [p.positions]}
    snaps = getattr(result, "snapshots", {}) or {}
    if "final_positions" in snaps:
        states["end"] = [snaps["final_positions"]]
    if "positions" in snaps and "times" in snaps:
        times = np.asarray(snaps["times"], float)
        states["window"] = [x for x, t in zip(snaps["positions"], times) if t > t_start]
    row = {}
    for label in ("start", "end", "window"):
        profiles = [coordination_profile(x, p.radii, p.role, intruder, *geometry) for x in states.get(label, [])]
        for f in PROFILE_FIELDS:
            vals = [q[f] for q in profiles if not math.isnan(q[f])]
            row[f"{f}_{label}"] = float(np.mean(vals)) if vals else float("nan")
    return row
