"""Measurements on one drag run: mean drag (−x-force) with an honest interval, contacts, coordination, κ, power.

Normalisation.  The paper divides the mean force by "the average weight of a particle in the bed" but
prints F̄ = F/(4πρr²), whose units are (kg m s⁻²)/(kg m⁻³ m²) = m² s⁻² — not dimensionless, and not a
weight.  Here F̄ = F / (m̄ g) with m̄ g = (4/3) π r̄³ ρ g, the mean grain weight the text describes.

Uncertainty.  Drag samples are strongly correlated (stick–slip cycles span many samples), so std/√N
understates the error.  :func:`block_average` uses Flyvbjerg–Petersen blocking (J. Chem. Phys. 91, 461
(1989)) with the block-size rule of Lee et al. (PRE 83, 066706 (2011)): the smallest block B with
B³ > 2 N (σ_B/σ_1)⁴, where σ_B is the standard error estimated from blocks of B samples.

κ (paper Eq. 6).  The text defines κ as n/Z times (R + r)²/(2√3 r²) — but then κ = 1 at Fr = 0 would mean
n = Z·2√3 r²/(R + r)², contradicting the stated static limit n = Z (R + r)²/(2√3 r²).  The printed
formula κ = Z (R + r)² / (n 2√3 r²) = n_static/n agrees with that limit, and with κ rising with Fr as
particles lose contact with the intruder's rear.  :func:`kappa` implements the printed formula.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

__all__ = ["BlockEstimate", "block_levels", "block_average", "cumulative_average", "grain_weight",
           "normalised_force", "froude", "static_contacts", "kappa", "power_per_contact", "DragMeasurement",
           "measure_run", "averaging_window"]


@dataclass(frozen=True)
class BlockEstimate:
    """Mean of correlated samples with its standard error from block averaging."""
    mean: float
    stderr: float          #: standard error of the mean at the chosen block size
    ci95: float            #: half-width of the 95 % interval, Student t with (blocks − 1) degrees of freedom
    block_size: int        #: samples per block at the chosen level
    blocks: int            #: number of blocks at that level
    naive_stderr: float    #: std/√N, for comparison only
    converged: bool        #: whether the Lee et al. criterion found a plateau level
    samples: int

    @property
    def inefficiency(self) -> float:
        """Statistical inefficiency s = (σ_B/σ_1)²: samples per independent sample."""
        return (self.stderr / self.naive_stderr) ** 2 if self.naive_stderr > 0 else float("nan")


def block_levels(x: np.ndarray) -> list[tuple[int, int, float, float]]:
    """Flyvbjerg–Petersen levels: (block size B, blocks n_B, σ_B, error of σ_B) while n_B ≥ 2.

    σ_B² = var_B / (n_B − 1) with var_B the (biased) variance of the n_B block means; its relative error
    is 1/√(2 (n_B − 1)).  Each level halves the data by averaging neighbouring blocks (an odd last block is
    dropped).
    """
    x = np.asarray(x, dtype=float)
    out = []
    size = 1
    while len(x) >= 2:
        n = len(x)
        var = float(np.var(x))
        se = math.sqrt(var / (n - 1))
        out.append((size, n, se, se / math.sqrt(2.0 * (n - 1))))
        m = n // 2
        x = 0.5 * (x[0:2 * m:2] + x[1:2 * m:2])
        size *= 2
    return out


def block_average(x, min_blocks: int = 8) -> BlockEstimate:
    """Mean and standard error of correlated samples ``x`` (see the module docstring for the rule).

    Only levels with at least ``min_blocks`` blocks are eligible; when none passes the criterion the
    largest standard error among them is returned with ``converged=False``.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 2:
        raise ValueError(f"samples = {n}: block averaging needs at least 2 samples")
    levels = block_levels(x)
    sigma1 = levels[0][2]
    eligible = [lv for lv in levels if lv[1] >= min_blocks] or levels[:1]
    chosen, converged = None, False
    if sigma1 > 0:
        for lv in eligible:
            size, _, se, _ = lv
            if size ** 3 > 2.0 * n * (se / sigma1) ** 4:
                chosen, converged = lv, True
                break
    if chosen is None:
        chosen = max(eligible, key=lambda lv: lv[2])
    size, blocks, se, _ = chosen
    t = float(stats.t.ppf(0.975, max(blocks - 1, 1)))
    return BlockEstimate(float(np.mean(x)), se, t * se, size, blocks, sigma1, converged, n)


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


def froude(speed: float, intruder_radius: float, gravity: float) -> float:
    """Fr = 2 v / √(g R)."""
    return 2.0 * speed / math.sqrt(gravity * intruder_radius)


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
    mean_force_ci: float           #: 95 % half-width (block averaging) [N]
    stderr: float
    naive_stderr: float
    block_size: int
    converged: bool
    normalised_force: float        #: F̄ = F / (m̄ g)
    normalised_force_ci: float
    froude: float
    contacts: float                #: n, time-averaged grains touching the intruder
    contacts_ci: float
    coordination: float            #: Z, time-averaged mean contacts per free grain
    kappa: float
    power_per_contact: float       #: F √(gR) / n [W]
    first_half_force: float        #: drift check: mean over the first and second halves of the window
    second_half_force: float
    samples: int
    window: float                  #: averaging window length [s]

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
    est = block_average(fx)
    n_est = block_average(n_c)
    weight = grain_weight(grain_radius, density, gravity)
    n_mean, z_mean = float(np.mean(n_c)), float(np.mean(z))
    half = len(fx) // 2
    tw = t[keep]
    return DragMeasurement(
        mean_force=est.mean, mean_force_ci=est.ci95, stderr=est.stderr, naive_stderr=est.naive_stderr,
        block_size=est.block_size, converged=est.converged, normalised_force=est.mean / weight,
        normalised_force_ci=est.ci95 / weight, froude=froude(speed, intruder_radius, gravity),
        contacts=n_mean, contacts_ci=n_est.ci95, coordination=z_mean,
        kappa=kappa(n_mean, z_mean, intruder_radius, grain_radius),
        power_per_contact=power_per_contact(est.mean, n_mean, intruder_radius, gravity),
        first_half_force=float(np.mean(fx[:half])), second_half_force=float(np.mean(fx[half:])),
        samples=int(len(fx)), window=float(tw[-1] - t_start),
    )
