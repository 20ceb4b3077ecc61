"""Closed-form references for contacts and collisions (Hertz 1882; Tsuji et al. 1992 damping; rigid-body
impulse theory; Mindlin 1949 spring with a Coulomb cap).

All in SI units.  ``e_star``/``r_star``/``m_star`` are the effective modulus, radius and mass of the pair
(for a sphere on a rigid plane, R* = r and m* = m).  The damped-Hertz ODE is integrated by
:func:`reference_engine.damping.solve_damped_hertz`, the same solver that maps restitution to α, so the
references and the engines' damping constant come from one integration.

- :func:`hertz_impact`: elastic impact peak values (closed form).
- :func:`damped_hertz` / :func:`damped_hertz_curve`: the scaled damped impact and its dimensional curve.
- :class:`ImpactReduction`: one contact reduced to a damped-Hertz impact (a head-on pair, or the frozen layer
  of :func:`layer_reduction`); its :meth:`~ImpactReduction.reference` values and its
  :meth:`~ImpactReduction.curve` come from the same reduction, so a figure draws what its check uses.
- :func:`contact_history`: the Mindlin spring with Coulomb cap along a prescribed path, step by step.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reference_engine.damping import ODE_START, alpha_from_restitution, solve_damped_hertz

__all__ = ["HERTZ_CONTACT_TIME_CONSTANT", "HertzImpact", "hertz_impact", "sliding_tangential_restitution",
           "sliding_spin", "sliding_threshold_tan", "DampedHertz", "damped_hertz", "damped_hertz_curve", "alpha_for",
           "ImpactReduction", "headon_reduction", "LAYER_COS_PHI", "layer_reduction", "contact_history"]

HERTZ_CONTACT_TIME_CONSTANT = 2.943275184   # t_c = C δ_max / v₀ = 2·(2/5)·B(2/5, 1/2)


@dataclass(frozen=True)
class HertzImpact:
    """Elastic Hertz impact of approach speed v₀: max overlap, peak force and contact time."""
    max_overlap: float
    peak_force: float
    contact_time: float


def hertz_impact(e_star: float, r_star: float, m_star: float, speed: float) -> HertzImpact:
    """δ_max = (15 m* v²/(16 E* √R*))^{2/5};  F_max = (4/3)E*√R* δ_max^{3/2};  t_c = 2.9433 δ_max/v."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    d = (15.0 * m_star * speed ** 2 / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    return HertzImpact(d, k * d ** 1.5, HERTZ_CONTACT_TIME_CONSTANT * d / speed)


def sliding_tangential_restitution(mu: float, e: float, impact_angle_deg: float) -> float:
    """Gross sliding throughout the impact: e_t = v_t'/v_t = 1 − μ(1+e)/tan θ (θ from the normal)."""
    return 1.0 - mu * (1.0 + e) / math.tan(math.radians(impact_angle_deg))


def sliding_spin(mu: float, e: float, normal_speed: float, radius: float, mass_ratio: float = 1.0) -> float:
    """|ω| after a gross-sliding impact: R ω = 2.5 μ (1+e) V_n (m*/m); mass_ratio = m*/m (1 for a plane)."""
    return 2.5 * mu * (1.0 + e) * normal_speed * mass_ratio / radius


def sliding_threshold_tan(mu: float, e: float, kappa: float = 3.5) -> float:
    """tan θ above which a sphere slides for the whole impact, rigid-body estimate (1 + 1/(2/5)) μ(1+e)."""
    return kappa * mu * (1.0 + e)


# ----------------------------------------------------------------------------------------- damped Hertz
@dataclass(frozen=True)
class DampedHertz:
    """Scaled damped-Hertz impact X'' = −F, F = X^{3/2} + α X^{1/4} X' (clamped: F ≥ 0), X(0)=0, X'(0)=1.

    Lengths in x₀ = (m* v²/K)^{2/5}, times in x₀/v, forces in K x₀^{3/2} (K = (4/3)E*√R*)."""
    max_overlap: float
    peak_force: float
    contact_time: float       #: while X > 0
    restitution: float


def _solve(alpha: float, end_rule: str):
    """(dense solution, end time, (X, X') at the end) of the scaled impact; ValueError when over-damped."""
    sol = solve_damped_hertz(alpha, end_rule, dense_output=True)
    if sol.status != 1:
        raise ValueError(f"alpha = {alpha}: the damped impact does not end (over-damped)")
    return sol, float(sol.t[-1]), (float(sol.y[0, -1]), float(sol.y[1, -1]))


def _scaled_force(x, v, alpha: float, end_rule: str):
    """F = X₊^{3/2} + α X₊^{1/4} X' (X₊ = max(X, 0)), clamped at 0 under the ``clamped`` rule."""
    xp = np.maximum(x, 0.0)
    force = xp ** 1.5 + alpha * xp ** 0.25 * v
    return np.maximum(force, 0.0) if end_rule == "clamped" else force


@functools.lru_cache(maxsize=64)
def damped_hertz(alpha: float, end_rule: str = "clamped") -> DampedHertz:
    """Peak overlap, peak total force, overlap time and restitution of the scaled damped-Hertz impact.

    The peaks are refined by a bounded scalar minimisation around the best of 20 001 dense-output samples.
    Clamped rule: once F reaches 0 the bodies separate force-free and X decreases linearly to 0, which
    adds X(end)/(−X'(end)) to the contact time."""
    from scipy.optimize import minimize_scalar

    sol, t_f, state = _solve(alpha, end_rule)
    grid = np.linspace(0.0, t_f, 20001)
    x, v = sol.sol(grid)
    force = _scaled_force(x, v, alpha, "free")
    k = int(np.argmax(force))

    def neg_force(t):
        xx, vv = sol.sol(t)
        return -float(_scaled_force(xx, vv, alpha, "free"))

    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    peak_f = -minimize_scalar(neg_force, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}).fun
    kx = int(np.argmax(x))
    lo, hi = grid[max(kx - 1, 0)], grid[min(kx + 1, len(grid) - 1)]
    peak_x = -minimize_scalar(lambda t: -sol.sol(t)[0], bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-13}).fun
    x_end, v_end = state
    contact = t_f + (x_end / -v_end if x_end > 0 and v_end < 0 else 0.0)
    return DampedHertz(float(peak_x), float(max(peak_f, force[k])), float(contact), float(-v_end))


def damped_hertz_curve(e_star: float, r_star: float, m_star: float, speed: float, alpha: float,
                       end_rule: str = "clamped", points: int = 400) -> pd.DataFrame:
    """Dimensional closed-form curve (time, overlap, force) of a damped (α > 0) or elastic (α = 0) impact.

    The scaled solution of :func:`solve_damped_hertz` with x₀ = (m* v²/K)^{2/5}, t₀ = x₀/v, F₀ = K x₀^{3/2},
    K = (4/3)E*√R*; after a clamped end the overlap closes force-free at the final speed."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    x0 = (m_star * speed ** 2 / k) ** 0.4
    t0, f0 = x0 / speed, k * x0 ** 1.5
    sol, t_f, (x_end, v_end) = _solve(alpha, end_rule)
    tau = np.linspace(ODE_START, t_f, points)
    x, v = sol.sol(tau)
    force = _scaled_force(x, v, alpha, end_rule)
    if x_end > 0 and v_end < 0:     # force-free separation after a clamped end
        tail = np.linspace(t_f, t_f + x_end / -v_end, 20)[1:]
        tau = np.concatenate([tau, tail])
        x = np.concatenate([x, x_end + v_end * (tail - t_f)])
        force = np.concatenate([force, np.zeros(len(tail))])
    import pandas as pd

    return pd.DataFrame({"time": tau * t0, "overlap": x * x0, "force": force * f0})


def alpha_for(restitution: float, end_rule: str) -> float:
    """Tsuji α of ``restitution`` under ``end_rule`` (0 for an elastic contact, e = 1)."""
    return alpha_from_restitution(restitution, end_rule) if restitution < 1.0 else 0.0


@dataclass(frozen=True)
class ImpactReduction:
    """A contact reduced to one damped-Hertz impact of (E*, R*, m*) at normal speed v with damping α.

    ``force_factor`` maps the reduced contact force to the measured one (1 for a single contact; 4 cos φ for
    four contacts at angle φ whose vertical components add), ``basis`` says where the reduction comes from.
    :meth:`reference` and :meth:`curve` share it, so a check and its figure cannot disagree."""
    e_star: float
    r_star: float
    m_star: float
    speed: float
    alpha: float = 0.0
    end_rule: str = "clamped"
    force_factor: float = 1.0
    basis: str = ""

    def reference(self) -> dict[str, float]:
        """peak_force, max_overlap, contact_time and restitution of the reduced impact.

        Elastic (α = 0): the Hertz closed form (:func:`hertz_impact`); damped: the scaled ODE
        (:func:`damped_hertz`) in x₀ = (m* v²/K)^{2/5}, x₀/v and K x₀^{3/2}."""
        if self.alpha == 0.0:
            h = hertz_impact(self.e_star, self.r_star, self.m_star, self.speed)
            return {"peak_force": self.force_factor * h.peak_force, "max_overlap": h.max_overlap,
                    "contact_time": h.contact_time, "restitution": 1.0}
        k = 4.0 / 3.0 * self.e_star * math.sqrt(self.r_star)
        x0 = (self.m_star * self.speed ** 2 / k) ** 0.4
        s = damped_hertz(self.alpha, self.end_rule)
        return {"peak_force": self.force_factor * s.peak_force * k * x0 ** 1.5, "max_overlap": s.max_overlap * x0,
                "contact_time": s.contact_time * x0 / self.speed, "restitution": s.restitution}

    def curve(self, points: int = 400) -> pd.DataFrame:
        """time, overlap and measured force (× ``force_factor``) of the reduced impact (:func:`damped_hertz_curve`)."""
        cf = damped_hertz_curve(self.e_star, self.r_star, self.m_star, self.speed, self.alpha, self.end_rule, points)
        cf["force"] *= self.force_factor
        return cf


def headon_reduction(e_star: float, r_star: float, m_star: float, speed: float, restitution: float = 1.0,
                     end_rule: str = "clamped", basis: str = "") -> ImpactReduction:
    """A single contact: the damped-Hertz impact of (E*, R*, m*) at ``speed`` with α of ``restitution``."""
    return ImpactReduction(e_star, r_star, m_star, speed, alpha_for(restitution, end_rule), end_rule, 1.0, basis)


#: the layer's contacts make 45° with the vertical (a sphere of radius r in the hollow of four touching
#: spheres of radius r centred at (±r, ±r, 0)); cos φ = 1/√2
LAYER_COS_PHI = 1.0 / math.sqrt(2.0)


def layer_reduction(e_star: float, r_star: float, mass: float, speed: float, restitution: float = 1.0,
                    end_rule: str = "clamped") -> ImpactReduction:
    """A free sphere of ``mass`` falling at ``speed`` into the hollow of a 2×2 layer of frozen grains.

    With δ ≈ Δ cos φ (Δ the penetration along the fall; terms of order δ/r neglected) the four contacts give
      m δ̈ = −4 cos²φ (K δ^{3/2} + α √(m K) δ^{1/4} δ̇)     (each contact damps with the free sphere's mass m),
    the damped-Hertz impact with m_eff = m/(4 cos²φ) = m/2, approach speed v cos φ and α_eff = α √(m/m_eff)
    = √2 α; the vertical force on the sphere is 4 cos φ times one contact's.  So the layer's restitution is
    that of √2 α, not e: a check of the mass each engine puts in the damping."""
    m_eff = mass / (4.0 * LAYER_COS_PHI ** 2)
    alpha = alpha_for(restitution, end_rule) * math.sqrt(mass / m_eff)
    return ImpactReduction(e_star, r_star, m_eff, speed * LAYER_COS_PHI, alpha, end_rule, 4.0 * LAYER_COS_PHI,
                           f"four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha ({end_rule})")


# ----------------------------------------------------------------------------------------- contact history
def _integrate(delta, normal, rv, k_n, kt_prefactor, damping, mu, ct_ratio, clamp, spring, cap, dt, twist=None):
    n_steps = len(delta)
    fn_el = np.zeros(n_steps)
    fn_d = np.zeros(n_steps)
    fn = np.zeros(n_steps)
    ft = np.zeros((n_steps, 3))
    xi_out = np.zeros((n_steps, 3))
    sliding = np.zeros(n_steps, bool)
    h = [0.0, 0.0, 0.0]          # elastic force (incremental) or ξ (total)
    total = spring == "total"
    for k in range(n_steps):
        dl = float(delta[k])
        if dl <= 0.0:
            h = [0.0, 0.0, 0.0]
            continue
        nx, ny, nz = (float(c) for c in normal[k])
        rx, ry, rz = (float(c) for c in rv[k])
        vn = rx * nx + ry * ny + rz * nz
        el = k_n * dl ** 1.5
        c = damping * dl ** 0.25
        damp = -c * vn
        f = el + damp
        if clamp and f < 0.0:
            f = 0.0
        fn_el[k], fn_d[k], fn[k] = el, damp, f
        vt = (rx - vn * nx, ry - vn * ny, rz - vn * nz)
        kt = kt_prefactor * math.sqrt(dl)
        old = math.sqrt(sum(x * x for x in h))
        hn = h[0] * nx + h[1] * ny + h[2] * nz
        h = [h[0] - hn * nx, h[1] - hn * ny, h[2] - hn * nz]
        if total:
            h = [h[i] + vt[i] * dt for i in range(3)]
            s = [-kt * x for x in h]
        else:
            new = math.sqrt(sum(x * x for x in h))
            if new > 0.0:
                h = [x * old / new for x in h]
            if twist is not None and twist[k] != 0.0:
                # YADE's ScGeom::rotate: F_el -= F_el x (phi n), phi = dt/2 n.(w_i + w_j)
                p = float(twist[k])
                h = [h[0] - p * (h[1] * nz - h[2] * ny), h[1] - p * (h[2] * nx - h[0] * nz),
                     h[2] - p * (h[0] * ny - h[1] * nx)]
            s = [h[i] - kt * vt[i] * dt for i in range(3)]
        ct = ct_ratio * c
        limit = mu * abs(f)
        if cap == "total":
            t = [s[i] - ct * vt[i] for i in range(3)]
            tm = math.sqrt(sum(x * x for x in t))
            if tm > limit:
                t = [x * limit / tm for x in t]
                s = [t[i] + ct * vt[i] for i in range(3)]
                sliding[k] = True
        else:
            sm = math.sqrt(sum(x * x for x in s))
            if sm > limit:
                s = [x * limit / sm for x in s]
                t = list(s)
                sliding[k] = True
            else:
                t = [s[i] - ct * vt[i] for i in range(3)]
        ft[k] = t
        if total:
            h = [-x / kt for x in s] if kt > 0 else [0.0, 0.0, 0.0]
            xi_out[k] = h
        else:
            h = s
            xi_out[k] = [-x / kt for x in s] if kt > 0 else [0.0, 0.0, 0.0]
    return {"delta": np.asarray(delta, float), "fn_elastic": fn_el, "fn_damping": fn_d, "fn": fn, "ft": ft,
            "sliding": sliding, "xi": xi_out}


def contact_history(delta: np.ndarray, normal: np.ndarray, rv: np.ndarray, k_n: float, kt_prefactor: float,
                    damping: float = 0.0, mu: float = 0.0, ct_ratio: float = 0.0, clamp: bool = True,
                    spring: str = "incremental", cap: str = "elastic", dt: float = 1.0,
                    twist: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Force on body j of one contact along a prescribed path, step by step (pure Python, no engine code).

    delta (N,): overlap at steps 1..N; normal (N, 3): unit normal from i to j; rv (N, 3): velocity of j's contact
    point relative to i's over each step.  Per step, with v_n = rv·n and v_t = rv − v_n n:

      F_n = K_n δ^{3/2} − c v_n,  c = damping·δ^{1/4}  (clamp: F_n ← max(F_n, 0))
      incremental: F_el ← R(F_el) − k_t v_t Δt, R rotating F_el into the new tangent plane keeping |F_el|
      total:       ξ ← P(ξ) + v_t Δt,  F_el = −k_t ξ, P projecting on the tangent plane (no rescaling)
      k_t = kt_prefactor √δ;  cap 'elastic': |F_el| ≤ μ|F_n| with no viscous part while sliding, otherwise
      F_t = F_el − C_t v_t (C_t = ct_ratio·c);  cap 'total': |F_el − C_t v_t| ≤ μ|F_n|.
    A step with δ ≤ 0 has no force and clears the tangential state.  (Hertz–Mindlin as in Hilton &
    Tordesillas 2013, Eqs. 1–5, with the spring families of YADE (incremental) and LIGGGHTS (total).)
    ``twist`` (N,), incremental spring only: after the projection the stored force also turns about the normal,
    F_el ← F_el − F_el × (φ_k n) with φ_k = ½Δt n·(ω_i + ω_j) (YADE's ScGeom::rotate, pkg/dem/ScGeom.cpp).

    Returns arrays delta, fn_elastic, fn_damping (−c v_n), fn (total after the clamp), ft (N, 3: tangential force
    on j), sliding (bool: the cap was active) and xi (N, 3: the spring's displacement, −F_el/k_t).
    """
    if spring not in ("incremental", "total"):
        raise ValueError(f"spring = {spring!r}: allowed: incremental, total")
    if cap not in ("elastic", "total"):
        raise ValueError(f"cap = {cap!r}: allowed: elastic, total")
    delta = np.asarray(delta, float)
    normal = np.asarray(normal, float).reshape(len(delta), 3)
    rv = np.asarray(rv, float).reshape(len(delta), 3)
    if twist is not None:
        if spring != "incremental":
            raise ValueError(f"twist with spring = {spring!r}: the twist rotation is part of the incremental spring")
        twist = np.asarray(twist, float).reshape(len(delta))
    return _integrate(delta, normal, rv, k_n, kt_prefactor, damping, mu, ct_ratio, clamp, spring, cap, dt, twist)
