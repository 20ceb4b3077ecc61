"""Regenerate the particle files the import tests read, with the real engines.

Run from the repository root: python tests/adapters/data/particles/regenerate.py  (needs liggghts and yade).

- ``pile_liggghts.data``: LIGGGHTS 3.8.0 ``write_data`` of a small pile in a box periodic in x and y: a 4 × 4
  floor of type-2 grains (r = 12.5 mm, ρ = 2600) under 8 type-1 grains (r = 10 mm, ρ = 2500) given a velocity
  (LIGGGHTS 3.8.0 `set` cannot spin them), one of them wrapped across the periodic x face (image flag 1);
- ``pile_yade.txt``: YADE ``export.textExt(..., 'x_y_z_r_matId')`` of the same kind of pile: the floor on
  material 1, the grains on material 0.
"""
import shutil
import subprocess
import tempfile
from pathlib import Path

OUT = Path(__file__).resolve().parent
FLOOR = [(0.0125 + 0.025 * i, 0.0125 + 0.025 * j, 0.0125) for i in range(4) for j in range(4)]
GRAINS = [(0.025 + 0.05 * i, 0.025 + 0.05 * j, 0.04 + 0.025 * k) for k in range(2) for i in range(2) for j in range(2)]

LIGGGHTS_INPUT = """units si
atom_style granular
atom_modify map array
boundary p p f
newton off
communicate single vel yes
region box block 0 0.1 0 0.1 0 0.2 units box
create_box 2 box
{atoms}
set type 1 diameter 0.02 density 2500
set type 2 diameter 0.025 density 2600
velocity all set 0.0 0.0 0.0 units box
set type 1 vx 0.05 vz -0.1
set atom 17 image 1 0 0
write_data pile_liggghts.data
"""

YADE_SCRIPT = """from yade import export
grain = O.materials.append(FrictMat(young=1e7, poisson=0.3, density=2500))
floor = O.materials.append(FrictMat(young=1e7, poisson=0.3, density=2600))
for c in {floor!r}:
    O.bodies.append(sphere(c, 0.0125, material=floor, fixed=True))
for c in {grains!r}:
    O.bodies.append(sphere(c, 0.01, material=grain))
export.textExt('pile_yade.txt', 'x_y_z_r_matId')
"""


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="dragbench-particles-"))
    atoms = [f"create_atoms 2 single {x!r} {y!r} {z!r} units box" for x, y, z in FLOOR]
    atoms += [f"create_atoms 1 single {x!r} {y!r} {z!r} units box" for x, y, z in GRAINS]
    (tmp / "in.pile").write_text(LIGGGHTS_INPUT.format(atoms="\n".join(atoms)))
    subprocess.run(["liggghts", "-in", "in.pile", "-log", "none"], cwd=tmp, check=True, capture_output=True)
    shutil.copy(tmp / "pile_liggghts.data", OUT / "pile_liggghts.data")
    (tmp / "pile.py").write_text(YADE_SCRIPT.format(floor=FLOOR, grains=GRAINS))
    subprocess.run(["yade", "-n", "-x", "pile.py"], cwd=tmp, check=True, capture_output=True)
    shutil.copy(tmp / "pile_yade.txt", OUT / "pile_yade.txt")
    print(f"wrote {OUT / 'pile_liggghts.data'} and {OUT / 'pile_yade.txt'}")


if __name__ == "__main__":
    main()
