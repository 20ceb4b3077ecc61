"""Force drops, spectra and the two-sample test on synthetic stick–slip signals with known content."""
import math

import numpy as np
import pandas as pd
import pytest

from validation.drag.fluctuations import (MIN_SEGMENT, drop_size_test, drop_statistics, fluctuation_table,
                                          force_drops, power_spectrum, spectrum)


def sawtooth(n, period, drop, dt=1e-3):
    """Slow linear rise by ``drop`` over ``period`` − 1 samples, then one sudden fall back: one drop per period."""
    i = np.arange(n)
    return 100 + drop * (i % period) / (period - 1)


def test_force_drops_finds_each_slip_with_its_size_and_duration():
    f = sawtooth(1000, 50, 20.0)
    sizes, durations = force_drops(f, 1e-3)
    assert len(sizes) == 1000 // 50 - 1 and np.allclose(sizes, 20.0) and np.allclose(durations, 1e-3)
    # a two-sample fall is one drop of the summed size
    g = np.array([0, 1, 2, 3, 1.5, 0.5, 1, 2])
    s, d = force_drops(g, 0.1)
    assert list(s) == [2.5] and list(d) == [pytest.approx(0.2)]
    assert len(force_drops(g, 0.1, min_size=3.0)[0]) == 0


def ar1(n, phi, rng, burn=1000):
    """x_t = φ x_{t−1} + e_t, e_t ~ N(0, 1): Var(x̄) → 1 / ((1 − φ)² n) for large n."""
    from scipy import signal
    return signal.lfilter([1.0], [1.0, -phi], rng.normal(size=n + burn))[burn:]


def test_spectrum_peaks_at_the_stick_slip_frequency():
    f = sawtooth(8192, 32, 10.0)
    freq, psd = power_spectrum(f, 1e-3)
    assert freq[1] == pytest.approx(1000 / MIN_SEGMENT)                      # ≈ 1 Hz bins, not 15.6 Hz
    assert freq[1 + np.argmax(psd[1:])] == pytest.approx(1000 / 32, rel=0.05)
    summary, _ = drop_statistics(f, 1e-3)
    assert summary.spectral_peak == pytest.approx(1000 / 32, rel=0.05) and not summary.red_spectrum
    assert summary.spectrum_note == "" and summary.spectrum_segments == 15
    assert summary.drop_rate == pytest.approx(1000 / 32, rel=0.05)


def test_a_red_spectrum_gets_no_peak_frequency():
    """AR(1) drag wanders slowly: its spectrum is highest at the lowest bins, which a 64-sample segment
    reported as a 15.6 Hz "peak"; here it is called red and gets no frequency."""
    rng = np.random.default_rng(3)
    for phi in (0.9, 0.99):
        sp = spectrum(100 + ar1(9000, phi, rng), 1e-3)
        assert math.isnan(sp.peak) and sp.note
        summary, _ = drop_statistics(100 + ar1(9000, phi, rng), 1e-3)
        assert math.isnan(summary.spectral_peak) and summary.spectrum_note
    assert spectrum(100 + ar1(9000, 0.99, rng), 1e-3).red
    # a sinusoid on the same red noise is a peak again
    t = np.arange(9000) * 1e-3
    sp = spectrum(100 + ar1(9000, 0.9, rng) + 20 * np.sin(2 * np.pi * 40 * t), 1e-3)
    assert sp.peak == pytest.approx(40, abs=1.0) and not sp.red


def test_a_window_shorter_than_one_segment_says_so_instead_of_a_spectrum():
    sp = spectrum(np.ones(1000), 1e-3)
    assert sp.segments == 0 and len(sp.psd) == 0 and math.isnan(sp.low_level)
    assert "1000 samples, fewer than one 1024-sample Welch segment" in sp.note
    summary, _ = drop_statistics(sawtooth(1000, 32, 10.0), 1e-3)
    assert summary.spectrum_segments == 0 and math.isnan(summary.spectral_peak) and "no spectrum" in summary.spectrum_note
    with pytest.raises(ValueError, match="1000 samples"):
        power_spectrum(np.ones(1000), 1e-3)
    with pytest.raises(ValueError, match=r"nperseg = 64: must be a whole number of samples >= 1024"):
        power_spectrum(np.ones(4096), 1e-3, nperseg=64)


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.8])
def test_the_low_frequency_level_gives_the_variance_of_the_mean(phi):
    """σ²_mean = G(0⁺)/(2T) for scipy's one-sided density: on AR(1), Var(x̄) = 1/((1 − φ)² N) to O(1/N)
    (off by 2 with G/T, by 0.8 with Welch bin 1).  Mean over 200 series: ± 1.5 % sampling error."""
    rng = np.random.default_rng(11)
    n, dt = 16384, 1e-3
    var = [spectrum(ar1(n, phi, rng), dt).mean_stderr ** 2 for _ in range(200)]
    assert np.mean(var) == pytest.approx(1.0 / ((1 - phi) ** 2 * n), rel=0.06)


def test_ks_tells_different_drop_distributions_apart():
    rng = np.random.default_rng(0)
    same = drop_size_test(rng.exponential(1.0, 300), rng.exponential(1.0, 300))
    other = drop_size_test(rng.exponential(1.0, 300), rng.exponential(2.0, 300))
    assert same["ks_pvalue"] > 0.01 and other["ks_pvalue"] < 1e-4
    assert np.isnan(drop_size_test([1.0], [1.0, 2.0])["ks_pvalue"])


def test_fluctuation_table_per_run_and_per_pair(tmp_path):
    rows = []
    for key, engine, drop in (("k1", "reference", 20.0), ("k2", "yade", 20.0), ("k3", "liggghts", 60.0)):
        d = tmp_path / "jobs" / key / "result"
        d.mkdir(parents=True)
        t = (np.arange(2000) + 1) * 1e-3
        pd.DataFrame({"time": t, "fx_3": -sawtooth(2000, 40, drop)}).to_csv(d / "timeseries.csv", index=False)
        rows.append({"key": key, "engine": engine, "intruder": 3, "transient": 0.1, "bed_key": "b", "radius": 0.05,
                     "speed": 0.5, "friction_angle": 15.0, "froude": 1.4, "stderr": 0.5})
    out = fluctuation_table(tmp_path, pd.DataFrame(rows))
    assert len(out["runs"]) == 3 and len(out["pairs"]) == 3
    by = {r["engine"]: r for r in out["runs"]}
    assert by["liggghts"]["mean_drop"] == pytest.approx(60.0) and by["yade"]["mean_drop"] == pytest.approx(20.0)
    assert by["yade"]["spectral_peak"] == pytest.approx(25.0, rel=0.05) and by["yade"]["spectrum_segments"] == 2
    assert by["yade"]["spectral_to_stderr"] == pytest.approx(by["yade"]["spectral_stderr"] / 0.5)
    pairs = {(p["engine"], p["reference"]): p for p in out["pairs"]}
    assert pairs[("yade", "reference")]["ks_statistic"] == 0.0
    assert pairs[("liggghts", "reference")]["ks_pvalue"] < 1e-6


def _store_runs(tmp_path, series):
    rows = []
    for key, (engine, f) in series.items():
        d = tmp_path / "jobs" / key / "result"
        d.mkdir(parents=True)
        t = (np.arange(len(f)) + 1) * 1e-3
        pd.DataFrame({"time": t, "fx_3": -f}).to_csv(d / "timeseries.csv", index=False)
        rows.append({"key": key, "engine": engine, "intruder": 3, "transient": 0.0, "bed_key": "b", "radius": 0.05,
                     "speed": 0.5, "friction_angle": 15.0, "froude": 1.4, "stderr": 0.1})
    return pd.DataFrame(rows)


def test_report_lines_and_figure_claim_no_frequency_for_a_red_or_short_spectrum(tmp_path):
    from validation.drag.report import fig_fluctuations, fluctuation_lines

    rng = np.random.default_rng(5)
    table = _store_runs(tmp_path, {"k1": ("reference", 100 + ar1(9000, 0.99, rng)),
                                   "k2": ("yade", sawtooth(9000, 32, 10.0)),
                                   "k3": ("liggghts", sawtooth(900, 32, 10.0))})
    lines = fluctuation_lines(fluctuation_table(tmp_path, table))
    row = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in lines if line.startswith("| ")}
    assert row["reference"][8] == "red"                               # no "15.6 Hz" from the first bin
    assert row["yade"][8] == "31.2"
    assert row["liggghts"][8].startswith("no spectrum: 900 samples")
    assert "1024-sample" in lines[0] and "σ from S(0)" in lines[2]
    assert fig_fluctuations(table, tmp_path, tmp_path / "fl.png").exists()
