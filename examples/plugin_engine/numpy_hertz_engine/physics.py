"""The contact law and the time step of the numpy-hertz engine, as small pure NumPy functions.

Normal contacts only, between spheres and between a sphere and a fixed plane; there is no tangential
force, so a contact exerts no torque and every spin stays what it was.

- Overlap (Hertz 1882; Johnson, *Contact Mechanics*, 1985, §4.2): δ = r_i + r_j − |x_j − x_i| for two
  spheres, δ = r − (x − p)·n for a sphere on the plane through p with unit normal n.
- Reduced quantities: E* = 1/((1 − ν_i²)/E_i + (1 − ν_j²)/E_j), R* = r_i r_j/(r_i + r_j) (R* = r on a
  plane), m* = m_i m_j/(m_i + m_j), or the free body's mass against a fixed body or a plane.
- Elastic force: F_e = (4/3) E* √R* δ^{3/2}.
- Viscous force (Tsuji, Tanaka & Ishida, Powder Technol. 71, 239, 1992): F_d = α √(m* K) δ^{1/4} δ̇ with
  K = (4/3) E* √R* and δ̇ the rate at which the overlap grows.  α follows from the restitution e by the
  closed form α = √5 β, β = −ln e / √(ln² e + π²) (the linear-spring restitution mapped onto the Hertz
  spring; LIGGGHTS' hertz model writes the same coefficient as 2√(5/6) β √(S_n m*), S_n = 2E*√(R*δ)).
  It is the restitution of a contact that ends when the overlap does, whatever the sign of the total
  force then (the "free" end rule): that is the only end rule this engine has.
- Integration: velocity Verlet (Swope et al., J. Chem. Phys. 76, 637, 1982), v ← v + F/m Δt/2,
  x ← x + v Δt, F ← F(x, v), v ← v + F/m Δt/2; the viscous force sees the half-step velocity.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["effective_modulus", "effective_radius", "effective_mass", "hertz_stiffness", "damping_alpha",
           "pair_restitution", "normal_force", "minimum_image", "sphere_contacts", "plane_contacts"]


def effective_modulus(e_i, nu_i, e_j, nu_j):
    """E* = 1 / ((1 − ν_i²)/E_i + (1 − ν_j²)/E_j)  [Pa]."""
    return 1.0 / ((1.0 - nu_i * nu_i) / e_i + (1.0 - nu_j * nu_j) / e_j)


def effective_radius(r_i, r_j):
    """R* = r_i r_j / (r_i + r_j)  [m]; a plane is r_j = inf, R* = r_i."""
    r_i, r_j = np.asarray(r_i, float), np.asarray(r_j, float)
    return np.where(np.isinf(r_j), r_i, r_i * r_j / np.where(np.isinf(r_j), 1.0, r_i + r_j))


def effective_mass(m_i, m_j):
    """m* = m_i m_j / (m_i + m_j)  [kg]; an infinite mass (a fixed body, a plane) leaves the other one."""
    m_i, m_j = np.asarray(m_i, float), np.asarray(m_j, float)
    finite = np.isfinite(m_i) & np.isfinite(m_j)
    safe_i, safe_j = np.where(finite, m_i, 1.0), np.where(finite, m_j, 1.0)
    return np.where(finite, safe_i * safe_j / (safe_i + safe_j), np.minimum(m_i, m_j))


def hertz_stiffness(e_star, r_star):
    """K = (4/3) E* √R*  [N/m^{3/2}], so that the elastic force is F_e = K δ^{3/2}."""
    return 4.0 / 3.0 * np.asarray(e_star, float) * np.sqrt(r_star)


def damping_alpha(restitution: float) -> float:
    """α = √5 β, β = −ln e / √(ln² e + π²): the Tsuji damping constant for restitution e (0 for e = 1)."""
    e = float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution = {e!r}: allowed range is (0, 1]")
    if e == 1.0:
        return 0.0
    log_e = math.log(e)
    return math.sqrt(5.0) * -log_e / math.sqrt(log_e * log_e + math.pi * math.pi)


def pair_restitution(e_i: float, e_j: float) -> float:
    """The restitution of a contact between two materials: their mean (one material: its own)."""
    return 0.5 * (float(e_i) + float(e_j))


def normal_force(stiffness, damping, delta, delta_rate):
    """F = K δ^{3/2} + C δ^{1/4} δ̇  [N] along the normal, repulsive when positive; C = α √(m* K)."""
    root = np.sqrt(delta)
    return stiffness * delta * root + damping * np.sqrt(root) * delta_rate


def minimum_image(d, lengths, periodic):
    """The separation vectors ``d`` (P, 3) with each periodic axis' component brought into [−L/2, L/2]."""
    d = np.array(d, float, copy=True)
    for axis in np.flatnonzero(periodic):
        d[:, axis] -= lengths[axis] * np.round(d[:, axis] / lengths[axis])
    return d


def sphere_contacts(pos, vel, radii, pair_i, pair_j, stiffness, damping, lengths, periodic):
    """(touching pair indices k, forces on i (k, 3)) of the candidate pairs (pair_i, pair_j) that overlap.

    The normal n points from i to j; the force on i is −F n and on j +F n (:func:`normal_force`), with
    δ̇ = −(v_j − v_i)·n.
    """
    d = minimum_image(pos[pair_j] - pos[pair_i], lengths, periodic)
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    delta = radii[pair_i] + radii[pair_j] - dist
    k = np.flatnonzero(delta > 0.0)
    if len(k) == 0:
        return k, np.zeros((0, 3))
    n = d[k] / dist[k, None]
    rate = -np.einsum("ij,ij->i", vel[pair_j[k]] - vel[pair_i[k]], n)
    force = normal_force(stiffness[k], damping[k], delta[k], rate)
    return k, -force[:, None] * n


def plane_contacts(pos, vel, radii, bodies, point, normal, stiffness, damping):
    """(touching indices into ``bodies``, forces on them (k, 3)) against the plane through ``point`` with
    unit ``normal`` (towards the grains): δ = r − (x − p)·n, δ̇ = −v·n, force +F n (:func:`normal_force`)."""
    gap = (pos[bodies] - point) @ normal
    delta = radii[bodies] - gap
    k = np.flatnonzero(delta > 0.0)
    if len(k) == 0:
        return k, np.zeros((0, 3))
    rate = -(vel[bodies[k]] @ normal)
    force = normal_force(stiffness[k], damping[k], delta[k], rate)
    return k, force[:, None] * normal[None, :]
