"""Measurements on one drag run: mean drag (−x-force) with an honest interval, contacts, coordination, κ, power.

Normalisation.  The paper divides the mean force by "the average weight of a particle in the bed" but
prints F̄ = F/(4πρr²), whose units are (kg m s⁻²)/(kg m⁻³ m²) = m² s⁻² — not dimensionless, and not a
weight.  Here F̄ = F / (m̄ g) with m̄ g = (4/3) π r̄³ ρ g, the mean grain weight the text describes.

Uncertainty.  Drag samples are strongly correlated (stick–slip cycles span many samples), so std/√N
understates the error.  :func:`validation.drag.statistics.estimate_mean` gives each mean the more
conservative of Flyvbjerg–Petersen blocking and Sokal's integrated autocorrelation time, with its standard
error and Student-t degrees of freedom, and flags it ``unconverged`` when the window holds fewer than 30
autocorrelation times.  Every run also reports its first- and second-half means and is ``drifting`` when
they differ by more than their combined 95 % error (:func:`validation.drag.statistics.drift_check`).

κ (paper Eq. 6).  The text defines κ as n/Z times (R + r)²/(2√3 r²) — but then κ = 1 at Fr = 0 would mean
n = Z·2√3 r²/(R + r)², contradicting the stated static limit n = Z (R + r)²/(2√3 r²).  The printed
formula κ = Z (R + r)² / (n 2√3 r²) = n_static/n agrees with that limit, and with κ rising with Fr as
particles lose contact with the intruder's rear.  :func:`kappa` implements the printed formula.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .presets import froude
from .statistics import BlockEstimate, block_average, block_levels, drift_check, estimate_mean

__all__ = ["BlockEstimate", "block_levels", "block_average", "cumulative_average", "grain_weight",
           "normalised_force", "froude", "static_contacts", "kappa", "power_per_contact", "DragMeasurement",
           "measure_run", "averaging_window"]


def cumulative_average(time: np.ndarray, force: np.ndarray, t_start: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, running mean of force over [t_start, t]) for samples with t > t_start (paper Fig. 3)."""
    time, force = np.asarray(time, float), np.asarray(force, float)
    keep = time > t_start
    f = force[keep]
    return time[keep], np.cumsum(f) / np.arange(1, len(f) + 1)


def grain_weight(grain_radius: float, density: float, gravity: float) -> float:
    """Mean grain weight m̄ g = (4/3) π r̄³ ρ g [N]."""
    return 4.0 / 3.0 * math.pi * grain_radius ** 3 * density * gravity


def normalised_force(force: float, grain_radius: float, density: float, gravity: float) -> float:
    """F̄ = F / ((4/3) π r̄³ ρ g), dimensionless (the paper's printed F/(4πρr²) is not; see module doc)."""
    return force / grain_weight(grain_radius, density, gravity)


def static_contacts(coordination: float, intruder_radius: float, grain_radius: float) -> float:
    """The paper's static limit n₀ = Z (R + r)² / (2√3 r²)."""
    return coordination * (intruder_radius + grain_radius) ** 2 / (2.0 * math.sqrt(3.0) * grain_radius ** 2)


def kappa(contacts: float, coordination: float, intruder_radius: float, grain_radius: float) -> float:
    """κ = Z (R + r)² / (n 2√3 r²) = n₀ / n (paper Eq. 6 as printed; equals 1 in the static limit)."""
    if contacts <= 0:
        return float("inf")
    return static_contacts(coordination, intruder_radius, grain_radius) / contacts


def power_per_contact(force: float, contacts: float, intruder_radius: float, gravity: float) -> float:
    """F √(g R) / n [W] with F the dimensional mean drag (paper Eq. 7, Fig. 7)."""
    if contacts <= 0:
        return float("nan")
    return force * math.sqrt(gravity * intruder_radius) / contacts


def averaging_window(time: np.ndarray, t_start: float) -> np.ndarray:
    """Boolean mask of samples strictly after the transient."""
    return np.asarray(time, float) > t_start


@dataclass(frozen=True)
class DragMeasurement:
    """Everything measured on one drag run (forces in N unless marked normalised)."""
    mean_force: float              #: mean drag −⟨F_x⟩ on the intruder over the window [N] (> 0 resists motion)
    mean_force_ci: float           #: 95 % half-width, t_{0.975, dof} · stderr [N]
    stderr: float                  #: standard error of mean_force (the more conservative method) [N]
    dof: float                     #: Student-t degrees of freedom of stderr
    naive_stderr: float
    tau: float                     #: autocorrelation time of the drag series [samples]
    error_method: str              #: "blocking" or "autocorrelation"
    block_size: int
    converged: bool                #: the window holds ≥ 30 autocorrelation times (see statistics.py)
    normalised_force: float        #: F̄ = F / (m̄ g)
    normalised_force_ci: float
    normalised_stderr: float
    froude: float
    contacts: float                #: n, time-averaged grains touching the intruder
    contacts_ci: float
    coordination: float            #: Z, time-averaged mean contacts per free grain
    kappa: float
    power_per_contact: float       #: F √(gR) / n [W]
    first_half_force: float        #: drift check: mean over the first and second halves of the window
    first_half_ci: float
    second_half_force: float
    second_half_ci: float
    drift_ci: float                #: 95 % half-width of second − first
    drifting: bool                 #: |second − first| > drift_ci
    samples: int
    window: float                  #: averaging window length [s]
    transient: float               #: start of the averaging window [s]
    transient_travel: float        #: intruder travel when averaging starts, v·transient [m]

    def to_dict(self) -> dict:
        return asdict(self)


def measure_run(timeseries, intruder: int, *, t_start: float, intruder_radius: float, speed: float,
                grain_radius: float, density: float, gravity: float) -> DragMeasurement:
    """Measure a drag run's time series (Result.timeseries) after the transient ``t_start``.

    The intruder moves along +x, so the drag is −F_x (positive when the bed resists the motion).
    """
    t = timeseries["time"].to_numpy(float)
    keep = averaging_window(t, t_start)
    if np.count_nonzero(keep) < 8:
        raise ValueError(f"samples after t_start = {t_start}: {np.count_nonzero(keep)}; need at least 8")
    fx = -timeseries[f"fx_{intruder}"].to_numpy(float)[keep]   # drag: the force opposing motion along +x
    n_c = timeseries[f"contacts_{intruder}"].to_numpy(float)[keep]
    z = timeseries["coordination"].to_numpy(float)[keep]
    est = estimate_mean(fx)
    n_est = estimate_mean(n_c)
    drift = drift_check(fx)
    weight = grain_weight(grain_radius, density, gravity)
    n_mean, z_mean = float(np.mean(n_c)), float(np.mean(z))
    tw = t[keep]
    return DragMeasurement(
        mean_force=est.mean, mean_force_ci=est.ci95, stderr=est.stderr, dof=est.dof,
        naive_stderr=est.naive_stderr, tau=est.tau, error_method=est.method, block_size=est.block_size,
        converged=est.converged, normalised_force=est.mean / weight, normalised_force_ci=est.ci95 / weight,
        normalised_stderr=est.stderr / weight, froude=froude(speed, intruder_radius, gravity),
        contacts=n_mean, contacts_ci=n_est.ci95, coordination=z_mean,
        kappa=kappa(n_mean, z_mean, intruder_radius, grain_radius),
        power_per_contact=power_per_contact(est.mean, n_mean, intruder_radius, gravity),
        first_half_force=drift.first, first_half_ci=drift.first_ci, second_half_force=drift.second,
        second_half_ci=drift.second_ci, drift_ci=drift.combined_ci, drifting=drift.drifting,
        samples=int(len(fx)), window=float(tw[-1] - t_start), transient=float(t_start),
        transient_travel=float(speed * t_start),
    )
