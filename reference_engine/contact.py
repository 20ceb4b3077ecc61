"""Hertz–Mindlin contact terms as small pure functions (Hilton & Tordesillas 2013, Eq. 1–5).

Notation: δ overlap, R* = r_i r_j/(r_i + r_j), m* reduced mass (or the free body's mass against a frozen or
kinematic partner), E* = 1/((1−ν_i²)/E_i + (1−ν_j²)/E_j), G* = 1/(2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j).
For identical materials these reduce to the paper's K_n = (2/3)E√r'/(1−ν²) and K_t = 2E√r'/((1+ν)(2−ν)).

Each function is compiled with Numba so that the step kernel can call it; each also works on plain floats.
"""
from __future__ import annotations

import math

import numba as nb

_jit = nb.njit(cache=True, error_model="numpy")   # IEEE results (inf, nan) instead of a zero check per division


@_jit
def effective_radius(r_i, r_j):
    """R* = r_i r_j / (r_i + r_j)  (the paper's r', Eq. 2).  A plane is r_j = inf → R* = r_i."""
    if math.isinf(r_j):
        return r_i
    return r_i * r_j / (r_i + r_j)


@_jit
def effective_mass(m_i, m_j):
    """m* = m_i m_j/(m_i + m_j); an infinite mass (frozen, kinematic, plane) leaves the other body's mass."""
    if math.isinf(m_j):
        return m_i
    if math.isinf(m_i):
        return m_j
    return m_i * m_j / (m_i + m_j)


@_jit
def effective_young(e_i, nu_i, e_j, nu_j):
    """E* = 1 / ((1−ν_i²)/E_i + (1−ν_j²)/E_j)."""
    return 1.0 / ((1.0 - nu_i * nu_i) / e_i + (1.0 - nu_j * nu_j) / e_j)


@_jit
def effective_shear(e_i, nu_i, e_j, nu_j):
    """G* = 1 / (2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j)  (Mindlin)."""
    return 1.0 / (2.0 * (2.0 - nu_i) * (1.0 + nu_i) / e_i + 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / e_j)


@_jit
def hertz_prefactor(e_star, r_star):
    """K_n = (4/3) E* √R*  [N/m^{3/2}]  (Eq. 2)."""
    return 4.0 / 3.0 * e_star * math.sqrt(r_star)


@_jit
def hertz_normal_force(k_n, delta):
    """Elastic normal force magnitude K_n δ^{3/2}  (Eq. 1)."""
    return k_n * delta * math.sqrt(delta)


@_jit
def damping_prefactor(alpha, m_star, k_n):
    """α √(m* K_n): the part of C_n (Eq. 3) fixed for a pair, computed once per list rebuild."""
    return alpha * math.sqrt(m_star * k_n)


@_jit
def damping_at_overlap(prefactor, delta):
    """C_n = prefactor · δ^{1/4}, with prefactor = α √(m* K_n) from :func:`damping_prefactor` (Eq. 3)."""
    return prefactor * math.sqrt(math.sqrt(delta))


@_jit
def normal_damping_coefficient(alpha, m_star, k_n, delta):
    """C_n = α √(m* K_n) δ^{1/4}  (Tsuji form, Eq. 3)."""
    return damping_at_overlap(damping_prefactor(alpha, m_star, k_n), delta)


@_jit
def mindlin_prefactor(g_star, r_star):
    """K_t / √δ = 8 G* √R*  (Eq. 5: K_t = 2E√r'/((1+ν)(2−ν)) √δ for identical materials)."""
    return 8.0 * g_star * math.sqrt(r_star)


@_jit
def mindlin_tangential_stiffness(kt_prefactor, delta):
    """k_t = 8 G* √(R* δ)  (Eq. 5)."""
    return kt_prefactor * math.sqrt(delta)


@_jit
def total_normal_force(elastic, damping_force, clamp):
    """F_n = K_n δ^{3/2} − C_n v_n (v_n < 0 approaching); clamped to ≥ 0 when ``clamp`` (no attraction)."""
    f = elastic + damping_force
    if clamp and f < 0.0:
        return 0.0
    return f


@_jit
def coulomb_limit(mu, normal_force):
    """Largest tangential force magnitude μ |F_n|  (Eq. 4, μ = tan θ).

    The absolute value matters only when F_n < 0: an unclamped ("free" end) damped contact that is
    separating fast enough pulls.  The cap is then μ|F_n|, not μ·max(F_n, 0), as in LIGGGHTS 3.8
    (``src/tangential_model_history.h``: ``Ft_friction = xmu * fabs(cdata.Fn)``), so the reference engine
    and LIGGGHTS agree on the same scene; with the clamped end F_n ≥ 0 and both rules coincide.
    """
    return mu * abs(normal_force)


def pair_restitution(e_a: float, e_b: float) -> float:
    """Restitution of a contact between two materials: the arithmetic mean (identical materials: e)."""
    return 0.5 * (e_a + e_b)


def pair_friction(mu_a: float, mu_b: float) -> float:
    """Friction coefficient of a contact between two materials: the smaller one (YADE's rule)."""
    return min(mu_a, mu_b)
