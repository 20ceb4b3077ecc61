"""Regenerate the stored LAMMPS outputs used by tests/adapters/test_lammps_parse.py.

Run from the repository root: python tests/adapters/data/lammps/regenerate.py  (needs lmp and mpirun).
Each case is a real LAMMPS run of the input the adapter writes, edited where a failure is to be provoked.
"""
import shutil
import tempfile
from pathlib import Path

import numpy as np

from adapters.lammps import LOG_NAME, LammpsEngine, inputs
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene

OUT = Path("tests/adapters/data/lammps")
TMP = Path(tempfile.mkdtemp(prefix="dragbench-lammps-data-"))
MAT = Material(1e9, 0.3, 2700.0, restitution=0.5)
R = 0.025
MODEL = ContactModel("clamped", "total", "total", 1.0)


def scene(n=40):
    """A clamped e = 0.5 pair, 40 steps, body 1 recorded every 4 steps, snapshots every 20."""
    dt = 1e-5
    return Scene(materials=(MAT,), particles=Particles(np.array([[-R - 1e-6, 0, 0], [R + 1e-6, 0, 0]]),
                                                       np.array([R, R]),
                                                       velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=dt, duration=n * dt, contact_model=MODEL,
                 recording=Recording(bodies=(1,), body_states=True, sample_interval=4 * dt,
                                     snapshot_interval=20 * dt))


def edited_run(name, sc, old, new, expect_failure, file=inputs.INPUT_NAME):
    """Write the adapter's input for ``sc``, replace ``old`` by ``new`` in ``file``, run lmp, keep the log."""
    eng = LammpsEngine()
    w = TMP / name
    w.mkdir()
    eng.write_input(sc, w)
    script = (w / file).read_text()
    assert old in script, old
    (w / file).write_text(script.replace(old, new))
    try:
        eng.execute(sc, w)
        assert not expect_failure, f"{name}: expected a failing run"
    except Exception as exc:  # noqa: BLE001 - the failure is the point; its type is printed
        assert expect_failure, f"{name}: {exc}"
        print(f"{name}: expected failure: {type(exc).__name__}")
    return w


eng = LammpsEngine()
w = TMP / "ok"
res = eng.run(scene(), w)
shutil.copy(w / LOG_NAME, OUT / "collision.log")
shutil.copy(w / inputs.GLOBAL_OUTPUT, OUT / "collision_global.txt")
shutil.copy(w / inputs.body_output_name(1), OUT / "collision_body_1.txt")
shutil.copy(w / inputs.SNAPSHOT_OUTPUT, OUT / "collision_snapshots.dump")
shutil.copy(w / inputs.FINAL_OUTPUT, OUT / "collision_final.dump")
res.timeseries.to_csv(OUT / "collision_expected.csv", index=False)

w = edited_run("err", scene(), "timestep", "fix bad all no_such_fix_style\ntimestep", True)
shutil.copy(w / LOG_NAME, OUT / "error.log")

w = edited_run("short", scene(), "run 40\n", "run 20\n", False)
shutil.copy(w / LOG_NAME, OUT / "unfinished.log")
shutil.copy(w / inputs.body_output_name(1), OUT / "unfinished_body_1.txt")

# lost atoms: fixed (not shrink-wrapped) boundaries and a sphere flying out of the box
lost = Scene(materials=(MAT,), particles=Particles(np.array([[0.09, 0, 0]]), np.array([0.005]),
                                                    velocities=np.array([[50.0, 0, 0]])),
             domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=1e-6, duration=1e-3, contact_model=MODEL,
             recording=Recording(coordination=False, sample_interval=1e-4))
w = edited_run("lost", lost, "boundary m m m", "boundary f f f", True)
shutil.copy(w / LOG_NAME, OUT / "lost_atoms.log")

# non-finite output: the data file puts atom 2 on atom 1's centre (the Scene refuses that), so the contact
# normal is 0/0 and the forces and then the positions become nan
ok = scene()
first = inputs.data_file_text(ok, inputs.make_plan(ok)).split("\n")
atom1 = next(line for line in first if line.startswith("1 1 "))
atom2 = next(line for line in first if line.startswith("2 1 "))
w = edited_run("nan", ok, atom2 + "\n", "2 " + atom1[2:] + "\n", False, file=inputs.DATA_NAME)
shutil.copy(w / LOG_NAME, OUT / "nan.log")
shutil.copy(w / inputs.body_output_name(1), OUT / "nan_body_1.txt")

w = TMP / "mpi"
sc = scene().with_changes(domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1), (True, False, False)))
LammpsEngine(mpi_ranks=2).run(sc, w)
shutil.copy(w / LOG_NAME, OUT / "collision_np2.log")
print("stored in", OUT, "from runs in", TMP)
