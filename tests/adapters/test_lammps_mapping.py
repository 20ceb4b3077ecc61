"""Scene → LAMMPS pair_style granular mapping, pure functions (no LAMMPS needed)."""
from __future__ import annotations

import numpy as np
import pytest

from adapters.errors import SceneNotSupported, UnrealizableOption
from adapters.lammps import LammpsEngine, inputs, mapping
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from reference_engine import contact
from reference_engine.damping import alpha_from_restitution


def pair_scene(materials=(Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0),), material=(0, 0),
               cm=ContactModel("clamped", "total", "total", 1.0, "radius"), planes=(), roles=(Role.FREE, Role.FREE)):
    r = 0.025
    return Scene(materials=materials, particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]),
                                                          np.array([r, r]), role=np.array(roles),
                                                          material=np.array(material),
                                                          velocities=np.array([[0.25, 0.1, 0], [-0.25, 0, 0]])),
                 domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=1e-6, duration=1e-4, planes=planes,
                 contact_model=cm, recording=Recording(bodies=(1,), body_states=True))


# ----------------------------------------------------------------------------------------- damping
def test_alpha_poly_is_lammps_tsuji_fit():
    assert mapping.alpha_poly(0.0) == 1.2728
    assert mapping.alpha_poly(1.0) == pytest.approx(3e-4, abs=1e-12)    # so "e = 1" still damps
    assert mapping.alpha_poly(0.5) == pytest.approx(0.34074, abs=1e-5)    # engines.md §1 table


@pytest.mark.parametrize("e,rule,expected", [(0.5, "clamped", 0.29642), (0.5, "free", 0.36665),
                                             (0.3, "clamped", 0.04178), (0.7, "clamped", 0.57567),
                                             (0.9, "clamped", 0.85931)])
def test_tsuji_input_matches_the_measured_remap(e, rule, expected):
    alpha = alpha_from_restitution(e, rule)
    e_in = mapping.tsuji_input(alpha)
    assert e_in == pytest.approx(expected, abs=2e-5)
    assert mapping.alpha_poly(e_in) == pytest.approx(alpha, rel=1e-13)


def test_strong_damping_takes_a_negative_fit_input_and_weak_damping_one_just_above_1():
    alpha = alpha_from_restitution(0.1, "clamped")                 # 2.78 > alpha_poly(0) = 1.2728
    e_in = mapping.tsuji_input(alpha)
    assert e_in < 0 and mapping.alpha_poly(e_in) == pytest.approx(alpha, rel=1e-13)
    assert mapping.TSUJI_ROOT == pytest.approx(1.00065377, abs=1e-8) and abs(mapping.alpha_poly(mapping.TSUJI_ROOT)) < 1e-14
    weak = alpha_from_restitution(0.9999, "clamped")               # 6.6e-5 < alpha_poly(1) = 3e-4
    e_in = mapping.tsuji_input(weak)
    assert 1.0 < e_in < mapping.TSUJI_ROOT and mapping.alpha_poly(e_in) == pytest.approx(weak, rel=1e-9)
    with pytest.raises(SceneNotSupported, match="alpha_poly"):
        mapping.tsuji_input(1e9)


# ----------------------------------------------------------------------------------------- pair_coeff
def test_pair_coeff_realizes_the_reference_constants_for_two_materials():
    a = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
    b = Material(3e9, 0.2, 2000.0, restitution=0.7, friction_angle=30.0)
    sc = pair_scene((a, b), (0, 1), ContactModel("free", "incremental", "total", 0.6, "radius"))
    c = mapping.pair_coeff(sc, a, b)
    e_star = contact.effective_young(a.young, a.poisson, b.young, b.poisson)
    # LAMMPS' K = (4/3) E/(2(1-nu^2)) for an explicitly set pair (no mixing)
    assert 4 / 3 * c.young / (2 * (1 - c.poisson ** 2)) == pytest.approx(4 / 3 * e_star, rel=1e-15)
    assert c.kt == pytest.approx(8 * contact.effective_shear(a.young, a.poisson, b.young, b.poisson), rel=1e-15)
    assert c.damping_model == "tsuji" and not c.limit_damping
    assert mapping.alpha_poly(c.damping_input) == pytest.approx(alpha_from_restitution(0.6, "free"), rel=1e-13)
    assert c.tangential_model == "mindlin/force" and c.ratio == 0.6
    assert c.friction == pytest.approx(np.tan(np.radians(20.0)))
    assert c.args().startswith("hertz/material ") and " damping tsuji tangential mindlin/force " in c.args()


def test_undamped_pair_uses_velocity_damping_zero_and_clamped_uses_limit_damping():
    elastic = Material(1e9, 0.3, 2700.0, restitution=1.0, friction_angle=20.0)
    c = mapping.pair_coeff(pair_scene((elastic,)), elastic, elastic)
    assert (c.damping_model, c.damping_input, c.limit_damping) == ("velocity", 0.0, False)
    damped = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
    c = mapping.pair_coeff(pair_scene((damped,)), damped, damped)
    assert c.limit_damping and c.args().endswith(" limit_damping") and c.tangential_model == "mindlin"


def test_wall_coeff_compensates_fix_wall_gran_modulus():
    mat = Material(1e9, 0.3, 2700.0, restitution=0.5)
    c = mapping.pair_coeff(pair_scene((mat,)), mat, mat)
    w = mapping.wall_coeff(c)
    # fix wall/gran stores K = (4/3) E/(2(1-nu)); pair_granular (4/3) E/(2(1-nu^2)): the same K
    assert w.young / (2 * (1 - w.poisson)) == pytest.approx(c.young / (2 * (1 - c.poisson ** 2)), rel=1e-15)
    assert (w.kt, w.damping_input, w.friction) == (c.kt, c.damping_input, c.friction)
    assert c.young != w.young                                  # the original is untouched


# ----------------------------------------------------------------------------------------- options
def test_elastic_cap_is_the_one_unrealizable_option():
    sc = pair_scene(cm=ContactModel("clamped", "incremental", "elastic", 1.0, "radius"))
    devs = mapping.unrealizable(sc)
    assert [(d.option, d.requested, d.closest) for d in devs] == [("coulomb_cap", "elastic", "total")]
    realized, closest_devs = mapping.realized_contact_model(sc, closest=True)
    assert realized["coulomb_cap"] == "total" and closest_devs == devs
    with pytest.raises(UnrealizableOption, match="coulomb_cap"):
        mapping.realized_contact_model(sc)                  # the factory's default: refuse, as the engine does
    with pytest.raises(UnrealizableOption, match="coulomb_cap"):
        LammpsEngine().check(sc)
    LammpsEngine(closest=True).check(sc)
    assert "coulomb_cap=elastic" in mapping.UNREALIZABLE
    assert mapping.CAPABILITIES["tangential_spring"].realizable == ("incremental", "total")
    assert mapping.CAPABILITIES["tangential_damping_ratio"].realizable is None          # any C_t/C_n


def test_elastic_cap_without_friction_is_not_a_deviation():
    frictionless = Material(1e9, 0.3, 2700.0, restitution=0.5)
    sc = pair_scene((frictionless,), cm=ContactModel("clamped", "incremental", "elastic", 1.0, "radius"))
    assert mapping.unrealizable(sc) == []


def test_input_script_has_one_pair_coeff_per_type_pair_and_freezes_frozen_grains():
    a = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
    b = Material(3e9, 0.2, 2000.0, restitution=0.7, friction_angle=30.0)
    sc = pair_scene((a, b), (0, 1), roles=(Role.FREE, Role.FROZEN))
    sc = sc.with_changes(recording=Recording(bodies=(0,), body_states=True))
    plan = inputs.make_plan(sc)
    script = inputs.input_script(sc, plan)
    assert sorted(plan.coeffs) == [(1, 1), (1, 2), (2, 2)]
    assert script.count("pair_coeff ") == 3 and "pair_style granular" in script
    assert "fix frz frozen freeze" in script and "fix integr free nve/sphere" in script
    assert "exclude type 2 2" in script


def test_planes_become_wall_gran_fixes_on_the_free_side():
    mat = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
    sc = pair_scene((mat,), planes=(Plane((0.0, 0.0, -0.05), (0, 0, 1)), Plane((0.2, 0.0, 0.0), (-1, 0, 0))))
    sc = sc.with_changes(domain=Domain((-0.1, -0.1, -0.1), (0.3, 0.1, 0.1)))
    script = inputs.input_script(sc, inputs.make_plan(sc))
    assert "wall/gran granular hertz/material" in script
    assert "zplane -0.05 NULL" in script and "xplane NULL 0.2" in script
    with pytest.raises(SceneNotSupported, match="axis-aligned"):
        mapping.plane_axis((0.6, 0.8, 0.0))


def test_known_differences_only_where_the_tangential_force_acts():
    frictionless = Material(1e9, 0.3, 2700.0, restitution=0.5)
    assert mapping.known_differences(pair_scene((frictionless,))) == []
    total = mapping.known_differences(pair_scene())
    assert len(total) == 1 and "rescaled" in total[0]
    incremental = mapping.known_differences(pair_scene(cm=ContactModel("clamped", "incremental", "total", 1.0, "radius")))
    assert incremental == []


def test_contact_point_arms_r_minus_half_delta_are_unrealizable_where_friction_acts():
    """pair_granular's relative velocity has the full radii: velocity_arm = deformed is refused (closest: a
    deviation) for a frictional scene, and no deviation without friction, where v_t never acts."""
    deformed = pair_scene(cm=ContactModel("clamped", "total", "total", 1.0))
    assert [(d.option, d.requested, d.closest) for d in mapping.unrealizable(deformed)] == [
        ("velocity_arm", "deformed", "radius")]
    with pytest.raises(UnrealizableOption, match="velocity_arm = 'deformed'.*full radii"):
        LammpsEngine().check(deformed)
    assert mapping.realized_contact_model(deformed, closest=True)[0]["velocity_arm"] == "radius"
    frictionless = Material(1e9, 0.3, 2700.0, restitution=0.5)
    assert mapping.unrealizable(pair_scene((frictionless,), cm=ContactModel())) == []
    twist = pair_scene(cm=ContactModel("clamped", "incremental", "total", 1.0, "radius", twist_rotation=True))
    assert [d.option for d in mapping.unrealizable(twist)] == ["twist_rotation"]


def test_a_plane_gets_one_wall_fix_per_free_material():
    a = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
    b = Material(3e9, 0.2, 2000.0, restitution=0.7, friction_angle=30.0)
    sc = pair_scene((a, b), (0, 1), planes=(Plane((0.0, 0.0, -0.05), (0, 0, 1), material=1),))
    plan = inputs.make_plan(sc)
    script = inputs.input_script(sc, plan)
    walls = [line for line in script.splitlines() if "wall/gran" in line]
    assert [w.split()[:3] for w in walls] == [["fix", "wall0t1", "wt1"], ["fix", "wall0t2", "wt2"]]
    assert walls[0].split()[6] == repr(mapping.wall_coeff(plan.coeffs[(1, 2)]).young)     # a–b law
    assert walls[1].split()[6] == repr(mapping.wall_coeff(plan.coeffs[(2, 2)]).young)     # b–b law


def test_elastic_cap_without_tangential_damping_is_not_a_deviation():
    """With C_t = 0 (or no normal damping) the capped force is the elastic one: both caps are one law."""
    undamped_t = pair_scene(cm=ContactModel("clamped", "incremental", "elastic", 0.0, "radius"))
    assert mapping.unrealizable(undamped_t) == []
    LammpsEngine().check(undamped_t)
    elastic = Material(1e9, 0.3, 2700.0, restitution=1.0, friction_angle=20.0)
    assert mapping.unrealizable(pair_scene((elastic,), cm=ContactModel("clamped", "incremental", "elastic", 1.0, "radius"))) == []
