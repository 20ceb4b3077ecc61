"""Throughput of each engine on the drag scene (pytest-benchmark, pedantic: one warm-up, timed rounds).

Run explicitly (not part of the test suite)::

    python -m pytest benchmarks/test_drag_throughput.py --benchmark-only --benchmark-json dragbench-out/drag-bench.json
    DRAG_BENCH_PRESET=paper-mini python -m pytest benchmarks/test_drag_throughput.py --benchmark-only

The scene is the settled bed of ``DRAG_BENCH_PRESET`` (default ci-tiny; beds cached in
``dragbench-out/cache``) with the intruder moving at 1 m/s for ``DRAG_BENCH_STEPS`` steps (default 2000).
``extra_info`` records particle-steps/s, the mean drag, and the CPU used by *other* processes during the
timed round (``foreign_cores``, from /proc/stat minus this process and its children), since the machine is
shared: a figure with foreign_cores well above 0 is contaminated.
"""
from __future__ import annotations

import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

import pytest

from validation.drag.bed import drag_scene, prepare_bed
from validation.drag.presets import preset
from adapters.factory import batch_engine

PRESET = os.environ.get("DRAG_BENCH_PRESET", "ci-tiny")
STEPS = int(os.environ.get("DRAG_BENCH_STEPS", "2000"))
CACHE = Path(os.environ.get("DRAG_BENCH_CACHE", "dragbench-out/cache"))


def _busy_seconds() -> float:
    """CPU-busy seconds of the whole machine since boot (user + nice + system + irq + softirq + steal)."""
    fields = open("/proc/stat").readline().split()[1:]
    user, nice, system, idle, iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


@pytest.fixture(scope="module")
def scene_and_bed():
    setup = preset(PRESET, speed=1.0)
    bed = prepare_bed(setup, CACHE)
    duration = STEPS * setup.dt
    scene = drag_scene(bed, setup).with_changes(duration=duration)
    return scene, bed


@pytest.mark.parametrize("engine_name", ["reference", "liggghts", "yade"])
def test_drag_throughput(benchmark, engine_name, scene_and_bed):
    if engine_name != "reference" and shutil.which(engine_name) is None:
        pytest.skip(f"{engine_name} binary not found: install with apt-get install -y {engine_name}")
    scene, bed = scene_and_bed
    engine = batch_engine(engine_name)
    info = {}

    def run():
        with tempfile.TemporaryDirectory(prefix=f"drag-bench-{engine_name}-") as tmp:
            busy0, own0, t0 = _busy_seconds(), _own_seconds(), time.perf_counter()
            result = engine.run(scene, Path(tmp))
            wall = time.perf_counter() - t0
            info["foreign_cores"] = max(0.0, (_busy_seconds() - busy0 - (_own_seconds() - own0)) / wall)
            info["engine_wall_time"] = float(result.metadata["wall_time"])
            info["mean_drag"] = float(-result.timeseries[f"fx_{bed.intruder}"].mean())
        return result

    benchmark.pedantic(run, rounds=2, warmup_rounds=1 if engine_name == "reference" else 0, iterations=1)
    n = scene.particles.count
    info.update(preset=PRESET, particles=n, steps=scene.n_steps,
                particle_steps_per_s=n * scene.n_steps / info["engine_wall_time"])
    benchmark.extra_info.update(info)
