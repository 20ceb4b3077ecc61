"""What one `paper` preset drag run costs on this machine: the reference engine on the real campaign scene.

Run:  python -m benchmarks.paper_run [--bed DIR | --cache DIR] [--threads 1,2] [--froude 1] [--steps 1000]
                                     [--rounds 2] [--out benchmarks/results]

benchmarks/throughput.py measures the engines on a tiled benchmark bed; this measures the scene the campaign
runs — the `paper` preset's settled bed (2 × 2 m, ≈ 47 000 grains, R = 0.1 m, θ = 15°) with the intruder at
``--froude`` — through the same engine options a `dragbench drag` job uses (sampling, intruder recording,
blow-up checks; no checkpoints), so its figure is the campaign's real price.  The bed comes from ``--bed``
(a settled bed's directory, e.g. ``OUT/cache/beds/<key>``, whichever kernel settled it) or is loaded from,
or settled into (≈ 10 min on one core), ``--cache``.  Per thread count the throughput is the difference of a
run of ``--steps`` and one of ``--steps``/5 (set-up and list building do not count), best of ``--rounds``;
every figure records the load average and the CPU other processes used meanwhile (``foreign_cores``), with
ns per contact-step and contacts per particle (counted as ``benchmarks.throughput`` counts them), which set
this scene's rate against the tiled benchmark bed's.
Projected: the full run (``total_time`` of the preset, 10 s) in minutes at that rate.
Writes ``paper-run-<date>.json`` and ``.md`` into ``--out``.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from .beds import campaign_scene
from .results_files import write_results
from .throughput import contact_count, timed_run


def measure(scene, threads: int, steps: int, contacts: int) -> dict:
    """One thread count: particle-steps per wall and per CPU second of a drag job's reference engine, and wall
    ns per contact-step (``contacts``: the scene's geometric contacts)."""
    from adapters.factory import batch_engine

    engine = batch_engine("reference", checkpoint_every=0, threads=threads)
    n = scene.particles.count
    with tempfile.TemporaryDirectory(prefix=f"paper-run-{threads}-") as tmp:
        tmp = Path(tmp)
        timed_run(engine, scene, 20, tmp / "warmup")     # JIT cache loads and first list build outside the figure
        short = timed_run(engine, scene, steps // 5, tmp / "short")
        long = timed_run(engine, scene, steps, tmp / "long")
    work = n * (steps - steps // 5)
    wall, cpu = long[0] - short[0], long[1] - short[1]
    return {"threads": threads, "particles": n, "steps": steps, "pst_wall": work / max(wall, 1e-9),
            "pst_cpu": work / max(cpu, 1e-9), "contacts": contacts,
            "ns_per_contact_step": 1e9 * wall / max((steps - steps // 5) * contacts, 1),
            "foreign_cores": (long[2] + short[2]) / max(long[0] + short[0], 1e-9), "load_average": os.getloadavg()[0]}


def markdown(report: dict) -> str:
    lines = [f"# One `paper` run, {report['date']} (Fr = {report['froude']:g}, θ = {report['friction_angle']:g}°, "
             f"R = {report['radius']:g} m, {report['particles']} bodies, {report['steps']} steps, best of "
             f"{report['rounds']} rounds, host {report['host_cores']} cores, threading layer "
             f"{report.get('threading_layer', '?')})", "",
             "| threads | particle-steps/s (wall) | per CPU s | ns per contact-step | contacts/particle | "
             "full run (10 s) projected, min | foreign cores | load |",
             "|---|---|---|---|---|---|---|---|"]
    for r in report["best"]:
        lines.append(f"| {r['threads']} | {r['pst_wall']:.3g} | {r['pst_cpu']:.3g} | {r['ns_per_contact_step']:.0f} | "
                     f"{2 * r['contacts'] / r['particles']:.2f} | {r['projected_minutes']:.0f} | "
                     f"{r['foreign_cores']:.2f} | {r['load_average']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bed", type=Path, help="a settled bed's directory (none: load or settle one in --cache)")
    ap.add_argument("--cache", type=Path, default=Path("dragbench-out/campaign/paper/cache"),
                    help="bed cache directory when no --bed is given")
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts")
    ap.add_argument("--froude", type=float, default=1.0)
    ap.add_argument("--friction-angle", type=float, default=15.0)
    ap.add_argument("--radius", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",")]
    if any(t < 1 for t in threads) or args.steps < 10 or args.rounds < 1:
        ap.error(f"--threads {args.threads!r}, --steps {args.steps}, --rounds {args.rounds}: "
                 "threads ≥ 1, steps ≥ 10, rounds ≥ 1")
    scene, setup = campaign_scene(args.bed, args.cache, args.froude, args.friction_angle, args.radius)
    full_steps = round(scene.duration / scene.dt)
    import numpy as np

    contacts = contact_count(scene, np)          # contacts/particle as in benchmarks.throughput's table
    best: dict[int, dict] = {}
    for _ in range(args.rounds):                   # thread counts alternate within a round (shared machine)
        for t in threads:
            m = measure(scene, t, args.steps, contacts)
            if t not in best or m["pst_wall"] > best[t]["pst_wall"]:
                best[t] = m
    for m in best.values():
        m["projected_minutes"] = full_steps * m["particles"] / m["pst_wall"] / 60.0
    from .profile_threads import threading_layer_name

    report = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "host_cores": os.cpu_count(), "froude": args.froude,
              "threading_layer": threading_layer_name(),
              "friction_angle": args.friction_angle, "radius": args.radius, "particles": scene.particles.count,
              "steps": args.steps, "rounds": args.rounds, "full_run_steps": full_steps,
              "bed": str(args.bed) if args.bed else str(args.cache), "best": [best[t] for t in threads]}
    write_results(args.out, "paper-run", report, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
