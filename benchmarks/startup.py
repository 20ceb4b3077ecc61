"""Start-up time of ``dragbench`` as whole processes: warm ``collide``, ``--help``, and the first ``collide``
on a fresh Numba cache, with or without ``python -m reference_engine.warmup`` first (what
``scripts/setup.sh`` runs).

Run:  python -m benchmarks.startup [--repeat 5] [--cold] [--after-setup [--drag]] [--imports]
                                    [--baseline OTHER_CHECKOUT] [--out benchmarks/results]

Every figure is a fresh interpreter started the way the ``dragbench`` entry point starts one
(``python -m validation.cli …``), timed from outside (wall and the child's own CPU seconds, ``os.wait4``).
The machine is shared, so each warm figure is the best of ``--repeat`` runs, with the median and the load
average beside it; on a busy machine the CPU seconds are the steadier figure (a process alone on an idle
core takes about its CPU time).  ``--imports`` adds the most expensive imports of one warm collide
(``python -X importtime``, top-level modules by cumulative time).  ``--after-setup`` also lists the Numba
cache index files that the first collide (and, with ``--drag``, the first default ``dragbench drag``) wrote
after the warm-up: any file there is a kernel the warm-up left uncompiled.  Writes ``startup-<date>.json``
and ``.md`` into ``--out``.  ``--baseline`` times another checkout's warm collide too (its sources first on
the path, its own Numba cache), alternating run by run with this one's, so the two compare.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .results_files import write_results

#: the default collision of ``dragbench collide`` (the figure the start-up target is about)
COLLIDE = ["-m", "validation.cli", "collide", "--engine", "reference"]
HELP = ["-m", "validation.cli", "--help"]
WARMUP = ["-m", "reference_engine.warmup"]
#: the main job: ``dragbench drag`` with its default preset, reference engine
DRAG = ["-m", "validation.cli", "drag", "--engines", "reference"]


def cache_index(directory: Path) -> dict[str, tuple[int, int]]:
    """Numba's cache index files under ``directory`` (``*.nbi``: one per cached function, rewritten when a
    new specialisation is compiled) → (size, mtime ns)."""
    return {str(p.relative_to(directory)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in directory.rglob("*.nbi")}


def compiled_between(before: dict, after: dict) -> list[str]:
    """The cache index files written between two :func:`cache_index` listings (new or changed)."""
    return sorted(k for k, v in after.items() if before.get(k) != v)


def run_measured(args: list[str], env: dict | None = None, cwd: Path | None = None) -> dict:
    """Run ``python args`` once; wall seconds, the child's own CPU seconds (user + system) and peak RSS."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *args], env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _pid, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"python {' '.join(args)} exited with {proc.returncode}: "
                           f"{err.decode(errors='replace').strip()[-400:]}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_bytes": usage.ru_maxrss * 1024}


def summary(runs: list[dict], load: float) -> dict:
    """Best and median wall and CPU seconds of some :func:`run_measured` runs, their largest peak RSS."""
    walls, cpus = [r["wall_s"] for r in runs], [r["cpu_s"] for r in runs]
    return {"wall_best_s": min(walls), "wall_median_s": statistics.median(walls), "cpu_best_s": min(cpus),
            "cpu_median_s": statistics.median(cpus), "peak_rss_bytes": max(r["peak_rss_bytes"] for r in runs),
            "runs": len(runs), "load_average": load}


def repeated(args: list[str], repeat: int, env: dict | None = None) -> dict:
    """:func:`summary` of ``repeat`` runs, with the load average before them."""
    load = os.getloadavg()[0]
    return summary([run_measured(args, env) for _ in range(repeat)], load)


def alternating(args: list[str], repeat: int, trees: dict[str, Path]) -> dict[str, dict]:
    """:func:`summary` per checkout of ``repeat`` rounds, each running ``args`` once in every checkout in
    turn (cwd and PYTHONPATH the checkout), so that a changing load hits all of them alike."""
    load = os.getloadavg()[0]
    runs: dict[str, list] = {name: [] for name in trees}
    for _ in range(repeat):
        for name, root in trees.items():
            env = {**os.environ, "PYTHONPATH": str(root)}
            runs[name].append(run_measured(args, env, cwd=root))
    return {name: summary(r, load) for name, r in runs.items()}


def import_costs(args: list[str], top: int = 12) -> list[tuple[str, float]]:
    """The ``top`` most expensive top-level imports of one run of ``python args`` [(module, seconds)],
    from ``-X importtime`` (cumulative microseconds of the imports nobody else imported first)."""
    res = subprocess.run([sys.executable, "-X", "importtime", *args], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, check=True)
    rows = []
    for line in res.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line.split("|")
        if name.startswith("  "):            # imported by another module: counted in that one
            continue
        rows.append((name.strip(), int(cumulative) / 1e6))
    return sorted(rows, key=lambda r: -r[1])[:top]


def measure(repeat: int = 5, cold: bool = False, after_setup: bool = False, imports: bool = False,
            drag: bool = False, baseline: Path | None = None) -> dict:
    """The start-up figures (see the module docstring); ``cold`` and ``after_setup`` each compile kernels
    into a fresh, temporary Numba cache (tens of seconds; minutes for the warm-up's combinations)."""
    with tempfile.TemporaryDirectory(prefix="startup-") as tmp:
        out_dir = ["--out", str(Path(tmp) / "collide")]
        report = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "python": sys.version.split()[0],
                  "host_cores": os.cpu_count()}
        run_measured(COLLIDE + out_dir)                      # fill the page cache and this tree's Numba cache
        if baseline is None:
            report["warm_collide"] = repeated(COLLIDE + out_dir, repeat)
        else:
            here = Path(__file__).resolve().parents[1]
            run_measured(COLLIDE + out_dir, {**os.environ, "PYTHONPATH": str(baseline)}, cwd=baseline)
            both = alternating(COLLIDE + out_dir, repeat, {"here": here, "baseline": baseline})
            report["warm_collide"], report["baseline_warm_collide"] = both["here"], both["baseline"]
            report["baseline"] = str(baseline)
        report["help"] = repeated(HELP, repeat)
        if cold:
            env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cold")}
            report["cold_collide"] = {**run_measured(COLLIDE + out_dir, env), "load_average": os.getloadavg()[0]}
        if after_setup:
            cache = Path(tmp) / "numba-setup"
            env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
            report["warmup"] = {**run_measured(WARMUP, env), "load_average": os.getloadavg()[0]}
            before = cache_index(cache)
            report["first_collide_after_setup"] = {**run_measured(COLLIDE + out_dir, env),
                                                   "load_average": os.getloadavg()[0]}
            after = cache_index(cache)
            report["compiled_by_first_collide"] = compiled_between(before, after)
            if drag:
                report["first_drag_after_setup"] = {**run_measured(DRAG + ["--out", str(Path(tmp) / "drag")], env),
                                                     "load_average": os.getloadavg()[0]}
                report["compiled_by_first_drag"] = compiled_between(after, cache_index(cache))
        if imports:
            report["collide_imports"] = import_costs(COLLIDE + out_dir)
    return report


def markdown(report: dict) -> str:
    lines = [f"# Start-up, {report['date']} (python {report['python']}, host {report['host_cores']} cores)", "",
             *([f"baseline_warm_collide: the same command in {report['baseline']}, run by run in turn with this "
                "checkout's", ""] if "baseline" in report else []),
             "| process | wall best s | wall median s | CPU best s | CPU median s | peak RSS MB | load |",
             "|---|---|---|---|---|---|---|"]
    for key in ("warm_collide", "baseline_warm_collide", "help"):
        if key not in report:
            continue
        r = report[key]
        lines.append(f"| {key} ({r['runs']} runs) | {r['wall_best_s']:.2f} | {r['wall_median_s']:.2f} | "
                     f"{r['cpu_best_s']:.2f} | {r['cpu_median_s']:.2f} | {r['peak_rss_bytes'] / 1e6:.0f} | "
                     f"{r['load_average']:.2f} |")
    for key in ("cold_collide", "warmup", "first_collide_after_setup", "first_drag_after_setup"):
        if key in report:
            r = report[key]
            lines.append(f"| {key} (1 run) | {r['wall_s']:.2f} | | {r['cpu_s']:.2f} | | "
                         f"{r['peak_rss_bytes'] / 1e6:.0f} | {r['load_average']:.2f} |")
    for key in ("compiled_by_first_collide", "compiled_by_first_drag"):
        if key in report:
            lines += ["", f"{key.replace('_', ' ')} (Numba cache index files written after the warm-up): "
                          + (", ".join(report[key]) or "none")]
    if "collide_imports" in report:
        lines += ["", "| top-level import of a warm collide | seconds |", "|---|---|"]
        lines += [f"| {name} | {sec:.3f} |" for name, sec in report["collide_imports"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each warm process; the best counts")
    ap.add_argument("--cold", action="store_true", help="also the first collide on an empty Numba cache")
    ap.add_argument("--after-setup", action="store_true",
                    help="also the warm-up of scripts/setup.sh on an empty cache, then the first collide")
    ap.add_argument("--drag", action="store_true",
                    help="with --after-setup: also the first default 'dragbench drag' (reference) after the warm-up")
    ap.add_argument("--imports", action="store_true", help="also the most expensive imports of a warm collide")
    ap.add_argument("--baseline", type=Path, help="another checkout whose warm collide is timed alternately")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: must be >= 1")
    if args.drag and not args.after_setup:
        ap.error("--drag: only with --after-setup")
    if args.baseline is not None and not (args.baseline / "validation" / "cli.py").is_file():
        ap.error(f"--baseline {args.baseline}: not a dragbench checkout (no validation/cli.py)")
    report = measure(args.repeat, args.cold, args.after_setup, args.imports, args.drag,
                     args.baseline.resolve() if args.baseline is not None else None)
    write_results(args.out, "startup", report, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
