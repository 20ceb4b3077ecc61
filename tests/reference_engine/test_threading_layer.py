"""Which Numba threading layer a threaded run asks for (reference_engine.simulation.prefer_openmp).

The layer never changes a result (tests/adapters/test_reference_threads.py compares bits across thread
counts); what it changes is speed: OpenMP on idle cores, TBB where other processes keep cores busy.  The
decision is tested with the machine's state and Numba's pool state substituted, so it does not depend on
what else runs while the suite does."""
from __future__ import annotations

import os

import numba
import pytest
from numba.np.ufunc import parallel

from reference_engine import simulation as sim


@pytest.fixture
def fresh(monkeypatch):
    """A process whose pool has not started, with no layer chosen by the user."""
    for name in ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(parallel, "_is_initialized", False)
    monkeypatch.setattr(numba.config, "THREADING_LAYER", "default")
    monkeypatch.setattr(numba.config, "THREADING_LAYER_PRIORITY", ["tbb", "omp", "workqueue"])
    return monkeypatch


def test_idle_cores_ask_for_openmp_with_a_short_spin(fresh):
    fresh.setattr(sim, "idle_cores", lambda: 1.97)
    sim.prefer_openmp(2)
    assert numba.config.THREADING_LAYER_PRIORITY[0] == "omp" and os.environ["GOMP_SPINCOUNT"] == "10000"


def test_busy_cores_keep_tbb_first(fresh):
    fresh.setattr(sim, "idle_cores", lambda: 1.0)           # another process holds one of two cores
    sim.prefer_openmp(2)
    assert numba.config.THREADING_LAYER_PRIORITY[0] == "tbb" and "GOMP_SPINCOUNT" not in os.environ


def test_the_users_choice_and_a_running_pool_are_left_alone(fresh):
    fresh.setattr(sim, "idle_cores", lambda: 2.0)
    fresh.setenv("OMP_WAIT_POLICY", "passive")
    sim.prefer_openmp(2)
    assert numba.config.THREADING_LAYER_PRIORITY[0] == "omp" and "GOMP_SPINCOUNT" not in os.environ
    fresh.setattr(numba.config, "THREADING_LAYER_PRIORITY", ["workqueue"])
    fresh.setenv("NUMBA_THREADING_LAYER_PRIORITY", "workqueue")
    sim.prefer_openmp(2)
    assert numba.config.THREADING_LAYER_PRIORITY == ["workqueue"]
    fresh.delenv("NUMBA_THREADING_LAYER_PRIORITY")
    fresh.setattr(parallel, "_is_initialized", True)          # the layer is fixed once the pool runs
    sim.prefer_openmp(2)
    assert numba.config.THREADING_LAYER_PRIORITY == ["workqueue"]


def test_idle_cores_counts_other_processes_only(monkeypatch):
    """This process's own CPU time is not other processes' load: the caller spinning through the interval
    reads about the same idle cores as the caller sleeping through it (not one fewer)."""
    import time

    asleep = sim.idle_cores(0.2)

    def spin(seconds):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass

    monkeypatch.setattr(time, "sleep", spin)
    spinning = sim.idle_cores(0.2)
    assert spinning > asleep - 0.5, (asleep, spinning)
    assert spinning <= len(os.sched_getaffinity(0)) + 1e-9
