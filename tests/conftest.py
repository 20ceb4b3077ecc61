"""Shared test settings.

- Hypothesis profiles: ``HYPOTHESIS_PROFILE=ci`` (derandomized: a green CI run is reproducible) or ``dev``
  (the default, random: failures it finds become explicit examples).
- One hook skips tests marked with an engine (``@pytest.mark.yade``, ``liggghts``, ``lammps``) when that
  engine is unavailable, with the engine's own reason (``get_engine(name, **marker.kwargs).info().reason``,
  which names the install command).  Marker keyword arguments are factory options, e.g.
  ``@pytest.mark.liggghts(mpi_ranks=2)`` also needs ``mpirun``, ``@pytest.mark.yade(precision="mpfr150")``
  needs that build.  An adapter that fails to import is an error, never a skip.
"""
from __future__ import annotations

import functools
import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

ENGINE_MARKERS = ("yade", "liggghts", "lammps")


@functools.lru_cache(maxsize=None)
def engine_unavailable(name: str, options: tuple = ()) -> str:
    """Why engine ``name`` (with factory ``options``) cannot run here, or "" when it can."""
    from adapters import ENGINE_NAMES, get_engine

    if name not in ENGINE_NAMES:
        return f"the {name} engine is not registered in adapters.factory.REGISTRY"
    info = get_engine(name, **dict(options)).info()
    return "" if info.available else f"{name}: {info.reason}"


def pytest_runtest_setup(item):
    for name in ENGINE_MARKERS:
        for marker in item.iter_markers(name):
            reason = engine_unavailable(name, tuple(sorted(marker.kwargs.items())))
            if reason:
                pytest.skip(reason)


def _jittered_bed(seed: int, friction: bool = True, skin: float | None = None):
    """A reference-engine System of 6 × 6 × 4 grains (spacing 1 mm) on a jittered lattice: neighbours overlap by up
    to ~20 % of r and many listed pairs are just apart; periodic in x and y, moving and spinning; the pair list
    spans several chunks of the batched pair loop, with runs of i across chunk ends.  ``skin``: the Verlet
    list's margin [m] (None: the engine's default)."""
    import numpy as np

    from reference_engine import simulation as sim
    from reference_engine.contact import effective_shear, effective_young

    rng = np.random.default_rng(seed)
    a = 1e-3
    idx = np.stack(np.meshgrid(np.arange(6), np.arange(6), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.05 * a, 0.05 * a, idx.shape)
    radius = rng.uniform(0.46 * a, 0.56 * a, len(pos))
    n = len(pos)
    e, g = effective_young(1e8, 0.3, 1e8, 0.3), effective_shear(1e8, 0.3, 1e8, 0.3)
    return sim.make_system(pos, radius, rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-500, 500, (n, 3)),
                           np.zeros(n, np.int64), np.zeros(n, np.int64), [2500.0], [[e]], [[g]], [[0.4]],
                           [[0.5 if friction else 0.0]], ct_ratio=0.5, upper=(6 * a, 6 * a, 4 * a),
                           periodic=(True, True, False), skin=skin)


@pytest.fixture
def jittered_bed():
    """:func:`_jittered_bed`, the small moving bed the pair-loop tests share (a factory: seed, friction, skin)."""
    return _jittered_bed
