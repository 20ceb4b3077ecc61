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

from .contact import (coulomb_limit, effective_mass, effective_radius, hertz_normal_force, hertz_prefactor,
                      mindlin_prefactor, mindlin_tangential_stiffness, normal_damping_coefficient,
                      total_normal_force)
from .neighbours import minimum_image

__all__ = ["compute_forces"]


@nb.njit(cache=True)
def _pair_force(k, i, j, nx, ny, nz, delta, arm_i, arm_j, vjx, vjy, vjz, wjx, wjy, wjz,
                vel, omega, m_i, m_j, r_i, r_j, ma, mb, e_star, g_star, alpha, mu, ct_ratio,
                clamp, spring_total, cap_total, dt, history, force, torque, two_sided):
    """Force on j from i (applied +to j, −to i when ``two_sided``); returns the normal force magnitude."""
    # relative velocity of j's contact point with respect to i's
    rvx = vjx - vel[i, 0]
    rvy = vjy - vel[i, 1]
    rvz = vjz - vel[i, 2]
    if omega is not None:
        # ω × (arm n): contact point of i at +arm_i n, of j at −arm_j n
        wix, wiy, wiz = omega[i, 0], omega[i, 1], omega[i, 2]
        rvx += -arm_j * (wjy * nz - wjz * ny) - arm_i * (wiy * nz - wiz * ny)
        rvy += -arm_j * (wjz * nx - wjx * nz) - arm_i * (wiz * nx - wix * nz)
        rvz += -arm_j * (wjx * ny - wjy * nx) - arm_i * (wix * ny - wiy * nx)
    vn = rvx * nx + rvy * ny + rvz * nz          # > 0 separating
    r_star = effective_radius(r_i, r_j)
    k_n = hertz_prefactor(e_star[ma, mb], r_star)
    fn = hertz_normal_force(k_n, delta)
    c_n = 0.0
    if alpha is not None:
        c_n = normal_damping_coefficient(alpha[ma, mb], effective_mass(m_i, m_j), k_n, delta)
        fn = total_normal_force(fn, -c_n * vn, clamp)
    fx = fn * nx
    fy = fn * ny
    fz = fn * nz
    if history is not None:
        vtx = rvx - vn * nx
        vty = rvy - vn * ny
        vtz = rvz - vn * nz
        hx, hy, hz = history[k, 0], history[k, 1], history[k, 2]
        # carry the stored state into the current tangent plane
        hn = hx * nx + hy * ny + hz * nz
        old = math.sqrt(hx * hx + hy * hy + hz * hz)
        hx -= hn * nx
        hy -= hn * ny
        hz -= hn * nz
        k_t = mindlin_tangential_stiffness(mindlin_prefactor(g_star[ma, mb], r_star), delta)
        if spring_total:
            # ξ ← ξ_projected + v_t Δt ; F_el = −k_t ξ  (LIGGGHTS)
            hx += vtx * dt
            hy += vty * dt
            hz += vtz * dt
            sx, sy, sz = -k_t * hx, -k_t * hy, -k_t * hz
        else:
            # F_el ← rotate(F_el) − k_t v_t Δt (YADE); keep |F_el| through the rotation
            new = math.sqrt(hx * hx + hy * hy + hz * hz)
            if new > 0.0:
                scale = old / new
                hx *= scale
                hy *= scale
                hz *= scale
            sx = hx - k_t * vtx * dt
            sy = hy - k_t * vty * dt
            sz = hz - k_t * vtz * dt
        c_t = 0.0
        if ct_ratio is not None:
            c_t = ct_ratio * c_n
        limit = coulomb_limit(mu[ma, mb], fn)
        s_mag = math.sqrt(sx * sx + sy * sy + sz * sz)
        if cap_total:
            tx, ty, tz = sx - c_t * vtx, sy - c_t * vty, sz - c_t * vtz
            t_mag = math.sqrt(tx * tx + ty * ty + tz * tz)
            if t_mag > limit:
                scale = limit / t_mag if t_mag > 0.0 else 0.0
                tx *= scale
                ty *= scale
                tz *= scale
                sx, sy, sz = tx + c_t * vtx, ty + c_t * vty, tz + c_t * vtz  # elastic part consistent with the cap
        else:
            if s_mag > limit:
                scale = limit / s_mag if s_mag > 0.0 else 0.0
                sx *= scale
                sy *= scale
                sz *= scale
                tx, ty, tz = sx, sy, sz                      # sliding: no viscous part
            else:
                tx, ty, tz = sx - c_t * vtx, sy - c_t * vty, sz - c_t * vtz
        if spring_total:
            if k_t > 0.0:
                history[k, 0], history[k, 1], history[k, 2] = -sx / k_t, -sy / k_t, -sz / k_t
        else:
            history[k, 0], history[k, 1], history[k, 2] = sx, sy, sz
        fx += tx
        fy += ty
        fz += tz
        if torque is not None:
            # torque on i: (arm_i n) × (−F_t); on j: (−arm_j n) × F_t
            cx = ny * tz - nz * ty
            cy = nz * tx - nx * tz
            cz = nx * ty - ny * tx
            torque[i, 0] -= arm_i * cx
            torque[i, 1] -= arm_i * cy
            torque[i, 2] -= arm_i * cz
            if two_sided:
                torque[j, 0] -= arm_j * cx
                torque[j, 1] -= arm_j * cy
                torque[j, 2] -= arm_j * cz
    force[i, 0] -= fx
    force[i, 1] -= fy
    force[i, 2] -= fz
    if two_sided:
        force[j, 0] += fx
        force[j, 1] += fy
        force[j, 2] += fz
    return fn


@nb.njit(cache=True)
def compute_forces(pos, vel, omega, radius, mass, mat, pair_i, pair_j, history,
                   e_star, g_star, alpha, mu, ct_ratio, lengths, periodic,
                   plane_point, plane_normal, plane_mat, plane_history,
                   clamp, spring_total, cap_total, dt, force, torque, contacts):
    """Zero and fill ``force`` (and ``torque``, ``contacts``) with all contact forces; gravity is not included.

    mass: per-particle mass, +inf for frozen and kinematic bodies (so m* is the free body's mass).
    e_star, g_star, mu (nmat, nmat) and alpha (nmat, nmat) or None: material-pair tables.
    history (P, 3) or None: tangential state per listed pair (reset to 0 when a contact opens).
    plane_point (Q,3), plane_normal (Q,3) or None, plane_mat (Q,), plane_history (N·Q, 3) or None
    (row i·Q + q; None whenever ``history`` is None).
    """
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        force[i, 2] = 0.0
        contacts[i] = 0
        if torque is not None:
            torque[i, 0] = 0.0
            torque[i, 1] = 0.0
            torque[i, 2] = 0.0
    for k in range(pair_i.shape[0]):
        i = pair_i[k]
        j = pair_j[k]
        dx = minimum_image(pos[j, 0] - pos[i, 0], lengths[0], periodic[0])
        dy = minimum_image(pos[j, 1] - pos[i, 1], lengths[1], periodic[1])
        dz = minimum_image(pos[j, 2] - pos[i, 2], lengths[2], periodic[2])
        dist2 = dx * dx + dy * dy + dz * dz
        rsum = radius[i] + radius[j]
        if dist2 >= rsum * rsum:
            if history is not None:
                history[k, 0] = 0.0
                history[k, 1] = 0.0
                history[k, 2] = 0.0
            continue
        dist = math.sqrt(dist2)
        delta = rsum - dist
        inv = 1.0 / dist
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        wjx = wjy = wjz = 0.0
        if omega is not None:
            wjx, wjy, wjz = omega[j, 0], omega[j, 1], omega[j, 2]
        _pair_force(k, i, j, nx, ny, nz, delta, radius[i] - 0.5 * delta, radius[j] - 0.5 * delta,
                    vel[j, 0], vel[j, 1], vel[j, 2], wjx, wjy, wjz, vel, omega,
                    mass[i], mass[j], radius[i], radius[j], mat[i], mat[j], e_star, g_star, alpha, mu, ct_ratio,
                    clamp, spring_total, cap_total, dt, history, force, torque, True)
        contacts[i] += 1
        contacts[j] += 1
    if plane_normal is not None:
        nplanes = plane_normal.shape[0]
        for i in range(n):
            if not math.isfinite(mass[i]):
                continue
            for q in range(nplanes):
                px, py, pz = plane_normal[q, 0], plane_normal[q, 1], plane_normal[q, 2]
                gap = ((pos[i, 0] - plane_point[q, 0]) * px + (pos[i, 1] - plane_point[q, 1]) * py
                       + (pos[i, 2] - plane_point[q, 2]) * pz)
                delta = radius[i] - gap
                if delta <= 0.0:
                    if plane_history is not None:
                        row = i * nplanes + q
                        plane_history[row, 0] = 0.0
                        plane_history[row, 1] = 0.0
                        plane_history[row, 2] = 0.0
                    continue
                # the plane plays j: n from the sphere towards the plane, infinite radius and mass, at rest
                _pair_force(i * nplanes + q, i, i, -px, -py, -pz, delta, radius[i] - 0.5 * delta, 0.0,
                            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, vel, omega,
                            mass[i], np.inf, radius[i], np.inf, mat[i], plane_mat[q], e_star, g_star, alpha, mu,
                            ct_ratio, clamp, spring_total, cap_total, dt, plane_history, force, torque, False)
                contacts[i] += 1
