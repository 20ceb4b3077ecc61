"""Random small polydisperse packings and material tables for the reference-engine tests (numpy rng based).

Grains sit on a jittered cubic lattice of spacing ``a`` with radii in [0.42a, 0.56a], so nearest neighbours
overlap by up to ~0.4 r (and many pairs are just apart, inside a Verlet skin); diagonal neighbours never touch.
"""
from __future__ import annotations

import numpy as np

from reference_engine import contact

FREE, FROZEN, KINEMATIC = 0, 1, 2
SPACING = 2e-3   # lattice spacing a [m]


def lattice_packing(rng: np.random.Generator, n_axis=(3, 3, 3), periodic=(False, False, False),
                    big_body: bool = False, non_free_fraction: float = 0.0):
    """Positions, radii, roles and box of a jittered lattice; optionally one large body replacing some grains.

    Returns dict(pos, radius, role, lower, upper, lengths, periodic).  On periodic axes the lattice wraps
    (box length n·a), so contacts cross the boundary.  ``big_body`` (open domains only) puts a sphere of radius
    1.3a–1.6a at a random place and removes grains that would overlap it by more than 0.3 of their radius.
    """
    a = SPACING
    n_axis = np.asarray(n_axis)
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n_axis], indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.05 * a, 0.05 * a, idx.shape)
    radius = rng.uniform(0.42 * a, 0.56 * a, len(pos))
    lower = np.zeros(3)
    upper = n_axis * a
    if big_body:
        assert not any(periodic)
        big_r = rng.uniform(1.3 * a, 1.6 * a)
        centre = rng.uniform(lower, upper)
        dist = np.linalg.norm(pos - centre, axis=1)
        keep = dist > big_r + radius - 0.3 * radius
        pos, radius = pos[keep], radius[keep]
        pos = np.vstack([pos, centre])
        radius = np.append(radius, big_r)
    # wrap into the box on periodic axes (positions of the kernel may be anywhere; the naive twin wants the box)
    for ax in range(3):
        if periodic[ax]:
            pos[:, ax] = np.mod(pos[:, ax], upper[ax])
    order = rng.permutation(len(pos))
    pos, radius = pos[order], radius[order]
    role = np.full(len(pos), FREE, np.int64)
    if non_free_fraction > 0:
        pick = rng.random(len(pos)) < non_free_fraction
        role[pick] = rng.choice([FROZEN, KINEMATIC], pick.sum())
        if np.all(role != FREE):
            role[0] = FREE
    return {"pos": pos, "radius": radius, "role": role, "lower": lower, "upper": upper.astype(float),
            "lengths": (upper - lower).astype(float), "periodic": np.asarray(periodic, np.bool_)}


def material_tables(rng: np.random.Generator, n_mat: int):
    """Random E*, G* (from random E, ν), α, μ tables (symmetric) and densities for ``n_mat`` materials."""
    young = rng.uniform(1e7, 1e9, n_mat)
    nu = rng.uniform(0.05, 0.45, n_mat)
    e_star = np.array([[contact.effective_young(young[p], nu[p], young[q], nu[q]) for q in range(n_mat)]
                       for p in range(n_mat)])
    g_star = np.array([[contact.effective_shear(young[p], nu[p], young[q], nu[q]) for q in range(n_mat)]
                       for p in range(n_mat)])
    sym = lambda m: np.triu(m) + np.triu(m, 1).T  # noqa: E731
    alpha = sym(rng.uniform(0.05, 1.5, (n_mat, n_mat)))
    mu = sym(rng.uniform(0.05, 1.0, (n_mat, n_mat)))
    density = rng.uniform(1000.0, 8000.0, n_mat)
    return {"e_star": e_star, "g_star": g_star, "alpha": alpha, "mu": mu, "density": density}


def masses(radius, density_of_body, role):
    """True masses with +inf for frozen and kinematic bodies (the kernel's ``mass`` argument)."""
    m = 4.0 / 3.0 * np.pi * radius ** 3 * density_of_body
    return np.where(role == FREE, m, np.inf)


def random_motion(rng, n, role, speed=1.0, spin=1000.0):
    """Random velocities [m/s] and spins [rad/s]; frozen bodies at rest."""
    vel = rng.uniform(-speed, speed, (n, 3))
    omega = rng.uniform(-spin, spin, (n, 3))
    vel[role == FROZEN] = 0.0
    omega[role == FROZEN] = 0.0
    return vel, omega


def random_rotation(rng) -> np.ndarray:
    """A uniformly random proper rotation matrix."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def gas(rng: np.random.Generator, n_axis=(3, 3, 3), speed=0.5):
    """Grains apart on a jittered lattice (radii 0.3a–0.44a, no initial contact) with random velocities."""
    a = SPACING
    n_axis = np.asarray(n_axis)
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n_axis], indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.05 * a, 0.05 * a, idx.shape)
    radius = rng.uniform(0.3 * a, 0.44 * a, len(pos))
    vel = rng.uniform(-speed, speed, pos.shape)
    vel -= vel.mean(axis=0)
    return {"pos": pos, "radius": radius, "vel": vel, "lower": np.zeros(3), "upper": (n_axis * a).astype(float)}


def elastic_energy(pos, radius, e_star, mat, lengths, periodic):
    """Σ over overlapping pairs of the Hertz potential (2/5) K_n δ^{5/2}, K_n = (4/3)E*√R* (minimum image)."""
    n = len(pos)
    total = 0.0
    for i in range(n):
        d = pos[i + 1:] - pos[i]
        for ax in range(3):
            if periodic[ax]:
                d[:, ax] -= lengths[ax] * np.round(d[:, ax] / lengths[ax])
        dist = np.linalg.norm(d, axis=1)
        rj = radius[i + 1:]
        delta = radius[i] + rj - dist
        hit = delta > 0
        r_star = radius[i] * rj[hit] / (radius[i] + rj[hit])
        k_n = 4.0 / 3.0 * e_star[mat[i], mat[i + 1:][hit]] * np.sqrt(r_star)
        total += float(np.sum(0.4 * k_n * delta[hit] ** 2.5))
    return total
