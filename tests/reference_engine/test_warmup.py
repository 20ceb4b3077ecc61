"""reference_engine.warmup compiles the kernels the real runs use: the step-kernel signature of each scene the
drag job and ``dragbench collide`` build (through the adapter) is one of the warm-up's combinations, so the
first run after ``scripts/setup.sh`` finds it in the cache (argument types include array flags, which a
read-only scene array would change)."""
from __future__ import annotations

import numpy as np
import pytest

from adapters.reference import system_from_scene
from adapters.scene import Domain, Material, Particles, Role, Scene
from reference_engine.simulation import kernel_signature
from reference_engine.warmup import MAIN, every_combination, tiny_system
from validation.collisions import CollisionSpec, collision_scene

WARM = {kernel_signature(tiny_system(c), c.threads) for c in MAIN}


def drag_like():
    """A periodic bed with a frozen floor grain, free grains and a kinematic intruder under gravity."""
    pos = [[0.05, 0.05, 0.0], [0.05, 0.05, 0.06], [0.11, 0.05, 0.06], [0.2, 0.2, 0.1]]
    role = [Role.FROZEN, Role.FREE, Role.FREE, Role.KINEMATIC]
    vel = [[0, 0, 0], [0, 0, 0], [0, 0, 0], [1.0, 0, 0]]
    return Scene((Material(1e9, 0.3, 2700.0, restitution=0.5, friction_angle=15.0),),
                 Particles(pos, [0.025, 0.025, 0.025, 0.1], role=role, velocities=vel),
                 Domain((0, 0, -0.03), (0.6, 0.6, 1.0), (True, True, False)), dt=1e-5, duration=1e-3,
                 gravity=(0, 0, -9.8))


@pytest.mark.parametrize("spec", [
    CollisionSpec(),                                                       # elastic, frictionless
    CollisionSpec(restitution=0.5),
    CollisionSpec(restitution=0.5, friction_angle=15, angle=30),
    CollisionSpec(restitution=0.5, friction_angle=15, angle=30, plane=True),
    CollisionSpec(restitution=0.5, plane=True),
], ids=["elastic", "damped", "frictional", "frictional-plane", "damped-plane"])
def test_collide_scenes_use_a_warmed_kernel(spec):
    assert kernel_signature(system_from_scene(collision_scene(spec))) in WARM


@pytest.mark.parametrize("threads", [1, 2])
def test_the_drag_scene_uses_a_warmed_kernel(threads):
    assert kernel_signature(system_from_scene(drag_like()), threads) in WARM


def test_every_combination_covers_main_and_is_distinct():
    combos = every_combination()
    assert set(c for c in MAIN if c.threads == 1) <= set(combos)
    signatures = [kernel_signature(tiny_system(c)) for c in combos]
    assert len(set(signatures)) == len(combos), "two combinations compile the same kernel"
    assert np.all([c.rotation for c in combos if c.friction])
