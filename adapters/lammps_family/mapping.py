"""Scene helpers of the LAMMPS-style recipe shared by the LIGGGHTS and LAMMPS adapters, as pure functions.

Both engines hold a particle the same way (``fix nve/sphere`` for free grains, one ``fix freeze`` for frozen
ones, ``fix move linear`` with a heavy density for kinematic bodies), split the box over MPI ranks the same
way and take axis-aligned planes only (``fix wall/gran ... xplane|yplane|zplane``).  What differs between
them is the contact-law mapping, in each adapter's own ``mapping`` module.
"""
from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np

from adapters.errors import SceneNotSupported
from adapters.scene import Role, Scene

__all__ = ["HEAVY_DENSITY_FACTOR", "AXES", "used_material_pairs", "holding_modes", "processor_grid",
           "plane_axis", "check_geometry"]

HEAVY_DENSITY_FACTOR = 1e12     #: kinematic bodies get ρ × this so that m* = m_grain (to 1e-12) in their contacts
AXES = "xyz"


def used_material_pairs(scene: Scene) -> list[tuple[int, int]]:
    """Material index pairs that can touch: particle–particle among used materials, and particle–plane."""
    used = sorted(set(np.unique(scene.particles.material).tolist()))
    pairs = set(combinations_with_replacement(used, 2))
    for plane in scene.planes:
        pairs |= {tuple(sorted((m, plane.material))) for m in used}
    return sorted(pairs)


def holding_modes(scene: Scene) -> np.ndarray:
    """Per particle: how the engine holds it — 'free' (nve/sphere), 'frozen' (fix freeze) or 'moved'
    (fix move linear: kinematic bodies, and frozen bodies whose force is recorded, which move at zero
    velocity because fix freeze would zero their force before output)."""
    role = scene.particles.role
    out = np.full(len(role), "free", dtype=object)
    out[role == Role.FROZEN] = "frozen"
    out[role == Role.KINEMATIC] = "moved"
    for b in scene.recording.bodies:
        if role[b] == Role.FROZEN:
            out[b] = "moved"
    return out


def processor_grid(scene: Scene, ranks: int) -> tuple[int, int, int]:
    """MPI grid: all ``ranks`` along the longest periodic axis (else the longest axis not along gravity)."""
    if ranks < 1:
        raise ValueError(f"mpi_ranks = {ranks}: must be >= 1")
    lengths = scene.domain.lengths
    candidates = [a for a in range(3) if scene.domain.periodic[a]]
    if not candidates:
        g = np.abs(np.asarray(scene.gravity))
        down = int(np.argmax(g)) if g.max() > 0 else 2
        candidates = [a for a in range(3) if a != down]
    axis = max(candidates, key=lambda a: lengths[a])
    grid = [1, 1, 1]
    grid[axis] = ranks
    return tuple(grid)


def plane_axis(normal: tuple[float, float, float], label: str) -> int:
    """Index of the axis an axis-aligned plane normal points along; SceneNotSupported (naming the engine
    ``label``) otherwise."""
    n = np.asarray(normal, dtype=float)
    k = int(np.argmax(np.abs(n)))
    if abs(abs(n[k]) - 1.0) > 1e-12:
        raise SceneNotSupported(f"plane normal = {tuple(normal)}: {label} fix wall/gran planes need an "
                                "axis-aligned normal (±x, ±y or ±z)")
    return k


def check_geometry(scene: Scene, label: str) -> None:
    """SceneNotSupported (one line) for planes and positions the recipe cannot hold: a plane that is not
    axis-aligned or lies across a periodic axis, a free grain's centre behind a plane (the engines' walls
    push from both sides, the reference engine's from the normal side only), a centre outside the box
    along a non-periodic axis."""
    free = scene.particles.role == Role.FREE
    for k, plane in enumerate(scene.planes):
        axis = plane_axis(plane.normal, label)
        if scene.domain.periodic[axis]:
            raise SceneNotSupported(f"planes[{k}].normal = {plane.normal}: {label} refuses a wall across "
                                    f"periodic axis {AXES[axis]}")
        gap = (scene.particles.positions[:, axis] - plane.point[axis]) * plane.normal[axis]
        behind = free & (gap <= 0)
        if np.any(behind):
            i = int(np.argmax(behind))
            raise SceneNotSupported(f"particles.positions[{i}] = {scene.particles.positions[i].tolist()}: centre "
                                    f"behind planes[{k}] ({label} walls push from both sides, the reference "
                                    "engine from the normal side only)")
    lo, hi = np.asarray(scene.domain.lower), np.asarray(scene.domain.upper)
    pos = scene.particles.positions
    for axis in range(3):
        if scene.domain.periodic[axis]:
            continue
        outside = (pos[:, axis] < lo[axis]) | (pos[:, axis] > hi[axis])
        if np.any(outside):
            i = int(np.argmax(outside))
            raise SceneNotSupported(f"particles.positions[{i}] = {pos[i].tolist()}: centre outside the domain "
                                    f"[{lo[axis]}, {hi[axis]}] along non-periodic axis {AXES[axis]}")
