"""Hypothesis fuzzing on the reference engine: contact states never give NaN or inf, and small random scenes
never produce non-finite values or energy from nothing."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from adapters import get_engine
from adapters.scene import Domain, Material, Particles, Recording, Scene
from reference_engine import contact
from reference_engine.forces import contact_force
from validation.theory import hertz_impact

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SCENES = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def contact_states(draw):
    """A contact with any normal, overlap up to 30 % of r, any relative velocity and stored tangential state."""
    n = np.array([draw(st.floats(-1, 1, **finite)) for _ in range(3)])
    assume(np.linalg.norm(n) > 1e-3)
    n /= np.linalg.norm(n)
    r = draw(st.floats(1e-3, 0.1))
    delta = draw(st.one_of(st.just(0.0), st.floats(0.0, 0.3 * r)))
    rv = [draw(st.floats(-50, 50, **finite)) for _ in range(3)]
    young = draw(st.floats(1e6, 2e11))
    e_star = contact.effective_young(young, 0.3, young, 0.3)
    g_star = contact.effective_shear(young, 0.3, young, 0.3)
    r_star = r / 2
    m_star = 4 / 3 * math.pi * r ** 3 * 2700 / 2
    k_n = contact.hertz_prefactor(e_star, r_star)
    alpha = draw(st.floats(0.0, 5.0))
    mu = draw(st.floats(0.0, 1.0))
    hist = [draw(st.floats(-1e3, 1e3, **finite)) for _ in range(3)]
    return dict(n=n, delta=delta, rv=rv, k_n=k_n, kt=contact.mindlin_prefactor(g_star, r_star),
                damping=alpha * math.sqrt(m_star * k_n), mu=mu, hist=tuple(hist),
                ct=draw(st.sampled_from([0.0, 0.9075, 1.0])), clamp=draw(st.booleans()),
                total=draw(st.booleans()), cap_total=draw(st.booleans()), dt=draw(st.floats(1e-8, 1e-4)),
                twist=draw(st.sampled_from([0.0, 1e-3, -0.05])))


def _state(**changes):
    """A sticking steel-like contact (r = 10 mm, δ = 0.1 mm), with ``changes`` applied."""
    e_star = contact.effective_young(2e11, 0.3, 2e11, 0.3)
    k_n = contact.hertz_prefactor(e_star, 0.005)
    base = dict(n=np.array([1.0, 0.0, 0.0]), delta=1e-4, rv=[0.0, 0.01, 0.0], k_n=k_n,
                kt=contact.mindlin_prefactor(contact.effective_shear(2e11, 0.3, 2e11, 0.3), 0.005),
                damping=0.5 * math.sqrt(0.005 * k_n), mu=0.5, hist=(0.0, 0.0, 0.0), ct=0.0, clamp=True,
                total=False, cap_total=False, dt=1e-6, twist=0.0)
    return {**base, **changes}


@FUZZ
@given(contact_states())
# stored elastic force almost along the normal: its projection is ~1e-163 of it, and √(old²/new²) overflowed
@example(_state(hist=(1e3, 1e-160, 0.0)))
# separating fast without the clamp: F_n < 0, the cap is μ|F_n|
@example(_state(rv=[50.0, 3.0, 0.0], clamp=False, cap_total=True, ct=1.0))
def test_contact_force_always_finite(s):
    out = contact_force(*s["n"], s["delta"], *s["rv"], s["k_n"], s["kt"], s["damping"], s["mu"], s["ct"], s["clamp"],
                        s["total"], s["cap_total"], s["dt"], s["twist"], s["hist"])
    assert np.all(np.isfinite(out[:6])), out
    assert np.all(np.isfinite(out[6])), out[6]
    f, ft = np.array(out[:3]), np.array(out[3:6])
    fn = float(f @ s["n"]) - float(ft @ s["n"])
    if s["clamp"]:
        assert fn >= -1e-9 * max(1.0, abs(fn)), "clamped normal force turned attractive"
    if s["cap_total"] and s["mu"] > 0:
        # the cap is μ|F_n| (LIGGGHTS' rule, see reference_engine.contact.coulomb_limit), also when an
        # unclamped damped contact pulls (F_n < 0)
        assert np.linalg.norm(ft) <= s["mu"] * abs(fn) * (1 + 1e-9) + 1e-12


@st.composite
def small_scenes(draw):
    """2–5 grains (r 5–30 mm, one shared material) with random velocities, never overlapping at the start."""
    n = draw(st.integers(2, 5))
    radii = np.array([draw(st.floats(0.005, 0.03)) for _ in range(n)])
    pos = np.array([[draw(st.floats(-0.06, 0.06, **finite)) for _ in range(3)] for _ in range(n)])
    for i in range(n):
        for j in range(i):
            assume(np.linalg.norm(pos[i] - pos[j]) > radii[i] + radii[j])
    # aim everyone at the centroid, so that collisions happen
    centre = pos.mean(axis=0)
    speed = np.array([draw(st.floats(0.05, 3.0)) for _ in range(n)])
    aim = centre - pos
    aim /= np.maximum(np.linalg.norm(aim, axis=1, keepdims=True), 1e-12)
    jitter = np.array([[draw(st.floats(-0.3, 0.3)) for _ in range(3)] for _ in range(n)])
    vel = (aim + jitter) * speed[:, None]
    spin = np.array([[draw(st.floats(-20, 20)) for _ in range(3)] for _ in range(n)])
    mat = Material(draw(st.floats(1e7, 1e10)), 0.3, 2700.0, draw(st.floats(0.2, 0.99)), draw(st.floats(1.0, 45.0)))
    spring = draw(st.sampled_from(["incremental", "total"]))
    return pos, radii, vel, spin, mat, spring


@SCENES
@given(small_scenes())
def test_small_scenes_stay_finite_and_never_gain_energy(tmp_path_factory, data):
    from adapters.scene import ContactModel

    pos, radii, vel, spin, mat, spring = data
    m = 4 / 3 * math.pi * radii ** 3 * mat.density
    v_rel = 2 * float(np.max(np.linalg.norm(vel, axis=1))) + 2 * float(np.max(np.linalg.norm(spin, axis=1) * radii))
    r_min = float(radii.min())
    h = hertz_impact(mat.young / (2 * (1 - 0.09)), r_min / 2, float(m.min()) / 2, v_rel)
    dt = min(h.contact_time / 60, 0.5 * r_min / math.sqrt(mat.young / mat.density))
    duration = 0.12 / max(v_rel / 2, 0.05) + 3 * h.contact_time
    steps = int(duration / dt)
    assume(steps < 20000)
    scene = Scene((mat,), Particles(pos, radii, velocities=vel, angular_velocities=spin),
                  Domain((-1, -1, -1), (1, 1, 1)), dt, duration,
                  contact_model=ContactModel(tangential_spring=spring),
                  recording=Recording(bodies=tuple(range(len(radii))), body_states=True,
                                      sample_interval=max(dt, duration / 200)))
    res = get_engine("reference", progress=False).run(scene, tmp_path_factory.mktemp("fuzz"))
    ts = res.timeseries
    assert np.all(np.isfinite(ts.to_numpy(float)))
    ke0 = float(np.sum(0.5 * m * np.einsum("ij,ij->i", vel, vel) + 0.2 * m * radii ** 2 * np.einsum("ij,ij->i", spin, spin)))
    # no potential at the start (no overlap): KE can only drop, up to the total spring's known ~1e-3 injection
    assert ts["kinetic_energy"].max() <= ke0 * (1 + 5e-3)
    p = sum(m[b] * np.array([ts[f"v{q}_{b}"].iloc[-1] for q in "xyz"]) for b in range(len(radii)))
    p0 = (m[:, None] * vel).sum(axis=0)
    assert np.linalg.norm(p - p0) <= 1e-9 * float(np.sum(m * np.linalg.norm(vel, axis=1)))
