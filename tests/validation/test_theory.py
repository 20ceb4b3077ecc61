"""Closed-form collision references against an independent ODE solution and quoted values."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.special import beta

from validation.theory import (HERTZ_CONTACT_TIME_CONSTANT, hertz_impact, sliding_spin, sliding_tangential_restitution,
                               sliding_threshold_tan)


def test_contact_time_constant():
    assert HERTZ_CONTACT_TIME_CONSTANT == pytest.approx(2 * 0.4 * beta(0.4, 0.5), rel=1e-9)


def ode_impact(e_star, r_star, m_star, v):
    """m* δ'' = −(4/3)E*√R* δ^{3/2} from δ = 0, δ' = v until δ = 0 again."""
    k = 4 / 3 * e_star * math.sqrt(r_star)

    def rhs(_t, y):
        return [y[1], -k * max(y[0], 0.0) ** 1.5 / m_star]

    def leave(_t, y):
        return y[0]
    leave.terminal, leave.direction = True, -1
    scale = (m_star * v * v / k) ** 0.4 / v
    sol = solve_ivp(rhs, (0, 20 * scale), [0.0, v], method="DOP853", rtol=1e-12, atol=1e-20 * v * scale,
                    events=leave, dense_output=True, max_step=scale / 50)
    t_c = sol.t_events[0][0]
    t = np.linspace(0, t_c, 20001)
    delta = sol.sol(t)[0]
    return delta.max(), k * delta.max() ** 1.5, t_c


@settings(max_examples=15, deadline=None)
@given(e_star=st.floats(1e6, 1e11), r_star=st.floats(1e-4, 0.1), m_star=st.floats(1e-6, 10.0), v=st.floats(0.01, 20.0))
def test_hertz_impact_matches_the_ode(e_star, r_star, m_star, v):
    h = hertz_impact(e_star, r_star, m_star, v)
    d, f, t_c = ode_impact(e_star, r_star, m_star, v)
    assert h.max_overlap == pytest.approx(d, rel=1e-7)
    assert h.peak_force == pytest.approx(f, rel=1e-7)
    assert h.contact_time == pytest.approx(t_c, rel=1e-7)


@pytest.mark.parametrize("args,expected", [
    # bed grains (E = 1 GPa, ν = 0.3, ρ = 2700, r = 25 mm) at 0.5 m/s
    ((1e9 / (2 * (1 - 0.09)), 0.0125, 4 / 3 * math.pi * 0.025 ** 3 * 2700 / 2, 0.5), (162.595e-6, 169.818, 957.13e-6)),
    # Chung & Ooi test 1, glass
    ((2.5e10, 0.005, 5.8643e-3, 20.0), (274.113e-6, 10.6969e3, 40.339e-6)),
    # Chung & Ooi test 2, Al alloy on a rigid plane
    ((7.0e10 / (1 - 0.09), 0.1, 4 / 3 * math.pi * 0.1 ** 3 * 2699, 0.2), (49.717e-6, 11.3699e3, 731.657e-6)),
])
def test_hertz_impact_quoted_values(args, expected):
    h = hertz_impact(*args)
    assert h.max_overlap == pytest.approx(expected[0], rel=2e-5)
    assert h.peak_force == pytest.approx(expected[1], rel=2e-5)
    assert h.contact_time == pytest.approx(expected[2], rel=2e-5)


def test_sliding_impact_formulas_chung_ooi_test4():
    """Al oxide, μ = 0.092, e = 0.98, |V| = 3.9 m/s, R = 2.5 mm: e_t = 0.8472, ω = 456.7 rad/s at 50°."""
    mu, e = 0.092, 0.98
    assert sliding_tangential_restitution(mu, e, 50.0) == pytest.approx(0.8472, abs=1e-4)
    assert sliding_spin(mu, e, 3.9 * math.cos(math.radians(50)), 0.0025) == pytest.approx(456.7, abs=0.1)
    assert math.degrees(math.atan(sliding_threshold_tan(mu, e))) == pytest.approx(32.52, abs=0.01)
    assert sliding_spin(mu, e, 1.0, 1.0, mass_ratio=0.5) == pytest.approx(0.5 * sliding_spin(mu, e, 1.0, 1.0))


@settings(max_examples=30, deadline=None)
@given(mu=st.floats(0.01, 1.0), e=st.floats(0.05, 1.0), theta=st.floats(5.0, 85.0), vn=st.floats(0.01, 10.0),
       radius=st.floats(1e-4, 0.1))
def test_sliding_formulas_follow_from_the_impulses(mu, e, theta, vn, radius):
    """Normal impulse J = m(1+e)V_n, friction impulse μJ: ΔV_t = μ(1+e)V_n and I Δω = μ J R with I = (2/5) m R²."""
    m = 1.7
    vt = vn * math.tan(math.radians(theta))
    j = m * (1 + e) * vn
    assert sliding_tangential_restitution(mu, e, theta) == pytest.approx((vt - mu * j / m) / vt, rel=1e-9, abs=1e-12)
    assert sliding_spin(mu, e, vn, radius) == pytest.approx(mu * j * radius / (0.4 * m * radius ** 2), rel=1e-12)
