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


# ----------------------------------------------------------------------------------------- damped Hertz
from reference_engine.damping import alpha_from_restitution, restitution_from_alpha  # noqa: E402
from validation.collisions import CollisionSpec  # noqa: E402
from validation.theory import (damped_hertz, damped_hertz_curve, headon_reduction,  # noqa: E402
                               layer_reduction)


def test_undamped_ode_is_the_hertz_closed_form():
    s = damped_hertz(0.0, "clamped")
    x_max = 1.25 ** 0.4                                # (5/4)^{2/5} in units of (m v²/K)^{2/5}
    assert s.max_overlap == pytest.approx(x_max, rel=1e-9)
    assert s.peak_force == pytest.approx(x_max ** 1.5, rel=1e-9)
    assert s.contact_time == pytest.approx(HERTZ_CONTACT_TIME_CONSTANT * x_max, rel=1e-8)
    assert s.restitution == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("rule", ["clamped", "free"])
@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_damped_ode_reproduces_the_restitution_of_its_alpha(rule, e):
    s = damped_hertz(alpha_from_restitution(e, rule), rule)
    assert s.restitution == pytest.approx(e, abs=1e-8)
    assert s.peak_force < 1.25 ** 0.6


def test_damped_peak_force_ratio_matches_the_measured_engines():
    """Peak forces measured at dt = 1e-7 s in all three engines (r = 25 mm, E = 1e9 Pa, 0.5 m/s, e = 0.5):
    125.116 N clamped and 128.337 N free against 169.818 N elastic."""
    elastic = damped_hertz(0.0).peak_force
    assert damped_hertz(alpha_from_restitution(0.5, "clamped"), "clamped").peak_force / elastic == \
        pytest.approx(125.116 / 169.818, rel=1e-4)
    assert damped_hertz(alpha_from_restitution(0.5, "free"), "free").peak_force / elastic == \
        pytest.approx(128.337 / 169.818, rel=1e-4)


def test_clamped_curve_ends_force_free_and_free_curve_attracts():
    a = alpha_from_restitution(0.5, "clamped")
    c = damped_hertz_curve(5.4945e8, 0.0125, 0.0884, 0.5, a, "clamped")
    assert c["force"].min() == 0.0 and c["overlap"].iloc[-1] == pytest.approx(0.0, abs=1e-12)
    f = damped_hertz_curve(5.4945e8, 0.0125, 0.0884, 0.5, alpha_from_restitution(0.5, "free"), "free")
    assert f["force"].min() < -0.05 * f["force"].max()


def test_frozen_layer_reduces_to_a_damped_hertz_impact_with_half_mass_and_root2_alpha():
    spec = CollisionSpec(speed=0.05, restitution=0.5)
    e_star, r_star, _ = spec.reduced()
    mass = 4.0 / 3.0 * math.pi * spec.radius ** 3 * spec.density
    ref = layer_reduction(e_star, r_star, mass, 0.05, 0.5, "clamped").reference()
    assert ref["restitution"] == pytest.approx(restitution_from_alpha(2 ** 0.5 * alpha_from_restitution(0.5, "clamped"),
                                                                      "clamped"), abs=1e-9)
    assert ref["restitution"] < 0.45                    # the layer damps more than one contact of e = 0.5
    elastic = layer_reduction(e_star, r_star, mass, 0.05).reference()
    h = hertz_impact(e_star, r_star, mass / 2, 0.05 / 2 ** 0.5)
    assert elastic["max_overlap"] == pytest.approx(h.max_overlap, rel=1e-9)
    assert elastic["peak_force"] == pytest.approx(2 * 2 ** 0.5 * h.peak_force, rel=1e-9)


@pytest.mark.parametrize("e, rule", [(1.0, "clamped"), (0.5, "clamped"), (0.5, "free")])
def test_a_reduction_draws_the_curve_its_reference_values_come_from(e, rule):
    """The figure's closed-form curve and the check's reference values are one reduction: the curve's peak
    force, peak overlap and duration are the reference's (the layer figure once used m/4 instead of m/2 and
    peaked 13 % low)."""
    spec = CollisionSpec(speed=0.05, restitution=e, damping_end=rule)
    e_star, r_star, _ = spec.reduced()
    mass = 4.0 / 3.0 * math.pi * spec.radius ** 3 * spec.density
    for red in (layer_reduction(e_star, r_star, mass, 0.05, e, rule),
                headon_reduction(e_star, r_star, mass / 2, 0.5, e, rule)):
        ref, cf = red.reference(), red.curve(points=4000)
        assert cf["force"].max() == pytest.approx(ref["peak_force"], rel=1e-5)
        assert cf["overlap"].max() == pytest.approx(ref["max_overlap"], rel=1e-5)
        assert cf["time"].iloc[-1] == pytest.approx(ref["contact_time"], rel=1e-6)


def test_alpha_map_and_reference_share_one_ode_solution():
    """The restitution that α was solved for is what the reference ODE returns (same solver, same events)."""
    for rule in ("clamped", "free"):
        alpha = alpha_from_restitution(0.3, rule)
        assert damped_hertz(alpha, rule).restitution == pytest.approx(restitution_from_alpha(alpha, rule), abs=1e-12)
