"""Regenerate the stored engine logs read by tests/adapters/test_run_progress.py: the screen log of one real run
per engine with the progress output the adapters ask for (LIGGGHTS and LAMMPS: thermo rows every
``adapters.base.progress_every(n_steps)`` steps; YADE: the driver's "dragbench-driver: step s of n" lines).

The scene: two spheres (r = 25 mm) colliding head-on at 0.25 m/s each, Δt = 1e-5 s, 400 steps (a progress
line every 4 steps).  Made with LIGGGHTS-PUBLIC 3.8.0, LAMMPS 29 Sep 2021 update 2 and YADE 2023.02a (Debian
packages, one rank, one thread).  The one-session auth cookie YADE prints for its local Python prompt is
replaced by "(redacted)"; nothing else is edited.

Run from the repository root: python tests/adapters/data/progress/regenerate.py  (needs liggghts, lmp, yade).
"""
import re
import tempfile
from pathlib import Path

import numpy as np

from adapters import get_engine
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene

OUT = Path(__file__).resolve().parent
N_STEPS = 400


def scene() -> Scene:
    r, dt = 0.025, 1e-5
    return Scene((Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                           velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 Domain((-0.1,) * 3, (0.1,) * 3), dt=dt, duration=N_STEPS * dt,
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075),
                 recording=Recording(bodies=(1,), sample_interval=40 * dt), name="pair")


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="dragbench-progress-data-") as tmp:
        for engine, log in (("liggghts", "liggghts.log"), ("lammps", "lammps.log"), ("yade", "yade.log")):
            work = Path(tmp, engine)
            result = get_engine(engine, closest=True, progress=False).run(scene(), work)
            assert result.metadata["steps"] == N_STEPS
            text = (work / log).read_text()
            (OUT / log).write_text(re.sub(r"auth cookie `[^']*'", "auth cookie `(redacted)'", text))
            print(engine, result.metadata["version"], "->", OUT / log)


if __name__ == "__main__":
    main()
