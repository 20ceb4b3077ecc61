"""Make the stored triclinic-box logs used by tests/adapters/test_engine_files.py.

Run from the repository root: python tests/adapters/data/lammps_family/make_triclinic_logs.py  (needs lmp and
liggghts).  For each engine it writes the inputs of the stored collision scene (tests/adapters/lammps_family.py
``Stored.scene``), adds the header line ``0.03 0 0 xy xz yz`` after ``zlo zhi`` in particles.data — what a
scene name ``"grain\\n0.03 0 0 xy xz yz\\n#"`` put there before names were kept out of the data file — runs the
real engine (it exits 0) and stores its screen log as ``triclinic_<engine>.log``.
"""
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, "tests/adapters")

from adapters import get_engine  # noqa: E402
from adapters.lammps_family import inputs  # noqa: E402
from lammps_family import LAMMPS, LIGGGHTS  # noqa: E402

OUT = Path("tests/adapters/data/lammps_family")
for stored in (LIGGGHTS, LAMMPS):
    engine = get_engine(stored.name)
    work = Path(tempfile.mkdtemp(prefix=f"dragbench-{stored.name}-triclinic-"))
    scene = stored.scene()
    engine.write_input(scene, work)
    data = work / inputs.DATA_NAME
    text = data.read_text()
    head, sep, rest = text.partition(" zlo zhi\n")
    data.write_text(head + sep + "0.03 0 0 xy xz yz\n" + rest)
    engine.execute(scene, work)
    shutil.copy(work / stored.log_name, OUT / f"triclinic_{stored.name}.log")
    shutil.rmtree(work)
    print(f"{stored.name}: wrote {OUT / f'triclinic_{stored.name}.log'}")
