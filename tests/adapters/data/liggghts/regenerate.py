"""Regenerate the stored LIGGGHTS outputs used by tests/adapters/test_liggghts_parse.py.

Run from the repository root: python tests/adapters/data/liggghts/regenerate.py  (needs liggghts and mpirun).
"""
import shutil
import tempfile

import numpy as np
from pathlib import Path
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene
from adapters.liggghts import LiggghtsEngine, inputs, LOG_NAME
out = Path("tests/adapters/data/liggghts")
TMP = tempfile.mkdtemp(prefix="dragbench-liggghts-data-")
mat = Material(1e9, 0.3, 2700.0, restitution=0.5)
r=0.025
def scene(n=40):
    dt = 1e-5
    return Scene(materials=(mat,), particles=Particles(np.array([[-r-1e-6,0,0],[r+1e-6,0,0]]), np.array([r,r]),
        velocities=np.array([[0.25,0,0],[-0.25,0,0]])), domain=Domain((-0.1,-0.1,-0.1),(0.1,0.1,0.1)),
        dt=dt, duration=n*dt, contact_model=ContactModel("clamped","total","elastic",0.9075),
        recording=Recording(bodies=(1,), body_states=True, sample_interval=4*dt, snapshot_interval=20*dt))
eng = LiggghtsEngine()
w = Path(TMP, "gen_ok"); shutil.rmtree(w, ignore_errors=True)
res = eng.run(scene(), w)
shutil.copy(w/LOG_NAME, out/"collision.log")
shutil.copy(w/inputs.GLOBAL_OUTPUT, out/"collision_global.txt")
shutil.copy(w/inputs.body_output_name(1), out/"collision_body_1.txt")
res.timeseries.to_csv(out/"collision_expected.csv", index=False)
shutil.copy(w/inputs.SNAPSHOT_OUTPUT, out/"collision_snapshots.dump")
shutil.copy(w/inputs.FINAL_OUTPUT, out/"collision_final.dump")
# failing: unknown fix style
w = Path(TMP, "gen_err"); shutil.rmtree(w, ignore_errors=True); w.mkdir()
eng.write_input(scene(), w)
s = (w/inputs.INPUT_NAME).read_text().replace("pair_coeff * *", "pair_coeff * *\nfix bad all no_such_fix_style")
(w/inputs.INPUT_NAME).write_text(s)
try: eng.execute(scene(), w)
except Exception as e: print("expected failure:", type(e).__name__)
shutil.copy(w/LOG_NAME, out/"error.log")
# unfinished: run half
w = Path(TMP, "gen_short"); shutil.rmtree(w, ignore_errors=True); w.mkdir()
eng.write_input(scene(), w)
s = (w/inputs.INPUT_NAME).read_text().replace("run 40\n", "run 20\n")
(w/inputs.INPUT_NAME).write_text(s)
eng.execute(scene(), w)
shutil.copy(w/LOG_NAME, out/"unfinished.log")
shutil.copy(w/inputs.body_output_name(1), out/"unfinished_body_1.txt")
# lost atoms: fixed boundaries, a sphere flying out
sc = Scene(materials=(mat,), particles=Particles(np.array([[0.09,0,0]]), np.array([0.005]), velocities=np.array([[50.0,0,0]])),
           domain=Domain((-0.1,-0.1,-0.1),(0.1,0.1,0.1)), dt=1e-6, duration=1e-3, contact_model=ContactModel("clamped","total","elastic",0.9075), recording=Recording(coordination=False, sample_interval=1e-4))
w = Path(TMP, "gen_lost"); shutil.rmtree(w, ignore_errors=True); w.mkdir()
eng.write_input(sc, w)
s = (w/inputs.INPUT_NAME).read_text().replace("boundary m m m", "boundary f f f")
(w/inputs.INPUT_NAME).write_text(s)
try: eng.execute(sc, w)
except Exception as e: print("expected failure:", type(e).__name__)
shutil.copy(w/LOG_NAME, out/"lost_atoms.log")
# MPI log
w = Path(TMP, "gen_mpi"); shutil.rmtree(w, ignore_errors=True)
sc = scene(); sc2 = sc.with_changes(domain=Domain((-0.1,-0.1,-0.1),(0.1,0.1,0.1),(True,False,False)))
LiggghtsEngine(mpi_ranks=2).run(sc2, w)
shutil.copy(w/LOG_NAME, out/"collision_np2.log")
