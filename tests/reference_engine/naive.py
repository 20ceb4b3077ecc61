"""A slow, obvious NumPy twin of :func:`reference_engine.forces.compute_forces` (tests only).

Every pair of bodies (O(N²), no pair list) and every sphere–plane pair is visited in plain Python with
3-vectors; the conventions are those of the kernel:

- n points from i to j (minimum image over the periodic images), δ = r_i + r_j − |x_j − x_i| > 0;
  contact arms a_i = r_i − δ/2, a_j = r_j − δ/2; the contact point of i is x_i + a_i n, of j is x_j − a_j n.
- relative velocity v = (v_j + ω_j × (−a_j n)) − (v_i + ω_i × (a_i n)); v_n = v·n (> 0 separating),
  v_t = v − v_n n.
- normal: F_n = K_n δ^{3/2} − C_n v_n, K_n = (4/3)E*√R*, C_n = α √(m* K_n) δ^{1/4}; ``clamp`` → F_n ≥ 0.
- tangential state h (per pair) is projected on the tangent plane, then
  ``incremental``: h rescaled to its old length, s = h − k_t v_t Δt (h stores s);
  ``total``: ξ = h + v_t Δt, s = −k_t ξ (h stores ξ); k_t = 8 G* √(R* δ).
  C_t = ratio · C_n.  ``elastic`` cap: |s| > μ|F_n| → s scaled to μ|F_n| and F_t = s, else F_t = s − C_t v_t.
  ``total`` cap: F_t = s − C_t v_t scaled to μ|F_n| when larger; then s = F_t + C_t v_t.
- force on j: F_n n + F_t, on i: the opposite; torques T_i = (a_i n) × (−F_t), T_j = (−a_j n) × F_t.
- planes act on free bodies (finite mass) only, as a body at rest with infinite radius and mass, n = −normal.
- a pair of two non-free bodies (both masses infinite) exerts nothing; pairs out of contact have zero state.
"""
from __future__ import annotations

import itertools
import math

import numpy as np


def _reduced_mass(m_i: float, m_j: float) -> float:
    if math.isinf(m_i) and math.isinf(m_j):
        raise ValueError("both masses infinite")
    if math.isinf(m_j):
        return m_i
    if math.isinf(m_i):
        return m_j
    return m_i * m_j / (m_i + m_j)


def _reduced_radius(r_i: float, r_j: float) -> float:
    return r_i if math.isinf(r_j) else r_i * r_j / (r_i + r_j)


def minimum_image_vector(d: np.ndarray, lengths, periodic) -> np.ndarray:
    """The shortest of d + k L over images k ∈ {−1, 0, 1} on each periodic axis (positions inside the box)."""
    best = None
    shifts = [(-1, 0, 1) if periodic[a] else (0,) for a in range(3)]
    for k in itertools.product(*shifts):
        cand = d + np.asarray(k, float) * np.asarray(lengths, float)
        if best is None or cand @ cand < best @ best:
            best = cand
    return best


def brute_force_pairs(pos, radius, movable, lengths, periodic, skin):
    """Every pair i < j with |x_j − x_i| < r_i + r_j + skin (minimum image) and at least one free body:
    the obvious O(N²) twin of :func:`reference_engine.neighbours.build_pairs`."""
    n = len(pos)
    i, j = np.triu_indices(n, k=1)
    d = pos[j] - pos[i]
    for a in range(3):
        if periodic[a]:
            d[:, a] -= lengths[a] * np.round(d[:, a] / lengths[a])
    dist2 = np.einsum("ij,ij->i", d, d)
    keep = (dist2 < (radius[i] + radius[j] + skin) ** 2) & (movable[i] | movable[j])
    return i[keep], j[keep]


def contact_force(n, delta, r_i, r_j, m_i, m_j, v_i, v_j, w_i, w_j, h, *, e_star, g_star, alpha, mu, ct_ratio,
                  clamp, spring_total, cap_total, dt, friction, radius_arm=False, twist=False):
    """One contact.  Returns (F on j, torque on i, torque on j, new state h, capped?, |F_n| + |F_t|).

    radius_arm: the contact points' velocities with arms r (else r − δ/2, the torque arms); twist: the
    incremental spring's force turns by θ = ½Δt n·(ω_i + ω_j) about n, F ← F − F × θn (YADE's ScGeom::rotate)."""
    n = np.asarray(n, float)
    a_i = r_i - 0.5 * delta
    a_j = 0.0 if math.isinf(r_j) else r_j - 0.5 * delta   # a plane's contact point does not move
    b_i, b_j = (r_i, 0.0 if math.isinf(r_j) else r_j) if radius_arm else (a_i, a_j)
    v_ci = v_i + np.cross(w_i, b_i * n)
    v_cj = v_j + np.cross(w_j, -b_j * n)
    v = v_cj - v_ci
    v_n = float(v @ n)
    v_t = v - v_n * n
    r_star = _reduced_radius(r_i, r_j)
    k_n = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    f_n = k_n * delta ** 1.5
    c_n = 0.0
    if alpha is not None:
        c_n = alpha * math.sqrt(_reduced_mass(m_i, m_j) * k_n) * delta ** 0.25
        f_n = f_n - c_n * v_n
        if clamp:
            f_n = max(f_n, 0.0)
    f_t = np.zeros(3)
    new_h = np.zeros(3)
    sliding = False
    if friction:
        h = np.asarray(h, float)
        h_proj = h - (h @ n) * n
        k_t = 8.0 * g_star * math.sqrt(r_star * delta)
        if spring_total:
            xi = h_proj + v_t * dt
            s = -k_t * xi
        else:
            if np.linalg.norm(h_proj) > 0:
                h_proj = h_proj * (np.linalg.norm(h) / np.linalg.norm(h_proj))
            if twist:
                theta = 0.5 * dt * float(n @ (np.asarray(w_i, float) + np.asarray(w_j, float)))
                h_proj = h_proj - np.cross(h_proj, theta * n)
            s = h_proj - k_t * v_t * dt
        c_t = 0.0 if ct_ratio is None else ct_ratio * c_n
        limit = mu * abs(f_n)
        if cap_total:
            f_t = s - c_t * v_t
            if np.linalg.norm(f_t) > limit:
                sliding = True
                f_t = f_t * (limit / np.linalg.norm(f_t))
                s = f_t + c_t * v_t
        else:
            if np.linalg.norm(s) > limit:
                sliding = True
                s = s * (limit / np.linalg.norm(s))
                f_t = s
            else:
                f_t = s - c_t * v_t
        new_h = -s / k_t if spring_total else s
    f_j = f_n * n + f_t
    t_i = np.cross(a_i * n, -f_t)
    t_j = np.cross(-a_j * n, f_t)
    return f_j, t_i, t_j, new_h, sliding, abs(f_n) + float(np.linalg.norm(f_t))


def naive_forces(pos, vel, omega, radius, mass, mat, history, e_star, g_star, alpha, mu, ct_ratio, lengths,
                 periodic, plane_point, plane_normal, plane_mat, plane_history, clamp, spring_total, cap_total, dt,
                 radius_arm=False, twist=False):
    """Forces, torques and contact counts of all contacts, like ``compute_forces``.

    history: dict {(i, j): 3-vector} for i < j (missing = zero) or None (no friction); plane_history:
    dict {(i, q): 3-vector} or None.  alpha, ct_ratio, omega, plane_normal may be None (term absent).
    Returns a dict with force (N,3), torque (N,3), contacts (N,), history and plane_history (dicts of the
    contacts present, new state), scale (N,): per body the sum over its contacts of |F_n| + |F_t|, and
    sliding: the number of contacts at the Coulomb cap.
    """
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    n_bodies = len(pos)
    zero3 = np.zeros(3)
    w = np.zeros((n_bodies, 3)) if omega is None else np.asarray(omega, float)
    friction = history is not None
    force = np.zeros((n_bodies, 3))
    torque = np.zeros((n_bodies, 3))
    contacts = np.zeros(n_bodies, int)
    scale = np.zeros(n_bodies)
    new_history, new_plane_history = {}, {}
    sliding = 0
    for i in range(n_bodies):
        for j in range(i + 1, n_bodies):
            if math.isinf(mass[i]) and math.isinf(mass[j]):
                continue
            d = minimum_image_vector(pos[j] - pos[i], lengths, periodic)
            dist = float(np.linalg.norm(d))
            delta = radius[i] + radius[j] - dist
            if delta <= 0:
                continue
            ma, mb = mat[i], mat[j]
            f_j, t_i, t_j, h, capped, size = contact_force(
                d / dist, delta, radius[i], radius[j], mass[i], mass[j], vel[i], vel[j], w[i], w[j],
                history.get((i, j), zero3) if friction else zero3, e_star=e_star[ma, mb], g_star=g_star[ma, mb],
                alpha=None if alpha is None else alpha[ma, mb], mu=mu[ma, mb], ct_ratio=ct_ratio, clamp=clamp,
                spring_total=spring_total, cap_total=cap_total, dt=dt, friction=friction, radius_arm=radius_arm,
                twist=twist)
            force[j] += f_j
            force[i] -= f_j
            if omega is not None:
                torque[i] += t_i
                torque[j] += t_j
            contacts[i] += 1
            contacts[j] += 1
            scale[i] += size
            scale[j] += size
            sliding += capped
            if friction:
                new_history[(i, j)] = h
    if plane_normal is not None:
        for i in range(n_bodies):
            if math.isinf(mass[i]):
                continue
            for q in range(len(plane_normal)):
                normal = np.asarray(plane_normal[q], float)
                gap = float((pos[i] - np.asarray(plane_point[q], float)) @ normal)
                delta = radius[i] - gap
                if delta <= 0:
                    continue
                ma, mb = mat[i], plane_mat[q]
                f_j, t_i, _, h, capped, size = contact_force(
                    -normal, delta, radius[i], math.inf, mass[i], math.inf, vel[i], zero3, w[i], zero3,
                    plane_history.get((i, q), zero3) if friction else zero3, e_star=e_star[ma, mb],
                    g_star=g_star[ma, mb], alpha=None if alpha is None else alpha[ma, mb], mu=mu[ma, mb],
                    ct_ratio=ct_ratio, clamp=clamp, spring_total=spring_total, cap_total=cap_total, dt=dt,
                    friction=friction, radius_arm=radius_arm, twist=twist)
                force[i] -= f_j
                if omega is not None:
                    torque[i] += t_i
                contacts[i] += 1
                scale[i] += size
                sliding += capped
                if friction:
                    new_plane_history[(i, q)] = h
    return {"force": force, "torque": torque, "contacts": contacts, "history": new_history,
            "plane_history": new_plane_history, "scale": scale, "sliding": sliding}


def naive_run(n_steps, dt, pos, vel, omega, radius, mass, inertia, role, mat, gravity, tables, lengths, periodic,
              plane_point, plane_normal, plane_mat, clamp, spring_total, cap_total, friction, rotation,
              radius_arm=False, twist=False):
    """Velocity Verlet with :func:`naive_forces` (history kept per pair in dicts, never dropped while in contact).

    v += ½Δt(F/m + g), ω += ½Δt T/I (free); x += Δt v (free and kinematic); forces; v, ω += ½Δt … again.
    Returns (pos, vel, omega, contacts) after ``n_steps`` (contacts: each body's count in the last force
    evaluation); frozen bodies never move, kinematic ones keep their velocity.
    """
    pos, vel = np.array(pos, float), np.array(vel, float)
    omega = np.array(omega, float) if rotation else None
    free = np.asarray(role) == 0
    moving = np.asarray(role) != 1
    g = np.zeros(3) if gravity is None else np.asarray(gravity, float)
    hist, plane_hist = ({}, {}) if friction else (None, None)
    m_eff = np.where(free, mass, np.inf)
    counts = np.zeros(len(pos), int)

    def forces(advance_springs=True):
        nonlocal hist, plane_hist
        out = naive_forces(pos, vel, omega, radius, m_eff, mat, hist, tables["e_star"], tables["g_star"],
                           tables["alpha"], tables["mu"], tables["ct_ratio"], lengths, periodic, plane_point,
                           plane_normal, plane_mat, plane_hist, clamp, spring_total, cap_total, dt, radius_arm, twist)
        if friction and advance_springs:
            hist, plane_hist = out["history"], out["plane_history"]
        counts[:] = out["contacts"]
        return out["force"], out["torque"]

    def kick(f, t):
        vel[free] += 0.5 * dt * (f[free] / mass[free, None] + g)
        if omega is not None:
            omega[free] += 0.5 * dt * t[free] / inertia[free, None]

    f, t = forces(advance_springs=False)     # the t = 0 evaluation leaves the springs as they are
    for _ in range(n_steps):
        kick(f, t)
        pos[moving] += dt * vel[moving]
        f, t = forces()
        kick(f, t)
    return pos, vel, omega, counts
