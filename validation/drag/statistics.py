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

Drift and steady state.  :func:`linear_trend` is the drift test with power: the least-squares slope of a
series against time or travel with a Newey–West interval, and the rise it detects with power 0.8 (two
halves compared by :func:`drift_check` detect a rise spread over the window less well, and say nothing
of the power).  :func:`travel_bins`, :func:`pool_bins` and :func:`steady_start` find where a drag record,
binned by travel and pooled over runs, stops changing (validation/drag/presets.py, *Transient by travel*).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

__all__ = ["BlockEstimate", "block_levels", "block_average", "autocorrelation", "integrated_time",
           "MeanEstimate", "estimate_mean", "t_halfwidth", "CONVERGENCE_MULTIPLE", "SOKAL_WINDOW",
           "half_means", "Drift", "drift_check", "Trend", "linear_trend", "TravelBins", "travel_bins", "pool_bins",
           "SteadyState", "steady_start", "steady_start_interval", "satterthwaite"]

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
    """Mean and standard error of correlated samples ``x`` by blocking: the plateau's upper edge.

    Rule.  Eligible levels hold at least ``min_blocks`` blocks.  The block size the autocorrelation
    suggests is B* = the smallest eligible level passing Lee et al.'s criterion B³ > 2 N (σ_B/σ_1)⁴
    (PRE 83, 066706 (2011), Eq. 13: (σ_B/σ_1)² is the inefficiency the level itself measures).  The
    standard error is the **largest** σ_B over the eligible levels at or above B* (Flyvbjerg & Petersen's
    plateau, read from above), with Student t on (blocks − 1) degrees of freedom of the level that gives
    it.  Taking the maximum over the plateau, not its first level, means that a new level becoming
    eligible as the series grows can only raise the estimate, never lower it: a stop rule fed by this
    estimate cannot be triggered by a deeper level that happens to scatter low.  When no eligible level
    passes the criterion the largest σ_B among all eligible levels is returned with ``converged=False``
    (an underestimate: the plateau was not reached, which is why :func:`estimate_mean` then flags the
    mean).
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 2:
        raise ValueError(f"samples = {n}: block averaging needs at least 2 samples")
    if int(min_blocks) != min_blocks or min_blocks < 2:
        raise ValueError(f"min_blocks = {min_blocks!r}: must be a whole number of blocks >= 2")
    levels = block_levels(x)
    sigma1 = levels[0][2]
    eligible = [lv for lv in levels if lv[1] >= min_blocks] or levels[:1]
    start, converged = None, False
    if sigma1 > 0:
        for i, lv in enumerate(eligible):
            size, _, se, _ = lv
            if size ** 3 > 2.0 * n * (se / sigma1) ** 4:
                start, converged = i, True
                break
    plateau = eligible[start:] if start is not None else eligible
    size, blocks, se, _ = max(plateau, key=lambda lv: lv[2])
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


def integrated_time(x, c: float = SOKAL_WINDOW, bias_corrected: bool = True) -> tuple[float, int]:
    """(τ, M): τ = 1 + 2 Σ_{t=1}^{M} ρ(t) with Sokal's window, the smallest M ≥ c·τ(M).

    The rule always fires by M = N − 1, where τ(M) has fallen to 0 (for the mean-subtracted series
    Σ_{t ≥ 1} ρ(t) = −1/2 exactly), so on a series far too short for its correlation it fires where τ(M)
    is already falling: τ is then an underestimate, which the ``unconverged`` rule of :func:`estimate_mean`
    (N < 30 τ) is there to catch.  Sums below 1 are kept (an anticorrelated series has a smaller error than
    std/√N), floored at 1/N so that τ stays positive.

    ``bias_corrected``: ρ̂ is computed about the sample mean, so every γ̂(t) is low by ≈ var(x̄) = τ σ²/N and
    the windowed sum by ≈ (2M + 1) τ/N of τ; τ is divided by 1 − (2M + 1)/N (where that is > 0) to undo it
    (the mean-subtraction bias of the autocovariance, e.g. Priestley, *Spectral Analysis and Time Series*
    (1981), §5.3.2).  Without it short series' intervals under-cover by a few per cent.
    """
    rho = autocorrelation(x)
    n = len(rho)
    if n < 2:
        return 1.0, 0
    taus = 1.0 + 2.0 * np.cumsum(rho[1:])          # τ(M) for M = 1 … N − 1
    ms = np.arange(1, n)
    ok = ms >= c * taus
    m = int(np.argmax(ok))
    tau, window = float(max(taus[m], 1.0 / n)), int(ms[m])
    if bias_corrected and 2 * window + 1 < n:
        tau /= 1.0 - (2.0 * window + 1.0) / n
    return tau, window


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


# ------------------------------------------------------------------------------- drift: slope with its interval
@dataclass(frozen=True)
class Trend:
    """Least-squares slope of y against x over a correlated series, with an autocorrelation-aware interval."""
    slope: float             #: dy/dx
    stderr: float            #: standard error of the slope (residual autocovariance summed to Sokal's window)
    dof: float               #: Student-t degrees of freedom of stderr, N/(2M + 1) as for the mean
    ci95: float              #: t_{0.975, dof} · stderr
    mean: float              #: mean of y
    span: float              #: x_last − x_first
    window: int              #: Sokal window M of the residuals [samples]

    @property
    def rise(self) -> float:
        """Relative change of the fitted line over the span, slope · span / |mean|."""
        return self.slope * self.span / abs(self.mean) if self.mean else float("nan")

    @property
    def rise_ci(self) -> float:
        return self.ci95 * self.span / abs(self.mean) if self.mean else float("nan")

    @property
    def detectable(self) -> float:
        """The relative rise over the span this test detects with power 0.8 at the 5 % level (two-sided):
        (t_{0.975, ν} + t_{0.8, ν}) · stderr · span / |mean|."""
        if not self.mean:
            return float("nan")
        k = stats.t.ppf(0.975, max(self.dof, 1.0)) + stats.t.ppf(0.8, max(self.dof, 1.0))
        return float(k * self.stderr * self.span / abs(self.mean))

    @property
    def drifting(self) -> bool:
        """The slope differs from 0 beyond its 95 % interval."""
        return bool(abs(self.slope) > self.ci95)


def linear_trend(x, y, c: float = SOKAL_WINDOW) -> Trend:
    """Ordinary least-squares slope b of y on x with a standard error that holds for autocorrelated residuals.

    b = Σ w_i y_i with w_i = (x_i − x̄)/Σ(x_j − x̄)².  Its variance for residuals e with autocovariance γ(k)
    is Σ_k γ(k) Σ_i w_i w_{i+k}; it is estimated with γ̂ of the residuals summed over |k| ≤ M under
    Bartlett weights 1 − |k|/(M + 1) (the Newey–West HAC estimator, Econometrica 55, 703 (1987), which
    stays positive), M the residuals' Sokal window (:func:`integrated_time`).  Degrees of freedom ν = N/(2M
    + 1), the rule used for the mean's Sokal error.  Raises ValueError for fewer than 3 samples or a constant x.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(y)
    if n < 3 or len(x) != n:
        raise ValueError(f"samples = {n}: a slope with an interval needs at least 3 samples (x and y alike)")
    dx = x - x.mean()
    sxx = float(dx @ dx)
    if sxx <= 0:
        raise ValueError("x: constant; a slope needs at least two distinct x values")
    w = dx / sxx
    slope = float(w @ y)
    resid = y - y.mean() - slope * dx
    _, m = integrated_time(resid, c, bias_corrected=False)
    m = max(int(m), 1)
    size = 1 << (2 * n - 1).bit_length()
    fr, fw = np.fft.rfft(resid, size), np.fft.rfft(w, size)
    gamma = np.fft.irfft(fr * np.conjugate(fr), size)[:m + 1] / n          # γ̂(k), biased 1/N
    ww = np.fft.irfft(fw * np.conjugate(fw), size)[:m + 1]                 # Σ_i w_i w_{i+k}
    k = np.arange(m + 1)
    bart = 1.0 - k / (m + 1.0)
    var = float(gamma[0] * ww[0] + 2.0 * np.sum(bart[1:] * gamma[1:] * ww[1:]))
    se = math.sqrt(max(var, 0.0))
    dof = max(n / (2.0 * m + 1.0), 1.0)
    return Trend(slope, se, dof, t_halfwidth(se, dof), float(y.mean()), float(x[-1] - x[0]), m)


# ------------------------------------------------------------------ steady state: where the running drag stops rising
@dataclass(frozen=True)
class TravelBins:
    """Means of a quantity in consecutive bins of travel, each with its standard error and degrees of freedom."""
    edges: np.ndarray        #: bin edges [m], len(means) + 1
    means: np.ndarray
    stderr: np.ndarray       #: one run: √(g s_j² / n_j), g the statistical inefficiency of the series' second half
    counts: np.ndarray
    dof: np.ndarray          #: Student-t degrees of freedom of each stderr (one run: that of g, the same in every bin)

    @property
    def width(self) -> float:
        return float(self.edges[1] - self.edges[0])

    @property
    def centres(self) -> np.ndarray:
        return 0.5 * (self.edges[:-1] + self.edges[1:])


def travel_bins(travel, y, width: float) -> TravelBins:
    """Bin ``y`` by ``travel`` into [k·width, (k + 1)·width), k = 0 … (only full bins, each ≥ 2 samples).

    Standard errors: s_j the sample standard deviation in bin j, n_j its count, g = N_h se_h² / s_h² the
    statistical inefficiency (samples per independent sample) measured by :func:`estimate_mean` on the
    second half of the series (the part most likely at steady state, and long enough for g): bins shorter
    than the correlation cannot estimate their own g.  Each bin's dof is that of g's estimate.
    """
    travel, y = np.asarray(travel, float), np.asarray(y, float)
    if not (math.isfinite(width) and width > 0):
        raise ValueError(f"width = {width!r}: must be a travel > 0 [m]")
    if len(y) < 16 or len(travel) != len(y):
        raise ValueError(f"samples = {len(y)}: travel bins need at least 16 samples (travel and y alike)")
    half = y[len(y) // 2:]
    est = estimate_mean(half)
    sd = float(np.std(half, ddof=1))
    g = max(len(half) * est.stderr ** 2 / sd ** 2, 1.0) if sd > 0 else 1.0
    nbins = int(math.floor((travel.max() + 1e-12) / width))
    idx = np.floor(travel / width).astype(int)
    means, ses, counts = [], [], []
    for j in range(nbins):
        v = y[idx == j]
        if len(v) < 2:
            nbins = j
            break
        means.append(float(v.mean()))
        ses.append(math.sqrt(g * float(np.var(v, ddof=1)) / len(v)))
        counts.append(len(v))
    return TravelBins(np.arange(nbins + 1) * width, np.array(means), np.array(ses), np.array(counts, int),
                      np.full(nbins, float(est.dof)))


def satterthwaite(coeffs, stderr, dof) -> tuple[float, float]:
    """(standard error, dof) of Σ a_j m_j for independent m_j with standard errors s_j on ν_j dof:
    se² = Σ a_j² s_j², ν = se⁴ / Σ (a_j² s_j²)² / ν_j (Welch–Satterthwaite; F. E. Satterthwaite,
    Biometrics Bull. 2, 110 (1946))."""
    v = np.asarray(coeffs, float) ** 2 * np.asarray(stderr, float) ** 2
    var = float(v.sum())
    den = float(np.sum(v ** 2 / np.asarray(dof, float)))
    return math.sqrt(var), (var ** 2 / den if den > 0 else math.inf)


def pool_bins(bins: list[TravelBins]) -> TravelBins:
    """Bins of several runs pooled bin by bin: each run divided by the mean of its second half of bins (runs at
    other speeds share one scale; the scale's own error, a few bins' worth, is neglected), then inverse-variance
    weighted: m_j = Σ_r w_rj m_rj / W_j, s_j = 1/√W_j, ν_j by :func:`satterthwaite`.  Runs of one bin width."""
    bins = [b for b in bins if len(b.means) >= 2]
    if not bins:
        raise ValueError("bins: none with at least 2 bins to pool")
    width = bins[0].width
    if any(abs(b.width - width) > 1e-12 * width for b in bins):
        raise ValueError(f"bins: widths {sorted({b.width for b in bins})} differ; pool runs binned alike")
    nmax = max(len(b.means) for b in bins)
    num, den, cnt, nu_den = np.zeros(nmax), np.zeros(nmax), np.zeros(nmax, int), np.zeros(nmax)
    for b in bins:
        scale = float(np.mean(b.means[len(b.means) // 2:]))
        w = (scale / b.stderr) ** 2
        k = len(b.means)
        num[:k] += w * b.means / scale
        den[:k] += w
        cnt[:k] += b.counts
        nu_den[:k] += w ** 2 / b.dof
    keep = int(np.count_nonzero(den > 0))
    den, nu_den = den[:keep], nu_den[:keep]
    return TravelBins(np.arange(keep + 1) * width, num[:keep] / den, 1.0 / np.sqrt(den), cnt[:keep],
                      den ** 2 / nu_den)


@dataclass(frozen=True)
class SteadyState:
    """Where a drag-versus-travel record reaches its plateau (:func:`steady_start`)."""
    start: float             #: travel from which the record is steady [m] (nan: not within the record)
    start_bin: int           #: index of the first steady bin (−1: none)
    plateau: float           #: weighted mean of the bins from start_bin on
    plateau_se: float
    slope: float             #: weighted least-squares slope of those bins [per m]
    slope_ci: float          #: its 95 % (``level``) half-width
    step: float              #: first steady bin minus the mean of the later ones
    step_ci: float
    bins: TravelBins

    @property
    def found(self) -> bool:
        return self.start_bin >= 0


def _tq(level: float, dof) -> float:
    return float(stats.t.ppf(0.5 + level / 2.0, max(float(dof), 1.0)))


def _step(m, s, nu, level):
    """(step, half-width): m_0 minus the weighted mean of m_1 …, with its two-sided t interval (ν by
    :func:`satterthwaite`)."""
    w = 1.0 / s[1:] ** 2
    rest = w / w.sum()
    se, dof = satterthwaite(np.r_[1.0, -rest], s, nu)
    return float(m[0] - rest @ m[1:]), _tq(level, dof) * se


def _remainder_steady(m, s, nu, c, level, head):
    """The tests of :func:`steady_start` on bins (means m, errors s, dof ν, centres c): (steady, plateau
    mean, its se, slope, slope half-width, step, step half-width)."""
    w = 1.0 / s ** 2
    sw = w.sum()
    mean = float((w * m).sum() / sw)
    cbar = float((w * c).sum() / sw)
    a = w * (c - cbar) / float((w * (c - cbar) ** 2).sum())          # slope = Σ a_j m_j
    slope = float(a @ m)
    se, dof = satterthwaite(a, s, nu)
    slope_ci = _tq(level, dof) * se
    steps = [_step(m[i:], s[i:], nu[i:], level) for i in range(head)]
    ok = abs(slope) <= slope_ci and all(abs(d) <= bound for d, bound in steps)
    return ok, mean, math.sqrt(1.0 / sw), slope, slope_ci, steps[0][0], steps[0][1]


def steady_start(bins: TravelBins, *, min_bins: int = 4, level: float = 0.95, head: int = 2) -> SteadyState:
    """The first bin from which a binned drag record is a plateau.

    Rule: the steady state starts at the left edge of the first bin k such that the bins k … J − 1 (at least
    ``min_bins`` of them) pass three tests at ``level``:

    (i)   **no trend**: their weighted least-squares slope against bin centre has an interval holding 0;
    (ii)  **no step**: bin k agrees with the weighted mean of the bins after it (m_k − M_{>k} within
          t · √(s_k² + 1/Σ_{>k} w)) — the test with power where a rise ends, which (i) dilutes over a long tail;
    (iii) **every bin agrees** with their weighted mean M within simultaneous intervals,
          |m_j − M| ≤ t_{1 − α/(2m), ν_j} √(s_j² − 1/Σw) (Bonferroni–Dunn over the m bins, O. J. Dunn, J. Am.
          Stat. Assoc. 56, 52 (1961); s_j² − 1/Σw is var(m_j − M) for independent bins, M holding m_j).

    Intervals are Student t, dof by :func:`satterthwaite` from the bins' own dof.  A stationary record fails
    one of the three at its first bin in ≲ 3 (1 − ``level``) of cases and is then called steady one bin
    later; a rising record fails (i) or (ii) until the rise left is within the bins' errors.  Bins must be
    longer than the correlation time (then neighbouring means are nearly independent).
    """
    m, s, nu = bins.means, bins.stderr, np.asarray(bins.dof, float) * np.ones(len(bins.means))
    c = bins.centres
    if min_bins < 3:
        raise ValueError(f"min_bins = {min_bins!r}: a slope and its interval need at least 3 bins")
    for k in range(0, len(m) - min_bins + 1):
        if not np.all(s[k:] > 0):
            continue
        ok, *numbers = _remainder_steady(m[k:], s[k:], nu[k:], c[k:], level, head)
        if ok:
            return SteadyState(float(bins.edges[k]), k, *numbers, bins)
    nan = float("nan")
    return SteadyState(nan, -1, nan, nan, nan, nan, nan, nan, bins)


def steady_start_interval(bins: TravelBins, *, draws: int = 400, seed: int = 0, level: float = 0.95,
                          min_bins: int = 4) -> tuple[float, float]:
    """(lo, hi): the 2.5 and 97.5 percentiles of :func:`steady_start`'s start over a parametric bootstrap
    that redraws every bin mean from N(m_j, s_j²) (bins independent); draws that find no plateau count as
    the record's end.  An interval for the rule's answer, not for a physical transient length."""
    rng = np.random.default_rng(seed)
    starts = []
    end = float(bins.edges[-1])
    for _ in range(draws):
        b = TravelBins(bins.edges, bins.means + bins.stderr * rng.standard_normal(len(bins.means)), bins.stderr,
                       bins.counts, bins.dof)
        st = steady_start(b, min_bins=min_bins, level=level)
        starts.append(st.start if st.found else end)
    lo, hi = np.percentile(starts, [2.5, 97.5])
    return float(lo), float(hi)
