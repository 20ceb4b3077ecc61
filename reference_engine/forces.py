"""The compiled contact-force kernel: assembles the pure terms of :mod:`reference_engine.contact`.

Effect elision: optional physics arrive as ``None`` and Numba prunes those branches at compile time, so the
machine code of a scene contains only the terms it needs —
  ``omega``/``torque`` None  → no rotation (no contact-point arms, no torques);
  ``history`` None           → no friction (no tangential spring, no history arrays at all);
  ``alpha`` None             → elastic (no damping term);
  ``ct_ratio`` None          → no tangential damping;
  ``planes`` None            → no planes.
The contact law's switches (clamp, spring type, cap, contact-point arm, twist) are constants of the Law's
type (:func:`switches`), so a switched-off branch leaves no code either.
The state travels in the named structures of :mod:`reference_engine.state` (Bodies, Pairs, Planes, Law, Box).
The pair loop (:func:`pair_block`) takes the list in chunks of :data:`CHUNK` entries, in four passes that meet
in one buffer, so that the physics of a chunk's contacts runs as a vectorised loop.  With one material the
list stores no per-pair constants: the vectorised pass computes them from the two bodies (:func:`listed_constants`).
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

from .contact import (coulomb_limit, damping_at_overlap, damping_prefactor, effective_mass, effective_radius,
                      hertz_normal_force, hertz_prefactor, mindlin_prefactor, mindlin_tangential_stiffness,
                      total_normal_force)
from .neighbours import nearest_image
from .state import Box, Law

# error_model="numpy": a division follows IEEE rules (inf, nan) instead of testing for zero and raising, which
# costs a branch per division in the inner loop (a non-finite state is caught by the blow-up check instead)
JIT = dict(cache=True, error_model="numpy")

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


def switches(law):
    """(clamp, spring_total, cap_total, radius_arm, twist) of a :class:`reference_engine.state.Law` as
    compile-time constants, read from the law's class (see ``Law``)."""
    return type(law).switches


@overload(switches, inline="always")
def _switches(law):
    key = tuple(law.instance_class.switches)
    return lambda law: key


__all__ = ["compute_forces", "contact_force", "velocity_arm", "twist_angle", "pair_constants", "plane_constants",
           "listed_constants", "listed_normal_stiffness",
           "pair_forces", "pair_forces_threaded", "pair_block",
           "plane_forces_on", "max_overlap_ratio", "JIT"]


def _contact_force_body(damped, friction, viscous_t):
    """The body of :func:`contact_force` with the present terms fixed: ``damped`` (damping not None),
    ``friction`` (h not None), ``viscous_t`` (ct_ratio not None).  Numba prunes the ``if`` on these
    closure constants before typing, so an absent term leaves no code and its None is never touched."""

    def contact_force_impl(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio,
                           clamp, spring_total, cap_total, dt, twist, h):
        vn = rvx * nx + rvy * ny + rvz * nz          # > 0 separating
        fn = hertz_normal_force(k_n, delta)
        c_n = 0.0
        if damped:
            c_n = damping_at_overlap(damping, delta)
            fn = total_normal_force(fn, -c_n * vn, clamp)
        tx = ty = tz = 0.0
        sx = sy = sz = 0.0
        if friction:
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
                if twist != 0.0:
                    # YADE's ScGeom::rotate: F ← F − F × (θ n), θ = ½Δt n·(ω_i + ω_j), the first-order turn
                    # of the stored force with the pair's spin about the normal (it does not keep |F|)
                    tw_x = ny * hz - nz * hy
                    tw_y = nz * hx - nx * hz
                    tw_z = nx * hy - ny * hx
                    hx += twist * tw_x
                    hy += twist * tw_y
                    hz += twist * tw_z
                sx = hx - k_t * vtx * dt
                sy = hy - k_t * vty * dt
                sz = hz - k_t * vtz * dt
            c_t = 0.0
            if viscous_t:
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
    return contact_force_impl


def contact_force_inline(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio, clamp,
                         spring_total, cap_total, dt, twist, h):
    """:func:`contact_force`, inlined into the compiled loops (see the overload below)."""


# inlined at Numba IR level: as an ordinary njit call LLVM keeps it out of line (it is large), so the pair loop
# paid a call with 17 arguments and 7 results per contact; the argument types fix which terms exist
@overload(contact_force_inline, inline="always", jit_options={"error_model": "numpy"})
def _contact_force_inline(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio, clamp,
                          spring_total, cap_total, dt, twist, h):
    return _contact_force_body(not isinstance(damping, types.NoneType), not isinstance(h, types.NoneType),
                               not isinstance(ct_ratio, types.NoneType))


@nb.njit(**JIT)
def contact_force(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio,
                  clamp, spring_total, cap_total, dt, twist, h):
    """Force on body j of one contact, from scalars only (no arrays: the call stays cheap).

    n: unit normal i → j; rv: velocity of j's contact point relative to i's; k_n: Hertz prefactor K_n;
    kt_prefactor: 8 G* √R*; damping: α √(m* K_n), None when elastic; ct_ratio: C_t/C_n (None: no
    tangential damping); twist: the angle θ = ½Δt n·(ω_i + ω_j) by which the incremental spring's stored
    force turns about n this step (YADE's ScGeom::rotate; 0 for none); h: the stored tangential state
    (3-tuple), None without friction.
    Returns (F_x, F_y, F_z, Ft_x, Ft_y, Ft_z, h_new): the total force on j, its tangential part and the new
    tangential state (None without friction).
    """
    return contact_force_inline(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor, damping, mu, ct_ratio, clamp,
                                spring_total, cap_total, dt, twist, h)


@nb.njit(**JIT)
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


@nb.njit(**JIT)
def velocity_arm(law, radius, deformed):
    """The arm of a contact point's rotational velocity ω × (arm n): the full radius r when
    ``law.radius_arm`` (LAMMPS pair_granular), else ``deformed`` = r − δ/2, the distance from the centre to
    the middle of the overlap (the torque arm, used by YADE and LIGGGHTS for both)."""
    radius_arm = switches(law)[3]
    return radius if radius_arm else deformed


@nb.njit(**JIT)
def twist_angle(law, wi, wj, nx, ny, nz):
    """θ = ½Δt n·(ω_i + ω_j): how far the pair turns about its normal in one step, by which YADE's
    ``ScGeom::rotate`` turns the stored shear force (``law.twist``); 0 without it or without rotation."""
    if wi is None:              # a lone ``is None`` test: Numba prunes it when there is no rotation
        return 0.0 * law.dt
    if switches(law)[4]:
        return 0.5 * law.dt * (nx * (wi[0] + wj[0]) + ny * (wi[1] + wj[1]) + nz * (wi[2] + wj[2]))
    return 0.0 * law.dt


@nb.njit(**JIT)
def _add3(values, k, x, y, z):
    """values[k] += (x, y, z); nothing when ``values`` is None (no rotation: no torque array)."""
    if values is not None:
        values[k, 0] += x
        values[k, 1] += y
        values[k, 2] += z


@nb.njit(**JIT)
def _forget(history, k):
    """An open contact loses its tangential state (written only when there is one, to spare memory traffic)."""
    if history is not None:
        if history[k, 0] != 0.0 or history[k, 1] != 0.0 or history[k, 2] != 0.0:
            history[k, 0] = 0.0
            history[k, 1] = 0.0
            history[k, 2] = 0.0


@nb.njit(**JIT)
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
        cn[k] = damping_prefactor(alpha[a, b], effective_mass(mass[i], mass[j]), kn[k])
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


def listed_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu):
    """The constants a Verlet list carries: (kn, kt, cn, mu, material, alpha) as the fields of ``state.Pairs``.

    With several materials, :func:`pair_constants` per entry, material and alpha None; with one, the per-entry
    arrays None, material = (E*, G*, μ) and alpha = (α,) (None: elastic) of its only pair: the pair loop
    computes each contact's constants from its bodies' radii and masses (bit for bit those of
    :func:`pair_constants`), so the list carries 4 numbers less per entry and a rebuild computes none."""
    if e_star.shape == (1, 1):
        material = np.array([e_star[0, 0], g_star[0, 0], mu[0, 0]], e_star.dtype)
        return None, None, None, None, material, None if alpha is None else alpha[0].copy()
    return (*pair_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu), None, None)


def listed_normal_stiffness(pairs, radius):
    """K_n = (4/3)E*√R* of every list entry (Eq. 2) as a float64 array, stored or (one material) computed."""
    if pairs.material is None:
        return pairs.kn.astype(np.float64)
    ri, rj = radius[pairs.i].astype(np.float64), radius[pairs.j].astype(np.float64)
    return 4.0 / 3.0 * float(pairs.material[0]) * np.sqrt(ri * rj / (ri + rj))


@nb.njit(**JIT)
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
            cn[row] = damping_prefactor(alpha[a, b], mass[i], kn[row]) if math.isfinite(mass[i]) else 0.0
            mu_p[row] = mu[a, b]
    return kn, kt, cn, mu_p


def plane_constants(radius, mass, mat, plane_mat, e_star, g_star, alpha, mu):
    """Per (particle, plane) constants, rows i·Q + q: K_n and 8G*√R* with R* = r, α√(m K_n) (or None), μ."""
    kn, kt, cn, mu_p = _plane_constants(radius, mass, mat, plane_mat, e_star, g_star,
                                        np.zeros_like(e_star) if alpha is None else alpha, mu)
    return kn, kt, (None if alpha is None else cn), mu_p


# The pair loop works on chunks of CHUNK listed pairs in four passes, so that the physics runs as a loop LLVM
# vectorises (several contacts per instruction): it cannot vectorise loads from rows chosen by an index (the j
# of each pair), and the scalar loop was bound by its ~250 instructions per contact, not by memory.  The
# passes meet in one buffer of rows of CHUNK slots (row r, slot m at r·CHUNK + m: constant distances between
# rows, so LLVM proves the rows independent without run-time checks).
CHUNK = 64
(_DX, _DY, _DZ, _RI, _RJ, _VX, _VY, _VZ, _WIX, _WIY, _WIZ, _WJX, _WJY, _WJZ, _KN, _KT, _CN, _MU, _MI, _MJ, _HX,
 _HY, _HZ, _FX, _FY, _FZ, _TIX, _TIY, _TIZ, _TJX, _TJY, _TJZ, _NHX, _NHY, _NHZ, _ROWS) = range(36)


def load3(buf, row, m, like):
    """Slots m of rows row, row + 1, row + 2 as a 3-tuple, or None when ``like`` is None (compile-time)."""


@overload(load3, inline="always")
def _load3(buf, row, m, like):
    if isinstance(like, types.NoneType):
        return lambda buf, row, m, like: None
    return lambda buf, row, m, like: (buf[row * CHUNK + m], buf[(row + 1) * CHUNK + m], buf[(row + 2) * CHUNK + m])


def load1(buf, row, m, like):
    """Slot m of row ``row``, or None when ``like`` is None (compile-time)."""


@overload(load1, inline="always")
def _load1(buf, row, m, like):
    if isinstance(like, types.NoneType):
        return lambda buf, row, m, like: None
    return lambda buf, row, m, like: buf[row * CHUNK + m]


def store1(buf, row, m, value):
    """Slot m of row ``row`` = value; nothing when ``value`` is None (compile-time)."""


@overload(store1, inline="always")
def _store1(buf, row, m, value):
    if isinstance(value, types.NoneType):
        return lambda buf, row, m, value: None

    def store(buf, row, m, value):
        buf[row * CHUNK + m] = value
    return store


def add3(acc, values):
    """acc + values componentwise (3-tuples); ``acc`` when ``values`` is None (compile-time)."""


@overload(add3, inline="always")
def _add3_tuple(acc, values):
    if isinstance(values, types.NoneType):
        return lambda acc, values: acc
    return lambda acc, values: (acc[0] + values[0], acc[1] + values[1], acc[2] + values[2])


def store3(buf, row, m, values):
    """Slots m of rows row … row + 2 = values; nothing when ``values`` is None (compile-time)."""


@overload(store3, inline="always")
def _store3(buf, row, m, values):
    if isinstance(values, types.NoneType):
        return lambda buf, row, m, values: None

    def store(buf, row, m, values):
        buf[row * CHUNK + m] = values[0]
        buf[(row + 1) * CHUNK + m] = values[1]
        buf[(row + 2) * CHUNK + m] = values[2]
    return store


def uniform_constants(material, alpha):
    """The one material's (E*, G*, α or None, μ) as scalars from ``Pairs.material`` and ``Pairs.alpha``, or
    None when the list stores its constants per entry (compile-time choice).  Kept as arrays in Pairs because
    a threaded loop's arguments cannot hold tuples."""


@overload(uniform_constants, inline="always")
def _uniform_constants(material, alpha):
    if isinstance(material, types.NoneType):
        return lambda material, alpha: None
    if isinstance(alpha, types.NoneType):
        return lambda material, alpha: (material[0], material[1], None, material[2])
    return lambda material, alpha: (material[0], material[1], alpha[0], material[2])


def gather_constants(buf, m, k, i, j, uniform, kn, kt, cn, mu, mass):
    """Pass 2's share of the contact constants, into slot m: the stored K_n, 8G*√R*, α√(m*K_n) and μ of list
    entry k, or with one material (``uniform``) only what pass 3 needs to compute them — the masses of i and
    j when the contact is damped, nothing when it is elastic (R* comes from the radii already in the buffer)."""


@overload(gather_constants, inline="always")
def _gather_constants(buf, m, k, i, j, uniform, kn, kt, cn, mu, mass):
    if isinstance(uniform, types.NoneType):
        def stored(buf, m, k, i, j, uniform, kn, kt, cn, mu, mass):
            buf[_KN * CHUNK + m] = kn[k]
            buf[_KT * CHUNK + m] = kt[k]
            store1(buf, _CN, m, entry(cn, k))
            buf[_MU * CHUNK + m] = mu[k]
        return stored
    if isinstance(uniform.types[2], types.NoneType):
        return lambda buf, m, k, i, j, uniform, kn, kt, cn, mu, mass: None

    def masses(buf, m, k, i, j, uniform, kn, kt, cn, mu, mass):
        buf[_MI * CHUNK + m] = mass[i]
        buf[_MJ * CHUNK + m] = mass[j]
    return masses


# contact.py's formulas inlined into Numba's IR: called as compiled functions they keep LLVM from vectorising
# pass 3's loop (measured: scalar code, 60 against 36 ns per contact)
_inlined = {f.__name__: nb.njit(inline="always", **JIT)(f.py_func) for f in
            (effective_radius, effective_mass, hertz_prefactor, mindlin_prefactor, damping_prefactor)}
_r_star, _m_star = _inlined["effective_radius"], _inlined["effective_mass"]
_kn_of, _kt_of, _cn_of = _inlined["hertz_prefactor"], _inlined["mindlin_prefactor"], _inlined["damping_prefactor"]


def batch_constants(buf, m, ri, rj, uniform, cn):
    """Pass 3's contact constants of slot m: (K_n, 8G*√R*, α√(m*K_n) or None (elastic), μ) — read from the
    buffer, or with one material (``uniform`` = (E*, G*, α, μ)) computed from R* = r_i r_j/(r_i + r_j) and
    m* as :func:`pair_constants` computes them (Eqs. 2, 3, 5), rounded to the buffer's precision as a
    stored constant is, so both give the same bits."""


@overload(batch_constants, inline="always")
def _batch_constants(buf, m, ri, rj, uniform, cn):
    if isinstance(uniform, types.NoneType):
        return lambda buf, m, ri, rj, uniform, cn: (buf[_KN * CHUNK + m], buf[_KT * CHUNK + m],
                                                     load1(buf, _CN, m, cn), buf[_MU * CHUNK + m])
    real = nb.np.numpy_support.as_dtype(buf.dtype).type
    if isinstance(uniform.types[2], types.NoneType):
        def elastic(buf, m, ri, rj, uniform, cn):
            r_star = _r_star(ri, rj)
            return real(_kn_of(uniform[0], r_star)), real(_kt_of(uniform[1], r_star)), None, real(uniform[3])
        return elastic

    def damped(buf, m, ri, rj, uniform, cn):
        r_star = _r_star(ri, rj)
        k_n = real(_kn_of(uniform[0], r_star))
        m_star = _m_star(buf[_MI * CHUNK + m], buf[_MJ * CHUNK + m])
        return k_n, real(_kt_of(uniform[1], r_star)), real(_cn_of(uniform[2], m_star, k_n)), real(uniform[3])
    return damped


def to_forget(flags, k, touching):
    """1 when entry k's tangential state must be forgotten now, else 0: without contact flags (None) every
    entry apart; with them only one whose contact has just opened (its flag set, not touching now), and the
    flag is set to ``touching`` (compile-time choice by the type of ``flags``)."""


@overload(to_forget, inline="always")
def _to_forget(flags, k, touching):
    if isinstance(flags, types.NoneType):
        return lambda flags, k, touching: 1 - touching

    def opened(flags, k, touching):
        was = flags[k]
        flags[k] = touching
        return was & (1 - touching)
    return opened


@nb.njit(**JIT)
def pair_separation(pos, radius, i, j, lx, ly, lz, px, py, pz):
    """(dx, dy, dz, r_i, r_j, touching): x_j − x_i at the nearest periodic image, the radii, and whether the
    spheres overlap, |x_j − x_i|² < (r_i + r_j)² (δ > 0 without a square root).  The one contact test of the
    force pass (:func:`_select_contacts`) and of :func:`count_contacts`.  Box lengths and periodic flags come as
    scalars, not a (3,) array of half lengths: the caller reads them once per chunk, and an array is an allocation."""
    dx = nearest_image(pos[j, 0] - pos[i, 0], lx, 0.5 * lx, px)
    dy = nearest_image(pos[j, 1] - pos[i, 1], ly, 0.5 * ly, py)
    dz = nearest_image(pos[j, 2] - pos[i, 2], lz, 0.5 * lz, pz)
    ri = radius[i]
    rj = radius[j]
    rsum = ri + rj
    return dx, dy, dz, ri, rj, dx * dx + dy * dy + dz * dz < rsum * rsum


@nb.njit(**JIT)
def _select_contacts(first, last, bodies, pairs, box, buf, slot):
    """Pass 1 over list entries first ≤ k < last (at most CHUNK): the entries in contact get the next slots
    m (slot[m] = k) with their separation x_j − x_i and radii; the others' tangential state is forgotten.
    Returns the number of contacts.  Branch-free selection: whether a listed pair touches is a coin toss
    (about half of them do), which a branch would mispredict half the time.

    With ``pairs.in_contact`` only the entries whose contact has just opened (flag set, not touching now)
    are forgotten — a few per chunk — instead of reading the state of every entry apart to find the few that
    are not zero: the same states, without half the list's history rows passing through the cache."""
    pos, radius, history, flags = bodies.pos, bodies.radius, pairs.history, pairs.in_contact
    lx, ly, lz = box.lengths[0], box.lengths[1], box.lengths[2]
    px, py, pz = box.periodic[0], box.periodic[1], box.periodic[2]
    m = 0
    apart = CHUNK               # the entries out of contact fill ``slot`` from the end
    for k in range(first, last):
        i = pairs.i[k]
        j = pairs.j[k]
        dx, dy, dz, ri, rj, touching = pair_separation(pos, radius, i, j, lx, ly, lz, px, py, pz)
        buf[_DX * CHUNK + m] = dx
        buf[_DY * CHUNK + m] = dy
        buf[_DZ * CHUNK + m] = dz
        buf[_RI * CHUNK + m] = ri
        buf[_RJ * CHUNK + m] = rj
        slot[m] = k
        slot[apart - 1] = k
        m += touching
        apart -= to_forget(flags, k, touching)
    if history is not None:
        for q in range(apart, CHUNK):
            _forget(history, slot[q])
    return m


@nb.njit(**JIT)
def _gather_contacts(count, bodies, pairs, uniform, buf, slot):
    """Pass 2: the rest of what the physics of contacts 0 ≤ m < count needs — v_j − v_i, ω_i, ω_j, the
    pair's constants (or with one material, ``uniform``, what computes them) and tangential state (rows
    absent with their terms)."""
    vel, omega = bodies.vel, bodies.omega
    for m in range(count):
        k = slot[m]
        i = pairs.i[k]
        j = pairs.j[k]
        buf[_VX * CHUNK + m] = vel[j, 0] - vel[i, 0]
        buf[_VY * CHUNK + m] = vel[j, 1] - vel[i, 1]
        buf[_VZ * CHUNK + m] = vel[j, 2] - vel[i, 2]
        store3(buf, _WIX, m, row3(omega, i))
        store3(buf, _WJX, m, row3(omega, j))
        gather_constants(buf, m, k, i, j, uniform, pairs.kn, pairs.kt, pairs.cn, pairs.mu, bodies.mass)
        store3(buf, _HX, m, row3(pairs.history, k))


@nb.njit(**JIT)
def _contact_batch(count, buf, law, omega, uniform, cn, history):
    """Pass 3: the contact forces of slots 0 ≤ m < count, from the buffer into the buffer — only scalars and
    rows of one array, so LLVM vectorises it.  ``omega``, ``cn``, ``history`` only say (by their type) which
    terms exist.  Writes the force on j, the torques on i and j ((arm_i n) × (−F_t), (−arm_j n) × F_t) and the
    new tangential state.  ``uniform`` and ``cn`` say where the contact constants come from (see
    :func:`batch_constants`)."""
    clamp, spring_total, cap_total = switches(law)[:3]
    for m in range(count):
        dx, dy, dz = buf[_DX * CHUNK + m], buf[_DY * CHUNK + m], buf[_DZ * CHUNK + m]
        ri, rj = buf[_RI * CHUNK + m], buf[_RJ * CHUNK + m]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        delta = ri + rj - dist
        inv = 1.0 / dist
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        arm_i = ri - 0.5 * delta
        arm_j = rj - 0.5 * delta
        wi, wj = load3(buf, _WIX, m, omega), load3(buf, _WJX, m, omega)
        zero = 0.0 * dx
        rvx, rvy, rvz = relative_velocity((zero, zero, zero), load3(buf, _VX, m, dx), wi, wj, nx, ny, nz,
                                          velocity_arm(law, ri, arm_i), velocity_arm(law, rj, arm_j))
        k_n, kt_prefactor, damping, mu = batch_constants(buf, m, ri, rj, uniform, cn)
        fx, fy, fz, tx, ty, tz, h = contact_force_inline(nx, ny, nz, delta, rvx, rvy, rvz, k_n, kt_prefactor,
                                                         damping, mu, law.ct_ratio, clamp, spring_total, cap_total, law.dt,
                                                         twist_angle(law, wi, wj, nx, ny, nz),
                                                         load3(buf, _HX, m, history))
        buf[_FX * CHUNK + m] = fx
        buf[_FY * CHUNK + m] = fy
        buf[_FZ * CHUNK + m] = fz
        if omega is not None:
            cx = ny * tz - nz * ty
            cy = nz * tx - nx * tz
            cz = nx * ty - ny * tx
            store3(buf, _TIX, m, (-arm_i * cx, -arm_i * cy, -arm_i * cz))
            store3(buf, _TJX, m, (-arm_j * cx, -arm_j * cy, -arm_j * cz))
        store3(buf, _NHX, m, h)


@nb.njit(**JIT)
def _add_contacts(count, bodies, pairs, buf, slot, run, cur):
    """Pass 4: add the forces of slots 0 ≤ m < count to the bodies and store the new tangential states.

    The list is sorted by i, so i's share (−F on i, its torque) is summed over its run of entries and written
    once, j's share goes straight to memory.  A run may go on in the next chunk: ``cur`` is the body of the
    open run, ``run`` its partial sums (F, T); returns the body of the open run.  Contacts are not counted
    here: nothing in the dynamics reads the counts (:func:`count_contacts` gives them when a sample asks)."""
    force, torque = bodies.force, bodies.torque
    fix, fiy, fiz, tix, tiy, tiz = run[0], run[1], run[2], run[3], run[4], run[5]
    for m in range(count):
        k = slot[m]
        i = pairs.i[k]
        if i != cur:
            if cur >= 0:
                force[cur, 0] += fix
                force[cur, 1] += fiy
                force[cur, 2] += fiz
                _add3(torque, cur, tix, tiy, tiz)
            cur = i
            fix = fiy = fiz = tix = tiy = tiz = 0.0 * fix
        j = pairs.j[k]
        fx, fy, fz = buf[_FX * CHUNK + m], buf[_FY * CHUNK + m], buf[_FZ * CHUNK + m]
        fix -= fx
        fiy -= fy
        fiz -= fz
        force[j, 0] += fx
        force[j, 1] += fy
        force[j, 2] += fz
        tix, tiy, tiz = add3((tix, tiy, tiz), load3(buf, _TIX, m, torque))
        put3(torque, j, add3(row3(torque, j), load3(buf, _TJX, m, torque)))
        put3(pairs.history, k, load3(buf, _NHX, m, pairs.history))
    run[0], run[1], run[2], run[3], run[4], run[5] = fix, fiy, fiz, tix, tiy, tiz
    return cur


@nb.njit(**JIT)
def pair_block(first, last, bodies, pairs, law, box):
    """Add the forces of list entries ``first`` ≤ k < ``last`` that are in contact, chunk by chunk (the four
    passes above; the sums are those of one pass over the entries in list order).  Positions on periodic
    axes must lie within 1.5 box lengths of each other (``wrap_positions`` at rebuild)."""
    dtype = bodies.pos.dtype
    buf = np.empty(_ROWS * CHUNK, dtype)
    slot = np.empty(CHUNK, np.int64)
    run = np.zeros(6, dtype)                  # the open run's −F on i and torque on i
    cur = -1
    uniform = uniform_constants(pairs.material, pairs.alpha)
    for start in range(first, last, CHUNK):
        count = _select_contacts(start, min(start + CHUNK, last), bodies, pairs, box, buf, slot)
        _gather_contacts(count, bodies, pairs, uniform, buf, slot)
        _contact_batch(count, buf, law, bodies.omega, uniform, pairs.cn, pairs.history)
        cur = _add_contacts(count, bodies, pairs, buf, slot, run, cur)
    close_run(bodies, run, cur)


@nb.njit(**JIT)
def close_run(bodies, run, cur):
    """Add the open run's sums (``run``: −F on i, torque on i) to body ``cur`` (none: cur < 0), when the list
    ends — the last write of pass 4 (``_add_contacts``)."""
    if cur >= 0:
        bodies.force[cur, 0] += run[0]
        bodies.force[cur, 1] += run[1]
        bodies.force[cur, 2] += run[2]
        _add3(bodies.torque, cur, run[3], run[4], run[5])


@nb.njit(**JIT)
def pair_forces(bodies, pairs, law, box):
    """Add the forces of every listed pair in contact (onto zeroed or partial accumulators), on one thread."""
    pair_block(0, pairs.i.shape[0], bodies, pairs, law, box)


@nb.njit(cache=True, error_model="numpy", parallel=True)
def pair_forces_threaded(bodies, pairs, law, box):
    """:func:`pair_forces` on T threads, T slabs (``pairs.blocks``, see ``neighbours.slab_order``).

    Each thread takes the pairs inside one slab — they touch disjoint bodies, so no two threads write the
    same memory and no per-thread copies of the force arrays are needed — then one thread the pairs across
    slabs.  The sums are in a fixed order for a given T (bit-reproducible), another order than with another T.
    A separate function, so that single-thread runs never compile the threaded code.
    """
    n_threads = pairs.blocks.shape[0] - 2
    for t in nb.prange(n_threads):
        pair_block(pairs.blocks[t], pairs.blocks[t + 1], bodies, pairs, law, box)
    pair_block(pairs.blocks[n_threads], pairs.blocks[n_threads + 1], bodies, pairs, law, box)


@nb.njit(**JIT)
def plane_overlap(pos, radius, i, normal, point, q):
    """(n_x, n_y, n_z, δ) of sphere i against plane q: n = −(the plane's normal), pointing from the grain into
    the plane as for a pair, and δ = r_i − (x_i − p_q)·normal_q (in contact when δ > 0).  The one plane test of
    :func:`plane_forces_on` and :func:`count_contacts`."""
    nx, ny, nz = -normal[q, 0], -normal[q, 1], -normal[q, 2]
    gap = -((pos[i, 0] - point[q, 0]) * nx + (pos[i, 1] - point[q, 1]) * ny + (pos[i, 2] - point[q, 2]) * nz)
    return nx, ny, nz, radius[i] - gap


@nb.njit(**JIT)
def plane_forces_on(i, bodies, planes, law):
    """Add the sphere–plane forces on body ``i`` (free grains only): the plane plays j, at rest, R* = r, m* = m."""
    pos, vel, omega, radius = bodies.pos, bodies.vel, bodies.omega, bodies.radius
    normal, point, history = planes.normal, planes.point, planes.history
    nplanes = normal.shape[0]
    for q in range(nplanes):
        nx, ny, nz, delta = plane_overlap(pos, radius, i, normal, point, q)
        row = i * nplanes + q
        if delta <= 0.0:
            _forget(history, row)
            continue
        arm_i = radius[i] - 0.5 * delta
        rest = (0.0, 0.0, 0.0)
        wi = row3(omega, i)
        rvx, rvy, rvz = relative_velocity(row3(vel, i), rest, wi, rest, nx, ny, nz,
                                          velocity_arm(law, radius[i], arm_i), 0.0)
        clamp, spring_total, cap_total = switches(law)[:3]
        fx, fy, fz, tx, ty, tz, h = contact_force_inline(nx, ny, nz, delta, rvx, rvy, rvz, planes.kn[row], planes.kt[row],
                                                  entry(planes.cn, row), planes.mu[row], law.ct_ratio, clamp,
                                                  spring_total, cap_total, law.dt,
                                                  twist_angle(law, wi, rest, nx, ny, nz), row3(history, row))
        put3(history, row, h)
        bodies.force[i, 0] -= fx
        bodies.force[i, 1] -= fy
        bodies.force[i, 2] -= fz
        cx = ny * tz - nz * ty
        cy = nz * tx - nx * tz
        cz = nx * ty - ny * tx
        _add3(bodies.torque, i, -arm_i * cx, -arm_i * cy, -arm_i * cz)


@nb.njit(**JIT)
def all_plane_forces(bodies, planes, law):
    """:func:`plane_forces_on` for every free body (frozen and kinematic ones ignore fixed planes)."""
    for i in range(bodies.pos.shape[0]):
        if bodies.role[i] == 0:
            plane_forces_on(i, bodies, planes, law)


@nb.njit(**JIT)
def count_contacts(bodies, pairs, planes, box):
    """``bodies.contacts`` ← each body's number of contacts at the current positions: the listed pairs that
    touch (one for each of the two bodies, whatever their roles) and the planes a free grain touches — the
    contacts whose forces the force pass sums, by the same tests (:func:`pair_separation`, :func:`plane_overlap`).

    Counted when a sample or a checkpoint asks, not in the force pass: nothing in the dynamics reads the
    counts, and counting them at every step cost 4–6 % of the pair loop at 52 000 grains."""
    pos, radius, contacts = bodies.pos, bodies.radius, bodies.contacts
    lx, ly, lz = box.lengths[0], box.lengths[1], box.lengths[2]
    px, py, pz = box.periodic[0], box.periodic[1], box.periodic[2]
    contacts[:] = 0
    for k in range(pairs.i.shape[0]):
        i, j = pairs.i[k], pairs.j[k]
        if pair_separation(pos, radius, i, j, lx, ly, lz, px, py, pz)[5]:
            contacts[i] += 1
            contacts[j] += 1
    if planes is not None:
        for i in range(pos.shape[0]):
            if bodies.role[i] == 0:
                for q in range(planes.normal.shape[0]):
                    if plane_overlap(pos, radius, i, planes.normal, planes.point, q)[3] > 0.0:
                        contacts[i] += 1


@nb.njit(**JIT)
def max_overlap_ratio(bodies, pairs, box):
    """max over listed pairs in contact of δ / min(r_i, r_j) (0 without contacts): the blow-up check's overlap."""
    pos, radius, lengths, periodic = bodies.pos, bodies.radius, box.lengths, box.periodic
    half = 0.5 * lengths
    worst = 0.0
    for k in range(pairs.i.shape[0]):
        i, j = pairs.i[k], pairs.j[k]
        d2 = 0.0
        for a in range(3):
            d = nearest_image(pos[j, a] - pos[i, a], lengths[a], half[a], periodic[a])
            d2 += d * d
        delta = radius[i] + radius[j] - math.sqrt(d2)
        if delta > 0.0:
            worst = max(worst, delta / min(radius[i], radius[j]))
    return worst


def compute_forces(pos, vel, omega, radius, mass, mat, pair_i, pair_j, history,
                   e_star, g_star, alpha, mu, ct_ratio, lengths, periodic,
                   plane_point, plane_normal, plane_mat, plane_history,
                   clamp, spring_total, cap_total, dt, force, torque, contacts, radius_arm=False, twist=False):
    """Zero and fill ``force`` (and ``torque``, ``contacts``) with all contact forces; gravity is not included.

    The one-call form of the constants + :func:`pair_forces` + :func:`plane_forces_on` (the integrator keeps
    the constants between list rebuilds instead).  ``pair_i`` must be sorted (ascending i).
    mass: per-particle mass, +inf for frozen and kinematic bodies (so m* is the free body's mass).
    e_star, g_star, mu (nmat, nmat) and alpha (nmat, nmat) or None: material-pair tables.
    history (P, 3) or None: tangential state per listed pair (reset to 0 when a contact opens).
    plane_point (Q,3), plane_normal (Q,3) or None, plane_mat (Q,), plane_history (N·Q, 3) or None
    (row i·Q + q; None whenever ``history`` is None).  radius_arm, twist: the Law switches of the same names.
    """
    from .state import Bodies, Pairs, Planes, contact_flags

    force[:] = 0.0
    contacts[:] = 0
    if torque is not None:
        torque[:] = 0.0
    dtype = pos.dtype.type
    role = np.where(np.isfinite(mass), 0, 1).astype(np.int64)
    bodies = Bodies(pos, vel, omega, radius, mass, None, None, role, force, torque, contacts, None)
    box = Box(np.asarray(lengths, pos.dtype), np.asarray(periodic, np.bool_))
    law = Law(None if ct_ratio is None else dtype(ct_ratio), bool(clamp), bool(spring_total), bool(cap_total),
              bool(radius_arm), bool(twist), dtype(dt))
    pair_i = np.asarray(pair_i, np.int32)
    pair_j = np.asarray(pair_j, np.int32)
    kn, kt, cn, mu_p, one, one_alpha = listed_constants(pair_i, pair_j, radius, mass, mat, e_star, g_star, alpha, mu)
    pairs = Pairs(pair_i, pair_j, kn, kt, cn, mu_p, one, one_alpha, history, contact_flags(history),
                  np.array([0, len(pair_i), len(pair_i)], np.int64), pos, dtype(0.0))
    pair_forces(bodies, pairs, law, box)
    planes = None
    if plane_normal is not None:
        pkn, pkt, pcn, pmu = plane_constants(radius, mass, mat, plane_mat, e_star, g_star, alpha, mu)
        planes = Planes(np.asarray(plane_point, pos.dtype), np.asarray(plane_normal, pos.dtype),
                        pkn, pkt, pcn, pmu, plane_history)
        all_plane_forces(bodies, planes, law)
    count_contacts(bodies, pairs, planes, box)
