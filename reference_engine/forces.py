"""The compiled contact-force kernel: assembles the pure terms of :mod:`reference_engine.contact`.

Effect elision: optional physics arrive as ``None`` and Numba prunes those branches at compile time, so the
machine code of a scene contains only the terms it needs —
  ``omega``/``torque`` None  → no rotation (no contact-point arms, no torques);
  ``history`` None           → no friction (no tangential spring, no history arrays at all);
  ``alpha`` None             → elastic (no damping term);
  ``ct_ratio`` None          → no tangential damping;
  ``plane_normal`` None      → no planes.
Sign conventions: n points from i to j; δ = r_i + r_j − |x_j − x_i|; the relative velocity is that of j's contact
point relative to i's; the stored tangential state (elastic force for the incremental spring, displacement ξ
for the total spring) belongs to j, and i receives the opposite.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import overload

from .contact import (coulomb_limit, effective_mass, effective_radius, hertz_normal_force, hertz_prefactor,
                      mindlin_prefactor, mindlin_tangential_stiffness, normal_damping_coefficient,
                      total_normal_force)
from .neighbours import nearest_image

def row3(values, k):
    """Row k of an (M, 3) array as a 3-tuple, or None when the array is None (compile-time choice)."""
    return None if values is None else (values[k, 0], values[k, 1], values[k, 2])


def entry(values, k):
    """values[k], or None when ``values`` is None (compile-time choice)."""
    return None if values is None else values[k]


def same_kind(h, x, y, z):
    """(x, y, z) when h is a state, None when h is None (compile-time choice)."""
    return None if h is None else (x, y, z)


def put3(values, k, h):
    """values[k] = h, nothing when ``values`` is None."""
    if values is not None:
        values[k, 0], values[k, 1], values[k, 2] = h


# Numba picks these implementations by argument *type*, so an absent term (None) leaves no code behind and
# present ones return plain values (a Python-level ``x if a is None else y`` would give Optional types).
@overload(row3, inline="always")
def _row3(values, k):
    if isinstance(values, types.NoneType):
        return lambda values, k: None
    return lambda values, k: (values[k, 0], values[k, 1], values[k, 2])


@overload(entry, inline="always")
def _entry(values, k):
    if isinstance(values, types.NoneType):
        return lambda values, k: None
    return lambda values, k: values[k]


@overload(same_kind, inline="always")
def _same_kind(h, x, y, z):
    if isinstance(h, types.NoneType):
        return lambda h, x, y, z: None
    return lambda h, x, y, z: (x, y, z)


@overload(put3, inline="always")
def _put3(values, k, h):
    if isinstance(values, types.NoneType):
        return lambda values, k, h: None

    def store(values, k, h):
        values[k, 0] = h[0]
        values[k, 1] = h[1]
        values[k, 2] = h[2]
    return store


__all__ = ["compute_forces", "contact_force", "pair_constants", "plane_constants", "pair_forces",
           "pair_forces_threaded", "pair_forces_range", "plane_forces", "clear"]


@nb.njit(cache=True)
def contact_force(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio,
                  clamp, spring_total, cap_total, dt, h):
    """Force on body j of one contact, from scalars only (no arrays: the call stays cheap).

    n: unit normal i → j; rv: velocity of j's contact point relative to i's; k_n: Hertz prefactor K_n;
    kt_prefactor: 8 G* √R*; damping: α √(m* K_n), None when elastic; ct_ratio: C_t/C_n (None: no
    tangential damping); h: the stored tangential state (3-tuple), None without friction.
    Returns (F_x, F_y, F_z, Ft_x, Ft_y, Ft_z, h_new): the total force on j, its tangential part and the new
    tangential state (None without friction).
    """
    vn = rvx * nx + rvy * ny + rvz * nz          # > 0 separating
    fn = hertz_normal_force(k_n, delta)
    c_n = 0.0
    if damping is not None:
        c_n = damping * math.sqrt(math.sqrt(delta))   # C_n = α √(m* K_n) δ^{1/4}  (Eq. 3)
        fn = total_normal_force(fn, -c_n * vn, clamp)
    tx = ty = tz = 0.0
    sx = sy = sz = 0.0
    if h is not None:
        vtx = rvx - vn * nx
        vty = rvy - vn * ny
        vtz = rvz - vn * nz
        hx, hy, hz = h
        # carry the stored state into the current tangent plane
        hn = hx * nx + hy * ny + hz * nz
        old2 = hx * hx + hy * hy + hz * hz
        hx -= hn * nx
        hy -= hn * ny
        hz -= hn * nz
        k_t = mindlin_tangential_stiffness(kt_prefactor, delta)
        if spring_total:
            # ξ ← ξ_projected + v_t Δt ; F_el = −k_t ξ  (LIGGGHTS)
            hx += vtx * dt
            hy += vty * dt
            hz += vtz * dt
            sx, sy, sz = -k_t * hx, -k_t * hy, -k_t * hz
        else:
            # F_el ← rotate(F_el) − k_t v_t Δt (YADE); the rotation keeps |F_el|
            new2 = hx * hx + hy * hy + hz * hz
            if new2 > 0.0 and new2 != old2:
                # √old2/√new2, not √(old2/new2): a state almost along n leaves new2 ~1e-162·old2, whose
                # quotient overflows to inf (→ NaN force); the two roots stay finite for any finite state
                scale = math.sqrt(old2) / math.sqrt(new2)
                hx *= scale
                hy *= scale
                hz *= scale
            sx = hx - k_t * vtx * dt
            sy = hy - k_t * vty * dt
            sz = hz - k_t * vtz * dt
        c_t = 0.0
        if ct_ratio is not None:
            c_t = ct_ratio * c_n
        limit = coulomb_limit(mu, fn)
        if cap_total:
            tx, ty, tz = sx - c_t * vtx, sy - c_t * vty, sz - c_t * vtz
            t2 = tx * tx + ty * ty + tz * tz
            if t2 > limit * limit:        # compare squares: no square root for sticking contacts
                scale = limit / math.sqrt(t2)
                tx *= scale
                ty *= scale
                tz *= scale
                sx, sy, sz = tx + c_t * vtx, ty + c_t * vty, tz + c_t * vtz  # elastic part consistent with the cap
        else:
            s2 = sx * sx + sy * sy + sz * sz
            if s2 > limit * limit:
                scale = limit / math.sqrt(s2)
                sx *= scale
                sy *= scale
                sz *= scale
                tx, ty, tz = sx, sy, sz                      # sliding: no viscous part
            else:
                tx, ty, tz = sx - c_t * vtx, sy - c_t * vty, sz - c_t * vtz
        if spring_total:
            if k_t > 0.0:
                inv_kt = -1.0 / k_t
                sx, sy, sz = sx * inv_kt, sy * inv_kt, sz * inv_kt
            else:
                sx = sy = sz = 0.0
    return fn * nx + tx, fn * ny + ty, fn * nz + tz, tx, ty, tz, same_kind(h, sx, sy, sz)


@nb.njit(cache=True)
def relative_velocity(vi, vj, wi, wj, nx, ny, nz, arm_i, arm_j):
    """Velocity of j's contact point (at −arm_j n from j) relative to i's (at +arm_i n from i).

    vi, vj: velocities (3-tuples); wi, wj: angular velocities, or None without rotation."""
    rvx = vj[0] - vi[0]
    rvy = vj[1] - vi[1]
    rvz = vj[2] - vi[2]
    if wi is not None:
        rvx -= arm_i * (wi[1] * nz - wi[2] * ny) + arm_j * (wj[1] * nz - wj[2] * ny)
        rvy -= arm_i * (wi[2] * nx - wi[0] * nz) + arm_j * (wj[2] * nx - wj[0] * nz)
        rvz -= arm_i * (wi[0] * ny - wi[1] * nx) + arm_j * (wj[0] * ny - wj[1] * nx)
    return rvx, rvy, rvz


@nb.njit(cache=True, inline="always")
def _apply(force, torque, i, j, fx, fy, fz, tx, ty, tz, nx, ny, nz, arm_i, arm_j):
    """+F on j, −F on i; torques (arm_i n) × (−F_t) on i and (−arm_j n) × F_t on j (j < 0: a plane)."""
    force[i, 0] -= fx
    force[i, 1] -= fy
    force[i, 2] -= fz
    if j >= 0:
        force[j, 0] += fx
        force[j, 1] += fy
        force[j, 2] += fz
    if torque is not None:
        cx = ny * tz - nz * ty
        cy = nz * tx - nx * tz
        cz = nx * ty - ny * tx
        torque[i, 0] -= arm_i * cx
        torque[i, 1] -= arm_i * cy
        torque[i, 2] -= arm_i * cz
        if j >= 0:
            torque[j, 0] -= arm_j * cx
            torque[j, 1] -= arm_j * cy
            torque[j, 2] -= arm_j * cz


@nb.njit(cache=True, inline="always")
def _forget(history, k):
    """An open contact loses its tangential state (written only when there is one, to spare memory traffic)."""
    if history is not None:
        if history[k, 0] != 0.0 or history[k, 1] != 0.0 or history[k, 2] != 0.0:
            history[k, 0] = 0.0
            history[k, 1] = 0.0
            history[k, 2] = 0.0


@nb.njit(cache=True)
def _pair_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu):
    p = pair_i.shape[0]
    kn = np.empty(p, radius.dtype)
    kt = np.empty(p, radius.dtype)
    cn = np.empty(p, radius.dtype)
    mu_p = np.empty(p, radius.dtype)
    for k in range(p):
        i = pair_i[k]
        j = pair_j[k]
        a, b = mat[i], mat[j]
        r_star = effective_radius(radius[i], radius[j])
        kn[k] = hertz_prefactor(e_star[a, b], r_star)
        kt[k] = mindlin_prefactor(g_star[a, b], r_star)
        cn[k] = alpha[a, b] * math.sqrt(effective_mass(mass[i], mass[j]) * kn[k])
        mu_p[k] = mu[a, b]
    return kn, kt, cn, mu_p


def pair_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu):
    """Per-pair constants of a Verlet list, computed once per rebuild.

    Returns K_n = (4/3)E*√R* (Eq. 2), 8G*√R* (Eq. 5), α√(m* K_n) (the damping coefficient without its
    δ^{1/4}, Eq. 3; None when ``alpha`` is None: elastic) and μ, each of shape (P,).
    """
    kn, kt, cn, mu_p = _pair_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star,
                                       np.zeros_like(e_star) if alpha is None else alpha, mu)
    return kn, kt, (None if alpha is None else cn), mu_p


@nb.njit(cache=True)
def _plane_constants(radius, mass, mat, plane_mat, e_star, g_star, alpha, mu):
    n, q = radius.shape[0], plane_mat.shape[0]
    kn = np.empty(n * q, radius.dtype)
    kt = np.empty(n * q, radius.dtype)
    cn = np.empty(n * q, radius.dtype)
    mu_p = np.empty(n * q, radius.dtype)
    for i in range(n):
        for p in range(q):
            row = i * q + p
            a, b = mat[i], plane_mat[p]
            kn[row] = hertz_prefactor(e_star[a, b], radius[i])          # R* = r against a plane
            kt[row] = mindlin_prefactor(g_star[a, b], radius[i])
            cn[row] = alpha[a, b] * math.sqrt(mass[i] * kn[row]) if math.isfinite(mass[i]) else 0.0
            mu_p[row] = mu[a, b]
    return kn, kt, cn, mu_p


def plane_constants(radius, mass, mat, plane_mat, e_star, g_star, alpha, mu):
    """Per (particle, plane) constants, rows i·Q + q: K_n and 8G*√R* with R* = r, α√(m K_n) (or None), μ."""
    kn, kt, cn, mu_p = _plane_constants(radius, mass, mat, plane_mat, e_star, g_star,
                                        np.zeros_like(e_star) if alpha is None else alpha, mu)
    return kn, kt, (None if alpha is None else cn), mu_p


@nb.njit(cache=True)
def pair_forces(pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio, lengths, periodic,
                clamp, spring_total, cap_total, dt, force, torque, contacts):
    """Add the forces of every listed pair in contact (constants from :func:`pair_constants`).

    Positions on periodic axes must lie within 1.5 box lengths of each other (``wrap_positions`` at rebuild).
    """
    pair_forces_range(0, pair_i.shape[0], pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history,
                      ct_ratio, lengths, periodic, clamp, spring_total, cap_total, dt, force, torque, contacts)


@nb.njit(cache=True, parallel=True)
def pair_forces_threaded(pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio, lengths,
                         periodic, clamp, spring_total, cap_total, dt, force, torque, contacts,
                         force_buf, torque_buf, contact_buf):
    """:func:`pair_forces` split over T threads: each thread owns a block of pairs and its own accumulation
    buffers (``force_buf`` (T, N, 3), ``torque_buf`` (T, N, 3) or None, ``contact_buf`` (T, N)), which are
    then summed, so no two threads ever write the same memory.  Histories are per pair, hence disjoint."""
    n_threads = force_buf.shape[0]
    n_pairs = pair_i.shape[0]
    for t in nb.prange(n_threads):
        force_buf[t] = 0.0
        contact_buf[t] = 0
        first = t * n_pairs // n_threads
        last = (t + 1) * n_pairs // n_threads
        if torque_buf is None:
            pair_forces_range(first, last, pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history,
                              ct_ratio, lengths, periodic, clamp, spring_total, cap_total, dt, force_buf[t], None,
                              contact_buf[t])
        else:
            torque_buf[t] = 0.0
            pair_forces_range(first, last, pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history,
                              ct_ratio, lengths, periodic, clamp, spring_total, cap_total, dt, force_buf[t],
                              torque_buf[t], contact_buf[t])
    for i in nb.prange(pos.shape[0]):
        for t in range(n_threads):
            force[i, 0] += force_buf[t, i, 0]
            force[i, 1] += force_buf[t, i, 1]
            force[i, 2] += force_buf[t, i, 2]
            contacts[i] += contact_buf[t, i]
            if torque is not None:
                torque[i, 0] += torque_buf[t, i, 0]
                torque[i, 1] += torque_buf[t, i, 1]
                torque[i, 2] += torque_buf[t, i, 2]


@nb.njit(cache=True)
def pair_forces_range(first, last, pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio,
                      lengths, periodic, clamp, spring_total, cap_total, dt, force, torque, contacts):
    """The pair loop over list entries ``first`` ≤ k < ``last``."""
    half = 0.5 * lengths
    for k in range(first, last):
        i = pair_i[k]
        j = pair_j[k]
        dx = nearest_image(pos[j, 0] - pos[i, 0], lengths[0], half[0], periodic[0])
        dy = nearest_image(pos[j, 1] - pos[i, 1], lengths[1], half[1], periodic[1])
        dz = nearest_image(pos[j, 2] - pos[i, 2], lengths[2], half[2], periodic[2])
        dist2 = dx * dx + dy * dy + dz * dz
        rsum = radius[i] + radius[j]
        if dist2 >= rsum * rsum:
            _forget(history, k)
            continue
        dist = math.sqrt(dist2)
        delta = rsum - dist
        inv = 1.0 / dist
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        arm_i = radius[i] - 0.5 * delta
        arm_j = radius[j] - 0.5 * delta
        rvx, rvy, rvz = relative_velocity(row3(vel, i), row3(vel, j), row3(omega, i), row3(omega, j),
                                          nx, ny, nz, arm_i, arm_j)
        fx, fy, fz, tx, ty, tz, h = contact_force(nx, ny, nz, delta, rvx, rvy, rvz, kn[k], kt[k], entry(cn, k),
                                                  mu_p[k], ct_ratio, clamp, spring_total, cap_total, dt,
                                                  row3(history, k))
        put3(history, k, h)
        _apply(force, torque, i, j, fx, fy, fz, tx, ty, tz, nx, ny, nz, arm_i, arm_j)
        contacts[i] += 1
        contacts[j] += 1


@nb.njit(cache=True)
def plane_forces(pos, vel, omega, radius, mass, plane_point, plane_normal, plane_kn, plane_kt, plane_cn, plane_mu,
                 plane_history, ct_ratio, clamp, spring_total, cap_total, dt, force, torque, contacts):
    """Add sphere–plane forces: the plane plays j, at rest, with R* = r and m* = m (free grains only)."""
    if plane_normal is None:
        return
    nplanes = plane_normal.shape[0]
    for i in range(pos.shape[0]):
        if not math.isfinite(mass[i]):
            continue          # frozen and kinematic bodies do not interact with fixed planes
        for q in range(nplanes):
            nx, ny, nz = -plane_normal[q, 0], -plane_normal[q, 1], -plane_normal[q, 2]
            gap = -((pos[i, 0] - plane_point[q, 0]) * nx + (pos[i, 1] - plane_point[q, 1]) * ny
                    + (pos[i, 2] - plane_point[q, 2]) * nz)
            delta = radius[i] - gap
            row = i * nplanes + q
            if delta <= 0.0:
                _forget(plane_history, row)
                continue
            arm_i = radius[i] - 0.5 * delta
            rest = (0.0, 0.0, 0.0)
            rvx, rvy, rvz = relative_velocity(row3(vel, i), rest, row3(omega, i), rest, nx, ny, nz, arm_i, 0.0)
            fx, fy, fz, tx, ty, tz, h = contact_force(nx, ny, nz, delta, rvx, rvy, rvz, plane_kn[row],
                                                      plane_kt[row], entry(plane_cn, row), plane_mu[row], ct_ratio,
                                                      clamp, spring_total, cap_total, dt, row3(plane_history, row))
            put3(plane_history, row, h)
            _apply(force, torque, i, -1, fx, fy, fz, tx, ty, tz, nx, ny, nz, arm_i, 0.0)
            contacts[i] += 1


@nb.njit(cache=True)
def clear(force, torque, contacts):
    force[:, :] = 0.0
    contacts[:] = 0
    if torque is not None:
        torque[:, :] = 0.0


def compute_forces(pos, vel, omega, radius, mass, mat, pair_i, pair_j, history,
                   e_star, g_star, alpha, mu, ct_ratio, lengths, periodic,
                   plane_point, plane_normal, plane_mat, plane_history,
                   clamp, spring_total, cap_total, dt, force, torque, contacts):
    """Zero and fill ``force`` (and ``torque``, ``contacts``) with all contact forces; gravity is not included.

    The one-call form of the constants + :func:`pair_forces` + :func:`plane_forces` (the integrator keeps
    the constants between list rebuilds instead).
    mass: per-particle mass, +inf for frozen and kinematic bodies (so m* is the free body's mass).
    e_star, g_star, mu (nmat, nmat) and alpha (nmat, nmat) or None: material-pair tables.
    history (P, 3) or None: tangential state per listed pair (reset to 0 when a contact opens).
    plane_point (Q,3), plane_normal (Q,3) or None, plane_mat (Q,), plane_history (N·Q, 3) or None
    (row i·Q + q; None whenever ``history`` is None).
    """
    clear(force, torque, contacts)
    kn, kt, cn, mu_p = pair_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu)
    pair_forces(pos, vel, omega, radius, pair_i, pair_j, kn, kt, cn, mu_p, history, ct_ratio, lengths, periodic,
                clamp, spring_total, cap_total, dt, force, torque, contacts)
    if plane_normal is not None:
        pkn, pkt, pcn, pmu = plane_constants(radius, mass, mat, plane_mat, e_star, g_star, alpha, mu)
        plane_forces(pos, vel, omega, radius, mass, plane_point, plane_normal, pkn, pkt, pcn, pmu, plane_history,
                     ct_ratio, clamp, spring_total, cap_total, dt, force, torque, contacts)
