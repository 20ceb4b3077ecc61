"""Per-phase, per-thread-count profile of a reference-engine step: where the second thread's time goes.

Run:  python -m benchmarks.profile_threads [--grains 5000,20000,50000 | --paper-bed DIR] [--threads 1,2]
                                           [--friction-angle 15] [--steps 600] [--rounds 5] [--out benchmarks/results]

On the benchmark bed (``benchmarks.throughput.bench_scene``; or with ``--paper-bed`` the campaign's `paper` drag
scene, ``benchmarks.beds.campaign_scene``; after 300 settling steps so the springs carry
history) it times, at each thread count T, every phase of a step *separately* (wall clock, best of
``--rounds`` batches; on 1 thread the CPU time agrees with it):

  pair pass        ``forces.pair_forces`` (T = 1) or ``pair_forces_threaded`` (T slab blocks in one parallel
                   region, then the pairs across slabs on one thread);
    per slab       each slab block alone on one thread (the load balance) and the cross-slab block;
  body pass        ``integrate.body_pass[_threaded]``: closing and opening half kicks, drift, with the rebuild
                   check fused in (``neighbours.needs_rebuild`` is timed alone for its share);
  region entry     an empty parallel region of T iterations: right after another one, and after a serial
                   gap of the length of the cross-slab block (what a step pays twice);
  rebuild          ``wrap_positions`` + ``build_pairs`` + ``transfer_history`` + the list's slab order and
                   per-pair constants (``simulation._pairs``), all on one thread, per rebuild and amortised
                   over the rebuild interval seen in the whole-step run;
  step loop        ``integrate.run_steps[_threaded]`` alone, both passes back to back, no rebuild;
  whole step       ``simulation.simulate`` itself (sampling every 100 steps as the adapter does): a run of
                   ``--steps`` minus one of ``--steps``/6, so start-up does not count; within the same runs,
                   the wall time inside the compiled step loop, inside list rebuilds and in the driver's own
                   Python between them (``CallClock``: the functions ``simulate`` calls, timed in place).

From these it derives the serial fraction (cross-slab block, rebuild, and the driver's Python work between
compiled calls), Amdahl's prediction of the 2-thread whole step, and compares it with the measured one: the
profile explains the parallel efficiency when the two agree.  There is no per-thread reduction buffer to
time: the slab blocks write disjoint bodies (``forces.pair_forces_threaded``).
At 1 thread it also reports ns per contact in the pair pass and per body in the body pass, the same pass
with the bodies in random and in Morton (Z-curve) order (what memory locality is worth), and what
``perf stat`` can count on this machine.  Writes ``profile-threads-<date>.json`` and ``.md``.
Two-thread figures mean something only on an otherwise idle machine (the table records the load).
"""
from __future__ import annotations

import argparse
import copy
import os
import queue
import subprocess
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

from reference_engine.forces import pair_block

from .results_files import write_results

SAMPLE_EVERY = 100          # the adapter's sampling of the benchmark scene (1e-3 s at Δt = 1e-5 s)


def best_us(fn, repeats: int, rounds: int, clock=time.perf_counter) -> float:
    """Best over ``rounds`` batches of the mean µs per call of ``fn`` (one call first, outside the timing)."""
    fn()
    best = np.inf
    for _ in range(rounds):
        t = clock()
        for _ in range(repeats):
            fn()
        best = min(best, (clock() - t) / repeats * 1e6)
    return best


@nb.njit(parallel=True, cache=True)
def _empty_region(n_threads, sink):
    """One parallel region of ``n_threads`` iterations doing next to nothing (the region's own cost)."""
    for t in nb.prange(n_threads):
        sink[t] += 1.0


@nb.njit(cache=True)
def _spin(n, sink):
    """Serial busy work of about ``n`` floating-point steps on the calling thread."""
    x = sink[0]
    for k in range(n):
        x = x * 0.999999 + 1e-9
    sink[0] = x


@nb.njit(cache=True)
def _regions_after_gaps(n_calls, n_spin, n_threads, sink, with_region):
    """``n_calls`` × (serial gap of ``n_spin`` steps, then an empty region when ``with_region``)."""
    for _ in range(n_calls):
        _spin(n_spin, sink)
        if with_region:
            _empty_region(n_threads, sink)


@nb.njit(parallel=True, cache=True)
def _slab_pass_recording_threads(bodies, pairs, law, box, ran_on):
    """The slab blocks of ``forces.pair_forces_threaded``, recording which thread ran each (``ran_on[t]``)."""
    n_threads = pairs.blocks.shape[0] - 2
    for t in nb.prange(n_threads):
        ran_on[t] = nb.get_thread_id()
        pair_block(pairs.blocks[t], pairs.blocks[t + 1], bodies, pairs, law, box)


def slabs_serialised(bodies, pairs, law, box, calls: int) -> float:
    """Fraction of slab passes in which one thread ran every slab block (a work-stealing pool whose other
    workers did not wake in time runs the region serially)."""
    n_threads = pairs.blocks.shape[0] - 2
    ran_on = np.zeros(n_threads, np.int64)
    _slab_pass_recording_threads(bodies, pairs, law, box, ran_on)
    serial = 0
    for _ in range(calls):
        _slab_pass_recording_threads(bodies, pairs, law, box, ran_on)
        serial += len(set(ran_on.tolist())) == 1
    return serial / calls


def region_entry_us(n_threads: int, gap_us: float, rounds: int) -> float:
    """µs one empty parallel region costs when entered after a serial gap of about ``gap_us`` µs."""
    sink = np.zeros(max(n_threads, 1))
    calls = 200
    probe = best_us(lambda: _spin(10000, sink), 50, 3)
    n_spin = int(gap_us / probe * 10000)
    with_ = best_us(lambda: _regions_after_gaps(calls, n_spin, n_threads, sink, True), 1, rounds)
    without = best_us(lambda: _regions_after_gaps(calls, n_spin, n_threads, sink, False), 1, rounds)
    return (with_ - without) / calls


def morton_order(pos: np.ndarray, lower, lengths, bits: int = 10) -> np.ndarray:
    """The body permutation along a Morton (Z-order) curve over the box, ``bits`` per axis."""
    span = np.where(np.asarray(lengths) > 0, lengths, 1.0)
    cells = np.clip(((pos - lower) / span * (1 << bits)).astype(np.int64), 0, (1 << bits) - 1)
    code = np.zeros(len(pos), np.int64)
    for b in range(bits):
        for a in range(3):
            code |= ((cells[:, a] >> b) & 1) << (3 * b + a)
    return np.argsort(code, kind="stable")


def permuted(system, perm):
    """A copy of ``system`` with its bodies in the order ``perm`` (every per-body array permuted)."""
    s = copy.deepcopy(system)
    for name in ("pos", "vel", "omega", "radius", "mass", "mass_eff", "inv_mass", "inv_inertia", "inertia", "mat",
                 "role"):
        v = getattr(s, name)
        if v is not None:
            setattr(s, name, np.ascontiguousarray(v[perm]))
    s.__post_init__()
    return s


def prepared(s, threads: int):
    """(bodies, pairs, planes, law, box, history) of ``s``'s current state, list in ``threads`` slab blocks,
    history zero (the pass costs the same; a tangential state only changes the values)."""
    from reference_engine import neighbours
    from reference_engine import simulation as sim

    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    bodies, pairs, planes, law, box = sim.kernel_arguments(s, pi, pj, threads)
    return bodies, pairs, planes, law, box


def pair_pass_1thread_us(s, repeats: int, rounds: int) -> float:
    from reference_engine.forces import pair_forces

    bodies, pairs, _, law, box = prepared(s, 1)
    return best_us(lambda: pair_forces(bodies, pairs, law, box), repeats, rounds, time.process_time)


#: what ``simulate`` calls between its own Python lines: the compiled step loop and the list rebuild's parts
COMPILED_STEP = ("run_steps", "run_steps_threaded", "finish_step", "finish_step_threaded")
REBUILD_PARTS = ("wrap_positions", "build_pairs", "transfer_history", "_pairs")


class CallClock:
    """Wall seconds spent inside the named functions of ``reference_engine.simulation`` while in use: they are
    swapped for timing wrappers (``simulate`` looks them up at each call), so what is left of a run's wall time
    is the driver's own Python work — sampling, checks, bookkeeping — measured in the run, not as a difference
    of separate timings."""

    def __init__(self):
        from reference_engine import simulation

        self.module, self.seconds = simulation, {name: 0.0 for name in COMPILED_STEP + REBUILD_PARTS}

    class _Timed:
        """``fn`` that adds its wall time to ``seconds[name]``; other attributes (a dispatcher's
        ``overloads``, which ``simulate`` reads) are ``fn``'s own."""

        def __init__(self, fn, name, seconds):
            self._fn, self._name, self._seconds = fn, name, seconds

        def __call__(self, *args, **kwargs):
            t = time.perf_counter()
            try:
                return self._fn(*args, **kwargs)
            finally:
                self._seconds[self._name] += time.perf_counter() - t

        def __getattr__(self, attr):
            return getattr(self._fn, attr)

    def __enter__(self):
        self.saved = {name: getattr(self.module, name) for name in self.seconds}
        for name, fn in self.saved.items():
            setattr(self.module, name, self._Timed(fn, name, self.seconds))
        return self

    def __exit__(self, *exc):
        for name, fn in self.saved.items():
            setattr(self.module, name, fn)

    def total(self, names) -> float:
        return sum(self.seconds[n] for n in names)


def whole_step(system, threads: int, steps: int, rounds: int) -> dict:
    """µs per step of ``simulate`` at ``threads`` (long run minus short run, best of ``rounds``; CPU time on
    1 thread, wall time on more) and its rebuild interval; and, of the same runs' wall time, the share inside
    the compiled step loop, inside list rebuilds and in the driver's Python between them (:class:`CallClock`)."""
    from reference_engine.simulation import simulate

    def run(k):
        s = copy.deepcopy(system)
        with CallClock() as calls:
            t, c = time.perf_counter(), time.process_time()
            _, _, stats = simulate(s, k, sample_every=SAMPLE_EVERY, progress=False, threads=threads)
            wall = time.perf_counter() - t
        step_loop, rebuild = calls.total(COMPILED_STEP), calls.total(REBUILD_PARTS)
        return wall, time.process_time() - c, stats["rebuilds"], step_loop, rebuild, wall - step_loop - rebuild

    run(SAMPLE_EVERY)                      # compile / load outside the timing
    k = steps - steps // 6
    wall = cpu = np.inf
    split = None
    for _ in range(rounds):
        short, long = run(steps // 6), run(steps)
        wall, cpu = min(wall, long[0] - short[0]), min(cpu, long[1] - short[1])
        if split is None or long[0] - short[0] <= wall:
            split = [(a - b) / k * 1e6 for a, b in zip(long[3:], short[3:])]
    rebuilds = long[2] - short[2]
    return {"step_us": (cpu if threads == 1 else wall) / k * 1e6, "step_wall_us": wall / k * 1e6,
            "step_cpu_us": cpu / k * 1e6, "rebuilds": rebuilds, "rebuild_every_steps": k / max(rebuilds, 1),
            "in_run_step_loop_us": split[0], "in_run_rebuild_us": split[1], "in_run_driver_us": split[2]}


def more_slabs(system, threads: int, per_thread: int, repeats: int, rounds: int) -> dict:
    """The threaded passes with ``per_thread`` × ``threads`` slab blocks on ``threads`` threads: a pool that
    balances work dynamically can then hand a late-waking worker the blocks the first thread has not begun."""
    from reference_engine.forces import pair_forces_threaded

    s = copy.deepcopy(system)
    bodies, pairs, _, law, box = prepared(s, threads * per_thread)
    slabs = slab_balance(bodies, pairs, box, law)
    return {"pair_pass_us": best_us(lambda: pair_forces_threaded(bodies, pairs, law, box), repeats, rounds),
            "cross_block_one_thread_us": slabs[-1]["one_thread_us"], "cross_contacts": slabs[-1]["contacts"],
            "serialised_fraction": slabs_serialised(bodies, pairs, law, box, repeats),
            "step_loop_us": step_loop_us(system, threads, rounds, slabs=threads * per_thread)}


def step_loop_us(system, threads: int, rounds: int, steps: int = 50, slabs: int = 0) -> float:
    """µs per step of the compiled step loop alone (``integrate.run_steps[_threaded]``, both passes back to
    back as a run does them), on a list whose rebuild check never fires (skin set huge for the check only);
    ``slabs`` slab blocks (default: one per thread)."""
    from reference_engine import integrate

    s = copy.deepcopy(system)
    bodies, pairs, planes, law, box = prepared(s, slabs or threads)
    pairs = pairs._replace(skin=pairs.skin * 0 + 1e9)
    step = integrate.run_steps if threads == 1 else integrate.run_steps_threaded
    clock = time.process_time if threads == 1 else time.perf_counter
    return best_us(lambda: step(steps, bodies, pairs, planes, law, box), 1, rounds, clock) / steps


def _touching(bodies, pairs, box) -> np.ndarray:
    """Which listed pairs are in contact (minimum image on periodic axes)."""
    pos, radius = bodies.pos, bodies.radius
    d = pos[pairs.j] - pos[pairs.i]
    per = np.asarray(box.periodic)
    lengths = np.asarray(box.lengths, float)
    d[:, per] -= lengths[per] * np.round(d[:, per] / lengths[per])
    return np.linalg.norm(d, axis=1) < radius[pairs.i] + radius[pairs.j]


def slab_balance(bodies, pairs, box, law) -> list[dict]:
    """Bodies, listed pairs, pairs in contact and the one-thread µs of each slab block (and the cross block)."""
    blocks = pairs.blocks
    touching = _touching(bodies, pairs, box)
    out = []
    for t in range(len(blocks) - 1):
        a, b = int(blocks[t]), int(blocks[t + 1])
        members = np.unique(np.concatenate([pairs.i[a:b], pairs.j[a:b]])) if b > a else np.zeros(0)
        us = best_us(lambda: pair_block(a, b, bodies, pairs, law, box), 20, 5, time.process_time)
        out.append({"block": "cross" if t == len(blocks) - 2 else f"slab {t}", "bodies_in_pairs": len(members),
                    "listed_pairs": b - a, "contacts": int(touching[a:b].sum()), "one_thread_us": us})
    return out


def perf_counters() -> str:
    """What ``perf stat`` can count here: the hardware events, or why not."""
    try:
        res = subprocess.run(["/usr/bin/perf", "stat", "-x,", "-e", "cycles,instructions,cache-misses,LLC-load-misses",
                              "true"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"perf unavailable: {exc}"
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    unsupported = [ln.split(",")[2] for ln in lines if "<not supported>" in ln]
    if len(unsupported) == len(lines):
        return "perf stat: no hardware counters in this VM (cycles, instructions, cache-misses: <not supported>)"
    return "; ".join(lines)


def profile_bed(scene, friction_angle: float, thread_counts, steps: int, rounds: int,
                skin_scales=(), label: str = "benchmark bed") -> dict:
    """The profile of ``scene`` (a benchmark bed, or the campaign's paper scene: ``--paper-bed``)."""
    from reference_engine import integrate, neighbours
    from reference_engine import simulation as sim
    from reference_engine.forces import pair_forces, pair_forces_threaded

    from adapters.reference import system_from_scene

    system = system_from_scene(scene)
    sim.simulate(system, 300, sample_every=300, progress=False)
    n = len(system.radius)
    repeats = max(5, int(2e6 / n))          # about a second of pair passes per round at any size
    out = {"particles": n, "scene": label, "friction_angle": friction_angle, "load_average_start": os.getloadavg()[0],
           "threads": {}}
    for T in thread_counts:
        if T > 1:
            nb.set_num_threads(T)
        s = copy.deepcopy(system)
        bodies, pairs, planes, law, box = prepared(s, T)
        ph: dict = {}
        # CPU time on 1 thread (a shared core distorts it less); wall time on more (CPU time would add the threads)
        clock = time.process_time if T == 1 else time.perf_counter
        pair = pair_forces if T == 1 else pair_forces_threaded
        body = integrate.body_pass if T == 1 else integrate.body_pass_threaded
        ph["pair_pass_us"] = best_us(lambda: pair(bodies, pairs, law, box), repeats, rounds, clock)
        saved = (s.pos.copy(), s.vel.copy(), None if s.omega is None else s.omega.copy())
        ph["body_pass_us"] = best_us(lambda: body(bodies, pairs, planes, law, True, True), repeats, rounds, clock)
        s.pos[:], s.vel[:] = saved[0], saved[1]
        if saved[2] is not None:
            s.omega[:] = saved[2]
        ph["rebuild_check_alone_us"] = best_us(lambda: neighbours.needs_rebuild(
            s.pos, pairs.built_at, s.lengths, s.periodic, s.skin), repeats, rounds, clock)
        slabs = slab_balance(bodies, pairs, box, law)
        few = max(3, repeats // 50)
        # the real rebuild: a fresh key-ordered list; the old one (``pairs``) in its slab order
        pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
        hist = np.zeros((len(pi), 3), s.dtype) if s.friction else None
        old_hist = np.zeros((len(pairs.i), 3), s.dtype) if s.friction else None
        rb = {"wrap_positions_us": best_us(lambda: neighbours.wrap_positions(
                  s.pos, s.lower, s.lengths, s.periodic, s.images), few, 3, time.process_time),
              "build_pairs_us": best_us(lambda: neighbours.build_pairs(
                  s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin), few, 3, time.process_time),
              "transfer_history_us": best_us(lambda: integrate.transfer_history(
                  pairs.i, pairs.j, old_hist, pi, pj, n), few, 3, time.process_time) if hist is not None else 0.0,
              "order_and_constants_us": best_us(lambda: sim._pairs(s, pi, pj, hist, T, pairs.built_at), few, 3, time.process_time)}
        ph["rebuild_us"] = sum(rb.values())
        ph["rebuild_parts"] = rb
        if T > 1:
            ph["region_entry_back_to_back_us"] = region_entry_us(T, 0.0, rounds)
            ph["region_entry_after_cross_block_us"] = region_entry_us(T, slabs[-1]["one_thread_us"], rounds)
            ph["slab_pass_serialised_fraction"] = slabs_serialised(bodies, pairs, law, box, repeats)
            # a worker that waited long enough goes to sleep, and waking it costs more than handing it work
            for gap in (100, 1000):
                ph[f"region_entry_after_{gap}us_gap_us"] = region_entry_us(T, gap, max(2, rounds // 2))
        ph["slabs"] = slabs
        ph["step_loop_us"] = step_loop_us(system, T, rounds)
        if T > 1:
            ph["more_slabs"] = {k: more_slabs(system, T, k, repeats, rounds) for k in (2, 4)}
        ph.update(whole_step(system, T, steps, max(2, rounds // 2)))
        ph["rebuild_per_step_us"] = ph["rebuild_us"] / ph["rebuild_every_steps"]
        ph["sum_of_phases_us"] = ph["pair_pass_us"] + ph["body_pass_us"] + ph["rebuild_per_step_us"]
        # a residual of separate timings; in_run_driver_us is the driver measured in the run
        ph["driver_and_sampling_us"] = ph["step_us"] - ph["sum_of_phases_us"]
        ph["step_minus_loop_and_rebuild_us"] = ph["step_us"] - ph["step_loop_us"] - ph["rebuild_per_step_us"]
        out["threads"][T] = ph
    if 1 in out["threads"]:
        one = out["threads"][1]
        contacts = sum(b["contacts"] for b in one["slabs"])
        out["contacts"] = contacts
        out["ns_per_contact_pair_pass"] = 1e3 * one["pair_pass_us"] / max(contacts, 1)
        out["ns_per_body_body_pass"] = 1e3 * one["body_pass_us"] / n
        out["ns_per_body_whole_step"] = 1e3 * one["step_us"] / n
        # locality: the same pass with the bodies in random order and along a Morton curve
        rng = np.random.default_rng(1)
        order = {"scene": np.arange(n), "random": rng.permutation(n),
                 "morton": morton_order(system.pos, system.lower, system.lengths)}
        # working set: the same pass over a prefix of the list covering ~6 000 bodies (what fits in cache
        # on the small bed), per contact — equal to the whole list's figure unless the size of the data matters
        b1, p1, _, law1, box1 = prepared(copy.deepcopy(system), 1)
        k = int(len(p1.i) * min(1.0, 6000 / n))
        touching = _touching(b1, p1, box1)
        us = best_us(lambda: pair_block(0, k, b1, p1, law1, box1), max(5, int(2e6 / 6000)), rounds, time.process_time)
        out["ns_per_contact_pair_pass_6000_body_prefix"] = 1e3 * us / max(int(touching[:k].sum()), 1)
        out["pair_pass_cpu_us_by_body_order"] = {k: pair_pass_1thread_us(permuted(system, p), repeats, rounds)
                                                for k, p in order.items()}
    for scale in skin_scales:
        # the list's margin trades pair-loop length (listed pairs not in contact) against rebuilds; the forces
        # depend only on the pairs in contact, so the skin changes no physics
        s = copy.deepcopy(system)
        s.skin = system.skin * scale
        out.setdefault("whole_step_1thread_by_skin_scale", {})[scale] = whole_step(s, 1, steps, max(2, rounds // 2))
    if 1 in out["threads"] and 2 in out["threads"]:
        out["amdahl"] = amdahl(out["threads"][1], out["threads"][2])
    return out


def amdahl(one: dict, two: dict) -> dict:
    """Amdahl's prediction of the 2-thread step from the 1-thread phases, against the measured one.

    Serial on 2 threads: the cross-slab block, the rebuild (per step) and the driver's work between compiled
    calls (both as measured inside the 1-thread whole-step run, :class:`CallClock`); parallel: the slab blocks
    (whose 2-thread time is the slower slab's) and the body pass.  Overhead: two parallel-region entries per
    step (pair pass, body pass), at the cost measured after a serial gap."""
    # on 1 thread the list is one block: the cross cost is the 2-thread list's cross block timed alone
    cross = two["slabs"][-1]["one_thread_us"]
    slab_times = [b["one_thread_us"] for b in two["slabs"][:-1]]
    t1 = one["step_us"]
    serial = cross + one["in_run_rebuild_us"] + max(one["in_run_driver_us"], 0.0)
    parallel = t1 - serial
    f = serial / t1
    ideal = serial + parallel / 2
    imbalance = (max(slab_times) - np.mean(slab_times)) if slab_times else 0.0
    entry = 2 * two.get("region_entry_after_cross_block_us", 0.0)
    predicted = ideal + imbalance + entry
    measured = two["step_us"]
    return {"serial_fraction": f, "amdahl_ideal_efficiency": t1 / (2 * ideal),
            "slab_imbalance_us": imbalance, "region_entries_us": entry,
            "predicted_step_us": predicted, "predicted_efficiency": t1 / (2 * predicted),
            "measured_step_us": measured, "measured_efficiency": t1 / (2 * measured),
            "phase_sum_efficiency": one["sum_of_phases_us"] / (2 * two["sum_of_phases_us"]),
            "unexplained_us": measured - predicted}


def markdown(report: dict) -> str:
    lines = [f"# Per-phase profile, {report['date']} (θ = {report['friction_angle']:g}°, wall µs per step, best of "
             f"{report['rounds']}; threading layer {report['threading_layer']}; load at start/end "
             f"{report['load_start']:.2f}/{report['load_end']:.2f})", "", report["perf"], ""]
    for bed in report["beds"]:
        th = bed["threads"]
        ts = sorted(th)
        lines += [f"## {bed['particles']} bodies, {bed.get('contacts', '?')} contacts", "",
                  "| phase | " + " | ".join(f"{t} thread(s)" for t in ts) + " | speed-up |",
                  "|---|" + "---|" * len(ts) + "---|"]

        def row(label, key, fmt="{:.1f}"):
            vals = [th[t].get(key) for t in ts]
            cells = [fmt.format(v) if isinstance(v, (int, float)) else "–" for v in vals]
            sp = f"{vals[0] / vals[-1]:.2f}" if len(ts) > 1 and all(isinstance(v, float) and v > 0 for v in vals) else ""
            lines.append(f"| {label} | " + " | ".join(cells) + f" | {sp} |")

        row("pair pass", "pair_pass_us")
        row("body pass (rebuild check fused)", "body_pass_us")
        row("rebuild check alone", "rebuild_check_alone_us")
        row("rebuild, per rebuild", "rebuild_us")
        row("rebuild interval [steps]", "rebuild_every_steps", "{:.0f}")
        row("rebuild, per step", "rebuild_per_step_us")
        row("region entry, back to back", "region_entry_back_to_back_us")
        row("region entry, after the cross block", "region_entry_after_cross_block_us")
        row("region entry, after 100 µs serial", "region_entry_after_100us_gap_us")
        row("region entry, after 1000 µs serial", "region_entry_after_1000us_gap_us")
        row("slab passes run by one thread only [fraction]", "slab_pass_serialised_fraction", "{:.2f}")
        row("sum of phases", "sum_of_phases_us")
        row("compiled step loop (no rebuild)", "step_loop_us")
        row("whole step (simulate)", "step_us")
        row("whole step, CPU µs", "step_cpu_us")
        row("whole step − sum of phases", "driver_and_sampling_us")
        row("whole step − step loop − rebuild", "step_minus_loop_and_rebuild_us")
        row("in the whole-step run: compiled step loop, wall", "in_run_step_loop_us")
        row("in the whole-step run: list rebuilds, wall", "in_run_rebuild_us")
        row("in the whole-step run: driver's Python (sampling, checks), wall", "in_run_driver_us")
        for t in ts:
            rb = th[t]["rebuild_parts"]
            lines.append(f"\nRebuild parts at {t} thread(s): " + ", ".join(f"{k[:-3]} {v:.0f} µs" for k, v in rb.items()))
        for t in ts:
            if len(th[t]["slabs"]) > 2:
                lines += ["", f"Slab balance at {t} threads:", "", "| block | bodies | listed pairs | contacts | "
                          "µs alone on 1 thread |", "|---|---|---|---|---|"]
                lines += [f"| {b['block']} | {b['bodies_in_pairs']} | {b['listed_pairs']} | {b['contacts']} | "
                          f"{b['one_thread_us']:.1f} |" for b in th[t]["slabs"]]
        for t in ts:
            for k, v in th[t].get("more_slabs", {}).items():
                lines.append(f"\n{t} threads, {k} slabs per thread: pair pass {v['pair_pass_us']:.1f} µs, cross block "
                             f"{v['cross_block_one_thread_us']:.1f} µs ({v['cross_contacts']} contacts), serialised "
                             f"{v['serialised_fraction']:.2f}, step loop {v['step_loop_us']:.1f} µs")
        if "amdahl" in bed:
            a = bed["amdahl"]
            lines += ["", "| Amdahl (2 threads) | value |", "|---|---|"]
            lines += [f"| {k} | {v:.3g} |" for k, v in a.items()]
        if "ns_per_contact_pair_pass" in bed:
            lines += ["", f"1 thread: {bed['ns_per_contact_pair_pass']:.1f} ns per contact (pair pass), "
                          f"{bed['ns_per_body_body_pass']:.1f} ns per body (body pass), "
                          f"{bed['ns_per_body_whole_step']:.1f} ns per body (whole step); "
                          f"{bed['ns_per_contact_pair_pass_6000_body_prefix']:.1f} ns per contact over the list's "
                          "first ~6000 bodies; pair pass CPU µs by body "
                          "order: " + ", ".join(f"{k} {v:.0f}" for k, v in bed["pair_pass_cpu_us_by_body_order"].items())]
        if "pair_pass_side_by_side" in bed:
            sb = bed["pair_pass_side_by_side"]
            lines.append(f"\nPair pass, 1 thread, mean CPU µs over {sb['calls']} passes: alone {sb['alone_us']:.0f}, "
                         f"each of {sb['copies']} processes at once "
                         + ", ".join(f"{u:.0f}" for u in sb["each_of_copies_us"])
                         + f" (slow-down {sb['slow_down']:.2f}; the 2-thread pass's best speed-up is then "
                           f"{sb['copies'] / sb['slow_down']:.2f})")
        for scale, r in bed.get("whole_step_1thread_by_skin_scale", {}).items():
            lines.append(f"\n1 thread, skin × {scale:g}: whole step {r['step_us']:.1f} CPU µs, a rebuild every "
                         f"{r['rebuild_every_steps']:.0f} steps")
        lines.append("")
    return "\n".join(lines) + "\n"


def spec_scene(spec, friction_angle: float):
    """The scene of ``spec``: ("paper", bed directory) for the campaign's drag scene, ("grains", g) for the
    benchmark bed of ~g grains (a spec, not a scene, so that a spawned process can rebuild it)."""
    kind, value = spec
    if kind == "paper":
        from .beds import campaign_scene

        return campaign_scene(Path(value), None, 1.0, friction_angle, 0.1)[0]
    from .throughput import bench_scene

    return bench_scene(int(value), friction_angle)[0]


def _side_by_side_worker(spec, friction_angle, calls, barrier, results):
    """One copy of the 1-thread pair pass: wait for the other copies, then its mean CPU µs per pass."""
    from adapters.reference import system_from_scene
    from reference_engine import simulation as sim
    from reference_engine.forces import pair_forces

    system = system_from_scene(spec_scene(spec, friction_angle))
    sim.simulate(system, 300, sample_every=300, progress=False)
    bodies, pairs, _, law, box = prepared(system, 1)
    pair_forces(bodies, pairs, law, box)
    barrier.wait(timeout=900)
    t = time.process_time()
    for _ in range(calls):
        pair_forces(bodies, pairs, law, box)
    results.put(1e6 * (time.process_time() - t) / calls)


def pair_pass_side_by_side(spec, friction_angle: float, particles: int, copies: int = 2) -> dict:
    """Mean CPU µs of the 1-thread pair pass alone, and in each of ``copies`` processes running it at the same
    time (spawned, started together at a barrier): how much the machine itself — shared caches, memory
    bandwidth, the host — slows two independent passes, against which the 2-thread pair pass's speed-up reads."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")           # a fork after GNU OpenMP has started is unsafe
    calls = max(20, int(4e6 / particles))   # a few seconds per copy
    out = {"calls": calls}
    for k in (1, copies):
        barrier, results = ctx.Barrier(k), ctx.Queue()
        procs = [ctx.Process(target=_side_by_side_worker, args=(spec, friction_angle, calls, barrier, results))
                 for _ in range(k)]
        for pr in procs:
            pr.start()
        us = []
        while len(us) < k:
            try:
                us.append(results.get(timeout=5))
            except queue.Empty:
                dead = [pr.exitcode for pr in procs if pr.exitcode not in (None, 0)]
                if dead:
                    for pr in procs:
                        pr.terminate()
                    raise RuntimeError(f"side-by-side pair-pass worker exited with status {dead[0]}")
        for pr in procs:
            pr.join()
        out["alone_us" if k == 1 else "each_of_copies_us"] = us[0] if k == 1 else us
    out["copies"] = copies
    out["slow_down"] = float(np.mean(out["each_of_copies_us"])) / out["alone_us"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", default="5000", help="comma-separated approximate bed sizes")
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts (1 must come first)")
    ap.add_argument("--friction-angle", type=float, default=15.0)
    ap.add_argument("--steps", type=int, default=1200, help="steps of the whole-step run (the short one is 1/6)")
    ap.add_argument("--rounds", type=int, default=5, help="timed batches per phase; the best counts")
    ap.add_argument("--skin-scale", default="", help="also the 1-thread whole step with the list's skin scaled by "
                                                      "these factors (comma-separated, e.g. 1,0.5)")
    ap.add_argument("--paper-bed", type=Path, help="profile the campaign's `paper` drag scene (R = 0.1 m, Fr = 1) "
                    "on this settled bed directory (OUT/cache/beds/<key>) instead of the --grains benchmark beds")
    ap.add_argument("--side-by-side", action="store_true",
                    help="also the 1-thread pair pass in two processes at once against one alone (the machine's "
                         "own slow-down of two independent passes)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    try:
        sizes = [int(float(g)) for g in args.grains.split(",")]
        threads = [int(t) for t in args.threads.split(",")]
    except ValueError:
        ap.error(f"--grains {args.grains!r} / --threads {args.threads!r}: expected comma-separated whole numbers")
    if any(t < 1 for t in threads) or args.steps < 60 or args.rounds < 1:
        ap.error("--threads must be >= 1 each, --steps >= 60, --rounds >= 1")
    from reference_engine.simulation import prefer_openmp

    prefer_openmp()                 # the layer simulate() would pick (before this process starts a pool)
    load_start = os.getloadavg()[0]
    try:
        scales = [float(x) for x in args.skin_scale.split(",")] if args.skin_scale else []
    except ValueError:
        ap.error(f"--skin-scale {args.skin_scale!r}: expected comma-separated numbers, e.g. 1,0.5")
    if any(x <= 0 for x in scales):
        ap.error(f"--skin-scale {args.skin_scale!r}: each factor must be > 0")
    specs = [("paper", str(args.paper_bed))] if args.paper_bed is not None else [("grains", g) for g in sizes]
    beds = []
    for spec in specs:
        label = f"paper drag scene, Fr = 1 ({args.paper_bed})" if spec[0] == "paper" else "benchmark bed"
        bed = profile_bed(spec_scene(spec, args.friction_angle), args.friction_angle, threads, args.steps,
                          args.rounds, scales, label=label)
        if args.side_by_side:
            bed["pair_pass_side_by_side"] = pair_pass_side_by_side(spec, args.friction_angle, bed["particles"])
        beds.append(bed)
    report = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "friction_angle": args.friction_angle,
              "rounds": args.rounds, "steps": args.steps, "threading_layer": threading_layer_name(), "load_start": load_start,
              "load_end": os.getloadavg()[0], "perf": perf_counters(), "beds": beds}
    write_results(args.out, f"profile-threads-{{date}}-theta{args.friction_angle:g}", report, markdown(report))
    return 0


def threading_layer_name() -> str:
    """The Numba threading layer in use, or "none (1 thread)" before any parallel region has run."""
    try:
        return nb.threading_layer()
    except ValueError:          # no parallel region has run yet
        return "none (1 thread)"


if __name__ == "__main__":
    sys.exit(main())
