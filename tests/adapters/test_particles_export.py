"""Particle export read back with real readers (VTK, MDAnalysis): positions, radii, steps match the Result."""
from pathlib import Path

import numpy as np
import pytest

from adapters import Domain, Material, Particles, Plane, Recording, Role, Scene, get_engine
from adapters.particles import ParticleFileError, contact_counts, export_result, frames_of_result

from particle_readers import read_dump, read_pvd

pytest.importorskip("vtkmodules", reason="pip install vtk (the test extra)")
pytest.importorskip("MDAnalysis", reason="pip install MDAnalysis (the test extra)")


def drop_scene(snapshot_interval=2e-3):
    """Three grains falling on a plane next to a frozen one, 200 steps, snapshots every 2 ms."""
    mat = Material(1e7, 0.3, 2500.0, restitution=0.5, friction_angle=20.0)
    pos = [[0.0, 0.0, 0.0101], [0.025, 0.0, 0.0102], [0.05, 0.0, 0.03], [0.075, 0.0, 0.0101]]
    p = Particles(pos, [0.01] * 4, role=[0, 0, 0, Role.FROZEN], velocities=[[0.1, 0, -0.2]] * 3 + [[0, 0, 0]],
                  angular_velocities=[[0, 1.0, 0]] * 3 + [[0, 0, 0]])
    return Scene((mat,), p, Domain((-0.1, -0.1, -0.1), (0.2, 0.1, 0.2)), dt=5e-5, duration=1e-2,
                 gravity=(0, 0, -9.81), planes=(Plane((0, 0, 0), (0, 0, 1)),),
                 recording=Recording(bodies=(0, 1), sample_interval=5e-4, snapshot_interval=snapshot_interval))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    scene = drop_scene()
    work = tmp_path_factory.mktemp("export")
    result = get_engine("reference").run(scene, work / "run")
    files = export_result(result, scene, work / "particles")
    return scene, result, work / "particles", files


def test_frames_are_initial_state_snapshots_and_final_state(exported):
    scene, result, _, _ = exported
    frames = frames_of_result(result, scene)
    assert [f.step for f in frames] == [0, 40, 80, 120, 160, 200]
    assert frames[0].angular_velocities is not None and frames[1].angular_velocities is None
    np.testing.assert_array_equal(frames[-1].angular_velocities, result.snapshots["final_angular_velocities"])


def test_vtu_series_reads_back_with_vtk(exported):
    scene, result, directory, files = exported
    series = read_pvd(directory / "reference.pvd")
    snaps = result.snapshots
    assert len(series) == 1 + len(snaps["times"])                      # the initial state + each snapshot
    assert [round(t / scene.dt) for t, _ in series] == [0, 40, 80, 120, 160, 200]
    assert series[-1][1]["step"] == result.metadata["steps"] == scene.n_steps
    np.testing.assert_array_equal(series[0][1]["points"], scene.particles.positions)
    for (t, frame), x, v in zip(series[1:], snaps["positions"], snaps["velocities"]):
        assert frame["TimeValue"] == t
        np.testing.assert_array_equal(frame["points"], x)             # 17 significant digits: exact
        np.testing.assert_array_equal(frame["velocity"], v)
        np.testing.assert_array_equal(frame["radius"], scene.particles.radii)
        assert frame["cells"] == scene.particles.count
    last = series[-1][1]
    np.testing.assert_array_equal(last["points"], snaps["final_positions"])
    np.testing.assert_array_equal(last["angular_velocity"], snaps["final_angular_velocities"])
    assert last["role"].tolist() == scene.particles.role.tolist()
    # the exported contact count is the engine's own count of the recorded bodies at the last step
    for b in scene.recording.bodies:
        assert last["contacts"][b] == result.timeseries[f"contacts_{b}"].iloc[-1]
    assert np.isnan(series[1][1]["angular_velocity"]).all()             # not recorded between the ends


def test_lammps_dump_reads_back_with_mdanalysis(exported):
    scene, result, directory, _ = exported
    frames = read_dump(directory / "reference.dump", scene.domain.lower)
    assert [f["step"] for f in frames] == [0, 40, 80, 120, 160, 200]
    snaps = result.snapshots
    for f, x, v in zip(frames[1:], snaps["positions"], snaps["velocities"]):
        np.testing.assert_allclose(f["positions"], x, rtol=0, atol=1e-7)     # MDAnalysis keeps float32
        np.testing.assert_allclose(f["velocities"], v, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(f["radius"], scene.particles.radii, rtol=1e-7)
    assert frames[-1]["contacts"][:2].tolist() == result.timeseries[["contacts_0", "contacts_1"]].iloc[-1].tolist()
    assert frames[-1]["role"].tolist() == scene.particles.role.tolist()


def test_contact_counts_exclude_fixed_pairs_and_count_planes():
    domain = Domain((-1, -1, -1), (1, 1, 1))
    x = np.array([[0.0, 0, 0.009], [0.0195, 0, 0.009], [0.039, 0, 0.009]])
    r = np.full(3, 0.01)
    plane = Plane((0, 0, 0), (0, 0, 1))
    assert contact_counts(x, r, [0, 0, 0], domain, [plane]).tolist() == [2, 3, 2]
    assert contact_counts(x, r, [0, 1, 1], domain, [plane]).tolist() == [2, 1, 0]


def test_an_unknown_export_format_is_refused(exported, tmp_path):
    scene, result, _, _ = exported
    with pytest.raises(ParticleFileError, match=r"formats = 'xyz': allowed: vtk, dump"):
        export_result(result, scene, tmp_path, formats=("xyz",))


def test_no_frames_is_a_one_line_error_not_a_traceback(tmp_path):
    from adapters.particles import export_frames

    with pytest.raises(ParticleFileError, match=r"frames = '\[\]': give at least one Frame to export"):
        export_frames([], drop_scene(), tmp_path)
    assert not any(tmp_path.iterdir())
