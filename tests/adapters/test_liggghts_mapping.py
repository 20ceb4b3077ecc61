"""LIGGGHTS parameter mapping and input generation, without LIGGGHTS."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adapters.errors import SceneNotSupported, UnrealizableOption
from adapters.liggghts import LiggghtsEngine, inputs, mapping
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from reference_engine.damping import alpha_from_restitution, restitution_from_alpha

GLASS = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)


def pair_scene(material=GLASS, contact_model=ContactModel(), roles=(0, 0), velocities=((0.25, 0, 0), (-0.25, 0, 0)),
               planes=(), periodic=(False, False, False), bodies=(0, 1), gravity=(0.0, 0.0, 0.0), materials=None,
               positions=((-0.0251, 0, 0), (0.0251, 0, 0))):
    mats = materials or (material,)
    return Scene(materials=mats, particles=Particles(np.array(positions, float), np.array([0.025, 0.025]),
                                                     role=np.array(roles), velocities=np.array(velocities, float)),
                 domain=Domain((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2), periodic), dt=1e-6, duration=1e-4,
                 planes=planes, contact_model=contact_model, gravity=gravity,
                 recording=Recording(bodies=bodies, body_states=True, sample_interval=1e-5))


# ----------------------------------------------------------------------------------------- damping
def test_beta_and_alpha_closed_forms():
    assert mapping.beta(1.0) == 0.0
    assert mapping.beta(0.5) == pytest.approx(math.log(0.5) / math.sqrt(math.log(0.5) ** 2 + math.pi ** 2))
    assert mapping.alpha_liggghts(0.5) == pytest.approx(0.48177, abs=1e-5)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.7, 0.9, 0.99])
def test_free_rule_passes_e_through_and_matches_the_exact_alpha(e):
    assert mapping.liggghts_restitution(e, "free") == e
    assert mapping.alpha_liggghts(e) == pytest.approx(alpha_from_restitution(e, "free"), rel=1e-8)


def test_clamped_e_half_maps_to_0_43629():
    assert mapping.liggghts_restitution(0.5, "clamped") == pytest.approx(0.43629, abs=1e-4)


@pytest.mark.parametrize("e,expected", [(0.3, 0.16522), (0.7, 0.67919), (0.9, 0.89789)])
def test_clamped_mapping_table(e, expected):
    assert mapping.liggghts_restitution(e, "clamped") == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_clamped_mapping_realizes_the_reference_alpha(e):
    e_l = mapping.liggghts_restitution(e, "clamped")
    alpha = mapping.alpha_liggghts(e_l)
    assert alpha == pytest.approx(alpha_from_restitution(e, "clamped"), rel=1e-10)
    assert restitution_from_alpha(alpha, "clamped") == pytest.approx(e, abs=1e-8)


def test_restitution_for_alpha_inverts_alpha_liggghts():
    for e_l in (0.06, 0.2, 0.5, 0.8, 1.0):
        assert mapping.restitution_for_alpha(mapping.alpha_liggghts(e_l)) == pytest.approx(e_l, rel=1e-12)
    assert mapping.restitution_for_alpha(math.sqrt(5.0)) == 0.0


def test_restitution_outside_liggghts_range_is_refused():
    with pytest.raises(SceneNotSupported, match=r"coefficientRestitution .*\(0\.05, 1\]"):
        mapping.liggghts_restitution(0.2, "clamped")      # e_L = 0.034
    with pytest.raises(SceneNotSupported):
        mapping.liggghts_restitution(0.04, "free")


# ----------------------------------------------------------------------------------------- moduli
def test_natural_damping_ratio_one_material():
    assert mapping.natural_damping_ratio(GLASS, GLASS) == pytest.approx(math.sqrt(2 * 0.7 / 1.7), rel=1e-14)
    assert mapping.natural_damping_ratio(GLASS, GLASS) == pytest.approx(0.9075, abs=1e-4)


def test_natural_damping_ratio_mixed_materials_uses_sn_st():
    steel = Material(2e11, 0.28, 7800.0)
    y = mapping.effective_young(GLASS, steel)
    g = mapping.effective_shear(GLASS, steel)
    assert y == pytest.approx(1 / ((1 - 0.09) / 1e9 + (1 - 0.28 ** 2) / 2e11))
    assert g == pytest.approx(1 / (2 * 1.7 * 1.3 / 1e9 + 2 * 1.72 * 1.28 / 2e11))
    assert mapping.natural_damping_ratio(GLASS, steel) == pytest.approx(math.sqrt(8 * g / (2 * y)))


# ----------------------------------------------------------------------------------------- options
def test_default_contact_model_with_friction_is_unrealizable():
    scene = pair_scene()
    options = {d.option: d for d in mapping.unrealizable(scene)}
    assert set(options) == {"tangential_spring", "tangential_damping_ratio"}
    assert options["tangential_spring"].closest == "total"
    assert options["tangential_damping_ratio"].closest == pytest.approx(0.907485, abs=1e-6)
    with pytest.raises(UnrealizableOption, match="tangential_spring"):
        LiggghtsEngine().check(scene)


def test_liggghts_native_model_is_realizable():
    cm = ContactModel("clamped", "total", "elastic", 0.9075)
    assert mapping.unrealizable(pair_scene(contact_model=cm)) == []
    assert mapping.unrealizable(pair_scene(contact_model=ContactModel("free", "total", "elastic", 0.0))) == []
    realized, devs = mapping.realized_contact_model(pair_scene(contact_model=cm))     # closest=False: no refusal
    assert devs == [] and realized["tangential_damping_ratio"] == pytest.approx(math.sqrt(1.4 / 1.7), rel=1e-12)
    assert mapping.model_settings(pair_scene(contact_model=cm)) == {"limitForce": "on", "tangential_damping": "on"}
    off = pair_scene(contact_model=ContactModel("free", "total", "elastic", 0.0))
    assert mapping.model_settings(off) == {"limitForce": "off", "tangential_damping": "off"}


def test_options_a_scene_does_not_exercise_are_never_refused():
    frictionless = Material(1e9, 0.3, 2700.0, restitution=0.5)
    scene = pair_scene(material=frictionless, contact_model=ContactModel("clamped", "incremental", "total", 1.0))
    assert mapping.unrealizable(scene) == []
    assert mapping.realized_contact_model(scene) == (scene.contact_model.to_dict(), [])     # kept as requested


def test_coulomb_cap_total_is_unrealizable():
    scene = pair_scene(contact_model=ContactModel("clamped", "total", "total", 0.0))
    assert [d.option for d in mapping.unrealizable(scene)] == ["coulomb_cap"]
    assert "elastic" in mapping.unrealizable(scene)[0].describe()


def test_closest_option_engine_passes_check():
    LiggghtsEngine(closest=True).check(pair_scene())


# ----------------------------------------------------------------------------------------- support
def test_oblique_plane_is_refused():
    scene = pair_scene(planes=(Plane((0, 0, -0.1), (0, 1, 1)),))
    with pytest.raises(SceneNotSupported, match="axis-aligned"):
        mapping.check_supported(scene)


def test_negative_poisson_is_refused():
    scene = pair_scene(material=Material(1e9, -0.2, 2700.0), bodies=())
    with pytest.raises(SceneNotSupported, match="poisson"):
        mapping.check_supported(scene)


def test_hard_and_soft_flags():
    assert mapping.particle_flags(pair_scene()) == []
    assert mapping.particle_flags(pair_scene(material=Material(7e10, 0.3, 2700.0))) == ["hard_particles yes"]
    assert mapping.particle_flags(pair_scene(material=Material(1e6, 0.3, 2700.0))) == ["soft_particles yes"]


def test_processor_grid_splits_longest_periodic_axis_never_gravity():
    scene = pair_scene(periodic=(True, False, False))
    assert mapping.processor_grid(scene, 2) == (2, 1, 1)
    tall = Scene(materials=(GLASS,), particles=Particles(np.array([[0.05, 0.05, 0.05]]), np.array([0.005])),
                 domain=Domain((0, 0, 0), (0.1, 0.06, 1.0)), dt=1e-6, duration=1e-5, gravity=(0, 0, -9.81))
    assert mapping.processor_grid(tall, 2) == (2, 1, 1)
    with pytest.raises(ValueError, match="processors"):
        LiggghtsEngine(mpi_ranks=2, processors=(1, 1, 1))


# ----------------------------------------------------------------------------------------- inputs
def native(**kw):
    return pair_scene(contact_model=ContactModel("clamped", "total", "elastic", 0.9075), **kw)


def test_types_per_material_and_role_and_heavy_kinematic_density():
    scene = native(roles=(Role.FREE, Role.KINEMATIC), bodies=(0,))
    plan = inputs.make_plan(scene)
    assert plan.type_holding == ["free", "moved"]
    data = inputs.data_file_text(scene, plan)
    atoms = data.split("Atoms")[1].split("Velocities")[0].split()
    assert atoms[:4] == ["1", "1", "0.05", "2700.0"]
    assert float(atoms[13]) == pytest.approx(2700.0 * mapping.HEAVY_DENSITY_FACTOR)
    assert plan.move_groups == [((-0.25, 0.0, 0.0), [1])]
    script = inputs.input_script(scene, plan)
    assert "fix mv0 mv0 move linear -0.25 0.0 0.0" in script
    assert "exclude type 2 2" in script
    assert "fix integr free nve/sphere" in script


def test_recorded_frozen_body_is_moved_at_zero_velocity_not_frozen():
    plan = inputs.make_plan(native(roles=(Role.FREE, Role.FROZEN), bodies=(0, 1)))
    assert plan.type_holding == ["free", "moved"]
    assert plan.move_groups == [((0.0, 0.0, 0.0), [1])]
    plan = inputs.make_plan(native(roles=(Role.FREE, Role.FROZEN), bodies=(0,)))
    assert plan.type_holding == ["free", "frozen"]
    script = inputs.input_script(native(roles=(Role.FREE, Role.FROZEN), bodies=(0,)), plan)
    assert script.count(" freeze") == 1


def test_clamped_restitution_matrix_and_model_keywords_in_script():
    scene = native()
    script = inputs.input_script(scene, inputs.make_plan(scene))
    e_l = float(script.split("coefficientRestitution peratomtypepair 1 ")[1].split()[0])
    assert e_l == pytest.approx(0.43629, abs=1e-4)
    assert "pair_style gran model hertz tangential history limitForce on tangential_damping on" in script
    assert "newton off" in script and "communicate single vel yes" in script and "bin" in script
    assert "multi" not in script
    mu = float(script.split("coefficientFriction peratomtypepair 1 ")[1].split()[0])
    assert mu == pytest.approx(math.tan(math.radians(20.0)))


def test_periodic_positions_are_wrapped_with_image_flags():
    scene = native(positions=((0.19, 0, 0), (0.2 + 0.05, 0, 0)), periodic=(True, False, False))
    data = inputs.data_file_text(scene, inputs.make_plan(scene))
    rows = [line.split() for line in data.split("Atoms")[1].split("Velocities")[0].strip().splitlines()]
    x2, ix2 = float(rows[1][4]), int(rows[1][7])
    assert x2 + 0.4 * ix2 == pytest.approx(0.25, abs=1e-15) and ix2 == 1 and -0.2 <= x2 < 0.2
    assert "boundary p m m" in inputs.input_script(scene, inputs.make_plan(scene))


def test_plane_becomes_primitive_wall_on_free_grains_and_gravity_is_removed_from_force():
    scene = native(planes=(Plane((0, 0, -0.1), (0, 0, 1)),), gravity=(0, 0, -9.81), bodies=(0,))
    script = inputs.input_script(scene, inputs.make_plan(scene))
    assert "fix wall0 free wall/gran model hertz tangential history primitive type 1 zplane -0.1 " \
           "limitForce on tangential_damping on" in script
    assert "fix grav free gravity 9.81 vector 0.0 0.0 -1.0" in script
    assert "variable fz0 equal fz[1]-mass[1]*(-9.81)" in script
    assert "(abs(z[1]-(-0.1))<c_rad[1])" in script


def test_too_many_kinematic_velocities_refused():
    n = inputs.MAX_MOVE_GROUPS + 1
    pos = np.array([[0.1 * k, 0, 0] for k in range(n)])
    scene = Scene(materials=(GLASS,), particles=Particles(pos, np.full(n, 0.01), role=np.full(n, Role.KINEMATIC),
                                                          velocities=np.array([[k, 0, 0] for k in range(n)], float)),
                  domain=Domain((-1, -1, -1), (3, 1, 1)), dt=1e-6, duration=1e-5)
    with pytest.raises(SceneNotSupported, match="fix move"):
        inputs.make_plan(scene)


def test_grain_behind_a_plane_is_refused():
    # the Scene itself refuses it now, before any engine sees it
    from adapters.scene import SceneError
    with pytest.raises(SceneError, match=r"behind planes\[0\]"):
        native(planes=(Plane((0, 0, 0.1), (0, 0, 1)),), bodies=())


def test_plane_material_without_particles_gets_its_own_type():
    wall = Material(7e10, 0.25, 7800.0, restitution=0.9, friction_angle=10.0, name="steel")
    scene = native(materials=(GLASS, wall), planes=(Plane((0, 0, -0.1), (0, 0, 1), material=1),), bodies=())
    plan = inputs.make_plan(scene)
    assert plan.type_holding == ["free", "plane"] and plan.plane_type == [2]
    e_pair = 0.5 * (0.5 + 0.9)
    assert plan.restitution[0, 1] == pytest.approx(mapping.liggghts_restitution(e_pair, "clamped"))
    assert plan.friction[0, 1] == pytest.approx(math.tan(math.radians(10.0)))
    script = inputs.input_script(scene, plan)
    assert "youngsModulus peratomtype 1000000000.0 70000000000.0" in script
    assert "hard_particles yes" in script
    assert "primitive type 2 zplane -0.1" in script
