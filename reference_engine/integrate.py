"""Velocity-Verlet time stepping (translation and rotation) with Verlet-list maintenance, compiled.

One step (LIGGGHTS/LAMMPS ordering; contact forces see the half-step velocity):
  v ← v + ½Δt (F/m + g);  ω ← ω + ½Δt T/I          (free grains only)
  x ← x + Δt v                                      (free and kinematic; kinematic v is constant)
  rebuild the pair list if some particle moved more than skin/2, carrying tangential history over
  F, T ← contact forces at the new positions
  v ← v + ½Δt (F/m + g);  ω ← ω + ½Δt T/I
Body updates are independent per body, so they give the same bits on any number of threads; only the pair
sums' order depends on the thread count (see :func:`reference_engine.forces.pair_forces`).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .forces import JIT, pair_forces, pair_forces_threaded, plane_forces_on

__all__ = ["run_steps", "finish_step", "run_steps_threaded", "finish_step_threaded", "transfer_history", "kick",
           "body_pass", "body_pass_threaded"]

FREE, FROZEN = 0, 1


@nb.njit(**JIT)
def transfer_history(old_i, old_j, old_history, new_i, new_j, n):
    """Tangential state of the new pair list, copied from the old one where a pair (i, j) persists.

    Neither list needs to be in key order; keys (i, j) are unique within a list.  The new list's entries
    are grouped by i (a counting sort), and each old pair looks for its j among the few new entries of its i:
    O(N + P), where sorting the old keys and searching each new one costs O(P log P)."""
    p = new_i.shape[0]
    new_history = np.zeros((p, 3), old_history.dtype)
    row = np.zeros(n + 1, np.int64)
    for k in range(p):
        row[new_i[k] + 1] += 1
    for i in range(n):
        row[i + 1] += row[i]
    fill = row[:-1].copy()
    entry = np.empty(p, np.int64)            # new entries grouped by i
    for k in range(p):
        entry[fill[new_i[k]]] = k
        fill[new_i[k]] += 1
    for q in range(old_i.shape[0]):
        i, j = old_i[q], old_j[q]
        for r in range(row[i], row[i + 1]):
            k = entry[r]
            if new_j[k] == j:
                new_history[k, 0] = old_history[q, 0]
                new_history[k, 1] = old_history[q, 1]
                new_history[k, 2] = old_history[q, 2]
                break
    return new_history


@nb.njit(**JIT)
def _spin(omega, torque, i, u):
    """ω_i ← ω_i + u T_i (u = ½Δt/I); nothing without rotation."""
    if omega is not None:
        omega[i, 0] += u * torque[i, 0]
        omega[i, 1] += u * torque[i, 1]
        omega[i, 2] += u * torque[i, 2]


@nb.njit(**JIT)
def _gravity(gravity):
    if gravity is None:
        return 0.0, 0.0, 0.0
    return gravity[0], gravity[1], gravity[2]


@nb.njit(**JIT)
def _zero3(values, i):
    if values is not None:
        values[i, 0] = 0.0
        values[i, 1] = 0.0
        values[i, 2] = 0.0


@nb.njit(**JIT)
def kick(i, bodies, half_dt):
    """v ← v + ½Δt (F/m + g) and ω ← ω + ½Δt T/I for body ``i`` (the caller checks it is free)."""
    gx, gy, gz = _gravity(bodies.gravity)
    vel, force = bodies.vel, bodies.force
    w = half_dt * bodies.inv_mass[i]
    vel[i, 0] += w * force[i, 0] + half_dt * gx
    vel[i, 1] += w * force[i, 1] + half_dt * gy
    vel[i, 2] += w * force[i, 2] + half_dt * gz
    _spin(bodies.omega, bodies.torque, i, half_dt * bodies.inv_inertia[i])


@nb.njit(**JIT)
def _body_range(first, last, bodies, pairs, planes, law, close, open_):
    """One pass over bodies first ≤ i < last: when ``close``, the plane forces and the closing half kick of
    the step whose pair forces are summed; when ``open_``, the opening half kick and drift of the next step,
    with the accumulators cleared.  Returns how many bodies moved more than skin/2 since the list was built.
    (Fusing the two halves saves a pass over memory per step; each body sees the same operations in the same
    order as in two passes, so the result is unchanged.)"""
    pos, vel, role, built = bodies.pos, bodies.vel, bodies.role, pairs.built_at
    dt = law.dt
    half_dt = 0.5 * dt
    limit = 0.25 * pairs.skin * pairs.skin
    moved = 0
    for i in range(first, last):
        r = role[i]
        if close and r == FREE:
            if planes is not None:
                plane_forces_on(i, bodies, planes, law)
            kick(i, bodies, half_dt)
        if open_:
            if r == FREE:
                kick(i, bodies, half_dt)
            if r != FROZEN:
                pos[i, 0] += dt * vel[i, 0]
                pos[i, 1] += dt * vel[i, 1]
                pos[i, 2] += dt * vel[i, 2]
                # positions are wrapped only at a rebuild, so the displacement since then is a plain difference
                dx = pos[i, 0] - built[i, 0]
                dy = pos[i, 1] - built[i, 1]
                dz = pos[i, 2] - built[i, 2]
                if dx * dx + dy * dy + dz * dz > limit:
                    moved += 1
            bodies.force[i, 0] = 0.0
            bodies.force[i, 1] = 0.0
            bodies.force[i, 2] = 0.0
            _zero3(bodies.torque, i)
    return moved


@nb.njit(**JIT)
def body_pass(bodies, pairs, planes, law, close, open_):
    """:func:`_body_range` over every body on one thread; True when the pair list has gone stale."""
    return _body_range(0, bodies.pos.shape[0], bodies, pairs, planes, law, close, open_) > 0


@nb.njit(cache=True, error_model="numpy", parallel=True)
def body_pass_threaded(bodies, pairs, planes, law, close, open_):
    """:func:`body_pass` with the bodies split into as many contiguous ranges as the list has threads."""
    n_threads = pairs.blocks.shape[0] - 2
    n = bodies.pos.shape[0]
    moved = 0
    for t in nb.prange(n_threads):
        moved += _body_range(t * n // n_threads, (t + 1) * n // n_threads, bodies, pairs, planes, law, close, open_)
    return moved > 0


@nb.njit(**JIT)
def finish_step(bodies, pairs, planes, law, box):
    """Second half of a step: contact forces at the new positions (accumulators cleared by the opening half),
    then the plane forces and the closing half kick."""
    pair_forces(bodies, pairs, law, box)
    body_pass(bodies, pairs, planes, law, True, False)


@nb.njit(**JIT)
def run_steps(n_steps, bodies, pairs, planes, law, box):
    """Advance up to ``n_steps`` whole steps.  Returns (steps completed, rebuild_needed).

    When the pair list goes stale after a drift, the step is left half done (kicked and drifted,
    accumulators cleared) and ``rebuild_needed`` is True: the caller rebuilds the list (carrying history)
    and calls :func:`finish_step`.  ``bodies.force``/``torque`` must hold the forces of the current state on
    entry (they do on exit).  The closing half of one step and the opening half of the next share one pass.
    """
    if n_steps == 0:
        return 0, False
    if body_pass(bodies, pairs, planes, law, False, True):
        return 0, True
    for s in range(n_steps):
        pair_forces(bodies, pairs, law, box)
        if body_pass(bodies, pairs, planes, law, True, s + 1 < n_steps):
            return s + 1, True
    return n_steps, False


# The same two drivers on T threads (``pairs.blocks``); separate functions, so that single-thread runs never
# compile the threaded code (parallel loops take long to compile).
@nb.njit(**JIT)
def finish_step_threaded(bodies, pairs, planes, law, box):
    """:func:`finish_step` on the list's threads."""
    pair_forces_threaded(bodies, pairs, law, box)
    body_pass_threaded(bodies, pairs, planes, law, True, False)


@nb.njit(**JIT)
def run_steps_threaded(n_steps, bodies, pairs, planes, law, box):
    """:func:`run_steps` on the list's threads."""
    if n_steps == 0:
        return 0, False
    if body_pass_threaded(bodies, pairs, planes, law, False, True):
        return 0, True
    for s in range(n_steps):
        pair_forces_threaded(bodies, pairs, law, box)
        if body_pass_threaded(bodies, pairs, planes, law, True, s + 1 < n_steps):
            return s + 1, True
    return n_steps, False
