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
