"""Where a reference-engine step spends its time, phase by phase, on a benchmark bed (CPU seconds).

Run:  python -m benchmarks.profile_step [--grains 5000,50000] [--friction-angle 15] [--repeats 200]
                                         [--out benchmarks/results]

Phases: the pair loop (``forces.pair_forces``), the body pass (plane forces, half kicks, drift, rebuild
check: ``integrate.body_pass``), and one list rebuild (``neighbours.build_pairs``, ``transfer_history``, the
slab order and per-pair constants), which a full run amortises over its steps between rebuilds.  The pair
loop is also split into its four passes (``forces.pair_block``: select the listed pairs in contact and forget
the others' history, gather their state, the batched physics, add the forces), timed as runs of the first
1, 2, 3 and 4 passes over the whole list: each pass's ns per contact is the difference of two of them.  Each is
timed on the bed after 300 steps (so the tangential springs carry history), with and without friction and
rotation, to show what each term costs per contact.  CPU time, so a loaded machine distorts it less than
wall time would; run it on a quiet one anyway.  Writes ``profile-step-<date>-theta<θ>.json`` and ``.md``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np


def cpu_us(fn, repeats: int) -> float:
    """Mean CPU µs per call of ``fn`` over ``repeats`` calls (after one untimed call)."""
    from .profile_threads import best_us

    return best_us(fn, repeats, 1, time.process_time)


def pass_runner():
    """A compiled run of the first ``passes`` (1–4) of ``forces.pair_block``'s four over list entries
    [0, P), chunk by chunk as ``pair_block`` runs them (its loop, cut short; the accumulators are left as
    the passes leave them, so run it on scratch force arrays).  ``tests/benchmarks/test_profile_step.py``
    holds it to ``pair_block``: all four passes give its state bit for bit.  Built on first use: only this profile needs it."""
    import numba as nb

    from reference_engine import forces as F

    @nb.njit(error_model="numpy")
    def first_passes(passes, bodies, pairs, law, box):
        last = pairs.i.shape[0]
        buf = np.empty(F._ROWS * F.CHUNK, bodies.pos.dtype)
        slot = np.empty(F.CHUNK, np.int64)
        run = np.zeros(6, bodies.pos.dtype)         # the open run's −F on i and torque on i
        cur = -1
        uniform = F.uniform_constants(pairs.material, pairs.alpha)
        for start in range(0, last, F.CHUNK):
            count = F._select_contacts(start, min(start + F.CHUNK, last), bodies, pairs, box, buf, slot)
            if passes >= 2:
                F._gather_contacts(count, bodies, pairs, uniform, buf, slot)
            if passes >= 3:
                F._contact_batch(count, buf, law, bodies.omega, uniform, pairs.cn, pairs.history)
            if passes >= 4:
                cur = F._add_contacts(count, bodies, pairs, buf, slot, run, cur)
        F.close_run(bodies, run, cur)
        return cur
    return first_passes


PASSES = ("select", "gather", "batch", "add")


def pass_breakdown(bodies, pairs, law, box, contacts: int, repeats: int) -> dict:
    """ns per contact of each of the pair loop's passes (differences of cumulative runs, see the module
    docstring), and of the select pass without the tangential history (what forgetting the history of the
    pairs out of contact costs)."""
    first_passes = pass_runner()
    cumulative = [cpu_us(lambda: first_passes(k, bodies, pairs, law, box), repeats) for k in (1, 2, 3, 4)]
    out = {f"pass_{name}_ns_per_contact": 1e3 * (cumulative[k] - (cumulative[k - 1] if k else 0.0)) / contacts
           for k, name in enumerate(PASSES)}
    if pairs.history is not None:
        bare = cpu_us(lambda: first_passes(1, bodies, pairs._replace(history=None), law, box), repeats)
        out["pass_select_without_history_ns_per_contact"] = 1e3 * bare / contacts
    return out


def profile(grains: int, friction_angle: float, repeats: int) -> dict:
    from adapters.reference import system_from_scene
    from reference_engine import integrate, neighbours
    from reference_engine import simulation as sim
    from reference_engine.forces import count_contacts, pair_forces
    from reference_engine.state import Box

    from .throughput import bench_scene

    scene, contacts = bench_scene(grains, friction_angle)
    s = system_from_scene(scene)
    rows, _, stats = sim.simulate(s, 300, sample_every=300, progress=False)
    n = len(s.radius)
    force, contacts_n = np.zeros((n, 3), s.dtype), np.zeros(n, np.int64)
    torque = np.zeros((n, 3), s.dtype) if s.omega is not None else None
    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    history = np.zeros((len(pi), 3), s.dtype) if s.friction else None
    bodies = sim._bodies(s, force, torque, contacts_n)
    pairs = sim._pairs(s, pi, pj, history, 1, s.pos.copy())
    planes = sim._planes(s, None)
    law, box = sim._law(s), Box(s.lengths, s.periodic)
    pair_forces(bodies, pairs, law, box)
    count_contacts(bodies, pairs, None, box)             # pairs only: planes are not pair contacts
    in_contact = int(contacts_n.sum()) // 2
    out = {"particles": n, "listed_pairs": int(len(pi)), "contacts": in_contact, "friction_angle": friction_angle,
           "rebuild_every_steps": 300 / max(stats["rebuilds"], 1)}
    out["pair_loop_us"] = cpu_us(lambda: pair_forces(bodies, pairs, law, box), repeats)
    if s.friction:
        out["pair_loop_without_history_us"] = cpu_us(
            lambda: pair_forces(bodies, pairs._replace(history=None), law, box), repeats)
        b0 = bodies._replace(omega=None, torque=None)
        out["pair_loop_without_history_and_rotation_us"] = cpu_us(
            lambda: pair_forces(b0, pairs._replace(history=None), law, box), repeats)
    scratch = bodies._replace(force=force.copy(), torque=None if torque is None else torque.copy(),
                              contacts=contacts_n.copy())
    out.update(pass_breakdown(scratch, pairs, law, box, max(in_contact, 1), repeats))
    saved = (s.pos.copy(), s.vel.copy(), None if s.omega is None else s.omega.copy())
    out["body_pass_us"] = cpu_us(lambda: integrate.body_pass(bodies, pairs, planes, law, True, True), repeats)
    s.pos[:], s.vel[:] = saved[0], saved[1]
    if saved[2] is not None:
        s.omega[:] = saved[2]
    few = max(3, repeats // 40)
    out["rebuild_build_pairs_us"] = cpu_us(lambda: neighbours.build_pairs(
        s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin), few)
    if history is not None:
        out["rebuild_transfer_history_us"] = cpu_us(
            lambda: integrate.transfer_history(pairs.i, pairs.j, history, pi, pj, n), few)
    out["rebuild_constants_us"] = cpu_us(lambda: sim._pairs(s, pi, pj, history, 2, s.pos), few)
    rebuild = sum(v for k, v in out.items() if k.startswith("rebuild_") and k.endswith("_us"))
    out["step_us"] = out["pair_loop_us"] + out["body_pass_us"] + rebuild / out["rebuild_every_steps"]
    out["ns_per_contact_pair_loop"] = 1e3 * out["pair_loop_us"] / max(in_contact, 1)
    out["particle_steps_per_cpu_s"] = n / (out["step_us"] * 1e-6)
    return out


def markdown(report: dict) -> str:
    beds = report["beds"]
    keys = [k for k in beds[0] if isinstance(beds[0][k], (int, float)) and k != "friction_angle"]
    lines = [f"# Step phases, {report['date']} (θ = {report['friction_angle']:g}°, CPU µs, mean of "
             f"{report['repeats']} calls; load at start/end {report['load_start']:.2f}/{report['load_end']:.2f})", "",
             "| quantity | " + " | ".join(f"{b['particles']} bodies" for b in beds) + " |",
             "|---|" + "---|" * len(beds)]
    for k in keys:
        lines.append(f"| {k} | " + " | ".join(f"{b.get(k, float('nan')):.4g}" for b in beds) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", default="5000", help="comma-separated approximate bed sizes")
    ap.add_argument("--friction-angle", type=float, default=15.0)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    try:
        sizes = [int(float(g)) for g in args.grains.split(",")]
    except ValueError:
        ap.error(f"--grains {args.grains!r}: expected comma-separated whole numbers, e.g. 5000,50000")
    if any(g < 100 for g in sizes) or args.repeats < 1:
        ap.error(f"--grains {args.grains!r}, --repeats {args.repeats}: grains >= 100 each, repeats >= 1")
    from .results_files import write_results

    load_start = os.getloadavg()[0]
    beds = [profile(g, args.friction_angle, max(3, args.repeats * min(sizes) // g)) for g in sizes]
    report = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "friction_angle": args.friction_angle,
              "repeats": args.repeats, "load_start": load_start, "load_end": os.getloadavg()[0], "beds": beds}
    write_results(args.out, f"profile-step-{{date}}-theta{args.friction_angle:g}", report, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
