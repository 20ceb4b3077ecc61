"""ReferenceEngine.run: the documented Result columns and metadata, float32 runs, Result files."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from adapters import get_engine
from adapters.reference import ReferenceEngine
from adapters.result import Result, body_columns
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene

DT = 2e-6
N_STEPS = 52
EVERY = 5
R = 1e-3


def bed_scene(bodies=None, snapshot_every=10, name="bed"):
    """Eight grains settling on a floor in a box periodic in x and y, plus a frozen and a kinematic sphere."""
    rng = np.random.default_rng(0)
    radii = R * rng.uniform(0.9, 1.0, 10)
    radii[[7, 8]] = R                                    # the frozen sphere 8 rests on grain 7 (0.25 % overlap)
    radii[[3, 9]] = 0.95 * R                             # the kinematic sphere 9 starts 10 µm above grain 3
    grid = np.array([[i, j, k] for i in range(2) for j in range(2) for k in range(2)], float)
    pos = 0.0012 + 0.001995 * grid                       # neighbours touch or overlap by < 0.5 % of r
    pos[:, 2] = 0.999 * radii[:8] + 0.001995 * grid[:, 2]  # bottom layer pressed 0.1 % into the floor z = 0
    pos = np.vstack([pos, [[pos[7, 0], pos[7, 1], pos[7, 2] + 0.001995], [pos[3, 0], pos[3, 1], pos[3, 2] + 0.00191]]])
    n = len(pos)
    role = [Role.FREE] * 8 + [Role.FROZEN, Role.KINEMATIC]
    vel = rng.uniform(-0.2, 0.2, (n, 3))
    vel[8] = 0.0
    vel[9] = [0.05, 0.0, -0.4]
    spin = rng.uniform(-50, 50, (n, 3))
    spin[8] = 0.0
    bodies = tuple(range(n)) if bodies is None else bodies
    return Scene(materials=(Material(1e7, 0.3, 2500.0, 0.6, 25.0),),
                 particles=Particles(pos, radii, role=role, velocities=vel,
                                     angular_velocities=spin),
                 domain=Domain((0, 0, -0.001), (0.005, 0.005, 0.01), (True, True, False)), dt=DT,
                 duration=N_STEPS * DT, gravity=(0, 0, -9.81), planes=(Plane((0, 0, 0), (0, 0, 1)),),
                 contact_model=ContactModel("clamped", "incremental", "elastic", 0.9),
                 recording=Recording(bodies=bodies, body_states=True, sample_interval=EVERY * DT,
                                     snapshot_interval=snapshot_every * DT), name=name)


@pytest.fixture(scope="module")
def bed_run(tmp_path_factory):
    scene = bed_scene()
    workdir = tmp_path_factory.mktemp("reference-run")
    return scene, ReferenceEngine().run(scene, workdir), workdir


def test_result_has_the_documented_columns(bed_run):
    scene, result, _ = bed_run
    ts = result.timeseries
    expected = ["time", "kinetic_energy", "coordination"]
    for b in scene.recording.bodies:
        expected += body_columns(b, True)
    assert list(ts.columns) == expected
    steps = np.arange(EVERY, N_STEPS + 1, EVERY)
    assert len(ts) == len(steps) == N_STEPS // EVERY
    np.testing.assert_allclose(ts["time"].to_numpy(), steps * DT, rtol=1e-14)
    assert ts.notna().all().all()


def test_result_metadata(bed_run):
    scene, result, workdir = bed_run
    md = result.metadata
    from adapters.base import METADATA_KEYS

    for key in METADATA_KEYS:
        assert key in md, key
    assert md["engine"] == "reference" and result.engine == "reference"
    assert md["precision"] == "float64"
    assert md["steps"] == N_STEPS and md["complete"] is True and md["stopped"] == ""
    assert md["particle_count"] == 10
    assert md["scene_hash"] == scene.content_hash
    assert md["contact_model"] == scene.contact_model.to_dict()
    assert ContactModel(**md["contact_model"]) == scene.contact_model
    assert md["deviations"] == []
    assert md["wall_time"] > 0
    assert set(md["effects"]) == {e.value for e in scene.effects}
    assert Scene.load(workdir / "scene").content_hash == scene.content_hash
    assert all((workdir / "scene" / f).exists() for f in ("scene.json", "particles.npz"))


def test_recorded_quantities_are_consistent(bed_run):
    """KE and coordination columns agree with the recorded body states; fixed bodies move as imposed."""
    scene, result, _ = bed_run
    ts = result.timeseries
    p = scene.particles
    m = 4 / 3 * np.pi * p.radii ** 3 * 2500.0
    inertia = 0.4 * m * p.radii ** 2
    free = np.flatnonzero(p.role == Role.FREE)
    ke = sum(0.5 * m[b] * sum(ts[f"v{a}_{b}"] ** 2 for a in "xyz") + 0.5 * inertia[b] * sum(ts[f"w{a}_{b}"] ** 2 for a in "xyz")
             for b in free)
    np.testing.assert_allclose(ts["kinetic_energy"], ke, rtol=1e-12)
    coordination = sum(ts[f"contacts_{b}"] for b in free) / len(free)
    np.testing.assert_allclose(ts["coordination"], coordination, rtol=1e-14)
    assert ts["coordination"].max() > 0, "the bed must have contacts"
    t = ts["time"].to_numpy()
    for a, axis in enumerate("xyz"):
        np.testing.assert_allclose(ts[f"{axis}_9"], p.positions[9, a] + p.velocities[9, a] * t, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ts[f"v{axis}_9"], p.velocities[9, a], rtol=0, atol=0)
        np.testing.assert_array_equal(ts[f"{axis}_8"], p.positions[8, a])
    assert ts["contacts_9"].max() > 0 and ts["contacts_8"].max() > 0
    # the recorded force is the sum of contact forces: gravity excluded (a grain out of contact feels none)
    for b in free:
        idle = ts[f"contacts_{b}"] == 0
        assert (ts.loc[idle, [f"fx_{b}", f"fy_{b}", f"fz_{b}"]] == 0).all().all()


def test_snapshots(bed_run):
    _, result, _ = bed_run
    snaps = result.snapshots
    np.testing.assert_allclose(snaps["times"], np.arange(10, N_STEPS + 1, 10) * DT, rtol=1e-14)
    assert snaps["positions"].shape == (5, 10, 3) and snaps["velocities"].shape == (5, 10, 3)
    last = len(result.timeseries) - 1                    # step 50: both a sample and a snapshot
    np.testing.assert_array_equal(snaps["positions"][-1][:, 0], result.timeseries.iloc[last][[f"x_{b}" for b in range(10)]])


def test_result_save_load_round_trip(bed_run, tmp_path):
    _, result, _ = bed_run
    result.save(tmp_path / "result")
    back = Result.load(tmp_path / "result")
    pd.testing.assert_frame_equal(back.timeseries, result.timeseries, check_dtype=False, rtol=0, atol=0)
    assert back.metadata == result.metadata
    assert set(back.snapshots) == set(result.snapshots)
    for key, arr in result.snapshots.items():
        np.testing.assert_array_equal(back.snapshots[key], arr)


def test_float32_run_is_float32_and_close_to_float64(bed_run, tmp_path):
    scene, result64, _ = bed_run
    result32 = get_engine("reference", precision="float32").run(scene, tmp_path)
    assert result32.metadata["precision"] == "float32" and result32.metadata["complete"]
    ts32, ts64 = result32.timeseries, result64.timeseries
    assert list(ts32.columns) == list(ts64.columns)
    pos_cols = [f"{a}_{b}" for b in range(8) for a in "xyz"]
    err = np.abs(ts32[pos_cols].to_numpy() - ts64[pos_cols].to_numpy()).max()
    assert 0 < err < 1e-4 * R, f"float32 positions differ by {err:.3g} m"   # different, but close
    np.testing.assert_allclose(ts32["kinetic_energy"], ts64["kinetic_energy"], rtol=1e-3)


def test_a_stopped_run_is_marked_incomplete(tmp_path):
    scene = bed_scene(bodies=(0,))
    result = ReferenceEngine(stop_if=lambda system, samples: "stop requested").run(scene, tmp_path)
    assert result.metadata["complete"] is False
    assert result.metadata["stopped"] == "stop requested"
    assert result.metadata["steps"] == EVERY < scene.n_steps
    assert len(result.timeseries) == 1


def test_unsampled_tail_steps_are_run_but_not_recorded(tmp_path):
    """n_steps = 52, every 5: the last two steps run (steps = 52) and the last sample is at step 50."""
    result = ReferenceEngine().run(bed_scene(bodies=(0,), snapshot_every=0), tmp_path)
    assert result.metadata["steps"] == N_STEPS
    assert result.timeseries["time"].iloc[-1] == pytest.approx(50 * DT, rel=1e-14)


@pytest.mark.parametrize("kwargs,word", [(dict(precision="float16"), "precision"), (dict(skin=-1.0), "skin"),
                                         (dict(skin=float("nan")), "skin")])
def test_bad_engine_options_are_refused(kwargs, word):
    with pytest.raises(ValueError, match=f"^{word} = "):
        ReferenceEngine(**kwargs)


def test_info():
    info = ReferenceEngine().info()
    assert info.available and info.name == "reference"
    assert info.precisions == ("float64", "float32")


def _pair(depth: float, speed: float = 0.0, planes=(), tolerance: float = 0.5):
    """Two free grains r = 1 mm overlapping by ``depth`` · r along x, approaching at ``speed`` each (no
    gravity)."""
    r = 1e-3
    particles = Particles(np.array([[0.0, 0.0, 0.0], [2 * r - depth * r, 0.0, 0.0]]), np.array([r, r]),
                          velocities=np.array([[speed, 0.0, 0.0], [-speed, 0.0, 0.0]]))
    return Scene((Material(1e7, 0.3, 2500.0, restitution=0.9, friction_angle=0.0),), particles,
                 Domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01)), dt=1e-7, duration=4e-5,
                 max_initial_overlap=tolerance, planes=planes)


def test_a_continued_state_keeps_the_overlaps_its_run_reached(tmp_path):
    """continued_scene raises max_initial_overlap to the state's largest overlap (a state under load is not
    an insertion), keeps the scene's tolerance where the state is within it, and refuses a blown-up state."""
    from adapters.reference import continued_scene
    from adapters.scene import SceneError, largest_overlap

    strict = _pair(0.0, speed=1.3, tolerance=0.05)       # touching, pressed together by the run
    result = ReferenceEngine(progress=False).run(strict, tmp_path / "run")
    with pytest.raises(SceneError, match="max_initial_overlap"):     # the same state as an insertion: refused
        strict.with_changes(particles=Particles(result.snapshots["final_positions"], strict.particles.radii))
    state = continued_scene(strict, result)
    worst = largest_overlap(state.particles, state.domain)
    assert 0.05 < worst < 0.5 and state.max_initial_overlap == worst
    assert continued_scene(strict.with_changes(max_initial_overlap=0.5), result).max_initial_overlap == 0.5
    blown = {**result.snapshots, "final_positions": np.array([[0.0, 0.0, 0.0], [1e-4, 0.0, 0.0]])}
    with pytest.raises(SceneError, match="max_initial_overlap"):
        continued_scene(strict, Result.from_rows([], [], {}, blown))


def test_largest_overlap_counts_planes_and_skips_fixed_pairs():
    from adapters.scene import largest_overlap

    s = _pair(0.1, planes=(Plane((0.0, 0.0, -0.9e-3), (0.0, 0.0, 1.0)),))
    assert largest_overlap(s.particles, s.domain, s.planes) == pytest.approx(0.1)       # the pair
    assert largest_overlap(s.particles, s.domain, ()) == pytest.approx(0.1)
    fixed = s.with_changes(particles=Particles(s.particles.positions, s.particles.radii,
                                               role=np.array([Role.FROZEN, Role.FROZEN])), planes=())
    assert largest_overlap(fixed.particles, fixed.domain) == 0.0
    low = s.with_changes(planes=(Plane((0.0, 0.0, -0.7e-3), (0.0, 0.0, 1.0)),))
    assert largest_overlap(low.particles, low.domain, low.planes) == pytest.approx(0.3)   # plane 0.3 r


# ----------------------------------------------------------------------------------------------- limits that hold
LONG = """name = "long"
dt = 1e-6
duration = {duration}
gravity = {gravity}
[[materials]]
young = 1e7
poisson = 0.3
density = 2500.0
[particles]
positions = [[-0.005, 0.0, 0.0], [0.005, 0.0, 0.0]]
radii = [0.001, 0.001]
[domain]
lower = [-0.01, -0.01, -0.01]
upper = [0.01, 0.01, 0.01]
periodic = [true, true, false]
[recording]
sample_interval = {sample}
"""


def _far_pair(duration: float, gravity=(0.0, 0.0, 0.0), dt: float = 1e-6, **kw) -> Scene:
    """Two grains 10 mm apart that never touch, sampled once at the end: a run of duration / dt steps that
    takes no sample before its last step."""
    return Scene((Material(1e7, 0.3, 2500.0),), Particles(np.array([[-0.005, 0.0, 0.0], [0.005, 0.0, 0.0]]),
                                                          np.array([R, R])),
                 Domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01), (True, True, False)), dt=dt,
                 duration=duration, gravity=gravity, recording=Recording(sample_interval=duration), name="far", **kw)


def test_a_coarse_sampled_long_run_stops_at_its_timeout(tmp_path):
    """3e7 steps sampled once: the deadline is looked at every DEADLINE_EVERY steps, not only at samples
    (the old engine was still running 300 s into a 5 s timeout)."""
    import time

    from adapters.errors import EngineTimeout

    ReferenceEngine().run(_far_pair(1e-3), tmp_path / "warm")           # the kernel compiled, off the clock
    start = time.monotonic()
    with pytest.raises(EngineTimeout, match=r"timed out after 1.5 s at step \d+ of 30000000") as err:
        ReferenceEngine(timeout=1.5).run(_far_pair(30.0), tmp_path / "long")
    assert time.monotonic() - start < 1.5 + 3.0
    from reference_engine.simulation import DEADLINE_EVERY

    step = int(str(err.value).split("at step ")[1].split()[0])
    # stopped at a chunk boundary: the deadline's, or the blow-up check's every 500 steps (simulate's check_every)
    assert 0 < step < 30_000_000 and step % math.gcd(500, DEADLINE_EVERY) == 0


def test_dragbench_run_timeout_holds_with_coarse_sampling(tmp_path, capsys):
    import time

    from validation.cli import main

    scene = tmp_path / "long.toml"
    scene.write_text(LONG.format(duration=30.0, gravity="[0.0, 0.0, 0.0]", sample=30.0))
    warm = tmp_path / "warm.toml"
    warm.write_text(LONG.format(duration=1e-3, gravity="[0.0, 0.0, 0.0]", sample=1e-3))
    assert main(["run", str(warm), "--engines", "reference", "--out", str(tmp_path / "w"), "--export", "none"]) == 0
    start = time.monotonic()
    assert main(["run", str(scene), "--engines", "reference", "--timeout", "2", "--out", str(tmp_path / "o"),
                 "--export", "none"]) == 4
    assert time.monotonic() - start < 2 + 3.0
    assert "engine failed (EngineTimeout)" in capsys.readouterr().err


def test_a_step_count_above_the_cap_is_refused_unless_allowed(tmp_path, capsys):
    """dt = 1e-300 asks for 1e297 steps: refused before anything runs; --allow-long-run lets a long run
    through (here it then times out)."""
    from adapters.scene import MAX_STEPS, SceneError
    from validation.cli import main

    with pytest.raises(SceneError, match=r"dt = 1e-300: duration 1 s / dt = 1e\+300 steps exceeds the cap of 1e\+09"):
        _far_pair(1.0, dt=1e-300)
    with pytest.raises(SceneError, match=r"dt = 1e-06: duration 2000 s / dt = 2e\+09 steps exceeds the cap"):
        _far_pair(2000.0)
    assert _far_pair(2000.0, allow_long_run=True).n_steps > MAX_STEPS
    scene = tmp_path / "long.toml"
    scene.write_text(LONG.format(duration=2000.0, gravity="[0.0, 0.0, 0.0]", sample=2000.0))   # 2e9 steps
    args = ["run", str(scene), "--engines", "reference", "--out", str(tmp_path / "o"), "--export", "none"]
    assert main(args) == 2
    assert "exceeds the cap of 1e+09 steps per run" in capsys.readouterr().err
    assert main(args + ["--allow-long-run", "--timeout", "1"]) == 4
    assert "EngineTimeout" in capsys.readouterr().err


def test_grains_falling_out_of_an_open_box_are_reported_as_leaving_it(tmp_path, capsys):
    """The issue's 2-grain scene, no floor, gravity on: GrainsLeftDomain naming the face, not EngineDiverged."""
    from adapters.errors import EngineDiverged, GrainsLeftDomain
    from validation.cli import main

    scene = _far_pair(2.0, gravity=(0.0, 0.0, -9.81), dt=1e-5)
    with pytest.raises(GrainsLeftDomain, match=r"far: reference engine stopped at step \d+ .*2 of 2 free grains left "
                                               r"the domain through a non-periodic face \(2 through z_min\)") as err:
        ReferenceEngine().run(scene, tmp_path / "run")
    assert not isinstance(err.value, EngineDiverged)
    toml = tmp_path / "fall.toml"
    toml.write_text(LONG.format(duration=2.0, gravity="[0.0, 0.0, -9.81]", sample=0.1).replace("dt = 1e-6", "dt = 1e-5"))
    assert main(["run", str(toml), "--engines", "reference", "--out", str(tmp_path / "o"), "--export", "none"]) == 4
    err = capsys.readouterr().err
    assert "engine failed (GrainsLeftDomain)" in err and "left the domain" in err and "blew up" not in err
