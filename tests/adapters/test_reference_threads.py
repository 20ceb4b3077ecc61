"""The threaded pair loop gives the serial result to round-off (only the summation order differs)."""
import numpy as np
import pytest

from adapters.reference import ReferenceEngine
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Role, Scene


def small_bed(seed=3, n=150):
    rng = np.random.default_rng(seed)
    side = 6 * 0.048
    grid = np.stack(np.meshgrid(*[np.arange(6)] * 2, np.arange(5), indexing="ij"), -1).reshape(-1, 3)[:n]
    pos = (grid + 0.5) * 0.048 + rng.uniform(-1e-5, 1e-5, (len(grid), 3))   # touching, slightly overlapped
    radii = rng.uniform(0.02405, 0.0241, len(grid))
    vel = rng.normal(0, 0.05, (len(grid), 3))
    role = np.full(len(grid), Role.FREE)
    role[:6] = Role.FROZEN
    mat = Material(1e8, 0.3, 2700, restitution=0.6, friction_angle=20)
    return Scene((mat,), Particles(pos, radii, role=role, velocities=vel),
                 Domain((0, 0, -0.1), (side, side, 1.0), (True, True, False)), dt=2e-5, duration=0.02,
                 gravity=(0, 0, -9.8), contact_model=ContactModel("clamped", "incremental", "elastic", 1.0),
                 recording=Recording(bodies=(10, 20), body_states=True, sample_interval=1e-3))


@pytest.mark.parametrize("threads", [2, 3])
def test_threaded_matches_serial(tmp_path, threads):
    scene = small_bed()
    serial = ReferenceEngine(progress=False).run(scene, tmp_path / "serial")
    threaded = ReferenceEngine(progress=False, threads=threads).run(scene, tmp_path / "threaded")
    assert threaded.metadata["threads"] == threads
    assert serial.timeseries["coordination"].max() > 0.5       # the bed really is in contact
    np.testing.assert_allclose(threaded.timeseries.to_numpy(), serial.timeseries.to_numpy(), rtol=1e-7, atol=1e-9)


def test_threads_must_be_positive_integer():
    with pytest.raises(ValueError, match="threads"):
        ReferenceEngine(threads=0)


def test_a_given_thread_count_is_bit_reproducible(tmp_path):
    scene = small_bed()
    a = ReferenceEngine(progress=False, threads=2).run(scene, tmp_path / "a")
    b = ReferenceEngine(progress=False, threads=2).run(scene, tmp_path / "b")
    np.testing.assert_array_equal(a.timeseries.to_numpy(), b.timeseries.to_numpy())
    np.testing.assert_array_equal(a.snapshots["final_positions"], b.snapshots["final_positions"])


def test_a_blown_up_run_is_an_engine_error_not_a_result(tmp_path):
    """The reference engine's BlowUp reaches the caller as the adapters' EngineDiverged (never a Result)."""
    from adapters.errors import EngineDiverged

    # 28× the p-wave bound r_min/c_P (1.1e-4 s): grains jump deep into each other and fly apart
    scene = small_bed().with_changes(dt=3e-3, duration=0.3, allow_unstable_dt=True)
    with pytest.raises(EngineDiverged, match="blew up"):
        ReferenceEngine(progress=False).run(scene, tmp_path / "blown")
