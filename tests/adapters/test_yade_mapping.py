"""YADE parameter mapping (adapters/yade/mapping.py, params.py): pure functions, no YADE binary needed."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adapters.errors import SceneNotSupported, UnrealizableOption
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from adapters.yade import YadeEngine
from adapters.yade import mapping
from adapters.yade.params import build_params, wall_materials
from reference_engine import contact
from reference_engine.damping import alpha_from_restitution

GRAIN = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=20.0)
R = 0.025


def pair_scene(mat=GRAIN, mat2=None, cm=ContactModel(), planes=(), periodic=(False, False, False), radii=(R, R),
               lower=(-1, -1, -1), upper=(1, 1, 1), roles=(Role.FREE, Role.FREE), positions=((-0.1, 0, 0), (0.1, 0, 0))):
    mats = (mat,) if mat2 is None else (mat, mat2)
    p = Particles([list(x) for x in positions], list(radii), material=[0, len(mats) - 1], role=list(roles),
                  velocities=[[0.1, 0, 0], [0, 0, 0]])
    return Scene(materials=mats, particles=p, domain=Domain(lower, upper, periodic), dt=1e-6, duration=1e-4,
                 planes=planes, contact_model=cm, recording=Recording(bodies=(0,)))


# ------------------------------------------------------------------------------------------- precision
def test_binary_for_each_precision():
    assert mapping.binary_for("double") == "yade"
    assert mapping.binary_for("longdouble") == "yade-longdouble"
    assert mapping.binary_for("mpfr150") == "yade-mpfr150"


def test_unknown_precision_names_field_value_and_allowed():
    with pytest.raises(ValueError, match=r"precision = 'quad': allowed: double, longdouble, float128, mpfr150"):
        YadeEngine(precision="quad")


def test_bad_threads_rejected():
    with pytest.raises(ValueError, match="threads = 0"):
        YadeEngine(threads=0)


# ------------------------------------------------------------------------------------------- damping
@pytest.mark.parametrize("e, betan", [(0.5, 0.23303), (0.3, 0.45392), (0.7, 0.11157), (0.9, 0.03128)])
def test_betan_matches_measured_clamped_table(e, betan):
    # betan = α_clamped(e)/√6; the table values are the ones that reproduce e in real YADE runs
    assert mapping.betan_for(alpha_from_restitution(e, "clamped")) == pytest.approx(betan, abs=2e-5)


def test_betan_zero_for_elastic():
    assert mapping.betan_for(alpha_from_restitution(1.0, "clamped")) == 0.0


def test_betan_rejects_negative_alpha():
    with pytest.raises(ValueError, match="alpha"):
        mapping.betan_for(-0.1)


def test_betas_identical_materials_closed_form():
    nu = GRAIN.poisson
    bn = 0.2
    got = mapping.betas_for(bn, 1.0, mapping.effective_young(GRAIN, GRAIN), mapping.effective_shear(GRAIN, GRAIN))
    assert got == pytest.approx(bn * math.sqrt((2 - nu) / (2 * (1 - nu))), rel=1e-14)


materials = st.builds(Material, young=st.floats(1e6, 1e11), poisson=st.floats(-0.9, 0.49), density=st.just(2500.0))


@settings(max_examples=60, deadline=None)
@given(a=materials, b=materials, ratio=st.floats(0.0, 2.0), betan=st.floats(0.01, 2.0), delta=st.floats(1e-7, 1e-3))
def test_yade_tangential_damping_ratio_is_realized(a, b, ratio, betan, delta):
    """YADE's c_s/c_n = (β_s/β_n)√(ks/kn), ks = 8G*√(Rδ), kn = 2E*√(Rδ): must equal the requested ratio."""
    e_star, g_star = mapping.effective_young(a, b), mapping.effective_shear(a, b)
    betas = mapping.betas_for(betan, ratio, e_star, g_star)
    r_star = 0.01
    kn = 1.5 * (4 / 3 * e_star * math.sqrt(r_star)) * math.sqrt(delta)
    ks = 8 * g_star * math.sqrt(r_star) * math.sqrt(delta)
    mass = 0.3
    c_n, c_s = 2 * betan * math.sqrt(mass * kn), 2 * betas * math.sqrt(mass * ks)
    assert c_s / c_n == pytest.approx(ratio, rel=1e-12, abs=1e-15)
    # and YADE's c_n equals the reference α √(m K_n) δ^{1/4} with α = √6 β_n
    k_n = 4 / 3 * e_star * math.sqrt(r_star)
    assert c_n == pytest.approx(math.sqrt(6) * betan * math.sqrt(mass * k_n) * delta ** 0.25, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(a=materials, b=materials)
def test_effective_moduli_match_reference(a, b):
    assert mapping.effective_young(a, b) == pytest.approx(
        contact.effective_young(a.young, a.poisson, b.young, b.poisson), rel=1e-13)
    assert mapping.effective_shear(a, b) == pytest.approx(
        contact.effective_shear(a.young, a.poisson, b.young, b.poisson), rel=1e-13)


# ------------------------------------------------------------------------------------------- walls
def _yade_wall_constants(sphere: Material, e_w: float, nu_w: float, r: float):
    wall = mapping.YadeMaterial(e_w, nu_w, 1.0, 0.0, "w")
    r_yade = r / 2   # YADE: both reference radii are the sphere's
    return (4 / 3 * mapping.effective_young(sphere, wall) * math.sqrt(r_yade),
            8 * mapping.effective_shear(sphere, wall) * math.sqrt(r_yade))


def test_wall_material_identical_closed_form():
    e_w, nu_w = mapping.wall_material(GRAIN, GRAIN)
    assert nu_w == pytest.approx(GRAIN.poisson, rel=1e-12)
    assert e_w == pytest.approx(GRAIN.young / (math.sqrt(2) - 1), rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(sphere=materials, soft=st.floats(0.05, 1.0), nu_p=st.floats(-0.5, 0.49))
def test_wall_material_realizes_reference_plane_stiffness(sphere, soft, nu_p):
    plane = Material(sphere.young * soft, nu_p, 2500.0, name="plane")
    try:
        e_w, nu_w = mapping.wall_material(sphere, plane)
    except SceneNotSupported:
        return  # no solution for this pair: refused clearly (checked below for a stiff plane)
    kno, kso = _yade_wall_constants(sphere, e_w, nu_w, R)
    assert kno == pytest.approx(4 / 3 * mapping.effective_young(sphere, plane) * math.sqrt(R), rel=1e-11)
    assert kso == pytest.approx(8 * mapping.effective_shear(sphere, plane) * math.sqrt(R), rel=1e-11)


def test_wall_material_refuses_rigid_plane():
    with pytest.raises(SceneNotSupported, match="no YADE wall material"):
        mapping.wall_material(GRAIN, dataclasses.replace(GRAIN, young=1e12, name="rigid"))


def test_stiff_plane_falls_back_to_hertzian_walls():
    rigid = dataclasses.replace(GRAIN, young=1e12, name="rigid")
    scene = pair_scene(mat2=rigid, planes=(Plane((0, 0, -0.5), (0, 0, 1), material=1),))
    mats, walls, hertzian = wall_materials(scene)
    assert hertzian and mats[0].young == 1e12 and walls[0]["material"] == 2


def test_plane_walls_axis_sense_position():
    planes = (Plane((0, 0, -0.5), (0, 0, 1)), Plane((0.7, 0, 0), (-1, 0, 0)))
    scene = pair_scene(planes=planes)
    mats, walls, hertzian = wall_materials(scene)
    assert not hertzian
    assert [(w["axis"], w["sense"], w["position"]) for w in walls] == [(2, 1, -0.5), (0, -1, 0.7)]
    assert [w["material"] for w in walls] == [1, 2]


def test_oblique_plane_refused():
    scene = pair_scene(planes=(Plane((0, 0, -0.5), (0, 1, 1)),))
    with pytest.raises(SceneNotSupported, match=r"planes\[0\].normal .* axis-aligned"):
        build_params(scene)


# ------------------------------------------------------------------------------------------- options
def test_default_contact_model_is_realizable():
    assert mapping.unrealizable(pair_scene()) == []


@pytest.mark.parametrize("option, value", [("damping_end", "free"), ("tangential_spring", "total"),
                                           ("coulomb_cap", "total")])
def test_each_unrealizable_option(option, value):
    cm = dataclasses.replace(ContactModel(), **{option: value})
    devs = mapping.unrealizable(pair_scene(cm=cm))
    assert [(d.option, d.requested, d.realized) for d in devs] == [(option, value, mapping.CAPABILITIES[option].realizable[0])]
    with pytest.raises(UnrealizableOption, match=f"yade cannot realize contact_model.{option} = '{value}'"):
        mapping.realized_contact_model(pair_scene(cm=cm), closest=False)


def test_option_without_its_effect_is_realizable():
    elastic_frictionless = Material(1e9, 0.3, 2700.0)
    scene = pair_scene(mat=elastic_frictionless, cm=ContactModel("free", "total", "total"))
    assert mapping.unrealizable(scene) == []
    realized, devs = mapping.realized_contact_model(scene, closest=False)
    assert devs == [] and realized["damping_end"] == "free"      # not exercised: kept as requested


def test_closest_records_every_difference():
    cm = ContactModel("free", "total", "total", 0.5)
    realized, devs = mapping.realized_contact_model(pair_scene(cm=cm), closest=True)
    assert realized == {"damping_end": "clamped", "tangential_spring": "incremental", "coulomb_cap": "elastic",
                        "tangential_damping_ratio": 0.5}
    assert [d.option for d in devs] == ["damping_end", "tangential_spring", "coulomb_cap"]
    assert "requested 'free', YADE ran 'clamped'" in str(devs[0])
    arm = mapping.realized_contact_model(pair_scene(cm=ContactModel(velocity_arm="radius")), closest=True)[1]
    assert [(d.option, d.closest) for d in arm] == [("velocity_arm", "deformed")]


def test_twist_is_a_known_difference_unless_the_scene_asks_for_it():
    assert any("twist" in d for d in mapping.known_differences(pair_scene()))
    twisted = pair_scene(cm=ContactModel(twist_rotation=True))
    assert not any("twist" in d for d in mapping.known_differences(twisted))
    assert mapping.unrealizable(twisted) == []


# ------------------------------------------------------------------------------------------- cell
def test_cell_lengths_periodic_and_open_axes():
    scene = pair_scene(periodic=(True, True, False), lower=(0, 0, 0), upper=(0.4, 0.3, 0.2))
    cell = mapping.cell_lengths(scene)
    assert cell[:2] == [0.4, 0.3]
    assert cell[2] >= 3 * 0.2
    assert mapping.cell_lengths(pair_scene()) is None


def test_body_wider_than_half_cell_refused():
    # diameter 0.048 < L/2 = 0.05 passes the Scene, but 2(r + 0.5 r_min) = 0.058 >= 0.05 cannot run in YADE
    scene = pair_scene(periodic=(True, True, True), lower=(-0.05, -0.2, -0.2), upper=(0.05, 0.3, 0.3),
                       radii=(0.024, 0.01), positions=((-0.02, 0, 0), (0.02, 0.1, 0)))
    with pytest.raises(SceneNotSupported, match=r"particles.radii\[0\] = 0.024: .* half the periodic cell 0.1 m along x"):
        mapping.check_cell(scene)


def test_body_just_narrow_enough_accepted():
    scene = pair_scene(periodic=(True, False, False), lower=(-0.2, -1, -1), upper=(0.2, 1, 1), radii=(0.04, 0.04))
    mapping.check_cell(scene)   # 2(0.04 + 0.02) = 0.12 < 0.2


def test_planes_in_periodic_scene_refused():
    scene = pair_scene(periodic=(True, True, False), planes=(Plane((0, 0, -0.5), (0, 0, 1)),))
    with pytest.raises(SceneNotSupported, match="periodic"):
        mapping.check_cell(scene)


# ------------------------------------------------------------------------------------------- params
def test_pair_table_mixed_materials():
    other = Material(3e9, 0.2, 2000.0, restitution=0.9, friction_angle=10.0, name="other")
    scene = pair_scene(mat2=other, cm=ContactModel(tangential_damping_ratio=0.8))
    params, realized, devs = build_params(scene)
    pairs = {(p["a"], p["b"]): p for p in params["pairs"]}
    assert set(pairs) == {(0, 0), (0, 1), (1, 1)}
    mixed = pairs[(0, 1)]
    e = 0.5 * (0.5 + 0.9)
    assert mixed["restitution"] == pytest.approx(e)
    assert mixed["betan"] == pytest.approx(alpha_from_restitution(e, "clamped") / math.sqrt(6), rel=1e-14)
    ratio = math.sqrt(mapping.effective_young(GRAIN, other) / (4 * mapping.effective_shear(GRAIN, other)))
    assert mixed["betas"] == pytest.approx(0.8 * mixed["betan"] * ratio, rel=1e-14)
    assert mixed["friction_angle_rad"] == pytest.approx(math.radians(10.0), rel=1e-14)   # the smaller μ
    assert params["materials"][0]["friction_angle_rad"] == pytest.approx(math.radians(20.0))
    assert params["n_steps"] == 100 and params["sample_every"] == 1 and params["cell"] is None
    assert devs == []


def test_params_include_wall_pairs():
    scene = pair_scene(planes=(Plane((0, 0, -0.5), (0, 0, 1)),))
    params, _, _ = build_params(scene)
    assert {(p["a"], p["b"]) for p in params["pairs"]} == {(0, 0), (0, 1)}
    assert params["wall_hertzian"] is False
    assert len(params["materials"]) == 2


def test_build_params_is_json_serialisable():
    import json
    params, _, _ = build_params(pair_scene(periodic=(True, True, False), lower=(-0.5, -0.5, -1), upper=(0.5, 0.5, 1)))
    again = json.loads(json.dumps(params))
    assert again == params
    assert np.isclose(again["verlet_dist"], 0.5 * R)


# ------------------------------------------------------------------------------------------- profile
def test_missing_binary_reports_install_command(monkeypatch, tmp_path):
    from adapters.errors import EngineUnavailable

    monkeypatch.setenv("PATH", str(tmp_path))          # no yade on this PATH
    engine = YadeEngine(precision="longdouble")
    info = engine.info()
    assert not info.available and info.precisions == ()
    assert "yade-longdouble" in info.reason and "apt-get install -y yade" in info.reason
    with pytest.raises(EngineUnavailable, match="apt-get install -y yade"):
        engine.run(pair_scene(), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_command_line():
    assert YadeEngine(precision="mpfr150", threads=2).command() == [
        "yade-mpfr150", "-j", "2", "-n", "-x", "driver.py", "params.json"]


def test_known_differences_list_the_twist_rotation_for_frictional_contacts_only():
    """ScGeom::rotate turns the shear force about the normal by dt/2 n.(w1 + w2); the reference engine does not."""
    assert mapping.known_differences(pair_scene(dataclasses.replace(GRAIN, friction_angle=0.0))) == []
    diffs = mapping.known_differences(pair_scene(dataclasses.replace(GRAIN, friction_angle=20.0)))
    assert len(diffs) == 1 and diffs[0].startswith("twist:") and "n.(w1 + w2)" in diffs[0]
