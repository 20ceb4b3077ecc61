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


def timed_run(engine, scene, steps: int, workdir: Path) -> float:
    s = scene.with_changes(duration=steps * scene.dt)
    t = time.perf_counter()
    engine.run(s, workdir)
    return time.perf_counter() - t


def throughput(engine, scene, steps: int, workdir: Path, repeats: int = 2) -> float:
    """Particle-steps/s from the difference of a long and a short run (best of ``repeats``)."""
    n = scene.particles.count
    best = 0.0
    for r in range(repeats):
        short = timed_run(engine, scene, steps // 5, workdir / f"short{r}")
        long = timed_run(engine, scene, steps, workdir / f"long{r}")
        best = max(best, n * (steps - steps // 5) / max(long - short, 1e-9))
    return best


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
        ref = get_engine("reference", progress=False)
        timed_run(ref, scene, 50, tmp / "warmup")            # JIT outside the measurement
        report["reference_pst"] = throughput(ref, scene, args.steps, tmp / "ref")
        ref2 = get_engine("reference", progress=False, threads=2)
        timed_run(ref2, scene, 50, tmp / "warmup2")
        report["reference_2threads_pst"] = throughput(ref2, scene, args.steps, tmp / "ref2threads")
        if not args.skip_liggghts:
            lig = get_engine("liggghts")
            if lig.info().available:
                report["liggghts_1rank_pst"] = throughput(lig, scene, args.steps, tmp / "lig1")
                report["liggghts_2rank_pst"] = throughput(get_engine("liggghts", mpi_ranks=2), scene, args.steps,
                                                          tmp / "lig2")
                report["reference_pst_again"] = throughput(ref, scene, args.steps, tmp / "ref2")
                ref_pst = 0.5 * (report["reference_pst"] + report["reference_pst_again"])
                report["ratio_reference_to_liggghts_1rank"] = ref_pst / report["liggghts_1rank_pst"]
                report["ratio_reference_to_liggghts_2rank"] = ref_pst / report["liggghts_2rank_pst"]
                report["ratio_reference_2threads_to_liggghts_2rank"] = (report["reference_2threads_pst"]
                                                                        / report["liggghts_2rank_pst"])
    report.update(startup_times())
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"throughput-{time.strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(report, indent=2))
    for k, v in report.items():
        print(f"{k:38s} {v:.4g}" if isinstance(v, float) else f"{k:38s} {v}")
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
