"""Real YADE runs through YadeEngine: closed-form Hertz, restitution, frozen/kinematic bodies, planes,
periodic contacts, option errors, failures and the precision builds.  Each run takes about a second."""
from __future__ import annotations

import dataclasses
import math
import os
import re

import numpy as np
import pytest

from adapters.errors import EngineError, SceneNotSupported, UnrealizableOption
from adapters.files import fresh_workdir
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from adapters.yade import YadeEngine, mapping
from adapters.yade.params import FILES

pytestmark = pytest.mark.yade

HERTZ_TC = 2.943275184


E, NU, RHO, R, V = 1e9, 0.3, 2700.0, 0.025, 0.5
MASS = 4 / 3 * math.pi * R ** 3 * RHO


def grain(e=1.0, theta=0.0, **kw) -> Material:
    return Material(E, NU, RHO, restitution=e, friction_angle=theta, **kw)


def hertz(e_star, r_star, m_star, v):
    """δ_max = (15 m* v²/(16 E* √R*))^{2/5}, F_max = (4/3)E*√R* δ_max^{3/2}, t_c = 2.943275184 δ_max/v."""
    d = (15 * m_star * v ** 2 / (16 * e_star * math.sqrt(r_star))) ** 0.4
    return d, 4 / 3 * e_star * math.sqrt(r_star) * d ** 1.5, HERTZ_TC * d / v


def e_star_of(a: Material, b: Material) -> float:
    return 1 / ((1 - a.poisson ** 2) / a.young + (1 - b.poisson ** 2) / b.young)


def peak(y):
    """Largest sample refined by a parabola through it and its neighbours."""
    k = int(np.argmax(y))
    y0, y1, y2 = y[k - 1], y[k], y[k + 1]
    return y1 - 0.125 * (y2 - y0) ** 2 / (y0 - 2 * y1 + y2)


def contact_time(t, overlap):
    """Time between the linearly interpolated up- and down-crossings of overlap = 0."""
    pos = np.flatnonzero(overlap > 0)
    a, b = pos[0], pos[-1]
    assert 0 < a and b < len(overlap) - 1, "the contact must start and end inside the run"
    t_in = t[a - 1] + (t[a] - t[a - 1]) * -overlap[a - 1] / (overlap[a] - overlap[a - 1])
    t_out = t[b] + (t[b + 1] - t[b]) * overlap[b] / (overlap[b] - overlap[b + 1])
    return t_out - t_in


def impact_scene(e=1.0, steps=100, partner="free", mat2=None, theta=0.0, cm=ContactModel(), v=V) -> Scene:
    """Body 0 moves +x at v into body 1 (free or frozen sphere) or a plane x = const facing −x."""
    mat = grain(e, theta)
    mats = (mat,) if mat2 is None else (mat, mat2)
    if partner == "plane":
        r_star, m_star = R, MASS
        e_star = e_star_of(mat, mats[-1])
    else:
        r_star, m_star, e_star = R / 2, (MASS if partner == "frozen" else MASS / 2), e_star_of(mat, mats[-1])
    _, _, t_c = hertz(e_star, r_star, m_star, v)
    dt = t_c / steps
    gap = 2 * v * dt
    vt = v * math.tan(math.radians(30)) if theta > 0 else 0.0   # 30° oblique impact when friction is on
    rec = Recording(bodies=(0,) if partner == "plane" else (0, 1), body_states=True)
    common = dict(materials=mats, dt=dt, duration=gap / v + 1.6 * t_c, contact_model=cm, recording=rec,
                  domain=Domain((-1, -1, -1), (1, 1, 1)), name=f"impact-{partner}",
                  allow_unstable_dt=True)   # dt is set by the contact time (steps per contact), not by r/c_P
    if partner == "plane":
        p = Particles([[0, 0, 0]], [R], velocities=[[v, vt, 0]])
        return Scene(particles=p, planes=(Plane((R + gap, 0, 0), (-1, 0, 0), material=len(mats) - 1),), **common)
    role = [Role.FREE, Role.FROZEN if partner == "frozen" else Role.FREE]
    p = Particles([[0, 0, 0], [2 * R + gap, 0, 0]], [R, R], material=[0, len(mats) - 1], role=role,
                  velocities=[[v, vt, 0], [0, 0, 0]])
    return Scene(particles=p, **common)


def measure(scene: Scene, ts, v=V):
    """(peak force on body 0, max overlap, contact time, normal restitution) from the recorded states."""
    t = np.concatenate([[0.0], ts["time"].to_numpy()])
    x0 = np.concatenate([[0.0], ts["x_0"].to_numpy()])
    if scene.planes:
        overlap = R - (scene.planes[0].point[0] - x0)
        v_after = -ts["vx_0"].iloc[-1]
    else:
        x1 = np.concatenate([[scene.particles.positions[1, 0]], ts["x_1"].to_numpy()])
        y0 = np.concatenate([[0.0], ts["y_0"].to_numpy()])
        y1 = np.concatenate([[0.0], ts["y_1"].to_numpy()])
        overlap = 2 * R - np.hypot(x1 - x0, y1 - y0)
        v_after = ts["vx_1"].iloc[-1] - ts["vx_0"].iloc[-1]
    force = np.concatenate([[0.0], -ts["fx_0"].to_numpy()])
    return peak(force), peak(overlap), contact_time(t, overlap), v_after / v


@pytest.fixture(scope="module")
def engine():
    return YadeEngine()


# --------------------------------------------------------------------------------------------- profile
def test_info_reports_version_and_precisions(engine):
    info = engine.info()
    assert info.available and info.name == "yade"
    assert re.fullmatch(r"\d{4}\.\d{2}\w*", info.version), info.version
    assert "double" in info.precisions


# --------------------------------------------------------------------------------------------- Hertz
def test_elastic_head_on_matches_hertz(engine, tmp_path):
    d_max, f_max, t_c = hertz(E / (2 * (1 - NU ** 2)), R / 2, MASS / 2, V)
    assert (d_max, f_max, t_c) == pytest.approx((1.62595e-4, 169.818, 9.5713e-4), rel=1e-5)
    scene = impact_scene(steps=60)
    res = engine.run(scene, tmp_path)
    f, d, tc, e = measure(scene, res.timeseries)
    assert f == pytest.approx(f_max, rel=1e-3)
    assert d == pytest.approx(d_max, rel=1e-3)
    assert tc == pytest.approx(t_c, rel=1e-3)
    assert e == pytest.approx(1.0, abs=1e-3)
    ke = res.timeseries["kinetic_energy"].to_numpy()
    assert ke[-1] == pytest.approx(0.5 * MASS * V ** 2, rel=1e-4)
    md = res.metadata
    assert md["engine"] == "yade" and md["steps"] == scene.n_steps and md["particle_count"] == 2
    assert md["contact_model"] == {"damping_end": "clamped", "tangential_spring": "incremental",
                                   "coulomb_cap": "elastic", "tangential_damping_ratio": 1.0}
    assert md["realized_contacts"]["0-0"]["kno"] == pytest.approx(4 / 3 * E / (2 * (1 - NU ** 2)) * math.sqrt(R / 2),
                                                                  rel=1e-12)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_damped_restitution(engine, tmp_path, e):
    scene = impact_scene(e=e, steps=60)
    res = engine.run(scene, tmp_path)
    assert measure(scene, res.timeseries)[3] == pytest.approx(e, abs=3e-3)


def test_sphere_on_frozen_sphere_uses_free_mass(engine, tmp_path):
    # with m̄ = m*/2 instead of m the same β_n would give e ≈ 0.616
    scene = impact_scene(e=0.5, partner="frozen", steps=60)
    res = engine.run(scene, tmp_path)
    ts = res.timeseries
    assert -ts["vx_0"].iloc[-1] / V == pytest.approx(0.5, abs=3e-3)
    np.testing.assert_array_equal(ts["x_1"], scene.particles.positions[1, 0])
    in_contact = ts["contacts_0"] > 0
    assert in_contact.any()
    # coordination counts the frozen partner: 1 contact per free grain while touching
    np.testing.assert_array_equal(ts.loc[in_contact, "coordination"], 1.0)


def test_elastic_sphere_on_frozen_sphere_matches_hertz(engine, tmp_path):
    d_max, f_max, t_c = hertz(E / (2 * (1 - NU ** 2)), R / 2, MASS, V)
    scene = impact_scene(partner="frozen", steps=60)
    f, d, tc, _ = measure(scene, engine.run(scene, tmp_path).timeseries)
    assert (f, d, tc) == pytest.approx((f_max, d_max, t_c), rel=1e-3)


# --------------------------------------------------------------------------------------------- planes
def test_sphere_plane_elastic_uses_plane_radius(engine, tmp_path):
    # reference law for a plane: R* = r (YADE's own wall would use r/2; the adapter's wall material corrects it)
    d_max, f_max, t_c = hertz(E / (2 * (1 - NU ** 2)), R, MASS, V)
    scene = impact_scene(partner="plane", steps=60)
    res = engine.run(scene, tmp_path)
    f, d, tc, e = measure(scene, res.timeseries)
    assert (f, d, tc) == pytest.approx((f_max, d_max, t_c), rel=1e-3)
    assert e == pytest.approx(1.0, abs=1e-3)
    assert res.metadata["realized_contacts"]["0-1"]["kno"] == pytest.approx(
        4 / 3 * E / (2 * (1 - NU ** 2)) * math.sqrt(R), rel=1e-12)


def test_sphere_plane_damped(engine, tmp_path):
    scene = impact_scene(e=0.5, partner="plane", steps=60)
    assert measure(scene, engine.run(scene, tmp_path).timeseries)[3] == pytest.approx(0.5, abs=3e-3)


def test_rigid_plane_uses_hertzian_walls(engine, tmp_path):
    rigid = dataclasses.replace(grain(), young=1e12, name="rigid")
    d_max, f_max, t_c = hertz(e_star_of(grain(), rigid), R, MASS, V)
    scene = impact_scene(partner="plane", mat2=rigid, steps=60)
    f, d, tc, _ = measure(scene, engine.run(scene, tmp_path).timeseries)
    assert (f, d, tc) == pytest.approx((f_max, d_max, t_c), rel=1e-3)


# --------------------------------------------------------------------------------------------- motion
def test_kinematic_body_moves_at_its_velocity_and_free_body_falls_exactly(engine, tmp_path):
    g = (0.0, 0.0, -9.81)
    v_kin, w_kin, v_free = np.array([0.2, -0.1, 0.05]), np.array([0.0, 0.0, 3.0]), np.array([0.1, 0.0, 0.3])
    p = Particles([[0, 0, 0], [0.5, 0.5, 0.5]], [R, R], role=[Role.KINEMATIC, Role.FREE],
                  velocities=[v_kin, v_free], angular_velocities=[w_kin, [0, 0, 0]])
    scene = Scene(materials=(grain(),), particles=p, domain=Domain((-1, -1, -1), (1, 1, 1)), dt=2e-5, duration=0.02,
                  gravity=g, recording=Recording(bodies=(0, 1), body_states=True, sample_interval=1e-3))
    ts = engine.run(scene, tmp_path).timeseries
    t = ts["time"].to_numpy()[:, None]
    np.testing.assert_allclose(ts[["x_0", "y_0", "z_0"]], t * v_kin, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ts[["vx_0", "vy_0", "vz_0"]], np.broadcast_to(v_kin, (len(t), 3)), rtol=1e-14)
    np.testing.assert_allclose(ts[["wx_0", "wy_0", "wz_0"]], np.broadcast_to(w_kin, (len(t), 3)), rtol=1e-14)
    # the free body follows x0 + v0 t + g t²/2 exactly (leap-frog started at v(-dt/2) = v0 - g dt/2)
    x_free = np.array([0.5, 0.5, 0.5]) + t * v_free + 0.5 * t ** 2 * np.array(g)
    np.testing.assert_allclose(ts[["x_1", "y_1", "z_1"]], x_free, rtol=0, atol=1e-13)
    np.testing.assert_allclose(ts[["vx_1", "vy_1", "vz_1"]], v_free + t * np.array(g), rtol=0, atol=1e-13)
    np.testing.assert_array_equal(ts[["fx_1", "fy_1", "fz_1"]], 0.0)   # gravity is not a contact force
    ke = 0.5 * MASS * np.sum((v_free + t * np.array(g)) ** 2, axis=1)      # free bodies only
    np.testing.assert_allclose(ts["kinetic_energy"], ke, rtol=1e-10)


def test_kinematic_body_keeps_velocity_through_a_contact(engine, tmp_path):
    # an elastic free sphere hit by a kinematic one leaves at 2 v (m̄ = its own mass)
    _, _, t_c = hertz(E / (2 * (1 - NU ** 2)), R / 2, MASS, V)
    dt = t_c / 60
    p = Particles([[0, 0, 0], [2 * R + 2 * V * dt, 0, 0]], [R, R], role=[Role.KINEMATIC, Role.FREE],
                  velocities=[[V, 0, 0], [0, 0, 0]])
    scene = Scene(materials=(grain(),), particles=p, domain=Domain((-1, -1, -1), (1, 1, 1)), dt=dt,
                  duration=1.5 * t_c, recording=Recording(bodies=(0, 1), body_states=True))
    ts = engine.run(scene, tmp_path).timeseries
    assert ts["contacts_0"].max() == 1 and ts["fx_0"].min() < -100   # the kinematic body feels the contact
    np.testing.assert_allclose(ts["x_0"], V * ts["time"], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ts["vx_0"], V)
    assert ts["vx_1"].iloc[-1] == pytest.approx(2 * V, rel=1e-3)


def test_fixed_bodies_exert_no_force_on_each_other(engine, tmp_path):
    # frozen 0 overlaps kinematic 1, which then drives through frozen 3; free 2 is far away
    p = Particles([[0, 0, 0], [2 * R - 1e-3, 0, 0], [0.5, 0.5, 0.5], [0.2, 0, 0]], [R] * 4,
                  role=[Role.FROZEN, Role.KINEMATIC, Role.FREE, Role.FROZEN], velocities=[[0, 0, 0], [0.5, 0, 0],
                                                                                     [0, 0, 0], [0, 0, 0]])
    scene = Scene((grain(0.5),), p, Domain((-1, -1, -1), (1, 1, 1)), dt=1e-5, duration=0.3,
                  recording=Recording(bodies=(0, 1, 3), body_states=True, sample_interval=1e-3))
    ts = engine.run(scene, tmp_path).timeseries
    assert ts["x_1"].iloc[-1] == pytest.approx(2 * R - 1e-3 + 0.15, abs=1e-12)   # it did pass body 3 at x = 0.2
    for b in (0, 1, 3):
        np.testing.assert_array_equal(ts[[f"fx_{b}", f"fy_{b}", f"fz_{b}", f"contacts_{b}"]], 0)
    np.testing.assert_array_equal(ts["coordination"], 0)


def test_periodic_contact_across_the_boundary(engine, tmp_path):
    d_max, f_max, t_c = hertz(E / (2 * (1 - NU ** 2)), R / 2, MASS / 2, V)
    dt = t_c / 60
    gap = 2 * V * dt
    length = 0.2
    # body 0 near the upper x boundary moving +x, body 1 near the lower one moving −x: they meet through it
    p = Particles([[length - R - gap / 2, 0, 0], [R + gap / 2, 0, 0]], [R, R],
                  velocities=[[V / 2, 0, 0], [-V / 2, 0, 0]])
    scene = Scene(materials=(grain(e=0.5),), particles=p, domain=Domain((0, -0.5, -0.5), (length, 0.5, 0.5),
                                                                          (True, False, False)),
                  dt=dt, duration=1.5 * t_c, recording=Recording(bodies=(0, 1), body_states=True))
    ts = engine.run(scene, tmp_path).timeseries
    assert ts["contacts_0"].max() == 1
    assert ts["fx_0"].min() < -100 and ts["fx_1"].max() > 100   # body 0 pushed back (−x), body 1 forward (+x)
    assert (ts["vx_1"].iloc[-1] - ts["vx_0"].iloc[-1]) / V == pytest.approx(0.5, abs=3e-3)


def test_periodic_positions_unwrapped_and_snapshots(engine, tmp_path):
    length, v, dt = 0.2, 2.0, 1e-5
    p = Particles([[0.15, 0.0, 0.0], [0.05, 0.3, 0.0]], [R, R], velocities=[[v, 0, 0], [0, 0, 0]])
    scene = Scene(materials=(grain(),), particles=p, domain=Domain((0, -0.5, -0.5), (length, 0.5, 0.5),
                                                                     (True, False, False)),
                  dt=dt, duration=0.05, recording=Recording(bodies=(0,), body_states=True, sample_interval=1e-3,
                                                            snapshot_interval=1e-2))
    res = engine.run(scene, tmp_path)
    ts, snaps = res.timeseries, res.snapshots
    x = ts["x_0"].to_numpy()
    assert x.max() > length                                   # crossed x = L and stayed continuous (unwrapped)
    np.testing.assert_allclose(x, 0.15 + v * ts["time"].to_numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(snaps["times"], [0.01, 0.02, 0.03, 0.04, 0.05], rtol=1e-12)
    assert snaps["positions"].shape == (5, 2, 3) and snaps["velocities"].shape == (5, 2, 3)
    np.testing.assert_allclose(snaps["positions"][:, 0, 0], 0.15 + v * snaps["times"], atol=1e-12)
    np.testing.assert_allclose(snaps["final_positions"][0], [0.15 + v * 0.05, 0, 0], atol=1e-12)
    np.testing.assert_allclose(snaps["final_velocities"][0], [v, 0, 0], rtol=1e-14)


# --------------------------------------------------------------------------------------------- materials
def test_mixed_materials_realize_pair_constants(engine, tmp_path):
    other = Material(3e9, 0.2, RHO, restitution=0.7, name="stiff")
    scene = impact_scene(e=0.5, mat2=other, steps=60)
    res = engine.run(scene, tmp_path)
    c = res.metadata["realized_contacts"]["0-1"]
    a = grain(0.5)
    e_star, g_star = mapping.effective_young(a, other), mapping.effective_shear(a, other)
    assert c["kno"] == pytest.approx(4 / 3 * e_star * math.sqrt(R / 2), rel=1e-12)
    assert c["kso"] == pytest.approx(8 * g_star * math.sqrt(R / 2), rel=1e-12)
    assert c["betas"] == pytest.approx(c["betan"] * math.sqrt(e_star / (4 * g_star)), rel=1e-12)   # C_t = C_n
    assert measure(scene, res.timeseries)[3] == pytest.approx(0.6, abs=3e-3)   # mean of 0.5 and 0.7


# --------------------------------------------------------------------------------------------- options
def test_unrealizable_option_raises_before_running(engine, tmp_path):
    scene = impact_scene(e=0.5, cm=ContactModel(damping_end="free"))
    work = tmp_path / "never"
    with pytest.raises(UnrealizableOption, match="yade cannot realize contact_model.damping_end = 'free'"):
        engine.run(scene, work)
    assert not work.exists()


def test_closest_option_runs_and_records_deviations(tmp_path):
    cm = ContactModel(damping_end="free", tangential_spring="total", coulomb_cap="total")
    scene = impact_scene(e=0.5, theta=20.0, cm=cm, steps=60)
    res = YadeEngine(closest=True).run(scene, tmp_path)
    md = res.metadata
    assert md["contact_model"] == {"damping_end": "clamped", "tangential_spring": "incremental",
                                   "coulomb_cap": "elastic", "tangential_damping_ratio": 1.0}
    assert len(md["deviations"]) == 3
    assert md["deviations"][0].startswith("contact_model.damping_end: requested 'free', YADE ran 'clamped'")
    assert measure(scene, res.timeseries)[3] == pytest.approx(0.5, abs=5e-3)   # e kept under the clamped rule


def test_too_wide_body_refused_before_running(engine, tmp_path):
    p = Particles([[-0.02, 0, 0], [0.02, 0.1, 0]], [0.024, 0.01])
    scene = Scene(materials=(grain(),), particles=p, domain=Domain((-0.05, -0.2, -0.2), (0.05, 0.3, 0.3),
                                                                     (True, True, True)),
                  dt=1e-6, duration=1e-5)
    work = tmp_path / "never"
    with pytest.raises(SceneNotSupported, match="half the periodic cell"):
        engine.run(scene, work)
    assert not work.exists()


# --------------------------------------------------------------------------------------------- failures
def test_failing_driver_raises_engine_error_and_keeps_workdir(engine, tmp_path):
    scene = impact_scene()
    files = engine.write_input(scene, tmp_path)
    (tmp_path / FILES["particles"]).unlink()          # the driver cannot load the particle table
    with pytest.raises(EngineError, match="exited with status") as info:
        engine.execute(scene, tmp_path)
    assert info.value.workdir == tmp_path
    assert "particles.npz" in info.value.log_tail
    assert (tmp_path / FILES["params"]).exists() and (tmp_path / FILES["log"]).exists()
    with pytest.raises(EngineError, match="did not finish"):
        engine.read_results(scene, tmp_path, 0.0, files)


def test_timeout_raises_engine_error_and_keeps_inputs(tmp_path):
    scene = impact_scene()
    with pytest.raises(EngineError, match="timed out") as info:
        YadeEngine(timeout=0.3).run(scene, tmp_path)
    assert info.value.workdir == tmp_path
    assert (tmp_path / FILES["params"]).exists() and (tmp_path / "scene" / "scene.json").exists()
    assert not (tmp_path / FILES["done"]).exists()


# --------------------------------------------------------------------------------------------- work directory
PLANTED = "open({marker!r}, 'w').write('planted module ran')\n"


def test_a_module_planted_in_a_reused_work_directory_never_runs(engine, tmp_path, monkeypatch):
    """A ``traceback.py`` left in ``OUT/yade/work``, with the common ``PYTHONPATH=.``: YADE's start-up (IPython's
    pydoc) imports ``traceback``, and with the work directory on sys.path it would be the planted one."""
    marker = tmp_path / "PLANTED"
    work = fresh_workdir(tmp_path / "out" / "yade" / "work")      # the directory a previous run used
    (work / "traceback.py").write_text(PLANTED.format(marker=str(marker)))
    monkeypatch.setenv("PYTHONPATH", ".")
    result = engine.run(impact_scene(steps=20), work)
    assert result.metadata["complete"]
    assert not marker.exists() and not (work / "traceback.py").exists()


def test_yade_starts_with_its_work_directory_off_sys_path(engine, tmp_path, monkeypatch):
    """The same module planted after the inputs are written (no clearing): still never imported, whatever
    relative or empty PYTHONPATH entries the caller has."""
    marker = tmp_path / "PLANTED"
    scene = impact_scene(steps=20)
    files = engine.write_input(scene, tmp_path / "w")
    (tmp_path / "w" / "traceback.py").write_text(PLANTED.format(marker=str(marker)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([".", "", str(tmp_path / "w")]))
    wall = engine.execute(scene, tmp_path / "w")
    assert not marker.exists()
    assert engine.read_results(scene, tmp_path / "w", wall, files).metadata["complete"]


def test_a_log_symlink_in_the_work_directory_is_not_followed(engine, tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("precious\n")
    work = fresh_workdir(tmp_path / "w")                          # the directory a previous run used
    for name in (FILES["log"], FILES["params"], FILES["driver"], FILES["timeseries"]):
        (work / name).symlink_to(precious)
    assert engine.run(impact_scene(steps=20), work).metadata["complete"]
    assert precious.read_text() == "precious\n"


# --------------------------------------------------------------------------------------------- precision
@pytest.mark.parametrize("precision", [pytest.param(p, marks=pytest.mark.yade(precision=p))
                                       for p in ("longdouble", "float128", "mpfr150")])
def test_precision_builds_agree_with_double(tmp_path, precision):
    scene = impact_scene(e=0.5, steps=20)
    ref = YadeEngine().run(scene, tmp_path / "double").timeseries
    res = YadeEngine(precision=precision).run(scene, tmp_path / precision)
    assert res.metadata["precision"] == precision
    np.testing.assert_allclose(res.timeseries["fx_0"], ref["fx_0"], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(res.timeseries["x_0"], ref["x_0"], rtol=0, atol=1e-14)


# --------------------------------------------------------------------------------------------- vs reference
def mini_bed(seed=7) -> Scene:
    """16 frictional, damped grains dropped on a frozen 4×4 floor, periodic in x and y, under gravity."""
    rng = np.random.default_rng(seed)
    g = (np.arange(4) + 0.5) * 0.05
    fx, fy = np.meshgrid(g, g, indexing="ij")
    floor = np.column_stack([fx.ravel(), fy.ravel(), np.zeros(fx.size)])
    gx, gy, gz = np.meshgrid(g, g, np.arange(2), indexing="ij")
    grains = np.column_stack([gx.ravel(), gy.ravel(), 0.09 + 0.07 * gz.ravel()])
    grains += rng.uniform(-0.002, 0.002, grains.shape)
    radii = np.concatenate([np.full(len(floor), 0.025), rng.uniform(0.018, 0.0225, len(grains))])
    vel = np.zeros((len(radii), 3))
    vel[len(floor):, :2] = rng.uniform(-0.1, 0.1, (len(grains), 2))
    role = [Role.FROZEN] * len(floor) + [Role.FREE] * len(grains)
    return Scene((grain(0.5, 20.0),), Particles(np.vstack([floor, grains]), radii, role=role, velocities=vel),
                 Domain((0, 0, -0.025), (0.2, 0.2, 1.0), (True, True, False)), dt=1e-5, duration=0.15,
                 gravity=(0, 0, -9.81), recording=Recording(bodies=(5,), sample_interval=2e-3))


def test_small_bed_agrees_with_reference_engine(engine, tmp_path):
    from adapters.reference import ReferenceEngine

    scene = mini_bed()
    ref = ReferenceEngine().run(scene, tmp_path / "reference").timeseries
    got = engine.run(scene, tmp_path / "yade").timeseries
    np.testing.assert_array_equal(got["time"], ref["time"])
    ke_err = np.abs(got["kinetic_energy"] - ref["kinetic_energy"]).max() / ref["kinetic_energy"].max()
    assert ke_err < 1e-3                                            # measured 4e-5 (chaotic growth after impacts)
    assert ref["coordination"].max() > 0.1                          # the grains did land on the floor and each other
    early = ref["time"] <= 0.12      # contacts made and broken identically until chaos amplifies round-off
    np.testing.assert_array_equal(got.loc[early, "coordination"], ref.loc[early, "coordination"])
    assert np.abs(got["coordination"] - ref["coordination"]).mean() < 0.01


def test_contact_present_at_start_matches_reference_engine(engine, tmp_path):
    """Two spheres overlapping at t = 0 and sliding past each other: the leap-frog start (v(-dt/2) from a_0)
    and the preset shear history make YADE's first steps those of the reference engine."""
    from adapters.reference import ReferenceEngine

    p = Particles([[0, 0, 0], [2 * R - 0.002 * R, 0, 0]], [R, R], velocities=[[0, 0.2, 0], [0, -0.2, 0]])
    scene = Scene((grain(0.5, 30.0),), p, Domain((-1, -1, -1), (1, 1, 1)), dt=1e-6, duration=2e-4,
                  gravity=(0, 0, -9.81), recording=Recording(bodies=(0, 1), body_states=True))
    ref = ReferenceEngine().run(scene, tmp_path / "reference").timeseries
    got = engine.run(scene, tmp_path / "yade").timeseries
    for col in ("fx_0", "fy_0", "vy_0", "wz_0", "x_1"):
        err = np.abs(got[col] - ref[col]).max() / np.abs(ref[col]).max()
        assert err < 1e-4, (col, err)        # measured ≤ 3e-5 (wz), 1e-6 (fx)
