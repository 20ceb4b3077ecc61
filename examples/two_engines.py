"""Run one scene on two engines and compare them: the dragbench Python API (README, "Python API").

    python examples/two_engines.py [OUT] [ENGINE ...]     # default: dragbench-out/example reference liggghts

Twelve grains fall onto a frozen floor in a box periodic in x and y; each engine's Result is saved, its
particles exported for ParaView (.pvd) and OVITO (.dump), and the kinetic energy, coordination and force
on grain 0 compared, paired sample by sample.
"""
import sys
from pathlib import Path

import numpy as np

from adapters import Domain, Material, Particles, Recording, Role, Scene, get_engine
from adapters.particles import export_result
from validation.compare.results import compare_results

out = Path(sys.argv[1] if len(sys.argv) > 1 else "dragbench-out/example")
engines = sys.argv[2:] or ["reference", "liggghts"]

grain = Material(young=1e7, poisson=0.3, density=2500.0, restitution=0.5, friction_angle=20.0)
floor = [(0.0125 + 0.025 * i, 0.0125 + 0.025 * j, 0.0125) for i in range(4) for j in range(4)]
grains = [(0.02 + 0.03 * i, 0.025 + 0.05 * j, 0.04 + 0.025 * k) for i in range(3) for j in range(2) for k in range(2)]
particles = Particles(positions=np.array(grains + floor), radii=[0.01] * 12 + [0.0125] * 16,
                      role=[Role.FREE] * 12 + [Role.FROZEN] * 16)
scene = Scene(materials=(grain,), particles=particles, gravity=(0.0, 0.0, -9.81), dt=5e-5, duration=0.06,
              domain=Domain((0, 0, 0), (0.1, 0.1, 0.2), periodic=(True, True, False)),
              recording=Recording(bodies=(0,), sample_interval=1e-3, snapshot_interval=0.01))
# or from a file: scene = validation.scene_file.load_scene_file("tests/validation/data/pile_liggghts.toml")

results = {}
for name in engines:
    engine = get_engine(name, closest=True)          # closest: run the nearest model the engine realizes
    results[name] = engine.run(scene, out / name / "work")
    results[name].save(out / name / "result")
    export_result(results[name], scene, out / name / "particles")

table = compare_results(results, scene)
print(table[["engine", "against", "quantity", "mean_a", "mean_b", "relative_rms", "trace_correlation"]].to_string())
