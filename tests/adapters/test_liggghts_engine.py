"""Real LIGGGHTS runs through LiggghtsEngine, checked against closed forms (each a fraction of a second)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adapters.errors import EngineError, EngineUnavailable, UnrealizableOption
from adapters.liggghts import LOG_NAME, LiggghtsEngine, inputs
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from lammps_family import check_free_fall, free_fall, shortened_run, small_bed

pytestmark = pytest.mark.liggghts

NATIVE = ContactModel("clamped", "total", "elastic", 0.9075)
HERTZ_TC = 2.943275184


def hertz(e_star, r_star, m_star, v):
    """δ_max = (15 m* v²/(16 E* √R*))^{2/5}, F_max = (4/3)E*√R* δ_max^{3/2}, t_c = 2.943275184 δ_max/v."""
    d = (15.0 * m_star * v * v / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    return d, 4.0 / 3.0 * e_star * math.sqrt(r_star) * d ** 1.5, HERTZ_TC * d / v


def peak(y):
    """Maximum of a sampled curve, refined by the parabola through the largest sample and its neighbours."""
    y = np.asarray(y, float)
    k = int(np.argmax(y))
    a, b, c = y[k - 1], y[k], y[k + 1]
    p = 0.5 * (a - c) / (a - 2 * b + c)
    return b - 0.25 * (a - c) * p


def crossing_span(t, d):
    """Time between the first upward and the last downward zero crossing of d(t), linearly interpolated."""
    pos = np.flatnonzero(d > 0)
    i, j = pos[0], pos[-1]
    t_in = t[i - 1] + (t[i] - t[i - 1]) * (-d[i - 1]) / (d[i] - d[i - 1])
    t_out = t[j] + (t[j + 1] - t[j]) * d[j] / (d[j] - d[j + 1])
    return t_out - t_in


def with_start(ts, column, value):
    return np.concatenate([[value], ts[column].to_numpy()])


def two_spheres(material, v_rel=0.5, r=0.025, gap=1e-6, roles=(Role.FREE, Role.FREE), contact_model=NATIVE,
                steps_per_contact=100, span=1.3, bodies=(0, 1), partner_mass_factor=0.5):
    """Head-on pair along x: body 0 at −(r + gap/2) moving +x, body 1 at +(r + gap/2) moving −x (or at rest)."""
    m = material.density * 4.0 / 3.0 * math.pi * r ** 3
    e_star = material.young / (2.0 * (1.0 - material.poisson ** 2))
    _, _, t_c = hertz(e_star, r / 2, m * partner_mass_factor, v_rel)
    dt = t_c / steps_per_contact
    if roles[1] == Role.FREE:
        vel = [[0.5 * v_rel, 0, 0], [-0.5 * v_rel, 0, 0]]
    else:
        vel = [[v_rel, 0, 0], [0, 0, 0]]
    return Scene(materials=(material,),
                 particles=Particles(np.array([[-r - gap / 2, 0, 0], [r + gap / 2, 0, 0]]), np.array([r, r]),
                                     role=np.array(roles), velocities=np.array(vel)),
                 domain=Domain((-0.2, -0.1, -0.1), (0.2, 0.1, 0.1)), dt=dt, duration=span * t_c + gap / v_rel,
                 contact_model=contact_model,
                 recording=Recording(bodies=bodies, body_states=True, sample_interval=dt))


def run(scene, tmp_path, **engine_options):
    return LiggghtsEngine(**engine_options).run(scene, tmp_path / "run")


def restitution(ts, v0_rel):
    return (ts["vx_1"].iloc[-1] - ts["vx_0"].iloc[-1]) / v0_rel


# ----------------------------------------------------------------------------------------- profile
def test_info_reports_version_3_8_0():
    info = LiggghtsEngine().info()
    assert info.available and info.version == "3.8.0"


def test_missing_binary_is_unavailable_with_install_hint(tmp_path):
    engine = LiggghtsEngine(binary="liggghts-not-installed-here")
    info = engine.info()
    assert not info.available and "apt-get install -y liggghts" in info.reason
    with pytest.raises(EngineUnavailable, match="apt-get install -y liggghts"):
        engine.run(two_spheres(Material(1e9, 0.3, 2700.0)), tmp_path)


# ----------------------------------------------------------------------------------------- physics
def test_elastic_head_on_collision_matches_hertz(tmp_path):
    mat = Material(1e9, 0.3, 2700.0, restitution=1.0)
    r, v = 0.025, 0.5
    m = mat.density * 4 / 3 * math.pi * r ** 3
    d_max, f_max, t_c = hertz(mat.young / (2 * (1 - 0.3 ** 2)), r / 2, m / 2, v)
    assert (d_max, f_max, t_c) == pytest.approx((1.62595e-4, 169.818, 9.5713e-4), rel=1e-5)
    scene = two_spheres(mat, v, r)
    assert t_c / scene.dt >= 50
    result = run(scene, tmp_path)
    ts = result.timeseries
    t = with_start(ts, "time", 0.0)
    overlap = with_start(ts, "x_0", scene.particles.positions[0, 0]) - with_start(ts, "x_1", scene.particles.positions[1, 0]) + 2 * r
    assert peak(ts["fx_1"].abs()) == pytest.approx(f_max, rel=1e-3)
    assert peak(overlap) == pytest.approx(d_max, rel=1e-3)
    assert crossing_span(t, overlap) == pytest.approx(t_c, rel=1e-3)
    assert restitution(ts, v) == pytest.approx(1.0, abs=5e-4)
    np.testing.assert_allclose(ts["fx_0"], -ts["fx_1"], atol=1e-9 * f_max)
    assert ts["contacts_0"].max() == 1 and ts["contacts_0"].iloc[-1] == 0
    assert ts["kinetic_energy"].iloc[-1] == pytest.approx(m * (v / 2) ** 2, rel=1e-3)   # both grains, after
    meta = result.metadata
    assert meta["engine"] == "liggghts" and meta["version"] == "3.8.0" and meta["steps"] == scene.n_steps
    assert meta["scene_hash"] == scene.content_hash and meta["deviations"] == []
    assert len(ts) == scene.n_steps // scene.sample_every
    assert ts["time"].iloc[0] == pytest.approx(scene.dt) and ts["time"].iloc[-1] == pytest.approx(scene.n_steps * scene.dt)


@pytest.mark.parametrize("rule", ["clamped", "free"])
@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_damped_restitution_both_end_rules(tmp_path, e, rule):
    mat = Material(1e9, 0.3, 2700.0, restitution=e)
    scene = two_spheres(mat, contact_model=ContactModel(rule, "total", "elastic", 0.9075), span=1.5)
    ts = run(scene, tmp_path).timeseries
    assert restitution(ts, 0.5) == pytest.approx(e, abs=3e-3)
    if rule == "clamped":
        assert ts["fx_1"].min() >= 0.0            # body 1 (at +x) is only ever pushed, never pulled back
    else:
        assert ts["fx_1"].min() < 0.0             # attraction at the end of the contact


@pytest.mark.parametrize("record_partner", [False, True])
def test_sphere_on_frozen_sphere_uses_grain_mass(tmp_path, record_partner):
    mat = Material(1e9, 0.3, 2700.0, restitution=0.5)
    scene = two_spheres(mat, roles=(Role.FREE, Role.FROZEN), bodies=(0, 1) if record_partner else (0,),
                        partner_mass_factor=1.0, span=1.5)
    ts = run(scene, tmp_path).timeseries
    e_out = -ts["vx_0"].iloc[-1] / 0.5
    assert e_out == pytest.approx(0.5, abs=3e-3)          # m* = m/2 would give 0.616
    if record_partner:
        np.testing.assert_allclose(ts["fx_1"], -ts["fx_0"], atol=1e-9 * ts["fx_0"].abs().max())
        assert ts["fx_1"].abs().max() > 10.0
        np.testing.assert_allclose(ts["x_1"], scene.particles.positions[1, 0], rtol=1e-14)
        np.testing.assert_array_equal(ts["vx_1"], 0.0)


@pytest.mark.parametrize("e", [1.0, 0.5])
def test_sphere_on_plane(tmp_path, e):
    mat = Material(7e10, 0.3, 2699.0, restitution=e)          # hard: needs hard_particles yes
    r, v, gap = 0.1, 0.2, 1e-6
    m = mat.density * 4 / 3 * math.pi * r ** 3
    d_max, f_max, t_c = hertz(mat.young / (2 * (1 - 0.3 ** 2)), r, m, v)   # plane: R* = r, m* = m
    dt = t_c / 100
    scene = Scene(materials=(mat,), particles=Particles(np.array([[0, 0, r + gap]]), np.array([r]),
                                                        velocities=np.array([[0, 0, -v]])),
                  domain=Domain((-0.5, -0.5, 0.0), (0.5, 0.5, 0.5)), dt=dt, duration=1.5 * t_c + gap / v,
                  planes=(Plane((0, 0, 0), (0, 0, 1)),), contact_model=NATIVE,
                  recording=Recording(bodies=(0,), body_states=True, sample_interval=dt))
    ts = run(scene, tmp_path).timeseries
    assert ts["vz_0"].iloc[-1] / v == pytest.approx(e, abs=3e-3)
    assert ts["contacts_0"].max() == 1 and ts["coordination"].max() == 1.0
    if e == 1.0:
        overlap = r - with_start(ts, "z_0", r + gap)
        assert peak(ts["fz_0"]) == pytest.approx(f_max, rel=1e-3)
        assert peak(overlap) == pytest.approx(d_max, rel=1e-3)
        assert crossing_span(with_start(ts, "time", 0.0), overlap) == pytest.approx(t_c, rel=1e-3)


def test_free_fall_force_excludes_gravity(tmp_path):
    check_free_fall(run(free_fall(NATIVE), tmp_path).timeseries)


def test_kinematic_body_moves_at_its_velocity_and_pushes_a_grain(tmp_path):
    mat = Material(1e9, 0.3, 2700.0, restitution=1.0)
    r, v = 0.025, 0.5
    m = mat.density * 4 / 3 * math.pi * r ** 3
    _, _, t_c = hertz(mat.young / (2 * (1 - 0.3 ** 2)), r / 2, m, v)
    dt = t_c / 100
    vk, wk = np.array([v, 0.0, 0.0]), np.array([1.0, 2.0, 3.0])
    x0 = np.array([[-r - 5e-7, 0, 0], [r + 5e-7, 0, 0]])
    scene = Scene(materials=(mat,), particles=Particles(x0, np.array([r, r]), role=np.array([Role.KINEMATIC, Role.FREE]),
                                                        velocities=np.array([vk, [0, 0, 0]]),
                                                        angular_velocities=np.array([wk, [0, 0, 0]])),
                  domain=Domain((-0.2, -0.1, -0.1), (0.3, 0.1, 0.1)), dt=dt, duration=1.5 * t_c,
                  contact_model=NATIVE, recording=Recording(bodies=(0, 1), body_states=True, sample_interval=dt,
                                                            snapshot_interval=10 * dt))
    result = run(scene, tmp_path)
    ts = result.timeseries
    t = ts["time"].to_numpy()
    snaps = result.snapshots
    np.testing.assert_allclose(snaps["times"], dt * np.arange(10, scene.n_steps + 1, 10), rtol=1e-14)
    np.testing.assert_allclose(snaps["positions"][:, 0, 0], x0[0, 0] + v * snaps["times"], atol=1e-14)
    np.testing.assert_array_equal(snaps["velocities"][:, 0], np.tile(vk, (len(snaps["times"]), 1)))
    np.testing.assert_allclose(ts["x_0"], x0[0, 0] + v * t, atol=1e-14)
    np.testing.assert_array_equal(ts["vx_0"], v)
    np.testing.assert_array_equal(ts[["wx_0", "wy_0", "wz_0"]].to_numpy(), np.tile(wk, (len(ts), 1)))
    np.testing.assert_allclose(ts["fx_0"], -ts["fx_1"], atol=1e-9 * ts["fx_1"].abs().max())
    assert ts["vx_1"].iloc[-1] == pytest.approx(2 * v, rel=1e-3)      # elastic bounce off an infinite mass
    assert ts["kinetic_energy"].iloc[-1] == pytest.approx(0.5 * m * (2 * v) ** 2, rel=2e-3)  # free grains only


def test_periodic_contact_across_the_boundary(tmp_path):
    mat = Material(1e9, 0.3, 2700.0, restitution=1.0)
    r, v, gap = 0.025, 0.5, 1e-6
    m = mat.density * 4 / 3 * math.pi * r ** 3
    d_max, f_max, t_c = hertz(mat.young / (2 * (1 - 0.3 ** 2)), r / 2, m / 2, v)
    dt = t_c / 100
    a = r + gap / 2                                   # each centre this far from its face of the cell
    scene = Scene(materials=(mat,), particles=Particles(np.array([[0.1 - a, 0, 0], [-0.1 + a, 0, 0]]), np.array([r, r]),
                                                        velocities=np.array([[v / 2, 0, 0], [-v / 2, 0, 0]])),
                  domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1), (True, False, False)), dt=dt,
                  duration=1.3 * t_c, contact_model=NATIVE,
                  recording=Recording(bodies=(0, 1), body_states=True, sample_interval=dt))
    ts = run(scene, tmp_path).timeseries
    assert peak(-ts["fx_0"]) == pytest.approx(f_max, rel=1e-3)
    assert ts["contacts_0"].max() == 1
    assert (ts["vx_0"].iloc[-1], ts["vx_1"].iloc[-1]) == pytest.approx((-v / 2, v / 2), rel=1e-3)
    overlap = 2 * r - (ts["x_1"] + 0.2 - ts["x_0"])  # unwrapped positions: body 1 sits one cell to the right
    assert peak(overlap) == pytest.approx(d_max, rel=1e-3)


def test_small_bed_agrees_with_the_reference_engine(tmp_path):
    from adapters.reference import ReferenceEngine

    scene = small_bed(NATIVE)      # LIGGGHTS' own ContactModel: both engines run the same law
    lig = run(scene, tmp_path)
    ref = ReferenceEngine().run(scene, tmp_path / "reference")
    a, b = lig.timeseries, ref.timeseries
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    intruder = scene.particles.count - 1
    assert a[f"contacts_{intruder}"].max() >= 1 and a["coordination"].max() > 0
    for col in a.columns:
        if col.startswith("contacts_") or col == "coordination":
            assert np.mean(np.abs(a[col] - b[col]) > 1e-9) <= 0.01, col
        else:
            scale = max(float(b[col].abs().max()), 1e-12)
            np.testing.assert_allclose(a[col], b[col], atol=1e-4 * scale, err_msg=col)
    for key in ("times", "positions", "velocities"):
        np.testing.assert_allclose(lig.snapshots[key], ref.snapshots[key], atol=1e-4 * np.abs(ref.snapshots[key]).max())


# ----------------------------------------------------------------------------------------- options
def oblique_scene(contact_model):
    mat = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=16.7)
    r = 0.025
    dt = 1e-5
    return Scene(materials=(mat,), particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0.0, 0]]),
                                                       np.array([r, r]),
                                                       velocities=np.array([[0.25, 0.25, 0], [-0.25, -0.25, 0]])),
                 domain=Domain((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2)), dt=dt, duration=150 * dt,
                 contact_model=contact_model, recording=Recording(bodies=(0,), body_states=True, sample_interval=dt))


def test_unrealizable_option_refused_before_anything_runs(tmp_path):
    with pytest.raises(UnrealizableOption, match="tangential_spring = 'incremental'"):
        LiggghtsEngine().run(oblique_scene(ContactModel()), tmp_path / "run")
    assert not (tmp_path / "run" / inputs.INPUT_NAME).exists()


def test_closest_option_runs_and_records_deviations(tmp_path):
    result = LiggghtsEngine(closest=True).run(oblique_scene(ContactModel()), tmp_path / "run")
    meta = result.metadata
    assert len(meta["deviations"]) == 2
    assert any("tangential_spring" in d and "'total'" in d for d in meta["deviations"])
    assert any("tangential_damping_ratio" in d for d in meta["deviations"])
    assert meta["contact_model"]["tangential_spring"] == "total"
    assert meta["contact_model"]["tangential_damping_ratio"] == pytest.approx(math.sqrt(1.4 / 1.7), rel=1e-12)
    ts = result.timeseries
    assert ts["wz_0"].abs().max() > 0 and ts["fy_0"].abs().max() > 0      # friction acted
    native = LiggghtsEngine().run(oblique_scene(NATIVE), tmp_path / "native").timeseries
    np.testing.assert_allclose(ts["fy_0"], native["fy_0"], rtol=1e-4, atol=1e-9)


# ----------------------------------------------------------------------------------------- failures
def test_failing_run_raises_and_keeps_workdir_with_log(tmp_path):
    engine = LiggghtsEngine()
    scene = two_spheres(Material(1e9, 0.3, 2700.0))
    work = tmp_path / "fail"
    work.mkdir()
    files = engine.write_input(scene, work)
    script = work / inputs.INPUT_NAME
    script.write_text(script.read_text().replace("pair_coeff * *", "pair_coeff * *\nfix bad all no_such_fix_style"))
    with pytest.raises(EngineError) as err:
        engine.execute(scene, work)
    assert err.value.workdir == work and "ERROR" in err.value.log_tail
    assert script.exists() and (work / inputs.DATA_NAME).exists()
    assert "ERROR" in (work / LOG_NAME).read_text(errors="replace")
    assert files == [script, work / inputs.DATA_NAME]


def test_unfinished_run_never_looks_complete(tmp_path):
    engine = LiggghtsEngine()
    scene = two_spheres(Material(1e9, 0.3, 2700.0))
    work = tmp_path / "short"
    files, wall = shortened_run(engine, scene, work)
    with pytest.raises(EngineError, match="did not finish"):
        engine.read_results(scene, work, wall, files)
    assert (work / LOG_NAME).exists()


def test_timeout_raises_and_keeps_workdir(tmp_path):
    with pytest.raises(EngineError, match="timed out") as err:
        LiggghtsEngine(timeout=0.05).run(small_bed(NATIVE, duration=0.2), tmp_path / "slow")
    assert (err.value.workdir / inputs.INPUT_NAME).exists() and (err.value.workdir / LOG_NAME).exists()


# ----------------------------------------------------------------------------------------- MPI
def small_periodic_bed():
    """48 frictional grains 0.5 mm apart with random velocities between two planes, periodic in x and y;
    the 2-rank split (x at 0.082 m, and the periodic seam) cuts through it."""
    rng = np.random.default_rng(10007)
    mat = Material(1e8, 0.3, 2500.0, restitution=0.6, friction_angle=25.0)
    r, a = 0.01, 0.0205
    grid = np.array([[x, y, z] for x in range(8) for y in range(3) for z in range(2)], float)
    pos = (grid + 0.5) * a + rng.uniform(-0.0002, 0.0002, grid.shape)
    vel = rng.normal(0.0, 0.3, grid.shape)
    n = len(pos)
    return Scene(materials=(mat,), particles=Particles(pos, np.full(n, r), velocities=vel),
                 domain=Domain((0, 0, 0), (8 * a, 3 * a, 2 * a), (True, True, False)), dt=2e-6, duration=6e-3,
                 contact_model=NATIVE, planes=(Plane((0, 0, 0), (0, 0, 1)), Plane((0, 0, 2 * a), (0, 0, -1))),
                 recording=Recording(bodies=(0, 18, 24, 46), body_states=True, sample_interval=2e-5))


@pytest.mark.liggghts(mpi_ranks=2)
def test_two_rank_mpi_matches_serial(tmp_path):
    scene = small_periodic_bed()
    serial = run(scene, tmp_path / "np1")
    parallel = LiggghtsEngine(mpi_ranks=2).run(scene, tmp_path / "np2")
    assert parallel.metadata["processors"] == [2, 1, 1] and parallel.metadata["mpi_ranks"] == 2
    a, b = serial.timeseries, parallel.timeseries
    assert sum(a[f"contacts_{k}"].sum() > 0 for k in scene.recording.bodies) >= 3
    for col in a.columns:
        if col[:2] in ("fx", "fy", "fz"):
            scale = max(a[col].abs().max(), 1e-12)
            np.testing.assert_allclose(b[col], a[col], atol=1e-6 * scale, err_msg=col)
        elif col.startswith("contacts_"):
            np.testing.assert_array_equal(b[col], a[col], err_msg=col)
    np.testing.assert_allclose(b["kinetic_energy"], a["kinetic_energy"], rtol=1e-6)
