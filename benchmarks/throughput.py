"""Particle-steps per second of the reference engine and LIGGGHTS on the same settled bed (issue 'Foundation' §6).

Run:  python -m benchmarks.throughput [--grains 5000] [--steps 2000] [--out benchmarks/results]

Measures the reference engine on one thread and on two (threaded pair loop), LIGGGHTS on 1 and 2 MPI ranks.

Both engines run the identical scene (bed of ~5 000 grains r = 25 mm ± 10 %, E = 1e9 Pa, ν = 0.3, e = 0.5,
θ = 15°, Δt = 1e-5 s, intruder R = 0.1 m at 1 m/s) with the contact options LIGGGHTS realizes exactly. Each
throughput is a difference of two run lengths (N and N/5 steps), so start-up, input writing and JIT do not
count; the two engines alternate within one process run, and the report gives their ratio, because the machine
is shared and noisy and only ratios measured together are meaningful.  Cold-JIT and warm-cache start-up of the
reference engine are measured in fresh subprocesses with an empty and a populated NUMBA_CACHE_DIR.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from adapters import get_engine

from .beds import liggghts_compatible, settled_bed, with_intruder

STARTUP_SNIPPET = (
    "import time; t=time.perf_counter();"
    "from validation.collisions import CollisionSpec, run_collision;"
    "from adapters.reference import ReferenceEngine; import tempfile;"
    "d=tempfile.mkdtemp(); run_collision(CollisionSpec(restitution=0.5, friction_angle=15, angle=30,"
    " steps_per_contact=50), ReferenceEngine(), d);"
    "print(time.perf_counter()-t)"
)


def _cpu_seconds() -> float:
    """CPU time of this process (all its threads) plus its finished children (engine subprocesses)."""
    import resource

    child = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + child.ru_utime + child.ru_stime


def timed_run(engine, scene, steps: int, workdir: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one run of ``steps`` steps."""
    s = scene.with_changes(duration=steps * scene.dt)
    t, c = time.perf_counter(), _cpu_seconds()
    engine.run(s, workdir)
    return time.perf_counter() - t, _cpu_seconds() - c


def throughput(engine, scene, steps: int, workdir: Path, repeats: int = 2) -> tuple[float, float]:
    """Particle-steps per wall second and per CPU second, from the difference of a long and a short run
    (best of ``repeats``).  Per CPU second is the fair per-core figure on a shared, oversubscribed machine."""
    n = scene.particles.count
    best_wall = best_cpu = 0.0
    for r in range(repeats):
        short = timed_run(engine, scene, steps // 5, workdir / f"short{r}")
        long = timed_run(engine, scene, steps, workdir / f"long{r}")
        work = n * (steps - steps // 5)
        best_wall = max(best_wall, work / max(long[0] - short[0], 1e-9))
        best_cpu = max(best_cpu, work / max(long[1] - short[1], 1e-9))
    return best_wall, best_cpu


def startup_times() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = {}
        for label in ("cold_jit_s", "warm_cache_s"):
            t = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", STARTUP_SNIPPET], env=env, capture_output=True, text=True,
                                 check=True)
            out[label] = time.perf_counter() - t
            out[label.replace("_s", "_inner_s")] = float(res.stdout.strip().splitlines()[-1])
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    ap.add_argument("--skip-liggghts", action="store_true")
    args = ap.parse_args(argv)
    scene = liggghts_compatible(with_intruder(settled_bed(args.grains)))
    report = {"particles": scene.particles.count, "steps": args.steps, "dt": scene.dt,
              "date": time.strftime("%Y-%m-%dT%H:%M:%S"), "host_cores": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = [("reference_1thread", get_engine("reference", progress=False)),
                ("reference_2threads", get_engine("reference", progress=False, threads=2))]
        lig = get_engine("liggghts")
        if not args.skip_liggghts and lig.info().available:
            runs += [("liggghts_1rank", lig), ("liggghts_2ranks", get_engine("liggghts", mpi_ranks=2))]
        for name, engine in runs:
            timed_run(engine, scene, 50, tmp / f"warmup-{name}")       # JIT and caches outside the measurement
        # two alternating rounds, so a load spike on the shared machine hits both engines alike
        for rnd in range(2):
            for name, engine in runs:
                wall, cpu = throughput(engine, scene, args.steps, tmp / f"{name}-{rnd}", repeats=1)
                report[f"{name}_pst_wall"] = max(report.get(f"{name}_pst_wall", 0.0), wall)
                report[f"{name}_pst_cpu"] = max(report.get(f"{name}_pst_cpu", 0.0), cpu)
        if "liggghts_1rank_pst_cpu" in report:
            report["ratio_reference_to_liggghts_per_cpu_second"] = (report["reference_1thread_pst_cpu"]
                                                                    / report["liggghts_1rank_pst_cpu"])
            report["ratio_reference_to_liggghts_1thread_vs_1rank_wall"] = (report["reference_1thread_pst_wall"]
                                                                           / report["liggghts_1rank_pst_wall"])
            report["ratio_reference_to_liggghts_2threads_vs_2ranks_wall"] = (
                report["reference_2threads_pst_wall"] / report["liggghts_2ranks_pst_wall"])
    report["load_average"] = os.getloadavg()[0]
    report.update(startup_times())
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"throughput-{time.strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(report, indent=2))
    for k, v in report.items():
        print(f"{k:52s} {v:.4g}" if isinstance(v, float) else f"{k:52s} {v}")
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
