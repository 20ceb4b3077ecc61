"""Measurements on one drag run: mean drag (−x-force) with an honest interval, contacts, coordination, κ, power.

Normalisation.  The paper divides the mean force by "the average weight of a particle in the bed" (Hilton &
Tordesillas 2013, §III) but prints F̄ = F/(4πρr²), whose units are (kg m s⁻²)/(kg m⁻³ m²) = m² s⁻² — not
dimensionless, and not a weight.  Here F̄ = F / (⟨m⟩ g) with ⟨m⟩ g = (4/3) π ρ g ⟨r³⟩ the mean over the
bed's grains (:func:`grain_weight`), the weight the text describes; the printed F/(4πρr̄²)
(:func:`paper_normalised_force`) is recorded beside it.  The weight of the mean grain m(r̄) g is not the mean
weight: for radii uniform in r̄ (1 ± s), ⟨r³⟩ = r̄³ (1 + s²), so F/(m(r̄)g) is 1 % high at s = 0.1.

Uncertainty.  Drag samples are strongly correlated (stick–slip cycles span many samples), so std/√N
understates the error.  :func:`validation.drag.statistics.estimate_mean` gives each mean the more
conservative of Flyvbjerg–Petersen blocking and Sokal's integrated autocorrelation time, with its standard
error and Student-t degrees of freedom, and flags it ``unconverged`` when the window holds fewer than 30
autocorrelation times.  Every run reports its first- and second-half means (descriptive) and the slope of
drag against time over the window with a Newey–West 95 % interval (:func:`validation.drag.statistics.
linear_trend`), as the relative rise over the window ``drift_rise`` ± ``drift_rise_ci`` beside the rise the
test detects with power 0.8 (``drift_detectable``); it is ``drifting`` when the slope's interval excludes 0
(a slope has the power that two halves lack for a rise spread over the window).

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
from .statistics import BlockEstimate, block_average, block_levels, drift_check, estimate_mean, linear_trend

__all__ = ["BlockEstimate", "block_levels", "block_average", "cumulative_average", "grain_weight",
           "normalised_force", "paper_normalised_force", "renormalised", "froude", "static_contacts", "kappa", "power_per_contact", "DragMeasurement",
           "measure_run", "averaging_window"]


def cumulative_average(time: np.ndarray, force: np.ndarray, t_start: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, running mean of force over [t_start, t]) for samples with t > t_start (paper Fig. 3)."""
    time, force = np.asarray(time, float), np.asarray(force, float)
    keep = time > t_start
    f = force[keep]
    return time[keep], np.cumsum(f) / np.arange(1, len(f) + 1)


def grain_weight(radii, density: float, gravity: float) -> float:
    """Mean grain weight ⟨m⟩ g = (4/3) π ρ g ⟨r³⟩ [N], the mean over ``radii`` (the bed's free grains; one
    radius: that grain's weight).  ValueError for no radii or a radius that is not a positive number."""
    r = np.atleast_1d(np.asarray(radii, float))
    if r.size == 0 or not np.all(np.isfinite(r) & (r > 0)):
        bad = "none" if r.size == 0 else repr(float(r[~(np.isfinite(r) & (r > 0))][0]))
        raise ValueError(f"grain radii: {bad}; allowed: one or more radii > 0 m")
    return 4.0 / 3.0 * math.pi * float(np.mean(r ** 3)) * density * gravity


def normalised_force(force: float, radii, density: float, gravity: float) -> float:
    """F̄ = F / (⟨m⟩ g), dimensionless, ⟨m⟩ g the mean weight of the grains of ``radii`` (:func:`grain_weight`)."""
    return force / grain_weight(radii, density, gravity)


def paper_normalised_force(force: float, grain_radius: float, density: float) -> float:
    """The paper's printed normalisation F/(4πρr̄²) [m² s⁻²] (Hilton & Tordesillas 2013, below Fig. 4), r̄ the
    mean grain radius: not dimensionless (see module doc); recorded beside :func:`normalised_force`."""
    return force / (4.0 * math.pi * density * grain_radius ** 2)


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


def renormalised(row: dict, radii, grain_radius: float, density: float, gravity: float) -> dict:
    """A measurement row (:meth:`DragMeasurement.to_dict`, e.g. stored before ``grain_weight`` was recorded)
    with its normalised fields recomputed by the mean weight ⟨m⟩ g of the grains of ``radii``:
    F̄ = mean_force/⟨m⟩g, its interval and standard error likewise, and F/(4πρr̄²) beside it."""
    w = grain_weight(radii, density, gravity)
    return {**row, "normalised_force": float(row["mean_force"]) / w,
            "normalised_force_ci": float(row["mean_force_ci"]) / w, "normalised_stderr": float(row["stderr"]) / w,
            "grain_weight": w, "weight_grains": int(np.size(radii)),
            "paper_normalised_force": paper_normalised_force(float(row["mean_force"]), grain_radius, density)}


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
    normalised_force: float        #: F̄ = F / (⟨m⟩ g), ⟨m⟩ g = grain_weight
    normalised_force_ci: float
    normalised_stderr: float
    grain_weight: float            #: ⟨m⟩ g, the mean weight of the bed's grains (m(r̄) g without them) [N]
    weight_grains: int             #: grains ⟨m⟩ g was averaged over (0: m(r̄) g, the bed's radii not given)
    paper_normalised_force: float  #: F/(4πρr̄²), the paper's printed normalisation [m² s⁻²]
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
    drifting: bool                 #: the slope of drag against time excludes 0 at 95 % (linear_trend)
    samples: int
    window: float                  #: averaging window length [s]
    transient: float               #: start of the averaging window [s]
    transient_travel: float        #: intruder travel when averaging starts, v·transient [m]
    drift_rise: float = math.nan           #: fitted relative change of drag over the window, slope · window / F
    drift_rise_ci: float = math.nan        #: its 95 % half-width
    drift_detectable: float = math.nan     #: the relative rise the slope test detects with power 0.8

    def to_dict(self) -> dict:
        return asdict(self)


def measure_run(timeseries, intruder: int, *, t_start: float, intruder_radius: float, speed: float,
                grain_radius: float, density: float, gravity: float, grain_radii=None) -> DragMeasurement:
    """Measure a drag run's time series (Result.timeseries) after the transient ``t_start``.

    ``grain_radii``: the bed's free-grain radii, whose mean weight normalises the drag (:func:`grain_weight`);
    None: m(r̄) g of the mean radius ``grain_radius`` (``weight_grains`` = 0 says so).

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
    trend = linear_trend(t[keep], fx)
    weight = grain_weight(grain_radius if grain_radii is None else grain_radii, density, gravity)
    n_mean, z_mean = float(np.mean(n_c)), float(np.mean(z))
    tw = t[keep]
    return DragMeasurement(
        mean_force=est.mean, mean_force_ci=est.ci95, stderr=est.stderr, dof=est.dof,
        naive_stderr=est.naive_stderr, tau=est.tau, error_method=est.method, block_size=est.block_size,
        converged=est.converged, normalised_force=est.mean / weight, normalised_force_ci=est.ci95 / weight,
        normalised_stderr=est.stderr / weight, grain_weight=weight,
        weight_grains=0 if grain_radii is None else int(np.size(grain_radii)),
        paper_normalised_force=paper_normalised_force(est.mean, grain_radius, density), froude=froude(speed, intruder_radius, gravity),
        contacts=n_mean, contacts_ci=n_est.ci95, coordination=z_mean,
        kappa=kappa(n_mean, z_mean, intruder_radius, grain_radius),
        power_per_contact=power_per_contact(est.mean, n_mean, intruder_radius, gravity),
        first_half_force=drift.first, first_half_ci=drift.first_ci, second_half_force=drift.second,
        second_half_ci=drift.second_ci, drift_ci=drift.combined_ci, drifting=trend.drifting,
        samples=int(len(fx)), window=float(tw[-1] - t_start), transient=float(t_start),
        transient_travel=float(speed * t_start), drift_rise=trend.rise, drift_rise_ci=trend.rise_ci,
        drift_detectable=trend.detectable,
    )
