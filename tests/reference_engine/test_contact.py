"""The pure Hertz–Mindlin terms against the paper's formulas (Hilton & Tordesillas 2013, Eq. 1–5)."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reference_engine import contact

young = st.floats(1e6, 1e11)
poisson = st.floats(-0.9, 0.49)
radius = st.floats(1e-4, 1.0)


@settings(max_examples=40, deadline=None)
@given(e=young, nu=poisson, r=radius, delta_frac=st.floats(1e-6, 0.1))
def test_identical_materials_reduce_to_the_paper(e, nu, r, delta_frac):
    """K_n = (2/3)E√r'/(1−ν²) and K_t = 2E√r'/((1+ν)(2−ν)) √δ for two equal spheres (r' = r/2)."""
    r_star = contact.effective_radius(r, r)
    assert r_star == pytest.approx(r / 2, rel=1e-14)
    e_star = contact.effective_young(e, nu, e, nu)
    g_star = contact.effective_shear(e, nu, e, nu)
    k_n = contact.hertz_prefactor(e_star, r_star)
    assert k_n == pytest.approx(2 / 3 * e * math.sqrt(r_star) / (1 - nu ** 2), rel=1e-12)
    delta = delta_frac * r
    k_t = contact.mindlin_tangential_stiffness(contact.mindlin_prefactor(g_star, r_star), delta)
    assert k_t == pytest.approx(2 * e * math.sqrt(r_star) / ((1 + nu) * (2 - nu)) * math.sqrt(delta), rel=1e-12)
    assert contact.hertz_normal_force(k_n, delta) == pytest.approx(k_n * delta ** 1.5, rel=1e-13)


@settings(max_examples=30, deadline=None)
@given(e1=young, nu1=poisson, e2=young, nu2=poisson)
def test_effective_moduli_are_symmetric(e1, nu1, e2, nu2):
    assert contact.effective_young(e1, nu1, e2, nu2) == pytest.approx(contact.effective_young(e2, nu2, e1, nu1), rel=1e-14)
    assert contact.effective_shear(e1, nu1, e2, nu2) == pytest.approx(contact.effective_shear(e2, nu2, e1, nu1), rel=1e-14)
    assert 1 / contact.effective_young(e1, nu1, e2, nu2) == pytest.approx((1 - nu1 ** 2) / e1 + (1 - nu2 ** 2) / e2, rel=1e-13)


def test_plane_and_infinite_mass_limits():
    assert contact.effective_radius(0.3, math.inf) == 0.3
    assert contact.effective_mass(2.0, math.inf) == 2.0
    assert contact.effective_mass(math.inf, 5.0) == 5.0
    assert contact.effective_mass(2.0, 2.0) == 1.0
    assert contact.effective_radius(1.0, 3.0) == pytest.approx(0.75)


def test_damping_coefficient_and_clamp():
    assert contact.normal_damping_coefficient(0.5, 2.0, 8.0, 16.0) == pytest.approx(0.5 * 4.0 * 2.0)
    assert contact.total_normal_force(1.0, -3.0, True) == 0.0
    assert contact.total_normal_force(1.0, -3.0, False) == -2.0
    assert contact.total_normal_force(1.0, 0.5, True) == 1.5
    assert contact.coulomb_limit(0.5, -4.0) == 2.0


def test_pair_rules():
    assert contact.pair_restitution(0.4, 0.8) == pytest.approx(0.6)
    assert contact.pair_friction(0.2, 0.7) == 0.2
