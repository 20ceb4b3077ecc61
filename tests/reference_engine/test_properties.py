"""Physical properties of one contact computed by compute_forces (hypothesis-generated two-body contacts).

Newton's third law, angular-momentum balance of the pair (x_i×F_i + x_j×F_j + T_i + T_j = 0, which holds
because both torque arms are r − δ/2 along n), covariance under rotations and translations, no force without
overlap, and the Coulomb cap |F_t| ≤ μ|F_n| where the chosen cap promises it.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from reference_engine import contact
from reference_engine.forces import compute_forces

from packings import random_rotation

E_STAR = np.array([[contact.effective_young(5e8, 0.3, 5e8, 0.3)]])
G_STAR = np.array([[contact.effective_shear(5e8, 0.3, 5e8, 0.3)]])


@st.composite
def two_body_contacts(draw, overlapping=True):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    r = draw(st.tuples(st.floats(0.5e-3, 3e-3), st.floats(0.5e-3, 3e-3)))
    if overlapping:
        delta = draw(st.floats(1e-6, 0.2)) * min(r)
    else:
        delta = -draw(st.floats(1e-9, 0.5)) * min(r)           # apart, but inside the pair list's skin
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    x0 = rng.uniform(-5e-3, 5e-3, 3)
    pos = np.array([x0, x0 + (r[0] + r[1] - delta) * n])
    partner_free = draw(st.booleans())
    mass = np.array([1e-5, 3e-5 if partner_free else math.inf])
    mu = draw(st.one_of(st.just(0.0), st.floats(1e-6, 1.5)))
    options = dict(
        clamp=draw(st.booleans()), spring_total=draw(st.booleans()), cap_total=draw(st.booleans()),
        damping=draw(st.sampled_from([None, 0.1, 0.6, 2.0])), ct_ratio=draw(st.sampled_from([None, 0.0, 0.9, 1.3])))
    hist_scale = draw(st.sampled_from([0.0, 1e-6, 1e-4, 1e-2, 1.0, 10.0]))
    return dict(pos=pos, vel=rng.uniform(-1, 1, (2, 3)), omega=rng.uniform(-2000, 2000, (2, 3)),
                radius=np.array(r), mass=mass, n=n, delta=delta, mu=mu,
                history=rng.normal(size=(1, 3)) * hist_scale * (1e-5 if options["spring_total"] else 1.0), **options)


def overlap(c):
    """δ as the kernel sees it, from the rounded positions (c["delta"] is the intended value), by the kernel's
    own sum √(dx² + dy² + dz²): at δ ~ 1e-9 r the last bit of |x_j − x_i| is a 1e-11 share of δ, which
    np.linalg.norm (another summation) would put into every stiffness derived from it."""
    d = c["pos"][1] - c["pos"][0]
    return float(c["radius"][0] + c["radius"][1] - math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))


def forces_of(c, pos=None, vel=None, omega=None, history=None):
    pos = c["pos"] if pos is None else pos
    vel = c["vel"] if vel is None else vel
    omega = c["omega"] if omega is None else omega
    history = (c["history"] if history is None else history).copy()
    force, torque, contacts = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2, np.int64)
    alpha = None if c["damping"] is None else np.array([[c["damping"]]])
    compute_forces(pos, vel, omega, c["radius"], c["mass"], np.zeros(2, np.int64), np.array([0]), np.array([1]),
                   history, E_STAR, G_STAR, alpha, np.array([[c["mu"]]]), c["ct_ratio"], np.ones(3),
                   np.zeros(3, np.bool_), np.zeros((0, 3)), None, np.zeros(0, np.int64), None,
                   c["clamp"], c["spring_total"], c["cap_total"], 1e-6, force, torque, contacts)
    return force, torque, contacts, history


@settings(max_examples=50, deadline=None)
@given(c=two_body_contacts())
def test_newton_third_law_and_angular_momentum_balance(c):
    force, torque, contacts, _ = forces_of(c)
    assert contacts.tolist() == [1, 1]
    size = np.linalg.norm(force[1])      # may be 0: a clamped, fast-separating damped contact
    np.testing.assert_allclose(force[0], -force[1], rtol=0, atol=1e-14 * size)
    lever = np.max(np.abs(c["pos"])) + c["radius"].max()
    balance = np.cross(c["pos"][0], force[0]) + np.cross(c["pos"][1], force[1]) + torque[0] + torque[1]
    assert np.all(np.abs(balance) <= 1e-12 * lever * size)


@settings(max_examples=50, deadline=None)
@given(c=two_body_contacts(), shift=st.tuples(*[st.floats(-0.05, 0.05)] * 3))
def test_forces_rotate_and_translate_with_the_bodies(c, shift):
    force, torque, _, history = forces_of(c)
    rot = random_rotation(np.random.default_rng(int(1e6 * abs(shift[0])) + 1))
    f2, t2, _, h2 = forces_of(c, pos=c["pos"] @ rot.T + np.asarray(shift), vel=c["vel"] @ rot.T,
                              omega=c["omega"] @ rot.T, history=c["history"] @ rot.T)
    size = np.linalg.norm(force[1])
    # separations are rounded after the translation, so allow a relative error of ~ |shift| ε / (r δ) · stiffness
    tol = 1e-7 * size
    np.testing.assert_allclose(f2, force @ rot.T, rtol=0, atol=tol)
    np.testing.assert_allclose(np.linalg.norm(f2, axis=1), np.linalg.norm(force, axis=1), rtol=0, atol=tol)
    np.testing.assert_allclose(t2, torque @ rot.T, rtol=0, atol=tol * c["radius"].max())
    np.testing.assert_allclose(h2, history @ rot.T, rtol=0, atol=1e-7 * (np.abs(history).max() + 1e-300))


@settings(max_examples=40, deadline=None)
@given(c=two_body_contacts(overlapping=False))
def test_no_force_without_overlap(c):
    force, torque, contacts, history = forces_of(c)
    assert np.all(force == 0.0) and np.all(torque == 0.0)
    assert contacts.tolist() == [0, 0]
    assert np.all(history == 0.0), "the tangential state of an open contact must be reset"


@settings(max_examples=80, deadline=None)
@given(c=two_body_contacts())
def test_coulomb_cap(c):
    force, _, _, history = forces_of(c)
    n = c["n"]
    f_n = float(force[1] @ n)
    f_t = force[1] - f_n * n
    limit = c["mu"] * abs(f_n)
    slack = 1e-12 * np.linalg.norm(force[1]) + 1e-300
    if c["cap_total"] or c["ct_ratio"] is None or c["damping"] is None:
        assert np.linalg.norm(f_t) <= limit + slack
    # the elastic part (the stored state) never exceeds the limit
    if c["spring_total"]:
        k_t = contact.mindlin_tangential_stiffness(
            contact.mindlin_prefactor(G_STAR[0, 0], contact.effective_radius(*c["radius"])), overlap(c))
        elastic = k_t * np.linalg.norm(history[0])
    else:
        elastic = np.linalg.norm(history[0])
    if not c["cap_total"]:
        assert elastic <= limit * (1 + 1e-12) + slack
    assert abs(float(history[0] @ n)) <= 1e-12 * (np.linalg.norm(history[0]) + 1e-300) + 1e-300, \
        "the stored state must lie in the tangent plane"


@settings(max_examples=30, deadline=None)
@given(c=two_body_contacts())
def test_elastic_cap_can_exceed_mu_fn_only_through_the_viscous_part(c):
    """With cap 'elastic' the total tangential force may exceed μ|F_n| only by |C_t v_t| (viscous part)."""
    assume(not c["cap_total"])
    force, _, _, _ = forces_of(c)
    n = c["n"]
    f_n = float(force[1] @ n)
    f_t = np.linalg.norm(force[1] - f_n * n)
    r = c["radius"]
    arms = r - 0.5 * overlap(c)
    v_rel = (c["vel"][1] + np.cross(c["omega"][1], -arms[1] * n)) - (c["vel"][0] + np.cross(c["omega"][0], arms[0] * n))
    v_t = np.linalg.norm(v_rel - (v_rel @ n) * n)
    k_n = contact.hertz_prefactor(E_STAR[0, 0], contact.effective_radius(*r))
    c_n = 0.0 if c["damping"] is None else contact.normal_damping_coefficient(
        c["damping"], contact.effective_mass(*c["mass"]), k_n, overlap(c))
    c_t = 0.0 if c["ct_ratio"] is None else c["ct_ratio"] * c_n
    assert f_t <= c["mu"] * abs(f_n) + c_t * v_t * (1 + 1e-9) + 1e-12 * np.linalg.norm(force[1])
