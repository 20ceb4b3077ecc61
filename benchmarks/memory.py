"""Where the reference engine's peak memory goes: resident set around each step of ``Engine.run`` on the
throughput benchmark's bed (``benchmarks.throughput.bench_scene``: the settled bed tiled to ~``--grains``).

Run:  python -m benchmarks.memory [--grains 50000] [--steps 1000] [--friction-angle 15] [--out benchmarks/results]

One process does what ``benchmarks.throughput`` measures for ``reference_1thread`` — a scene made with
``with_changes`` and run by ``Engine.run`` (a Scene's checks, its files, the kernel's set-up and steps, the
Result) — and reads the resident set (``VmRSS``) and its peak (``VmHWM``, restarted at every mark through
``/proc/self/clear_refs``) at the boundaries of each step, so every step's peak above the process before
the run shows, per particle.  Memory that NumPy allocates is also traced (``tracemalloc``), so the rest
(Numba's own allocations, allocator slack) is told apart.  A list rebuild is marked at its first occurrence
only (``--steps`` long enough to have one: the old and the new list coexist there).  pandas is imported
before the marks: it is a constant of the process (≈ 60 MB), not of the run.  Writes ``memory-<date>.json``
and ``.md``.
"""
from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from .results_files import write_results

from .throughput import bench_scene, reset_peak_rss, vm_hwm


def vm_rss() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


class Marks:
    """Resident set and peaks between marks: :meth:`mark` records (label, RSS now, peak RSS since the last
    mark, peak traced NumPy/Python memory since the last mark) and restarts both peaks."""

    def __init__(self):
        self.rows: list[dict] = []
        self.base = reset_peak_rss()
        tracemalloc.start()
        self.traced_base = tracemalloc.get_traced_memory()[0]

    def mark(self, label: str) -> None:
        traced_now, traced_peak = tracemalloc.get_traced_memory()
        self.rows.append({"step": label, "rss": vm_rss(), "peak_rss": vm_hwm(), "traced": traced_now,
                          "peak_traced": traced_peak})
        tracemalloc.reset_peak()
        try:
            with open("/proc/self/clear_refs", "w") as fh:
                fh.write("5")
        except OSError:
            pass

    def around(self, owner, name: str, labels: dict[int, str] | str):
        """Wrap ``owner.name`` so that its calls are marked before and after (the peak of a call shows at
        its "after" mark): every call under one label, or only the calls ``labels`` numbers (1 = first)."""
        original = getattr(owner, name)
        calls = [0]

        @functools.wraps(original)
        def wrapped(*args, **kwargs):
            calls[0] += 1
            label = labels if isinstance(labels, str) else labels.get(calls[0])
            if label is None:
                return original(*args, **kwargs)
            self.mark(f"before {label}")
            try:
                return original(*args, **kwargs)
            finally:
                self.mark(f"after {label}")
        setattr(owner, name, wrapped)
        return original


def profile(grains: int, steps: int, friction_angle: float) -> dict:
    """Marks around each step of one reference ``Engine.run`` of the benchmark bed (see the docstring)."""
    import pandas  # noqa: F401  (a constant of the process: see the module docstring)

    import adapters.base as base
    import adapters.reference as reference
    import reference_engine.simulation as simulation
    from adapters import get_engine
    from adapters.result import Result
    from adapters.scene import Scene

    scene, contacts = bench_scene(grains, friction_angle)
    engine = get_engine("reference", progress=False)
    n = scene.particles.count
    with tempfile.TemporaryDirectory(prefix="memory-") as tmp:
        engine.run(scene.with_changes(duration=5 * scene.dt), Path(tmp) / "warm")   # kernels loaded, JIT done
        marks = Marks()
        rebuild = {2: "first rebuild: build_pairs"}
        originals = [(owner, name, marks.around(owner, name, labels)) for owner, name, labels in (
            (Scene, "__post_init__", "Scene checks"),
            (Scene, "save", "Scene.save"),
            (base.Engine, "check_memory", "check_memory"),
            (reference, "system_from_scene", "system_from_scene"),
            (simulation, "build_pairs", {1: "build_pairs", **rebuild}),
            (simulation, "kernel_arguments", "kernel_arguments"),
            (simulation, "energy_scale", "energy_scale"),
            (simulation, "transfer_history", {1: "first rebuild: transfer_history"}),
            (simulation, "_pairs", {2: "first rebuild: _pairs"}),
            (simulation, "simulate", "simulate"),
            (reference.ReferenceEngine, "read_results", "read_results"),
        )]
        try:
            marks.mark("start")
            run_scene = scene.with_changes(duration=steps * scene.dt)
            marks.mark("scene made")
            result = engine.run(run_scene, Path(tmp) / "run")
            marks.mark("run returned")
            result.timeseries                       # the DataFrame a caller reads (built on demand)
            marks.mark("timeseries read")
            del result
            marks.mark("result dropped")
        finally:
            for owner, name, original in originals:
                setattr(owner, name, original)
            tracemalloc.stop()
    rows = [{**r, "rss_over_base_per_particle": (r["rss"] - marks.base) / n,
             "peak_over_base_per_particle": (r["peak_rss"] - marks.base) / n,
             "peak_traced_per_particle": (r["peak_traced"] - marks.traced_base) / n} for r in marks.rows]
    peak = max(r["peak_rss"] for r in marks.rows)
    return {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "particles": n, "contacts": contacts, "steps": steps,
            "friction_angle": friction_angle, "base_rss_bytes": marks.base, "peak_rss_bytes": peak,
            "engine_rss_bytes": peak - marks.base, "engine_rss_per_particle": (peak - marks.base) / n,
            "marks": rows, "result_type": Result.__name__}


def markdown(report: dict) -> str:
    lines = [f"# Reference-engine memory, {report['date']} ({report['particles']} particles, "
             f"{report['steps']} steps, θ = {report['friction_angle']:g}°)", "",
             f"Peak rise over the process before the run: {report['engine_rss_bytes'] / 1e6:.0f} MB = "
             f"{report['engine_rss_per_particle']:.0f} bytes per particle (the figure benchmarks/throughput.py "
             "reports as RSS bytes/particle).", "",
             "| mark | RSS MB | RSS over base B/particle | peak since last mark over base B/particle | "
             "traced peak since last mark B/particle |", "|---|---|---|---|---|"]
    for r in report["marks"]:
        lines.append(f"| {r['step']} | {r['rss'] / 1e6:.0f} | {r['rss_over_base_per_particle']:.0f} | "
                     f"{r['peak_over_base_per_particle']:.0f} | {r['peak_traced_per_particle']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=50000, help="approximate bed size (the 5.7k bed tiled k × k)")
    ap.add_argument("--steps", type=int, default=1000, help="steps of the measured run")
    ap.add_argument("--friction-angle", type=float, default=15.0, help="θ in degrees")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    if args.grains < 100 or args.steps < 1:
        ap.error(f"--grains {args.grains}, --steps {args.steps}: need >= 100 grains and >= 1 step")
    report = profile(args.grains, args.steps, args.friction_angle)
    write_results(args.out, "memory-{date}-" + str(report["particles"]), report, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
