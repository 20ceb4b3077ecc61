"""Effect elision: a term passed as None (pruned at compile time) gives the same run as the full term at zero.

Each comparison also checks that the term is live when non-zero, so an always-equal pair cannot pass.
"""
from __future__ import annotations

import numpy as np
import pytest

from adapters.reference import system_from_scene
from adapters.scene import Domain, Material, Particles, Plane, Scene
from reference_engine import contact
from reference_engine.simulation import make_system, simulate
from validation.theory import hertz_impact

from packings import SPACING, gas

YOUNG, POISSON, DENSITY = 1e8, 0.3, 2500.0
E_STAR = contact.effective_young(YOUNG, POISSON, YOUNG, POISSON)
G_STAR = contact.effective_shear(YOUNG, POISSON, YOUNG, POISSON)
STEPS = 1500


def box_system(**kw):
    """A gas periodic in x, y above a floor z = 0 (open z), spinning grains; keyword overrides for make_system."""
    rng = np.random.default_rng(5)
    g = gas(rng, (3, 3, 2), 1.0)
    n = len(g["radius"])
    r = g["radius"].min()
    t_c = hertz_impact(E_STAR, r / 2, 4 / 3 * np.pi * r ** 3 * DENSITY / 2, 2.0).contact_time
    args = dict(alpha=None, mu=[[0.0]], gravity=None, ct_ratio=None, rotation=None,
                angular_velocities=rng.uniform(-500, 500, (n, 3)))
    args.update(kw)
    omega = args.pop("angular_velocities")
    alpha, mu = args.pop("alpha"), args.pop("mu")
    return make_system(g["pos"], g["radius"], g["vel"], omega, np.zeros(n), np.zeros(n), [DENSITY], [[E_STAR]],
                       [[G_STAR]], alpha, mu, lower=g["lower"], upper=g["upper"], periodic=(True, True, False),
                       plane_point=[[0.0, 0.0, 0.0]], plane_normal=[[0.0, 0.0, 1.0]], plane_material=[0],
                       dt=t_c / 100, **args)


def run(system, force_friction=False):
    if force_friction:
        system.friction = True          # history arrays although μ = 0
    rows, _, _ = simulate(system, STEPS, sample_every=50)
    assert sum(r["coordination"] for r in rows) > 0, "no contact happened: the comparison would prove nothing"
    return system


def assert_same(a, b):
    np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-12 * SPACING)
    np.testing.assert_allclose(a.vel, b.vel, rtol=0, atol=1e-11)
    if a.omega is not None or b.omega is not None:
        wa = np.zeros_like(a.pos) if a.omega is None else a.omega
        wb = np.zeros_like(b.pos) if b.omega is None else b.omega
        np.testing.assert_allclose(wa, wb, rtol=0, atol=1e-9)


def assert_differs(a, b):
    assert np.abs(a.vel - b.vel).max() > 1e-4


def test_damping_none_equals_zero_alpha_table():
    base = dict(mu=[[0.4]], ct_ratio=1.0)
    elided, zero = run(box_system(alpha=None, **base)), run(box_system(alpha=[[0.0]], **base))
    assert elided.alpha is None
    assert_same(elided, zero)
    assert_differs(elided, run(box_system(alpha=[[0.5]], **base)))


def test_gravity_none_equals_zero_gravity():
    elided, zero = run(box_system(gravity=None)), run(box_system(gravity=[0.0, 0.0, 0.0]))
    assert elided.gravity is None
    assert_same(elided, zero)
    assert_differs(elided, run(box_system(gravity=[0.0, 0.0, -9.81])))


def test_rotation_none_equals_zero_spins_without_friction():
    elided = run(box_system(rotation=None))
    zero = run(box_system(rotation=True, angular_velocities=np.zeros((18, 3))))
    assert elided.omega is None and zero.omega is not None
    assert_same(elided, zero)
    np.testing.assert_array_equal(zero.omega, 0.0)        # no friction: nothing spins a grain up


def test_tangential_damping_none_equals_zero_ratio():
    base = dict(alpha=[[0.5]], mu=[[0.4]])
    elided, zero = run(box_system(ct_ratio=None, **base)), run(box_system(ct_ratio=0.0, **base))
    assert_same(elided, zero)
    assert_differs(elided, run(box_system(ct_ratio=1.0, **base)))


@pytest.mark.parametrize("spring_total", [False, True])
def test_no_history_equals_history_with_zero_friction(spring_total):
    base = dict(alpha=[[0.5]], ct_ratio=1.0, rotation=True, spring_total=spring_total)
    elided = run(box_system(mu=[[0.0]], **base))
    assert not elided.friction
    with_history = run(box_system(mu=[[0.0]], **base), force_friction=True)
    assert_same(elided, with_history)
    assert_differs(elided, run(box_system(mu=[[0.3]], **base)))


def scene(restitution=1.0, friction_angle=0.0, gravity=(0, 0, 0), planes=(), spin=0.0):
    pos = [[0.005, 0.005, 0.005], [0.008, 0.005, 0.005]]
    return Scene(materials=(Material(1e8, 0.3, 2500, restitution, friction_angle),),
                 particles=Particles(pos, [1e-3, 1e-3], velocities=[[0.1, 0, 0], [0, 0, 0]],
                                     angular_velocities=[[0, 0, spin], [0, 0, 0]]),
                 domain=Domain((0, 0, 0), (0.02, 0.02, 0.02)), dt=1e-6, duration=1e-5, gravity=gravity,
                 planes=planes)


def test_system_from_scene_elides_what_the_scene_does_not_need():
    s = system_from_scene(scene())
    assert s.alpha is None and s.omega is None and s.gravity is None and s.ct_ratio is None
    assert s.plane_normal is None and not s.friction
    full = system_from_scene(scene(0.5, 20.0, (0, 0, -9.81), (Plane((0, 0, 0), (0, 0, 1)),)))
    assert full.alpha is not None and full.omega is not None and full.gravity is not None
    assert full.ct_ratio == 1.0 and full.plane_normal is not None and full.friction
    spinning = system_from_scene(scene(spin=10.0))
    assert spinning.omega is not None and not spinning.friction
