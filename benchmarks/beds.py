"""A settled periodic bed of ~5 000 grains for throughput benchmarks (issue 'Foundation' §6).

Grains r = 25 mm ± 10 % (uniform), E = 1e9 Pa, ν = 0.3, e = 0.5, θ = 15°, ρ = 2700 kg/m³, Δt = 1e-5 s, on a
frozen square-lattice floor, periodic in x and y, with a kinematic intruder R = 0.1 m moving at 1 m/s along x.
The bed is poured from a jittered cubic lattice and settled with the reference engine; the settled state is
cached under ``.dragbench-cache/benchmarks`` by content hash.

:func:`campaign_scene` is the other bed the benchmarks run on: the campaign's `paper` drag scene
(benchmarks/paper_run.py, ``profile_threads --paper-bed``).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from adapters.reference import ReferenceEngine, continued_scene
from adapters.scene import Domain, Material, Particles, Recording, Role, Scene

CACHE = Path(os.environ.get("DRAGBENCH_CACHE", ".dragbench-cache")) / "benchmarks"
MATERIAL = Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=15.0)


def poured_bed(n_target: int = 5000, seed: int = 20131203, r_mean: float = 0.025, fuzz: float = 0.1,
               intruder_radius: float = 0.1, speed: float = 1.0, dt: float = 1e-5) -> Scene:
    rng = np.random.default_rng(seed)
    spacing = 2 * r_mean * (1 + fuzz) * 1.02
    nx = ny = int(round((n_target / 8) ** 0.5))     # 8 layers' worth per column pair keeps the bed squat
    lx = ly = nx * spacing
    nz = int(np.ceil(n_target / (nx * ny)))
    floor_d = 2 * r_mean
    nfx = int(round(lx / floor_d))
    floor_d = lx / nfx
    fx, fy = np.meshgrid((np.arange(nfx) + 0.5) * floor_d, (np.arange(nfx) + 0.5) * floor_d, indexing="ij")
    floor = np.column_stack([fx.ravel(), fy.ravel(), np.zeros(fx.size)])
    gx, gy, gz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    grains = (np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]) + 0.5) * spacing
    grains[:, 2] += floor_d
    grains = grains[:n_target] + rng.uniform(-0.01, 0.01, (min(n_target, len(grains)), 3)) * spacing
    radii = np.concatenate([np.full(len(floor), floor_d / 2),
                            r_mean * rng.uniform(1 - fuzz, 1 + fuzz, len(grains))])
    pos = np.vstack([floor, grains])
    role = np.concatenate([np.full(len(floor), Role.FROZEN), np.full(len(grains), Role.FREE)])
    top = pos[:, 2].max() + 4 * r_mean
    return Scene((MATERIAL,), Particles(pos, radii, role=role),
                 Domain((0, 0, -r_mean), (lx, ly, top + 1.0), (True, True, False)), dt=dt, duration=0.4,
                 gravity=(0, 0, -9.8), recording=Recording(sample_interval=0.01), name="benchmark-pour")


def settled_bed(n_target: int = 5000, settle_time: float = 0.4, **kw) -> Scene:
    """The poured bed after ``settle_time`` s of settling (cached), with the intruder inserted at mid depth."""
    pour = poured_bed(n_target, **kw).with_changes(duration=settle_time)
    key = hashlib.sha256(pour.content_hash.encode()).hexdigest()[:16]
    path = CACHE / f"bed-{key}"
    if (path / "scene.json").exists():
        settled = Scene.load(path)
    else:
        result = ReferenceEngine(progress=True).run(pour, CACHE / f"run-{key}")
        settled = continued_scene(pour, result)
        settled = settled.with_changes(particles=Particles(settled.particles.positions, settled.particles.radii,
                                                           role=settled.particles.role))
        settled.save(path)
    return settled


def tiled(bed: Scene, kx: int, ky: int) -> Scene:
    """The periodic ``bed`` repeated kx × ky times in x and y (seamless, since the bed is periodic there):
    a large settled bed without settling one from scratch (the paper's bed is ~50 000 grains)."""
    p = bed.particles
    lengths = np.asarray(bed.domain.upper, float) - np.asarray(bed.domain.lower, float)
    offsets = [np.array([a * lengths[0], b * lengths[1], 0.0]) for a in range(kx) for b in range(ky)]
    pos = np.vstack([p.positions + o for o in offsets])
    rep = len(offsets)
    upper = (bed.domain.lower[0] + kx * lengths[0], bed.domain.lower[1] + ky * lengths[1], bed.domain.upper[2])
    return bed.with_changes(
        particles=Particles(pos, np.tile(p.radii, rep), material=np.tile(p.material, rep), role=np.tile(p.role, rep),
                            velocities=np.tile(p.velocities, (rep, 1)),
                            angular_velocities=np.tile(p.angular_velocities, (rep, 1))),
        domain=Domain(bed.domain.lower, upper, bed.domain.periodic), name=f"{bed.name}-tiled-{kx}x{ky}")


def liggghts_compatible(scene: Scene) -> Scene:
    """The same scene with the contact-model options LIGGGHTS 3.8.0 realizes exactly (total-displacement
    spring, elastic Coulomb cap, C_t/C_n = √(2(1−ν)/(2−ν))), so both engines run identical physics."""
    from adapters.scene import ContactModel

    nu = scene.materials[0].poisson
    return scene.with_changes(contact_model=ContactModel("clamped", "total", "elastic",
                                                         ((2 * (1 - nu)) / (2 - nu)) ** 0.5))


def with_intruder(bed: Scene, radius: float = 0.1, speed: float = 1.0) -> Scene:
    """Insert a kinematic intruder at mid-depth (grains in its volume removed), moving along +x."""
    p = bed.particles
    free = p.role == Role.FREE
    top = float(np.max(p.positions[free, 2] + p.radii[free]))
    centre = np.array([0.5 * bed.domain.lengths[0], 0.5 * bed.domain.lengths[1], 0.5 * top])
    keep = np.linalg.norm(p.positions - centre, axis=1) > radius + p.radii
    pos = np.vstack([p.positions[keep], centre])
    radii = np.concatenate([p.radii[keep], [radius]])
    role = np.concatenate([p.role[keep], [Role.KINEMATIC]])
    vel = np.vstack([np.zeros((int(keep.sum()), 3)), [[speed, 0.0, 0.0]]])
    n = len(radii)
    return bed.with_changes(particles=Particles(pos, radii, role=role, velocities=vel),
                            recording=Recording(bodies=(n - 1,), sample_interval=1e-3), name="benchmark-intruder")


def campaign_scene(bed_dir: Path | None, cache: Path, froude: float, friction_angle: float, radius: float):
    """(scene, setup) of the campaign's `paper` drag run at ``froude``."""
    from validation.drag.bed import drag_scene, load_bed, prepare_bed
    from validation.drag.presets import preset, speed_for_froude

    setup = preset("paper", intruder_radius=radius, friction_angle=friction_angle)
    setup = setup.with_(speed=speed_for_froude(froude, radius, setup.gravity))      # Fr = 2v/√(gR) (Sec. I)
    bed = load_bed(bed_dir, None) if bed_dir is not None else prepare_bed(setup, cache)
    return drag_scene(bed, setup), setup
