"""Binary impacts on the reference engine against closed-form theory (validation/collisions.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adapters.errors import EngineError
from adapters.reference import ReferenceEngine
from adapters.scene import SceneError
from validation.collisions import CollisionSpec, analyse_collision, collision_scene, run_collision
from validation.theory import hertz_impact, sliding_spin, sliding_tangential_restitution

GEOMETRIES = {
    "equal spheres": dict(),
    "unequal spheres": dict(radius2=0.012),
    "sphere-plane": dict(plane=True),
    "sphere on a frozen sphere": dict(frozen_partner=True),
}
ENGINE = ReferenceEngine()


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_elastic_head_on_impact_matches_hertz(geometry, tmp_path):
    spec = CollisionSpec(steps_per_contact=50, **GEOMETRIES[geometry])
    outcome, result = run_collision(spec, ENGINE, tmp_path)
    h = spec.hertz()
    assert outcome.peak_force == pytest.approx(h.peak_force, rel=1e-3)
    assert outcome.max_overlap == pytest.approx(h.max_overlap, rel=1e-3)
    assert outcome.contact_time == pytest.approx(h.contact_time, rel=1e-3)
    assert outcome.restitution == pytest.approx(1.0, abs=5e-4)
    assert result.metadata["complete"]


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_reduced_quantities_of_each_geometry(geometry):
    spec = CollisionSpec(**GEOMETRIES[geometry])
    e_star, r_star, m_star = spec.reduced()
    m1 = 4 / 3 * math.pi * spec.radius ** 3 * spec.density
    m2 = 4 / 3 * math.pi * spec.r2 ** 3 * spec.density
    assert e_star == pytest.approx(spec.young / (2 * (1 - spec.poisson ** 2)), rel=1e-14)
    if spec.plane:
        assert (r_star, m_star) == (spec.radius, pytest.approx(m1, rel=1e-14))
    else:
        assert r_star == pytest.approx(spec.radius * spec.r2 / (spec.radius + spec.r2), rel=1e-14)
        assert m_star == pytest.approx(m1 if spec.frozen_partner else m1 * m2 / (m1 + m2), rel=1e-14)


def test_pair_collision_conserves_momentum(tmp_path):
    spec = CollisionSpec(radius2=0.012, restitution=0.4, friction_angle=20.0, angle=30.0, steps_per_contact=50)
    _, result = run_collision(spec, ENGINE, tmp_path)
    ts = result.timeseries
    m1 = 4 / 3 * math.pi * spec.radius ** 3 * spec.density
    m2 = 4 / 3 * math.pi * spec.r2 ** 3 * spec.density
    for axis, v0 in (("x", spec.normal_speed), ("y", spec.tangential_speed), ("z", 0.0)):
        p = m1 * ts[f"v{axis}_0"] + m2 * ts[f"v{axis}_1"]
        assert np.all(np.abs(p - m1 * v0) <= 1e-12 * m1 * spec.speed)


RESTITUTIONS = [0.1, 0.3, 0.5, 0.7, 0.9]


@pytest.mark.parametrize("rule", ["clamped", "free"])
@pytest.mark.parametrize("e", RESTITUTIONS)
def test_damped_impact_reproduces_the_restitution(e, rule, tmp_path):
    """At 100 steps per contact the worst case (e = 0.1, free) is 1.7e-3 off; 200 steps halve it."""
    spec = CollisionSpec(restitution=e, damping_end=rule, steps_per_contact=100)
    outcome, _ = run_collision(spec, ENGINE, tmp_path)
    assert outcome.restitution == pytest.approx(e, abs=2e-3)


def test_free_rule_lets_the_force_turn_attractive_and_clamped_does_not(tmp_path):
    free, free_result = run_collision(CollisionSpec(restitution=0.3, damping_end="free", steps_per_contact=100),
                                      ENGINE, tmp_path / "free")
    clamped, clamped_result = run_collision(CollisionSpec(restitution=0.3, steps_per_contact=100), ENGINE,
                                            tmp_path / "clamped")
    # force on body 0 along +x means attraction towards its partner
    assert free_result.timeseries["fx_0"].max() > 0.01 * free.peak_force
    assert clamped_result.timeseries["fx_0"].max() == 0.0


MU = 0.1
SPRINGS_AND_CAPS = [(s, c) for s in ("incremental", "total") for c in ("elastic", "total")]


@pytest.mark.parametrize("spring,cap", SPRINGS_AND_CAPS)
@pytest.mark.parametrize("e", [1.0, 0.5])
def test_oblique_gross_sliding_impact_on_a_plane(spring, cap, e, tmp_path):
    """tan θ = 1.73 > 3.5 μ(1+e): the contact slides throughout; C_t = 0 (see the report on C_t = C_n)."""
    theta = 60.0
    spec = CollisionSpec(plane=True, angle=theta, restitution=e, friction_angle=math.degrees(math.atan(MU)),
                         tangential_spring=spring, coulomb_cap=cap, tangential_damping_ratio=0.0,
                         steps_per_contact=100)
    outcome, _ = run_collision(spec, ENGINE, tmp_path)
    assert outcome.tangential_restitution == pytest.approx(sliding_tangential_restitution(MU, e, theta), rel=1e-2)
    assert outcome.angular_velocity < 0        # +y slip on a wall facing −x spins the sphere about −z
    assert -outcome.angular_velocity == pytest.approx(sliding_spin(MU, e, spec.normal_speed, spec.radius), rel=1e-2)
    assert outcome.restitution == pytest.approx(e, abs=2e-3)


def test_unfinished_impact_is_refused(tmp_path):
    """A run stopped mid-contact must not yield an outcome that looks like a complete impact."""
    spec = CollisionSpec(steps_per_contact=50)
    scene = collision_scene(spec)
    result = ENGINE.run(scene.with_changes(duration=0.5 * spec.hertz().contact_time), tmp_path)
    with pytest.raises(EngineError, match="did not separate"):
        analyse_collision(spec, scene, result.timeseries)


def test_collision_scene_geometry():
    spec = CollisionSpec(radius2=0.01, angle=30.0, steps_per_contact=60)
    scene = collision_scene(spec)
    gap = np.linalg.norm(scene.particles.positions[1] - scene.particles.positions[0]) - spec.radius - spec.r2
    assert gap == pytest.approx(2 * spec.normal_speed * scene.dt, rel=1e-9)
    assert scene.dt == pytest.approx(spec.hertz().contact_time / 60, rel=1e-12)
    np.testing.assert_allclose(scene.particles.velocities[0], [spec.normal_speed, spec.tangential_speed, 0.0])
    assert scene.duration > 2.5 * spec.hertz().contact_time
    assert scene.recording.body_states and scene.recording.bodies == (0, 1)


def test_stiff_plane_has_its_own_material_and_the_rigid_reduced_modulus():
    spec = CollisionSpec(plane=True, plane_young_factor=1e6)
    scene = collision_scene(spec)
    assert len(scene.materials) == 2 and scene.planes[0].material == 1
    assert scene.materials[1].young == 1e6 * spec.young and scene.materials[1].poisson == spec.poisson
    e_star, r_star, m_star = spec.reduced()
    assert e_star == pytest.approx(spec.young / (1 - spec.poisson ** 2), rel=2e-6)
    assert r_star == spec.radius
    assert scene.dt == pytest.approx(hertz_impact(e_star, r_star, m_star, spec.speed).contact_time / 200, rel=1e-12)
    grain = collision_scene(CollisionSpec(plane=True))
    assert len(grain.materials) == 1 and grain.planes[0].material == 0


def test_stiff_plane_impact_matches_the_rigid_plane_closed_form(tmp_path):
    """A plane 1e6 × stiffer than the grain: E* = E/(1 − ν²), R* = r, m* = m within 1e-3 (an engine that gives
    the plane the grain's material instead peaks 24 % low and stays in contact 32 % long)."""
    spec = CollisionSpec(plane=True, plane_young_factor=1e6, steps_per_contact=100)
    outcome, _ = run_collision(spec, ENGINE, tmp_path)
    mass = 4 / 3 * math.pi * spec.radius ** 3 * spec.density
    h = hertz_impact(spec.young / (1 - spec.poisson ** 2), spec.radius, mass, spec.speed)
    assert outcome.peak_force == pytest.approx(h.peak_force, rel=1e-3)
    assert outcome.max_overlap == pytest.approx(h.max_overlap, rel=1e-3)
    assert outcome.contact_time == pytest.approx(h.contact_time, rel=1e-3)


@pytest.mark.parametrize("kwargs,field_name", [
    (dict(speed=0.0), "speed"), (dict(speed=math.nan), "speed"), (dict(angle=90.0), "angle"),
    (dict(angle=-1.0), "angle"), (dict(steps_per_contact=4), "steps_per_contact"),
    (dict(plane=True, radius2=0.01), "radius2"), (dict(radius2=-0.01), "radius2"), (dict(radius=0.0), "radius"),
    (dict(plane=True, plane_young_factor=0.0), "plane_young_factor"),
    (dict(plane=True, plane_young_factor=math.inf), "plane_young_factor"),
    (dict(plane_young_factor=1e6), "plane_young_factor"),
])
def test_bad_collision_spec_names_the_field(kwargs, field_name):
    with pytest.raises(SceneError) as info:
        CollisionSpec(**kwargs)
    assert info.value.field_name == field_name


@pytest.mark.parametrize("rule", ["clamped", "free"])
@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_restitution_uses_the_right_mass_in_every_geometry(geometry, rule, tmp_path):
    """C_n = α√(m* K_n)δ^{1/4} with m* the reduced mass, or the free body's mass against a plane or frozen sphere."""
    spec = CollisionSpec(restitution=0.5, damping_end=rule, steps_per_contact=100, **GEOMETRIES[geometry])
    outcome, _ = run_collision(spec, ENGINE, tmp_path)
    assert outcome.restitution == pytest.approx(0.5, abs=2e-3)


@pytest.mark.parametrize("geometry", ["equal spheres", "unequal spheres", "sphere on a frozen sphere"])
@pytest.mark.parametrize("e", [1.0, 0.5])
def test_oblique_gross_sliding_between_spheres(geometry, e, tmp_path):
    """Same impulse theory for two spheres, with Rω scaled by m*/m₁.  E = 100 GPa: the line of centres turns by
    ~V_t t_c/(r₁+r₂) during the contact (not in the theory), 1.5 % off at 1 GPa, < 0.5 % here."""
    spec = CollisionSpec(young=1e11, angle=60.0, restitution=e, friction_angle=math.degrees(math.atan(MU)),
                         tangential_damping_ratio=0.0, steps_per_contact=100, **GEOMETRIES[geometry])
    outcome, _ = run_collision(spec, ENGINE, tmp_path)
    _, _, m_star = spec.reduced()
    m1 = 4 / 3 * math.pi * spec.radius ** 3 * spec.density
    assert outcome.tangential_restitution == pytest.approx(sliding_tangential_restitution(MU, e, 60.0), rel=1e-2)
    assert -outcome.angular_velocity == pytest.approx(
        sliding_spin(MU, e, spec.normal_speed, spec.radius, mass_ratio=m_star / m1), rel=1e-2)
