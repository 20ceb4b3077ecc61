"""Compile the reference engine's kernels into Numba's on-disk cache ahead of the first real run.

Run:  python -m reference_engine.warmup [--all] [--list]

Numba compiles one specialisation of the step kernel per combination of present terms (friction and
rotation, damping, tangential damping, gravity, planes) and precision; a cold one takes about
:data:`reference_engine.simulation.COMPILE_SECONDS` seconds.  This runs a tiny scene (two grains in a
periodic box, a few steps) for each combination in :data:`MAIN` — the drag job, ``dragbench collide`` (sphere
and plane) and the contact-law checks — or, with ``--all``, every combination the scene vocabulary can ask
for, so that later runs start at once.  ``scripts/setup.sh`` calls it.
"""
from __future__ import annotations

import argparse
import itertools
import logging
import sys
import time
from typing import NamedTuple

import numpy as np

from .contact import effective_shear, effective_young
from .simulation import make_system, simulate

log = logging.getLogger(__name__)


class Combination(NamedTuple):
    """Which terms a run has; each distinct combination is one compiled specialisation."""
    friction: bool          # tangential spring and history (implies rotation)
    rotation: bool
    damping: bool
    tangential_damping: bool
    gravity: bool
    planes: bool
    dtype: str = "float64"
    threads: int = 1        # > 1: the threaded drivers (``integrate.run_steps_threaded``) instead

    @property
    def label(self) -> str:
        on = [name for name in ("friction", "rotation", "damping", "tangential_damping", "gravity", "planes")
              if getattr(self, name)]
        threads = f", {self.threads} threads" if self.threads > 1 else ""
        return f"{'+'.join(on) or 'elastic frictionless'} ({self.dtype}{threads})"


MAIN = (
    Combination(True, True, True, True, True, False),       # drag: bed settling and the intruder run
    Combination(True, True, True, True, True, False, "float64", 2),     # the same on two threads
    Combination(True, True, True, True, False, False),      # dragbench collide, compare suite
    Combination(True, True, True, True, False, True),       # collide --plane
    Combination(True, True, True, False, False, False),     # tangential damping ratio 0
    Combination(False, False, True, False, False, False),   # frictionless damped collisions
    Combination(False, False, False, False, False, False),  # elastic frictionless collisions
    Combination(False, False, True, False, False, True),    # frictionless plane impacts
    Combination(True, True, True, True, True, False, "float32"),
    Combination(True, True, True, True, False, False, "float32"),
)


def every_combination() -> list[Combination]:
    """All combinations a Scene can produce (``adapters.scene.Scene.effects``), in both precisions."""
    out = []
    for friction, rotation, damping, tdamp, gravity, planes, dtype in itertools.product(
            (True, False), (True, False), (True, False), (True, False), (True, False), (True, False),
            ("float64", "float32")):
        if friction and not rotation:
            continue                    # friction always brings rotation
        if tdamp and not (friction and damping):
            continue                    # C_t = ratio · C_n needs both
        out.append(Combination(friction, rotation, damping, tdamp, gravity, planes, dtype))
    return out


def tiny_system(c: Combination):
    """Two grains about to touch in a box periodic in x and y (one plane below when ``c.planes``)."""
    r = 0.01
    e_star, g_star = effective_young(1e8, 0.3, 1e8, 0.3), effective_shear(1e8, 0.3, 1e8, 0.3)
    pos = [[0.05, 0.05, 0.05], [0.05 + 2.05 * r, 0.05, 0.05]]
    vel = [[0.5, 0.1, -0.1], [0.0, 0.0, 0.0]]
    return make_system(pos, [r, r], vel, np.zeros((2, 3)), [0, 0], [0, 0], [2500.0], [[e_star]], [[g_star]],
                       [[0.4]] if c.damping else None, [[0.3 if c.friction else 0.0]],
                       gravity=(0.0, 0.0, -9.81) if c.gravity else None,
                       ct_ratio=1.0 if c.tangential_damping else None, lower=(0, 0, 0), upper=(0.1, 0.1, 0.1),
                       periodic=(True, True, False), plane_point=[[0.0, 0.0, 0.039]] if c.planes else None,
                       plane_normal=[[0.0, 0.0, 1.0]] if c.planes else None,
                       plane_material=[0] if c.planes else None, dt=1e-6, rotation=c.rotation,
                       dtype=np.dtype(c.dtype))


def warm(combinations) -> list[tuple[str, float]]:
    """Run each combination's tiny scene (20 steps, a list rebuild on the way); returns (label, seconds)."""
    out = []
    for c in combinations:
        t = time.perf_counter()
        system = tiny_system(c)
        system.skin = 0.0       # every step rebuilds: the rebuild path compiles too
        simulate(system, 20, sample_every=10, progress=False, threads=c.threads)
        out.append((c.label, time.perf_counter() - t))
        log.info("warm: %s in %.1f s", c.label, out[-1][1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="every combination of terms and precisions (slow)")
    ap.add_argument("--list", action="store_true", help="list the combinations and exit")
    args = ap.parse_args(argv)
    combos = every_combination() if args.all else list(MAIN)
    if args.list:
        print("\n".join(c.label for c in combos))
        return 0
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    start = time.perf_counter()
    for label, seconds in warm(combos):
        print(f"warm  {seconds:6.1f} s  {label}", flush=True)
    print(f"reference-engine kernels cached: {len(combos)} combinations in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
