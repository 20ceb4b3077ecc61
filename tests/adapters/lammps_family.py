"""Test helpers shared by the LIGGGHTS and LAMMPS adapter tests (both run the LAMMPS-family recipe of
adapters/lammps_family/): the stored-output scene and work directories, their common checks, and the small
bed both engines are run on."""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from adapters.lammps_family import inputs
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene

DATA = Path(__file__).parent / "data"


@dataclass(frozen=True)
class Stored:
    """One engine's stored outputs (tests/adapters/data/<name>/, made by regenerate.py there from real runs)."""
    name: str
    log_name: str                   #: the adapter's LOG_NAME
    contact_model: ContactModel     #: the law regenerate.py ran (the engine's own)
    error_match: str                #: what error.log's ERROR line says
    first_row: int                  #: the first step in a ``fix print`` table (LAMMPS also prints at setup, 0)

    @property
    def data(self) -> Path:
        return DATA / self.name

    def text(self, file: str) -> str:
        return (self.data / file).read_text(errors="replace")   # LIGGGHTS writes stray bytes after an ERROR line

    def scene(self, n_steps: int = 40) -> Scene:
        """The scene regenerate.py ran: a clamped e = 0.5 pair, 40 steps, body 1 recorded every 4 steps,
        snapshots every 20."""
        r, dt = 0.025, 1e-5
        return Scene(materials=(Material(1e9, 0.3, 2700.0, restitution=0.5),),
                     particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                                         velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                     domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=dt, duration=n_steps * dt,
                     contact_model=self.contact_model,
                     recording=Recording(bodies=(1,), body_states=True, sample_interval=4 * dt,
                                         snapshot_interval=20 * dt))

    def workdir(self, tmp_path: Path, log: str, body: str) -> Path:
        """A work directory holding the stored ``log`` and ``body`` table as a run's output."""
        work = tmp_path / "work"
        work.mkdir()
        shutil.copy(self.data / log, work / self.log_name)
        shutil.copy(self.data / "collision_global.txt", work / inputs.GLOBAL_OUTPUT)
        shutil.copy(self.data / body, work / inputs.body_output_name(1))
        shutil.copy(self.data / "collision_snapshots.dump", work / inputs.SNAPSHOT_OUTPUT)
        shutil.copy(self.data / "collision_final.dump", work / inputs.FINAL_OUTPUT)
        return work


    def result(self, tmp_path: Path):
        """The Result the adapter reads from the stored completed run, checked against the stored expected
        time series (collision_expected.csv) and the snapshot / final-state checks every engine passes."""
        from adapters import get_engine

        work = self.workdir(tmp_path, "collision.log", "collision_body_1.txt")
        result = get_engine(self.name).read_results(self.scene(), work, 0.5, [work / inputs.INPUT_NAME])
        expected = pd.read_csv(self.data / "collision_expected.csv")
        pd.testing.assert_frame_equal(result.timeseries, expected, check_dtype=False, rtol=1e-14)
        assert result.timeseries["contacts_1"].dtype == np.int64
        assert result.timeseries["time"].iloc[0] == pytest.approx(4e-5)      # LAMMPS' step-0 row is dropped
        check_stored_snapshots(result)
        return result


LIGGGHTS = Stored("liggghts", "liggghts.log", ContactModel("clamped", "total", "elastic", 0.9075), "Invalid fix style", 4)
LAMMPS = Stored("lammps", "lammps.log", ContactModel("clamped", "total", "total", 1.0), "Unrecognized fix style", 0)


def check_stored_snapshots(result) -> None:
    """The snapshots and the final state of the stored collision, as every engine returns them: at steps 20
    and 40, and the final state equal to the last snapshot and to body 1's last sample."""
    snaps = result.snapshots
    np.testing.assert_allclose(snaps["times"], [2e-4, 4e-4], rtol=1e-15)
    assert snaps["positions"].shape == (2, 2, 3) and snaps["velocities"].shape == (2, 2, 3)
    assert snaps["positions"][1, 1, 0] == pytest.approx(result.timeseries["x_1"].iloc[-1], rel=1e-14)
    assert snaps["final_positions"].shape == snaps["final_velocities"].shape == (2, 3)
    np.testing.assert_allclose(snaps["final_positions"], snaps["positions"][-1], rtol=1e-15)
    np.testing.assert_allclose(snaps["final_velocities"], snaps["velocities"][-1], rtol=1e-15)
    assert snaps["final_velocities"][1, 0] == pytest.approx(result.timeseries["vx_1"].iloc[-1], rel=1e-14)
    np.testing.assert_array_equal(snaps["final_angular_velocities"], np.zeros((2, 3)))


def small_bed(contact_model: ContactModel, duration: float = 0.02) -> Scene:
    """Frozen floor, 48 free frictional grains with random spins, a kinematic intruder, gravity, a lid plane;
    periodic in x and y; bodies intruder, a grain and a floor sphere recorded."""
    rng = np.random.default_rng(10007)
    mat = Material(1e8, 0.3, 2500.0, restitution=0.6, friction_angle=25.0)
    r = 0.01
    floor = np.array([[(i + 0.5) * 0.025, (j + 0.5) * 0.025, r] for i in range(8) for j in range(3)])
    grid = np.array([[x, y, z] for x in range(8) for y in range(3) for z in range(2)], float)
    grains = (grid + 0.5) * 0.025 + rng.uniform(-0.001, 0.001, grid.shape) + [0, 0, 0.02]
    pos = np.vstack([floor, grains, [[0.1, 0.0375, 0.09]]])
    n = len(pos)
    radii = np.full(n, r)
    radii[-1] = 0.015
    role = np.array([Role.FROZEN] * len(floor) + [Role.FREE] * len(grains) + [Role.KINEMATIC])
    vel = np.zeros((n, 3))
    vel[len(floor):-1] = rng.normal(0, 0.3, (len(grains), 3))
    vel[-1] = [0.2, 0, -0.3]
    spin = np.zeros((n, 3))
    spin[len(floor):-1] = rng.normal(0, 5, (len(grains), 3))
    return Scene(materials=(mat,), particles=Particles(pos, radii, role=role, velocities=vel, angular_velocities=spin),
                 domain=Domain((0, 0, 0), (0.2, 0.075, 0.15), (True, True, False)), dt=2e-6, duration=duration,
                 gravity=(0, 0, -9.81), planes=(Plane((0, 0, 0.15), (0, 0, -1)),), contact_model=contact_model,
                 recording=Recording(bodies=(n - 1, 30, 3), body_states=True, sample_interval=2e-5,
                                     snapshot_interval=2e-3))


def free_fall(contact_model: ContactModel) -> Scene:
    """One grain falling freely for 100 steps from z = 0.5 m (no contact), recorded every 10 steps."""
    dt = 1e-4
    return Scene(materials=(Material(1e7, 0.3, 2500.0),),
                 particles=Particles(np.array([[0, 0, 0.5]]), np.array([0.01])),
                 domain=Domain((-1, -1, 0), (1, 1, 1)), dt=dt, duration=100 * dt, gravity=(0, 0, -9.81),
                 contact_model=contact_model,
                 recording=Recording(bodies=(0,), body_states=True, sample_interval=10 * dt))


def check_free_fall(ts) -> None:
    """A free grain's recorded force excludes its weight, and it falls at g."""
    np.testing.assert_allclose(ts[["fx_0", "fy_0", "fz_0"]].to_numpy(), 0.0, atol=1e-12)
    np.testing.assert_allclose(ts["vz_0"], -9.81 * ts["time"], rtol=1e-12)
    np.testing.assert_allclose(ts["z_0"], 0.5 - 0.5 * 9.81 * ts["time"] ** 2, rtol=1e-12)


def shortened_run(engine, scene: Scene, work: Path):
    """Write ``scene``'s inputs into ``work``, cut the run to half its steps and execute it: (files, wall time)."""
    work.mkdir()
    files = engine.write_input(scene, work)
    script = work / inputs.INPUT_NAME
    n = scene.n_steps
    script.write_text(script.read_text().replace(f"run {n}\n", f"run {n // 2}\n"))
    return files, engine.execute(scene, work)
