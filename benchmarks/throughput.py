"""Particle-steps per second of the reference engine, LIGGGHTS (and YADE) on the same settled beds.

Run:  python -m benchmarks.throughput [--grains 5000,20000,50000] [--friction-angle 0] [--steps 1000]
                                       [--rounds 2] [--yade] [--startup] [--out benchmarks/results]

Every engine runs the identical scene: a settled bed (grains r = 25 mm ± 10 %, E = 1e9 Pa, ν = 0.3, e = 0.5,
θ = 15° or ``--friction-angle``, Δt = 1e-5 s) periodic in x and y, with a kinematic intruder R = 0.1 m at
1 m/s, and the contact options LIGGGHTS realizes exactly (``benchmarks.beds.liggghts_compatible``).  Beds
of ~20k and ~50k grains are the settled ~5.7k bed tiled k × k (periodic, so seamless), as the paper-size bed.

Each measurement runs in a fresh subprocess, so its peak RSS is its own; its throughput is the difference of
a run of ``--steps`` and one of ``--steps``/5 (start-up, input writing and JIT do not count; a bed k times
smaller than the largest runs k times the steps, so that every measurement lasts alike).  The
configurations alternate within each round and the best of ``--rounds`` counts, because the machine is
shared: every measurement records the load average and the CPU that *other* processes used meanwhile
(``foreign_cores``, from /proc/stat), and ratios are only meaningful between figures taken together.  Besides
the ratio of two bests, the summary gives each ratio within a round, as median, smallest and largest over the
rounds (``*_round_median`` …): this VM's speed drifts over minutes, so two figures of one round compare best.
``--side-by-side`` adds, per engine, two 1-way workers of the same bed started together (they wait for each
other after their warm-up, then time alike): each one's rate against the same configuration alone is what
this machine gives two independent single-core jobs (shared caches, memory bandwidth, the host's sharing of
its cores), the ceiling for a 2-way run of that engine's code; the summary sets each engine's 2-way
efficiency against it.
Writes ``throughput-<date>.json`` and ``.md`` (the table) into ``--out``.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .results_files import write_results

PAPER_PARTICLE_STEPS = 5e4 * 1e6          # one paper run: ~50k grains, 10 s at Δt = 1e-5 s

# (label, engine name, options)
CONFIGS = {
    "reference_1thread": ("reference", {"threads": 1}),
    "reference_2threads": ("reference", {"threads": 2}),
    "liggghts_1rank": ("liggghts", {}),
    "liggghts_2ranks": ("liggghts", {"mpi_ranks": 2}),
    "yade_1thread": ("yade", {"closest": True}),      # YADE has no total-displacement spring: nearest option
}
#: 1-way configurations run twice at once by ``--side-by-side`` (label of the pair: ``<label>_side_by_side``)
SIDE_BY_SIDE = ("reference_1thread", "liggghts_1rank")
SIDE_SUFFIX = "_side_by_side"

log = logging.getLogger(__name__)


def busy_seconds() -> float:
    """CPU-busy seconds of the whole machine since boot (reference_engine.simulation.busy_cpu_seconds)."""
    from reference_engine.simulation import busy_cpu_seconds

    return busy_cpu_seconds()


def own_seconds() -> float:
    """CPU seconds of this process (all threads) and its finished children (engine subprocesses)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def reset_peak_rss() -> int:
    """Return freed heap to the system (glibc ``malloc_trim``) and restart this process's peak-RSS mark
    (``/proc/self/clear_refs`` 5), so a later :func:`vm_hwm` measures what was allocated since; returns the
    resident set now [bytes].  Without the trim, the engine would reuse pages the benchmark's own Scene
    preparation freed, and its growth would not show."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def vm_hwm(pid: int | str = "self") -> int:
    """Peak resident set of one process in bytes (VmHWM of /proc/<pid>/status; 0 if it is gone).

    Not ``getrusage``: Linux carries a parent's high-water mark into a forked child across exec, so the
    children's ``ru_maxrss`` would report the Python process that launched the engine, not the engine."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


class DescendantPeak:
    """Polls the peak RSS (VmHWM) of this process's descendants — the engine and its MPI ranks — in a thread."""

    def __init__(self, every: float = 0.1):
        import threading

        self.peaks: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, args=(every,), daemon=True)

    def _descendants(self) -> list[str]:
        parent = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as fh:
                        parent[entry] = fh.read().rsplit(")", 1)[1].split()[1]
                except OSError:
                    continue
        mine, frontier = [], [str(os.getpid())]
        while frontier:
            p = frontier.pop()
            kids = [c for c, pp in parent.items() if pp == p]
            mine += kids
            frontier += kids
        return mine

    def _poll(self, every):
        while not self._stop.is_set():
            for pid in self._descendants():
                self.peaks[pid] = max(self.peaks.get(pid, 0), vm_hwm(pid))
            self._stop.wait(every)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    @property
    def largest(self) -> int:
        return max(self.peaks.values(), default=0)


def bench_scene(grains: int, friction_angle: float):
    """The benchmark scene with ~``grains`` bodies (the settled bed tiled k × k) and its geometric contacts."""
    import numpy as np

    from adapters.scene import Material

    from .beds import liggghts_compatible, settled_bed, tiled, with_intruder

    bed = settled_bed(5000)
    k = max(1, round(math.sqrt(grains / bed.particles.count)))
    scene = liggghts_compatible(with_intruder(tiled(bed, k, k) if k > 1 else bed))
    m = scene.materials[0]
    if friction_angle != m.friction_angle:
        scene = scene.with_changes(materials=(Material(m.young, m.poisson, m.density, m.restitution,
                                                       friction_angle),))
    return scene, contact_count(scene, np)


def contact_count(scene, np) -> int:
    """Overlapping pairs with at least one free body (what the pair loop computes forces for)."""
    from reference_engine.neighbours import build_pairs, split_small_large

    p = scene.particles
    d = scene.domain
    lower, lengths = np.asarray(d.lower, float), np.asarray(d.upper, float) - np.asarray(d.lower, float)
    pi, pj = build_pairs(np.array(p.positions, float), np.array(p.radii, float), p.role == 0,
                         split_small_large(p.radii), lengths, lower, np.asarray(d.periodic, bool), 0.0)
    return int(len(pi))


def timed_run(engine, scene, steps: int, workdir: Path) -> tuple[float, float, float]:
    """(wall s, this process's and its children's CPU s, other processes' CPU s) of ``engine`` running
    ``scene`` for ``steps`` steps in ``workdir``."""
    busy0, own0, t0 = busy_seconds(), own_seconds(), time.perf_counter()
    engine.run(scene.with_changes(duration=steps * scene.dt), workdir)
    wall, own = time.perf_counter() - t0, own_seconds() - own0
    return wall, own, max(0.0, busy_seconds() - busy0 - own)


def wait_for_peers(barrier: Path | None, peers: int, timeout: float = 600.0) -> None:
    """Mark this worker ready in the directory ``barrier`` and wait until ``peers`` workers are (nothing when
    ``barrier`` is None), so that side-by-side workers time the same stretch of wall clock."""
    if barrier is None:
        return
    (barrier / f"ready-{os.getpid()}").touch()
    deadline = time.monotonic() + timeout
    while len(list(barrier.glob("ready-*"))) < peers:
        if time.monotonic() > deadline:
            raise TimeoutError(f"side-by-side barrier {barrier}: {peers} workers did not all get ready in {timeout:g} s")
        time.sleep(0.01)


def measure(label: str, grains: int, friction_angle: float, steps: int, barrier: Path | None = None,
            peers: int = 1) -> dict:
    """One configuration in this (fresh) process: throughput, CPU, foreign load, peak RSS.  With ``barrier``
    the timing starts only once ``peers`` workers have finished their warm-up (:func:`wait_for_peers`)."""
    from adapters import get_engine

    name, options = CONFIGS[label]
    scene, contacts = bench_scene(grains, friction_angle)
    engine = get_engine(name, **({"progress": False} if name == "reference" else {}), **options)
    n = scene.particles.count
    rss_before = reset_peak_rss()
    with tempfile.TemporaryDirectory(prefix=f"throughput-{label}-") as tmp, DescendantPeak() as children:
        tmp = Path(tmp)

        # JIT, caches and file system outside the measurement: as long as the short run, so that whatever the
        # short run meets (a list rebuild's kernels, a thread pool) is compiled and started here — a compile
        # inside the short run alone would shrink long − short and inflate the rate many times
        timed_run(engine, scene, max(20, steps // 5), tmp / "warmup")
        wait_for_peers(barrier, peers)
        short = timed_run(engine, scene, steps // 5, tmp / "short")
        long = timed_run(engine, scene, steps, tmp / "long")
    work = n * (steps - steps // 5)
    wall, cpu = long[0] - short[0], long[1] - short[1]
    # steady running costs the long run 5× the short one's steps, so about 5× its time; far from that, some
    # one-off cost landed in one of them and the difference measures it, not the engine
    step_time_ratio = (long[0] / max(steps, 1)) / max(short[0] / max(steps // 5, 1), 1e-12)
    if not 0.5 <= step_time_ratio <= 2.0:
        log.warning("%s at %d grains: the long run took %.2f× the short run's time per step; this measurement "
                    "is not a steady rate", label, n, step_time_ratio)
    # the reference engine runs in this process; LIGGGHTS and YADE in children (per MPI rank: the largest).
    # The reference figure is the rise over the process before the runs (trimmed, see reset_peak_rss), which
    # already held the Python runtime and the benchmark's Scene objects — harness, not engine.
    peak = vm_hwm() if name == "reference" else children.largest
    engine_rss = peak - rss_before if name == "reference" else peak
    return {"config": label, "engine": name, "particles": n, "contacts": contacts, "steps": steps,
            "pst_wall": work / max(wall, 1e-9), "pst_cpu": work / max(cpu, 1e-9),
            "ns_per_contact_step": 1e9 * wall / max((steps - steps // 5) * contacts, 1),
            "foreign_cores": (long[2] + short[2]) / max(long[0] + short[0], 1e-9),
            "load_average": os.getloadavg()[0], "peak_rss_bytes": peak, "python_rss_before_bytes": rss_before,
            "engine_rss_bytes": engine_rss, "long_over_short_step_time": step_time_ratio,
            "friction_angle": friction_angle}


def worker_command(label, grains, friction_angle, steps, barrier: str = "", peers: int = 1) -> list[str]:
    return [sys.executable, "-m", "benchmarks.throughput", "--worker", label, "--grains", str(grains),
            "--friction-angle", str(friction_angle), "--steps", str(steps)] + (
        ["--barrier", barrier, "--peers", str(peers)] if barrier else [])


def worker_row(label: str, returncode: int, stdout: str, stderr: str) -> dict:
    if returncode != 0:
        return {"config": label, "error": stderr.strip().splitlines()[-1] if stderr.strip() else "failed"}
    return json.loads(stdout.strip().splitlines()[-1])


def run_worker(label, grains, friction_angle, steps) -> dict:
    res = subprocess.run(worker_command(label, grains, friction_angle, steps), capture_output=True, text=True)
    return worker_row(label, res.returncode, res.stdout, res.stderr)


def run_side_by_side(label, grains, friction_angle, steps, copies: int = 2) -> dict:
    """``copies`` workers of ``label`` at once, timed over the same stretch (a barrier after their warm-up):
    the row of ``<label>_side_by_side`` with each worker's rate and their mean as ``pst_wall``/``pst_cpu``."""
    with tempfile.TemporaryDirectory(prefix="throughput-barrier-") as barrier:
        procs = [subprocess.Popen(worker_command(label, grains, friction_angle, steps, barrier, copies),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(copies)]
        outputs = [p.communicate() for p in procs]
        rows = [worker_row(label, p.returncode, *out) for p, out in zip(procs, outputs)]
    failed = [r for r in rows if "error" in r]
    if failed:
        return {"config": label + SIDE_SUFFIX, "error": failed[0]["error"]}
    mean = lambda k: sum(r[k] for r in rows) / len(rows)
    return {**rows[0], "config": label + SIDE_SUFFIX, "copies": copies,
            "pst_wall": mean("pst_wall"), "pst_cpu": mean("pst_cpu"),
            "ns_per_contact_step": mean("ns_per_contact_step"),
            "per_copy_pst_wall": [r["pst_wall"] for r in rows], "foreign_cores": mean("foreign_cores")}


def startup_times() -> dict:
    """Whole-process seconds of the default ``dragbench collide`` on the reference engine (the start-up
    target): once on an empty Numba cache (its kernels compile), then warm on that cache, best and median of
    3 with the best CPU seconds (see benchmarks/startup.py for the rest of the start-up figures)."""
    from .startup import COLLIDE, repeated, run_measured

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        out = ["--out", str(Path(tmp) / "collide")]
        cold = run_measured(COLLIDE + out, env)
        warm = repeated(COLLIDE + out, 3, env)
    return {"cold_jit_s": cold["wall_s"], "warm_cache_s": warm["wall_best_s"],
            "warm_cache_median_s": warm["wall_median_s"], "warm_cache_cpu_s": warm["cpu_best_s"]}


def available(name: str) -> bool:
    from adapters import get_engine

    return name == "reference" or get_engine(name).info().available


def summarize(best: dict[tuple[int, str], dict], measurements: list[dict] = ()) -> dict:
    """Ratios and projections per bed size from the best measurement of each configuration (by wall time;
    the per-CPU-second ratio takes each configuration's best per-CPU figure over all rounds)."""
    best_cpu: dict[tuple[int, str], float] = {}
    for m in measurements:
        if "error" not in m:
            key = (m["grains"] if "grains" in m else m["particles"], m["config"])
            best_cpu[key] = max(best_cpu.get(key, 0.0), m["pst_cpu"])
    out = {}
    for grains in sorted({g for g, _ in best}):
        row = {c: best[(grains, c)] for c in CONFIGS if (grains, c) in best and "error" not in best[(grains, c)]}
        s = {}
        r1, r2 = row.get("reference_1thread"), row.get("reference_2threads")
        l1, l2 = row.get("liggghts_1rank"), row.get("liggghts_2ranks")
        if r1 and l1:
            s["reference_1thread_over_liggghts_1rank"] = r1["pst_wall"] / l1["pst_wall"]
            c1 = best_cpu.get((grains, "reference_1thread"), r1["pst_cpu"])
            cl = best_cpu.get((grains, "liggghts_1rank"), l1["pst_cpu"])
            s["reference_over_liggghts_per_cpu_second"] = c1 / cl
            s["reference_1thread_best_pst_cpu"], s["liggghts_1rank_best_pst_cpu"] = c1, cl
        if r2 and l2:
            s["reference_2threads_over_liggghts_2ranks"] = r2["pst_wall"] / l2["pst_wall"]
        if r1 and r2:
            s["reference_parallel_efficiency"] = r2["pst_wall"] / (2 * r1["pst_wall"])
        if l1 and l2:
            s["liggghts_parallel_efficiency"] = l2["pst_wall"] / (2 * l1["pst_wall"])
        if r2:
            s["paper_run_projected_minutes_2threads"] = PAPER_PARTICLE_STEPS / r2["pst_wall"] / 60
        if r1 and l1:
            s["reference_engine_rss_over_liggghts_rank"] = r1["engine_rss_bytes"] / l1["engine_rss_bytes"]
        # 2-way efficiency set against the machine's ceiling: two independent 1-way copies side by side
        for one, two, name in (("reference_1thread", "reference_2threads", "reference"),
                               ("liggghts_1rank", "liggghts_2ranks", "liggghts")):
            a, pair = row.get(one), best.get((grains, one + SIDE_SUFFIX))
            if a and pair and "error" not in pair:
                s[f"{name}_side_by_side_efficiency"] = pair["pst_wall"] / a["pst_wall"]
                if row.get(two):
                    s[f"{name}_2way_efficiency_over_side_by_side"] = (
                        row[two]["pst_wall"] / (2 * a["pst_wall"]) / s[f"{name}_side_by_side_efficiency"])
        y1 = row.get("yade_1thread")
        if r1 and y1:
            s["reference_1thread_over_yade_1thread"] = r1["pst_wall"] / y1["pst_wall"]
        out[grains] = s
    for grains, per_round in round_ratios(measurements).items():
        out.setdefault(grains, {}).update(per_round)
    sizes = sorted(out)
    if len(sizes) > 1:
        for c in ("reference_1thread", "reference_2threads", "liggghts_1rank"):
            lo, hi = best.get((sizes[0], c)), best.get((sizes[-1], c))
            if lo and hi and "error" not in lo and "error" not in hi:
                out.setdefault("scaling", {})[f"{c}_largest_over_smallest"] = hi["pst_wall"] / lo["pst_wall"]
                # bytes per particle at the margin: what each extra grain costs, without the process baseline
                out["scaling"][f"{c}_marginal_rss_bytes_per_particle"] = (
                    (hi["engine_rss_bytes"] - lo["engine_rss_bytes"]) / max(hi["particles"] - lo["particles"], 1))
    return out


#: (name, numerator, denominator, factor): ratios taken within one round, whose spread over the rounds is the
#: measurement's own noise (a ratio of two bests mixes the luck of two different rounds)
ROUND_RATIOS = (("reference_1thread_over_liggghts_1rank", "reference_1thread", "liggghts_1rank", 1.0),
                ("reference_2threads_over_liggghts_2ranks", "reference_2threads", "liggghts_2ranks", 1.0),
                ("reference_parallel_efficiency", "reference_2threads", "reference_1thread", 0.5),
                ("reference_side_by_side_efficiency", "reference_1thread" + SIDE_SUFFIX, "reference_1thread", 1.0))


def round_ratios(measurements) -> dict:
    """Per bed size, for each of :data:`ROUND_RATIOS` measured in at least one round: the median over the
    rounds of the ratio within a round (wall rates), with its smallest and largest value."""
    import numpy as np

    rate: dict[tuple, float] = {}
    for m in measurements:
        if "error" not in m and "round" in m:
            rate[(m["grains"], m["round"], m["config"])] = m["pst_wall"]
    out: dict = {}
    for grains in sorted({g for g, _, _ in rate}):
        for name, num, den, factor in ROUND_RATIOS:
            values = [factor * rate[(g, r, num)] / rate[(g, r, den)] for g, r, c in rate
                      if g == grains and c == num and (g, r, den) in rate]
            if values:
                out.setdefault(grains, {}).update({f"{name}_round_median": float(np.median(values)),
                                                   f"{name}_round_min": min(values),
                                                   f"{name}_round_max": max(values)})
    return out


def markdown(report: dict) -> str:
    lines = [f"# Throughput, {report['date']} (θ = {report['friction_angle']:g}°, "
             f"{report['steps']} steps on the largest bed, "
             f"best of {report['rounds']} rounds, host {report['host_cores']} cores)", "",
             "| bed | configuration | particle-steps/s (wall) | per CPU s | ns per contact-step | engine RSS MB | "
             "RSS bytes/particle | contacts/particle | foreign cores | load |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for m in report["measurements"]:
        if "error" in m:
            lines.append(f"| {m.get('particles', '?')} | {m['config']} | failed: {m['error']} |||||||| ")
            continue
        lines.append(f"| {m['particles']} | {m['config']} | {m['pst_wall']:.3g} | {m['pst_cpu']:.3g} | "
                     f"{m['ns_per_contact_step']:.0f} | {m['engine_rss_bytes'] / 2**20:.0f} | "
                     f"{m['engine_rss_bytes'] / m['particles']:.0f} | {2 * m['contacts'] / m['particles']:.2f} | "
                     f"{m['foreign_cores']:.2f} | {m['load_average']:.2f} |")
    pairs = [m for m in report["measurements"] if "per_copy_pst_wall" in m]
    if pairs:
        lines += ["", f"`*{SIDE_SUFFIX}`: {pairs[0]['copies']} 1-way workers started together and timed over the "
                  "same stretch; the rate is their mean per worker (each: "
                  + "; ".join(f"{m['particles']} {m['config']} {', '.join(f'{x:.3g}' for x in m['per_copy_pst_wall'])}"
                              for m in pairs) + ")."]
    lines += ["", "Engine RSS: the reference engine's rise in peak RSS over its process before the runs; LIGGGHTS "
              "and YADE: the peak RSS of the engine process (per MPI rank, the largest).",
              "", "| bed | ratio or projection | value |", "|---|---|---|"]
    for grains, s in report["summary"].items():
        for k, v in s.items():
            lines.append(f"| {grains} | {k} | {v:.3g} |")
    if "startup" in report:
        lines += ["", "| start-up | seconds |", "|---|---|"] + [f"| {k} | {v:.2f} |" for k, v in report["startup"].items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", default="5000", help="comma-separated approximate bed sizes (default 5000)")
    ap.add_argument("--friction-angle", type=float, default=15.0, help="θ in degrees (0: frictionless variant)")
    ap.add_argument("--steps", type=int, default=1000,
                    help="steps of the long run on the largest bed (the short one is 1/5); a bed k times smaller "
                         "runs k times as many, so every measurement does the same work")
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds; the best counts")
    ap.add_argument("--yade", action="store_true", help="also YADE -j1 on the largest bed (≈10× slower)")
    ap.add_argument("--startup", action="store_true",
                    help="also time a cold-cache and a warm-cache 'dragbench collide' as whole processes")
    ap.add_argument("--skip-liggghts", action="store_true")
    ap.add_argument("--configs", help=f"comma-separated subset of {', '.join(CONFIGS)} (default: reference and "
                                      "LIGGGHTS, 1 and 2 ways)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    ap.add_argument("--side-by-side", action="store_true",
                    help=f"also two 1-way workers at once of {' and '.join(SIDE_BY_SIDE)}: the machine's own "
                         "ceiling for a 2-way run")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--barrier", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--peers", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    try:
        sizes = [int(float(g)) for g in args.grains.split(",")]
    except ValueError:
        ap.error(f"--grains {args.grains!r}: expected comma-separated whole numbers, e.g. 5000,20000,50000")
    if any(g < 100 for g in sizes) or args.steps < 10 or args.rounds < 1:
        ap.error("--grains must be >= 100 each, --steps >= 10, --rounds >= 1")
    if args.worker:
        print(json.dumps(measure(args.worker, sizes[0], args.friction_angle, args.steps, args.barrier, args.peers)))
        return 0
    for g in sizes:
        bench_scene(g, args.friction_angle)          # settle and cache the beds before any timing
    configs = ["reference_1thread", "reference_2threads"]
    if not args.skip_liggghts and available("liggghts"):
        configs += ["liggghts_1rank", "liggghts_2ranks"]
    if args.configs:
        configs = [c.strip() for c in args.configs.split(",")]
        unknown = [c for c in configs if c not in CONFIGS]
        if unknown:
            ap.error(f"--configs {','.join(unknown)}: allowed: {', '.join(CONFIGS)}")
        configs = [c for c in configs if available(CONFIGS[c][0])]
    measurements, best = [], {}
    for rnd in range(args.rounds):
        for g in sizes:
            todo = configs + (["yade_1thread"] if args.yade and g == max(sizes) and rnd == 0 and available("yade")
                              else [])
            if args.side_by_side:
                todo += [c + SIDE_SUFFIX for c in SIDE_BY_SIDE if c in configs]
            for label in todo:
                # the same work in every measurement: a short one is at the mercy of a few seconds of noise
                steps = args.steps * max(1, round(max(sizes) / g))
                steps = steps if not label.startswith("yade") else max(10, steps // 10)
                m = (run_side_by_side(label[:-len(SIDE_SUFFIX)], g, args.friction_angle, steps)
                     if label.endswith(SIDE_SUFFIX) else run_worker(label, g, args.friction_angle, steps))
                m.setdefault("particles", g)
                m["grains"] = g
                m["round"] = rnd
                measurements.append(m)
                print(json.dumps(m), flush=True)
                key = (g, label)
                if "error" not in m and (key not in best or m["pst_wall"] > best[key]["pst_wall"]):
                    best[key] = m
                elif key not in best:
                    best[key] = m
    report = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "host_cores": os.cpu_count(), "steps": args.steps,
              "rounds": args.rounds, "friction_angle": args.friction_angle, "grains": sizes,
              "measurements": measurements,
              "best": {f"{g}:{c}": m for (g, c), m in sorted(best.items())},
              "summary": {str(k): v for k, v in summarize(best, measurements).items()}}
    if args.startup:
        report["startup"] = startup_times()
    write_results(args.out, f"throughput-{{date}}-theta{args.friction_angle:g}", report, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
