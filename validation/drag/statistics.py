"""Means of correlated series with intervals that cover: blocking beside the integrated autocorrelation time.

Two estimators of the standard error of the mean of a stationary, correlated series x_1 … x_N:

* **Blocking** (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)), with the block-size rule of Lee et
  al. (PRE 83, 066706 (2011)): the smallest block B with B³ > 2 N (σ_B/σ_1)⁴, where σ_B is the standard
  error estimated from blocks of B samples.  Its interval is Student t with (blocks − 1) degrees of freedom.
* **Integrated autocorrelation time** with Sokal's automatic window (A. Sokal, "Monte Carlo methods in
  statistical mechanics", Cargèse lectures 1996, §3; the same rule as emcee's ``integrated_time``):
  τ(M) = 1 + 2 Σ_{t=1}^{M} ρ(t), with M the smallest window such that M ≥ c_w τ(M), c_w = 5.
  σ_mean² = τ σ_x² / N.  The estimator's variance is var(τ̂)/τ² ≈ 2(2M + 1)/N (Sokal, Eq. 3.19 in the τ
  = 1 + 2Σρ convention), so the standard error has relative variance (2M + 1)/(2N) and, by
  Satterthwaite's rule ν = 1/(2 var_rel), the interval is Student t with ν = N/(2M + 1) degrees of freedom.

τ here is "samples per independent sample" (the statistical inefficiency; N/τ is the effective sample
size), not Sokal's τ_int = τ/2.

:func:`estimate_mean` runs both and keeps the **more conservative** one (the wider 95 % interval), carrying
its standard error and degrees of freedom together so that no caller converts an interval back into a σ
with 1.96.  The estimate is ``unconverged`` when N < c τ̂ with c = :data:`CONVERGENCE_MULTIPLE` = 30 and τ̂
the larger of the two estimators' τ.  Why 30: τ̂ itself scatters by ≈ ±45 % at N = 10 τ, so a threshold at
the 10 τ below which intervals start to under-cover must sit higher to flag such series reliably.  On
stationary AR(1) series (tests/validation/drag/test_drag_statistics.py) the interval covers the true mean
in ≥ 0.93 of cases at N ≥ 50 τ, and at N < 10 τ nearly every series is flagged, so none under-covers
silently.  Blocking's own plateau test (Lee et al.) needs N ≳ 32 τ with 8 blocks and fails often even at
N = 50 τ, so it is reported (``blocking_converged``) but does not decide the flag.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

__all__ = ["BlockEstimate", "block_levels", "block_average", "autocorrelation", "integrated_time",
           "MeanEstimate", "estimate_mean", "t_halfwidth", "CONVERGENCE_MULTIPLE", "SOKAL_WINDOW",
           "half_means", "Drift", "drift_check"]

#: a mean is ``unconverged`` when the series holds fewer than this many autocorrelation times τ
CONVERGENCE_MULTIPLE = 30.0
#: Sokal's window constant c_w: the sum over ρ(t) stops at the first M ≥ c_w τ(M)
SOKAL_WINDOW = 5.0


def t_halfwidth(stderr: float, dof: float, level: float = 0.95) -> float:
    """Half-width t_{(1+level)/2, dof} · stderr of a Student-t interval (dof may be fractional, ≥ 1)."""
    if not math.isfinite(stderr):
        return math.inf
    return float(stats.t.ppf(0.5 + level / 2.0, max(float(dof), 1.0))) * stderr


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
    def dof(self) -> int:
        return max(self.blocks - 1, 1)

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
    """Mean and standard error of correlated samples ``x`` by blocking (rule in the module docstring).

    Only levels with at least ``min_blocks`` blocks are eligible; when none passes the criterion the
    largest standard error among them is returned with ``converged=False`` (an underestimate: the plateau
    was not reached, which is why :func:`estimate_mean` then flags the mean).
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
    return BlockEstimate(float(np.mean(x)), se, t_halfwidth(se, max(blocks - 1, 1)), size, blocks, sigma1,
                         converged, n)


def autocorrelation(x) -> np.ndarray:
    """Normalised autocorrelation ρ(t), t = 0 … N − 1, of a series (FFT, biased 1/N estimator, ρ(0) = 1)."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    d = x - x.mean()
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(d, size)
    acov = np.fft.irfft(f * np.conjugate(f), size)[:n]
    if acov[0] <= 0:
        out = np.zeros(n)
        out[0] = 1.0
        return out
    return acov / acov[0]


def integrated_time(x, c: float = SOKAL_WINDOW) -> tuple[float, int]:
    """(τ, M): τ = 1 + 2 Σ_{t=1}^{M} ρ(t) with Sokal's window, the smallest M ≥ c·τ(M).

    The rule always fires by M = N − 1, where τ(M) has fallen to 0 (for the mean-subtracted series
    Σ_{t ≥ 1} ρ(t) = −1/2 exactly), so on a series far too short for its correlation it fires where τ(M)
    is already falling: τ is then an underestimate, which the ``unconverged`` rule of :func:`estimate_mean`
    (N < 30 τ) is there to catch.  Sums below 1 are kept (an anticorrelated series has a smaller error than
    std/√N), floored at 1/N so that τ stays positive.
    """
    rho = autocorrelation(x)
    n = len(rho)
    if n < 2:
        return 1.0, 0
    taus = 1.0 + 2.0 * np.cumsum(rho[1:])          # τ(M) for M = 1 … N − 1
    ms = np.arange(1, n)
    ok = ms >= c * taus
    m = int(np.argmax(ok))
    return float(max(taus[m], 1.0 / n)), int(ms[m])


@dataclass(frozen=True)
class MeanEstimate:
    """A mean with the standard error and degrees of freedom of its 95 % interval, and how it was chosen."""
    mean: float
    stderr: float            #: standard error of the mean from the chosen method
    dof: float               #: Student-t degrees of freedom of that standard error
    ci95: float              #: t_{0.975, dof} · stderr
    method: str              #: "blocking" or "autocorrelation": the more conservative of the two
    tau: float               #: autocorrelation time in samples (the larger of the two methods' estimates)
    tau_window: int          #: Sokal window M
    samples: int
    unconverged: bool        #: N < CONVERGENCE_MULTIPLE · τ
    block_size: int
    blocks: int
    blocking_converged: bool
    naive_stderr: float      #: std/√N, for comparison only
    blocking_stderr: float
    autocorrelation_stderr: float

    @property
    def converged(self) -> bool:
        return not self.unconverged

    @property
    def effective_samples(self) -> float:
        return self.samples / self.tau if self.tau > 0 else float(self.samples)

    def to_dict(self) -> dict:
        return asdict(self)


def estimate_mean(x, *, multiple: float = CONVERGENCE_MULTIPLE, min_blocks: int = 8) -> MeanEstimate:
    """Mean of a correlated series with the more conservative of blocking and Sokal-window errors.

    Raises ValueError for fewer than 2 samples.  See the module docstring for both methods and the
    ``unconverged`` rule.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 2:
        raise ValueError(f"samples = {n}: a mean with an interval needs at least 2 samples")
    blk = block_average(x, min_blocks=min_blocks)
    sigma_x = float(np.std(x, ddof=1))
    tau, window = integrated_time(x)
    se_iat = math.sqrt(max(tau, 0.0) * sigma_x ** 2 / n)
    dof_iat = max(n / (2.0 * window + 1.0), 1.0)
    ci_iat = t_halfwidth(se_iat, dof_iat)
    if blk.ci95 >= ci_iat:
        method, se, dof, ci = "blocking", blk.stderr, float(blk.dof), blk.ci95
    else:
        method, se, dof, ci = "autocorrelation", se_iat, dof_iat, ci_iat
    tau_blk = blk.inefficiency if math.isfinite(blk.inefficiency) else 1.0
    tau_max = max(tau, tau_blk)
    unconverged = bool(n < multiple * tau_max)
    if sigma_x == 0:                      # a constant series: its mean is exact
        unconverged = False
    return MeanEstimate(float(np.mean(x)), float(se), float(dof), float(ci), method, float(tau_max), window, n,
                        unconverged, blk.block_size, blk.blocks, blk.converged, blk.naive_stderr, blk.stderr,
                        se_iat)


def half_means(x) -> tuple[MeanEstimate, MeanEstimate]:
    """Estimates over the first and the second half of a series (the middle sample of an odd N goes second)."""
    x = np.asarray(x, dtype=float)
    half = len(x) // 2
    return estimate_mean(x[:half]), estimate_mean(x[half:])


@dataclass(frozen=True)
class Drift:
    """Stationarity check: first- and second-half means and whether they differ beyond their combined error."""
    first: float
    first_ci: float
    second: float
    second_ci: float
    combined_ci: float       #: 95 % half-width of (second − first): t_ν √(se₁² + se₂²), Welch–Satterthwaite ν
    drifting: bool           #: |second − first| > combined_ci

    def to_dict(self) -> dict:
        return asdict(self)


def drift_check(x) -> Drift:
    """Compare the two halves of a series: ``drifting`` when |m₂ − m₁| > t_ν √(se₁² + se₂²).

    ν from the Welch–Satterthwaite rule ν = (se₁² + se₂²)² / (se₁⁴/ν₁ + se₂⁴/ν₂), each half's standard error
    and ν₁, ν₂ from :func:`estimate_mean`.
    """
    a, b = half_means(x)
    v1, v2 = a.stderr ** 2, b.stderr ** 2
    den = (v1 ** 2 / a.dof if v1 else 0.0) + (v2 ** 2 / b.dof if v2 else 0.0)
    nu = (v1 + v2) ** 2 / den if den > 0 else 1.0
    combined = t_halfwidth(math.sqrt(v1 + v2), nu)
    return Drift(a.mean, a.ci95, b.mean, b.ci95, combined, bool(abs(b.mean - a.mean) > combined))
