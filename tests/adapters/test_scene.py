"""The Scene contract: every validation rule refuses bad input naming the field; effects; files; hash."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from adapters.scene import (ContactModel, Domain, Effect, Material, Particles, Plane, Recording, Role, Scene,
                            SceneError)

NAN, INF = math.nan, math.inf
MAT = dict(young=1e8, poisson=0.3, density=2500.0, restitution=0.5, friction_angle=20.0)
POS = [[0.01, 0.01, 0.01], [0.0125, 0.01, 0.01], [0.01, 0.0125, 0.01]]


def particles(**kw):
    args = dict(positions=POS, radii=[1e-3, 1e-3, 1e-3], role=[Role.FREE, Role.FROZEN, Role.KINEMATIC],
                velocities=[[0.1, 0, 0], [0, 0, 0], [0, 0.05, 0]])
    args.update(kw)
    return Particles(**args)


def scene(**kw):
    args = dict(materials=(Material(**MAT),), particles=particles(), domain=Domain((0, 0, 0), (0.02, 0.02, 0.02)),
                dt=1e-7, duration=1e-5, gravity=(0, 0, -9.81), planes=(Plane((0, 0, 0.005), (0, 0, 1)),),
                recording=Recording(bodies=(0, 2), body_states=True, sample_interval=1e-6), name="probe")
    args.update(kw)
    return Scene(**args)


def material(**kw):
    return Material(**{**MAT, **kw})


BAD_INPUTS = {
    # materials
    "young zero": (lambda: material(young=0.0), "material.young"),
    "young negative": (lambda: material(young=-1e9), "material.young"),
    "young nan": (lambda: material(young=NAN), "material.young"),
    "young text": (lambda: material(young="stiff"), "material.young"),
    "poisson -1": (lambda: material(poisson=-1.0), "material.poisson"),
    "poisson 0.5": (lambda: material(poisson=0.5), "material.poisson"),
    "poisson 0.7": (lambda: material(poisson=0.7), "material.poisson"),
    "poisson nan": (lambda: material(poisson=NAN), "material.poisson"),
    "density zero": (lambda: material(density=0.0), "material.density"),
    "density negative": (lambda: material(density=-2.0), "material.density"),
    "density inf": (lambda: material(density=INF), "material.density"),
    "restitution zero": (lambda: material(restitution=0.0), "material.restitution"),
    "restitution above 1": (lambda: material(restitution=1.01), "material.restitution"),
    "restitution negative": (lambda: material(restitution=-0.5), "material.restitution"),
    "friction angle negative": (lambda: material(friction_angle=-1.0), "material.friction_angle"),
    "friction angle 90": (lambda: material(friction_angle=90.0), "material.friction_angle"),
    "friction angle inf": (lambda: material(friction_angle=INF), "material.friction_angle"),
    "no materials": (lambda: scene(materials=()), "materials"),
    # particles
    "radius zero": (lambda: particles(radii=[1e-3, 0.0, 1e-3]), "particles.radii[1]"),
    "radius negative": (lambda: particles(radii=[1e-3, 1e-3, -1e-3]), "particles.radii[2]"),
    "radius nan": (lambda: particles(radii=[1e-3, NAN, 1e-3]), "particles.radii[1]"),
    "position nan": (lambda: particles(positions=[POS[0], [0.0125, 0.01, NAN], POS[2]]), "particles.positions[1, 2]"),
    "position inf": (lambda: particles(positions=[[INF, 0.01, 0.01], *POS[1:]]), "particles.positions[0, 0]"),
    "velocity nan": (lambda: particles(velocities=[[0, NAN, 0], [0, 0, 0], [0, 0, 0]]), "particles.velocities[0, 1]"),
    "spin inf": (lambda: particles(angular_velocities=[[0, 0, 0], [0, 0, 0], [0, 0, -INF]]),
                 "particles.angular_velocities[2, 2]"),
    "positions 2d": (lambda: particles(positions=[[0, 0], [1, 1], [2, 2]]), "particles.positions.shape"),
    "radii count": (lambda: particles(radii=[1e-3, 1e-3]), "particles.radii.shape"),
    "material count": (lambda: particles(material=[0, 0]), "particles.material.shape"),
    "velocity count": (lambda: particles(velocities=[[0, 0, 0]]), "particles.velocities.shape"),
    "no particles": (lambda: Particles(np.zeros((0, 3)), np.zeros(0)), "particles.positions"),
    "role unknown": (lambda: particles(role=[0, 5, 2]), "particles.role[1]"),
    "material index too big": (lambda: scene(particles=particles(material=[0, 1, 0])), "particles.material[1]"),
    "material index negative": (lambda: scene(particles=particles(material=[0, 0, -1])), "particles.material[2]"),
    "plane material index": (lambda: scene(planes=(Plane((0, 0, 0), (0, 0, 1), material=3),)), "planes[0].material"),
    "recorded body index": (lambda: scene(recording=Recording(bodies=(0, 7))), "recording.bodies"),
    "recorded body negative": (lambda: scene(recording=Recording(bodies=(-1,))), "recording.bodies"),
    # geometry
    "plane normal zero": (lambda: Plane((0, 0, 0), (0, 0, 0)), "plane.normal"),
    "plane point nan": (lambda: Plane((0, NAN, 0), (0, 0, 1)), "plane.point"),
    "plane normal 2d": (lambda: Plane((0, 0, 0), (0, 1)), "plane.normal"),
    "domain inverted": (lambda: Domain((0, 0, 0), (1, -1, 1)), "domain.upper[1]"),
    "domain flat": (lambda: Domain((0, 0, 0), (1, 1, 0)), "domain.upper[2]"),
    "domain nan": (lambda: Domain((0, NAN, 0), (1, 1, 1)), "domain.lower"),
    "domain periodic 2 axes": (lambda: Domain((0, 0, 0), (1, 1, 1), (True, False)), "domain.periodic"),
    # scalars
    "dt nan": (lambda: scene(dt=NAN), "dt"),
    "dt zero": (lambda: scene(dt=0.0), "dt"),
    "dt negative": (lambda: scene(dt=-1e-7), "dt"),
    "duration inf": (lambda: scene(duration=INF), "duration"),
    "duration below dt": (lambda: scene(duration=1e-8), "duration"),
    "gravity nan": (lambda: scene(gravity=(0, 0, NAN)), "gravity"),
    "gravity 2d": (lambda: scene(gravity=(0, -9.81)), "gravity"),
    "overlap tolerance 1": (lambda: scene(max_initial_overlap=1.0), "max_initial_overlap"),
    "overlap tolerance negative": (lambda: scene(max_initial_overlap=-0.01), "max_initial_overlap"),
    "overlap tolerance nan": (lambda: scene(max_initial_overlap=NAN), "max_initial_overlap"),
    "sample interval negative": (lambda: Recording(sample_interval=-1e-3), "recording.sample_interval"),
    "snapshot interval nan": (lambda: Recording(snapshot_interval=NAN), "recording.snapshot_interval"),
    # contact model enums and ratio
    "damping end": (lambda: ContactModel(damping_end="sticky"), "contact_model.damping_end"),
    "tangential spring": (lambda: ContactModel(tangential_spring="elastic"), "contact_model.tangential_spring"),
    "coulomb cap": (lambda: ContactModel(coulomb_cap="none"), "contact_model.coulomb_cap"),
    "ct ratio negative": (lambda: ContactModel(tangential_damping_ratio=-0.1), "contact_model.tangential_damping_ratio"),
    "ct ratio nan": (lambda: ContactModel(tangential_damping_ratio=NAN), "contact_model.tangential_damping_ratio"),
    # physics checks
    "initial overlap": (lambda: scene(particles=particles(positions=[POS[0], [0.01195, 0.01, 0.01], POS[2]])),
                        "particles.positions[0],[1]"),
    "overlap across the periodic boundary": (
        lambda: scene(domain=Domain((0, 0, 0), (0.02, 0.02, 0.02), (True, False, False)), planes=(),
                      particles=particles(positions=[[0.0005, 0.01, 0.01], [0.0194, 0.01, 0.01], POS[2]])),
        "particles.positions[0],[1]"),
    "coincident centres": (lambda: scene(particles=particles(positions=[POS[0], POS[0], POS[2]])),
                           "particles.positions[1]"),
    "body wider than half the periodic length": (
        lambda: scene(domain=Domain((0, 0, 0), (0.02, 0.0079, 0.02), (False, True, False)), planes=(),
                      particles=particles(positions=[[0.005, 0.002, 0.01], [0.01, 0.002, 0.01], [0.015, 0.002, 0.01]],
                                          radii=[1e-3, 2e-3, 1e-3])),
        "particles.radii[1]"),
    "dt above the stability bound": (lambda: scene(dt=1e-5), "dt"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_is_refused_naming_the_field(case):
    build, field_name = BAD_INPUTS[case]
    with pytest.raises(SceneError) as info:
        build()
    message = str(info.value)
    assert info.value.field_name == field_name
    assert message.startswith(f"{field_name} = "), message
    assert "\n" not in message and len(message) < 300


def test_the_base_scene_and_boundary_values_are_valid():
    s = scene()
    assert s.particles.count == 3
    for kw in (dict(poisson=-0.99), dict(poisson=0.49), dict(restitution=1.0), dict(friction_angle=0.0),
               dict(friction_angle=89.9)):
        material(**kw)
    ContactModel(tangential_damping_ratio=0.0)


def test_unstable_dt_is_allowed_on_request():
    bound = scene().stability_time_step
    c_p = math.sqrt(1e8 * 0.7 / (2500 * 1.3 * 0.4))
    assert bound == pytest.approx(1e-3 / c_p, rel=1e-12)
    scene(dt=0.99 * bound)
    with pytest.raises(SceneError, match="^dt = "):
        scene(dt=1.01 * bound)
    assert scene(dt=1.01 * bound, allow_unstable_dt=True).dt == 1.01 * bound


def test_overlaps_within_tolerance_and_between_fixed_bodies_are_accepted():
    # 0.5 % of r between free grain 0 and frozen 1
    scene(particles=particles(positions=[POS[0], [0.011995, 0.01, 0.01], POS[2]]))
    with pytest.raises(SceneError):
        scene(particles=particles(positions=[POS[0], [0.011995, 0.01, 0.01], POS[2]]), max_initial_overlap=0.001)
    # frozen 1 and kinematic 2 overlapping by half a radius exert no force on each other
    scene(particles=particles(positions=[[0.005, 0.01, 0.01], [0.01, 0.01, 0.01], [0.0115, 0.01, 0.01]]))


def test_a_narrow_enough_body_fits_a_periodic_box():
    scene(domain=Domain((0, 0, 0), (0.02, 0.0081, 0.02), (False, True, False)), planes=(),
          particles=particles(positions=[[0.005, 0.002, 0.01], [0.01, 0.002, 0.01], [0.015, 0.002, 0.01]],
                              radii=[1e-3, 2e-3, 1e-3]))


def test_arrays_are_frozen_copies():
    pos = np.array(POS)
    p = particles(positions=pos)
    pos[0, 0] = 99.0
    assert p.positions[0, 0] == 0.01
    with pytest.raises(ValueError):
        p.positions[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene().dt = 1.0


# ---------------------------------------------------------------------------------------------- effects
def effect_scene(restitution=1.0, friction_angle=0.0, gravity=(0, 0, 0), roles=(0, 0), spins=None, planes=(),
                 periodic=(False, False, False), ratio=1.0, materials=None, material_index=(0, 0)):
    mats = materials or (Material(1e8, 0.3, 2500, restitution, friction_angle),)
    return Scene(materials=mats,
                 particles=Particles([[0.01, 0.01, 0.01], [0.013, 0.01, 0.01]], [1e-3, 1e-3], material=material_index,
                                     role=roles, angular_velocities=spins),
                 domain=Domain((0, 0, 0), (0.02, 0.02, 0.02), periodic), dt=1e-7, duration=1e-6, gravity=gravity,
                 planes=planes, contact_model=ContactModel(tangential_damping_ratio=ratio))


@pytest.mark.parametrize("kwargs,expected", [
    (dict(), set()),
    (dict(restitution=0.5), {Effect.NORMAL_DAMPING}),
    (dict(friction_angle=20), {Effect.FRICTION, Effect.ROTATION}),
    (dict(restitution=0.5, friction_angle=20), {Effect.NORMAL_DAMPING, Effect.FRICTION, Effect.ROTATION,
                                                Effect.TANGENTIAL_DAMPING}),
    (dict(restitution=0.5, friction_angle=20, ratio=0.0), {Effect.NORMAL_DAMPING, Effect.FRICTION, Effect.ROTATION}),
    (dict(gravity=(0, 0, -9.81)), {Effect.GRAVITY}),
    (dict(gravity=(0, 0, -9.81), roles=(1, 2)), {Effect.FROZEN, Effect.KINEMATIC}),   # nothing free to fall
    (dict(spins=[[0, 0, 5.0], [0, 0, 0]]), {Effect.ROTATION}),
    (dict(spins=[[0, 0, 5.0], [0, 0, 0]], roles=(1, 0)), {Effect.FROZEN}),         # a frozen spin is no rotation
    (dict(spins=[[0, 0, 5.0], [0, 0, 0]], roles=(2, 0)), {Effect.ROTATION, Effect.KINEMATIC}),
    (dict(planes=(Plane((0, 0, 0), (0, 0, 1)),)), {Effect.PLANES}),
    (dict(periodic=(True, False, True)), {Effect.PERIODIC}),
    # an unused frictional, damped material does not switch the effects on ...
    (dict(materials=(Material(1e8, 0.3, 2500), Material(1e8, 0.3, 2500, 0.5, 30))), set()),
    # ... a plane made of it does
    (dict(materials=(Material(1e8, 0.3, 2500), Material(1e8, 0.3, 2500, 0.5, 30)),
          planes=(Plane((0, 0, 0), (0, 0, 1), material=1),)),
     {Effect.PLANES, Effect.NORMAL_DAMPING, Effect.FRICTION, Effect.ROTATION, Effect.TANGENTIAL_DAMPING}),
])
def test_effects_of_representative_scenes(kwargs, expected):
    assert effect_scene(**kwargs).effects == frozenset(expected)


# ---------------------------------------------------------------------------------------------- files and hash
def test_save_load_round_trip(tmp_path):
    s = scene(contact_model=ContactModel("free", "total", "total", 0.9075), allow_unstable_dt=True, dt=2e-7,
              max_initial_overlap=0.02)
    s.save(tmp_path / "scene")
    assert sorted(p.name for p in (tmp_path / "scene").iterdir()) == ["particles.npz", "scene.json"]
    back = Scene.load(tmp_path / "scene")
    assert back.to_dict() == s.to_dict()
    for key, arr in s.particle_arrays().items():
        np.testing.assert_array_equal(back.particle_arrays()[key], arr)
        assert back.particle_arrays()[key].dtype == arr.dtype
    assert back.content_hash == s.content_hash
    assert back.name == "probe" and back.effects == s.effects and back.n_steps == s.n_steps


def test_load_refuses_another_format_version(tmp_path):
    import json
    scene().save(tmp_path)
    meta = json.loads((tmp_path / "scene.json").read_text())
    meta["format_version"] = 99
    (tmp_path / "scene.json").write_text(json.dumps(meta))
    with pytest.raises(SceneError, match="^format_version = 99"):
        Scene.load(tmp_path)


def test_content_hash_is_stable_and_ignores_the_name():
    a, b = scene(), scene()
    assert a.content_hash == b.content_hash
    assert len(a.content_hash) == 64
    assert scene(name="other").content_hash == a.content_hash


@pytest.mark.parametrize("change", [
    dict(dt=1.0000001e-7), dict(duration=2e-5), dict(gravity=(0, 0, -9.8)), dict(materials=(material(young=1.01e8),)),
    dict(materials=(material(friction_angle=20.0001),)), dict(planes=()),
    dict(planes=(Plane((0, 0, 0.005), (0, 0.01, 1)),)), dict(contact_model=ContactModel(damping_end="free")),
    dict(contact_model=ContactModel(tangential_damping_ratio=0.9)), dict(recording=Recording(bodies=(0,))),
    dict(max_initial_overlap=0.02), dict(allow_unstable_dt=True),
    dict(domain=Domain((0, 0, 0), (0.02, 0.02, 0.02), (False, False, True))),
    dict(domain=Domain((0, 0, 0), (0.02, 0.02, 0.021))),
    dict(particles=particles(positions=[[np.nextafter(0.01, 1), 0.01, 0.01], *POS[1:]])),
    dict(particles=particles(radii=[1e-3, 1e-3, 1.0001e-3])), dict(particles=particles(role=[0, 0, 2])),
    dict(particles=particles(velocities=[[0.1, 0, 0], [0, 0, 0], [0, 0.05, 1e-12]])),
    dict(particles=particles(angular_velocities=[[0, 0, 1], [0, 0, 0], [0, 0, 0]])),
], ids=lambda c: next(iter(c)))
def test_any_change_changes_the_content_hash(change):
    assert scene(**change).content_hash != scene().content_hash


def test_derived_step_counts():
    s = scene(dt=1e-7, duration=1e-5, recording=Recording(sample_interval=2.5e-7))
    assert s.n_steps == 100
    assert s.sample_every == 2            # 2.5 steps rounds (to even) to 2
    assert scene(recording=Recording()).sample_every == 1


@pytest.mark.parametrize("x", [-1e-20, -1e-17, 0.02, 0.04 - 1e-19, -0.02])
def test_centres_on_or_just_outside_a_periodic_face_are_accepted(x):
    """np.mod(-1e-20, L) rounds to L, which the periodic k-d tree used to refuse with a bare ValueError."""
    s = Scene(materials=(Material(1e8, 0.3, 2500),),
              particles=Particles([[x, 0.01, 0.01], [0.005, 0.01, 0.01]], [1e-3, 1e-3]),
              domain=Domain((0, 0, 0), (0.02, 0.02, 0.02), (True, False, False)), dt=1e-7, duration=1e-6)
    assert s.particles.count == 2
    with pytest.raises(SceneError, match=r"^particles.positions\[0\],\[1\]"):
        Scene(materials=(Material(1e8, 0.3, 2500),),
              particles=Particles([[x, 0.01, 0.01], [0.0199, 0.01, 0.01]], [1e-3, 1e-3]),
              domain=Domain((0, 0, 0), (0.02, 0.02, 0.02), (True, False, False)), dt=1e-7, duration=1e-6)


def test_contact_point_options_are_validated_and_written_only_away_from_their_defaults():
    with pytest.raises(SceneError, match=r"^contact_model.velocity_arm = 'full': allowed: deformed, radius$"):
        ContactModel(velocity_arm="full")
    with pytest.raises(SceneError, match=r"^contact_model.twist_rotation = 'yes': must be true or false$"):
        ContactModel(twist_rotation="yes")
    plain = scene()
    assert set(plain.to_dict()["contact_model"]) == {"damping_end", "tangential_spring", "coulomb_cap",
                                                     "tangential_damping_ratio"}   # hashes saved before them hold
    arm = scene(contact_model=ContactModel(velocity_arm="radius", twist_rotation=True))
    assert arm.to_dict()["contact_model"]["velocity_arm"] == "radius"
    assert arm.to_dict()["contact_model"]["twist_rotation"] is True
    assert arm.content_hash != plain.content_hash


# ------------------------------------------------------------------------------------------- names
BAD_NAMES = ["grain\n0.03 0 0 xy xz yz\n#", "", "x" * 65, "a#b", "a'b", 'a"b', "a$b", "a;b", "a/b", "tab\there",
             "é", "a\rb", "a\0b", 7, None]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_name_outside_the_printable_set_is_refused_naming_the_field(name):
    """issue row 1: a newline in Scene.name went into the data file's title and made LAMMPS run a triclinic box."""
    for build, field in ((lambda: scene(name=name), "name"), (lambda: material(name=name), "material.name")):
        with pytest.raises(SceneError, match=rf"^{field} = .*: must be 1-64 characters from \[A-Za-z0-9 _\.\+-\]$"):
            build()


def test_names_of_the_allowed_set_are_accepted():
    for name in ("probe", "x" * 64, "paper-mini R0.05 v0.5+th15_bed.1"):
        assert scene(name=name).name == name and material(name=name).name == name


def test_as_name_makes_a_valid_name_from_any_text():
    from adapters.scene import NAME_MAX, as_name, check_name

    assert as_name("contact-law co-t3/key/e=0.5") == "contact-law co-t3_key_e_0.5"
    long = as_name("p" * 70, "-R0.05-v0.5-th15")
    assert len(long) == NAME_MAX and long.endswith("-R0.05-v0.5-th15") and check_name("name", long) == long
    assert as_name("") == "_" and as_name("a\nb") == "a_b"


def test_a_drag_setup_name_is_checked_where_it_is_built():
    from validation.drag.presets import DragSetup, preset

    with pytest.raises(SceneError, match=r"^name = 'ci\\ntouch': must be 1-64 characters"):
        DragSetup(name="ci\ntouch")
    with pytest.raises(SceneError, match=r"^name = "):
        dataclasses.replace(preset("ci-tiny"), name="a" * 65)
