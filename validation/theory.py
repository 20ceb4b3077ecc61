"""Closed-form references for binary collisions (Hertz 1882; rigid-body impulse theory; Thornton 2000).

All in SI units.  ``e_star``/``r_star``/``m_star`` are the effective modulus, radius and mass of the pair
(for a sphere on a rigid plane of the same material, R* = r and m* = m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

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
