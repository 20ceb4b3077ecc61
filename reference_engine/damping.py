"""The Tsuji damping constant α as an exact function of the restitution e and the end-of-contact rule.

With F_n = K_n δ^{3/2} + α √(m* K_n) δ^{1/4} (−δ̇) the scaled equation X'' = −X^{3/2} − α X^{1/4} X' has a
restitution that depends on α alone (not on v, E, R or m).  It also depends on when a contact ends:

- ``free`` (attraction allowed, the contact ends at δ = 0): α = √5 β′, β′ = −ln e / √(ln² e + π²).
  That closed form is what LIGGGHTS uses; it reproduces the damped-Hertz restitution to ~1e-5.
  Here we solve the ODE exactly so both rules come from one function.
- ``clamped`` (force ≥ 0, the bodies separate force-free when the damped force reaches 0): the root of
  e(α) = e_target, solved numerically once and cached.
"""
from __future__ import annotations

import functools
import math

# scipy (≈ 0.4 s to import) is imported inside the two functions that solve something: an elastic run
# (e = 1, α = 0) or one whose α is cached never needs it.

__all__ = ["restitution_from_alpha", "alpha_from_restitution", "alpha_free_closed_form", "solve_damped_hertz",
           "ODE_START"]


def _rhs(alpha):
    def f(_t, y):
        x, v = y
        xp = max(x, 0.0)
        return [v, -xp ** 1.5 - alpha * xp ** 0.25 * v]
    return f


#: start of the integration, slightly inside the contact to step over the X^{1/4} singularity at X = 0
#: (X ≈ t, X' ≈ 1 there)
ODE_START = 1e-9


def solve_damped_hertz(alpha: float, end_rule: str, dense_output: bool = False):
    """Integrate the scaled damped-Hertz impact until the contact ends under ``end_rule``.

    X'' = −X^{3/2} − α X^{1/4} X',  X(t₀) = t₀, X'(t₀) = 1 (t₀ = :data:`ODE_START`), DOP853 with rtol 1e-12,
    atol 1e-14, up to t = 50.  Lengths are in x₀ = (m* v²/K)^{2/5}, times in x₀/v, forces in K x₀^{3/2}
    (K = (4/3)E*√R*; Hertz 1882 with the Tsuji et al. 1992 damping term).  The contact ends when X reaches 0
    (both rules) or, under ``clamped``, when the force F = X^{3/2} + α X^{1/4} X' reaches 0 first (the bodies
    then separate force-free).  Returns scipy's OdeResult: ``status`` 1 when an end event fired (0: the
    bodies never separated within the window, over-damped); ``t_events``/``y_events`` in the order
    [overlap zero, force zero].
    """
    from scipy.integrate import solve_ivp

    if end_rule not in ("free", "clamped"):
        raise ValueError(f"end_rule = {end_rule!r}: allowed: clamped, free")

    def overlap_zero(_t, y):
        return y[0]
    overlap_zero.terminal, overlap_zero.direction = True, -1

    def force_zero(_t, y):
        x, v = y
        if x <= 0:
            return -1.0
        return x ** 1.25 + alpha * v  # F / X^{1/4}; its sign is the force's sign
    force_zero.terminal, force_zero.direction = True, -1

    events = [overlap_zero] if end_rule == "free" or alpha == 0.0 else [overlap_zero, force_zero]
    t0 = ODE_START
    return solve_ivp(_rhs(alpha), (t0, 50.0), [t0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14,
                     events=events, dense_output=dense_output)


def restitution_from_alpha(alpha: float, end_rule: str) -> float:
    """Normal restitution of the scaled damped Hertz contact with constant α under ``end_rule``.

    e = −X'(end) of :func:`solve_damped_hertz`; 0 when the contact does not end (over-damped)."""
    if alpha == 0.0:
        return 1.0
    if end_rule not in ("free", "clamped"):
        raise ValueError(f"end_rule = {end_rule!r}: allowed: clamped, free")
    sol = solve_damped_hertz(alpha, end_rule)
    if sol.status != 1:
        return 0.0  # over-damped: the bodies never separate within the window, no rebound
    v_end = sol.y_events[0][0][1] if sol.t_events[0].size else sol.y_events[1][0][1]
    return float(-v_end)


def alpha_free_closed_form(e: float) -> float:
    """√5 · (−ln e)/√(ln² e + π²)  — LIGGGHTS' map, exact to ~1e-5 for the ``free`` rule."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return math.sqrt(5.0) * (-le) / math.sqrt(le * le + math.pi ** 2)


#: significant digits α keeps (see :func:`alpha_from_restitution`)
ALPHA_DIGITS = 11


@functools.lru_cache(maxsize=256)
def alpha_from_restitution(e: float, end_rule: str = "clamped") -> float:
    """α such that a damped Hertz contact under ``end_rule`` rebounds with restitution ``e``, to
    :data:`ALPHA_DIGITS` significant digits.

    The root's last bits depend on the BLAS kernel that SciPy's ODE solver reaches through NumPy (OpenBLAS
    picks it by the CPU), and one ulp in α is enough for a settle of 10⁵ steps to end as another bed on
    another machine.  Under ``clamped`` the Haswell, SkylakeX and Sandybridge kernels give roots within
    2e-14 of each other for e = 0.05–0.99; the ODE is solved to rtol 1e-12, so the digits dropped carry
    nothing, and rounded, α is the same on every machine unless the roots straddle a rounding boundary
    (about 1 chance in 500 per e).  Under ``free`` the roots differ by up to 2e-10 (the overlap-zero end
    is located less sharply), so its α can still differ between machines in the last digits kept."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution = {e}: allowed range is (0, 1]")
    if e == 1.0:
        return 0.0
    from scipy.optimize import brentq

    guess = alpha_free_closed_form(e)
    lo, hi = 0.5 * guess, 1.5 * guess + 0.05
    while restitution_from_alpha(hi, end_rule) > e:
        hi *= 2.0
    root = brentq(lambda a: restitution_from_alpha(a, end_rule) - e, lo, hi, xtol=1e-13, rtol=1e-12)
    return float(f"{root:.{ALPHA_DIGITS}g}")
