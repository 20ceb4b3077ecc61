"""Velocity-Verlet time stepping (translation and rotation) with Verlet-list maintenance, compiled.

One step (LIGGGHTS/LAMMPS ordering; contact forces see the half-step velocity):
  v ← v + ½Δt (F/m + g);  ω ← ω + ½Δt T/I          (free grains only)
  x ← x + Δt v                                      (free and kinematic; kinematic v is constant)
  rebuild the pair list if some particle moved more than skin/2, carrying tangential history over
  F, T ← contact forces at the new positions
  v ← v + ½Δt (F/m + g);  ω ← ω + ½Δt T/I
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .forces import clear, pair_forces, pair_forces_threaded, plane_forces
from .neighbours import needs_rebuild

__all__ = ["run_steps", "finish_step", "transfer_history", "half_kick", "drift"]


@nb.njit(cache=True)
def transfer_history(old_i, old_j, old_history, new_i, new_j, n):
    """Tangential state of the new pair list, copied from the old one where a pair persists (keys sorted)."""
    new_history = np.zeros((new_i.shape[0], 3), old_history.dtype)
    old_keys = old_i * n + old_j
    m = old_keys.shape[0]
    for k in range(new_i.shape[0]):
        key = new_i[k] * n + new_j[k]
        p = np.searchsorted(old_keys, key)
        if p < m and old_keys[p] == key:
            new_history[k, 0] = old_history[p, 0]
            new_history[k, 1] = old_history[p, 1]
            new_history[k, 2] = old_history[p, 2]
    return new_history


@nb.njit(cache=True)
def half_kick(vel, omega, force, torque, inv_mass, inv_inertia, gravity, free_index, half_dt):
    """v ← v + ½Δt (F/m + g) and ω ← ω + ½Δt T/I for the free grains."""
    gx = gy = gz = 0.0
    if gravity is not None:
        gx, gy, gz = gravity[0], gravity[1], gravity[2]
    for f in range(free_index.shape[0]):
        i = free_index[f]
        w = half_dt * inv_mass[i]
        vel[i, 0] += w * force[i, 0] + half_dt * gx
        vel[i, 1] += w * force[i, 1] + half_dt * gy
        vel[i, 2] += w * force[i, 2] + half_dt * gz
        if omega is not None:
            u = half_dt * inv_inertia[i]
            omega[i, 0] += u * torque[i, 0]
            omega[i, 1] += u * torque[i, 1]
            omega[i, 2] += u * torque[i, 2]


@nb.njit(cache=True)
def drift(pos, vel, moving_index, dt):
    """x ← x + Δt v for free grains and kinematic bodies."""
    for f in range(moving_index.shape[0]):
        i = moving_index[f]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        pos[i, 2] += dt * vel[i, 2]


@nb.njit(cache=True)
def finish_step(dt, pos, vel, omega, force, torque, contacts, radius, mass, inv_mass, inv_inertia,
                free_index, gravity, pair_i, pair_j, kn, kt, cn, mu_p, history, lengths, periodic, ct_ratio,
                plane_point, plane_normal, plane_kn, plane_kt, plane_cn, plane_mu, plane_history,
                clamp, spring_total, cap_total, buffers):
    """Second half of a step: contact forces at the new positions, then the closing half kick.

    ``buffers`` None: one thread; else (force_buf, torque_buf, contact_buf) for the threaded pair loop.
    """
    clear(force, torque, contacts)
    if buffers is None:
        pair_forces(pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio, lengths, periodic,
                    clamp, spring_total, cap_total, dt, force, torque, contacts)
    else:
        pair_forces_threaded(pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio, lengths,
                             periodic, clamp, spring_total, cap_total, dt, force, torque, contacts,
                             buffers[0], buffers[1], buffers[2])
    plane_forces(pos, vel, omega, radius, mass, plane_point, plane_normal, plane_kn, plane_kt, plane_cn, plane_mu,
                 plane_history, ct_ratio, clamp, spring_total, cap_total, dt, force, torque, contacts)
    half_kick(vel, omega, force, torque, inv_mass, inv_inertia, gravity, free_index, 0.5 * dt)


@nb.njit(cache=True)
def run_steps(n_steps, dt, pos, vel, omega, force, torque, contacts, radius, mass, inv_mass, inv_inertia,
              free_index, moving_index, gravity, pair_i, pair_j, kn, kt, cn, mu_p, history, pos_at_build, skin,
              lengths, periodic, ct_ratio, plane_point, plane_normal, plane_kn, plane_kt, plane_cn, plane_mu,
              plane_history, clamp, spring_total, cap_total, buffers):
    """Advance up to ``n_steps`` whole steps.  Returns (steps completed, rebuild_needed).

    When the pair list goes stale after a drift, the step is left half done (kicked and drifted) and
    ``rebuild_needed`` is True: the caller rebuilds the list (carrying history) and calls :func:`finish_step`.
    ``force``/``torque`` must hold the forces of the current state on entry (they do on exit).
    """
    half_dt = 0.5 * dt
    for s in range(n_steps):
        half_kick(vel, omega, force, torque, inv_mass, inv_inertia, gravity, free_index, half_dt)
        drift(pos, vel, moving_index, dt)
        if needs_rebuild(pos, pos_at_build, lengths, periodic, skin):
            return s, True
        finish_step(dt, pos, vel, omega, force, torque, contacts, radius, mass, inv_mass, inv_inertia,
                    free_index, gravity, pair_i, pair_j, kn, kt, cn, mu_p, history, lengths, periodic, ct_ratio,
                    plane_point, plane_normal, plane_kn, plane_kt, plane_cn, plane_mu, plane_history,
                    clamp, spring_total, cap_total, buffers)
    return n_steps, False
