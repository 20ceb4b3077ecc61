"""Force drops, spectra and the two-sample test on synthetic stick–slip signals with known content."""
import numpy as np
import pandas as pd
import pytest

from validation.drag.fluctuations import (drop_size_test, drop_statistics, fluctuation_table, force_drops,
                                          power_spectrum)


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


def test_spectrum_peaks_at_the_stick_slip_frequency():
    f = sawtooth(4096, 32, 10.0)
    freq, psd = power_spectrum(f, 1e-3, nperseg=512)
    assert freq[1 + np.argmax(psd[1:])] == pytest.approx(1000 / 32, rel=0.05)
    summary, _ = drop_statistics(f, 1e-3)
    assert summary.spectral_peak == pytest.approx(1000 / 32, rel=0.2)
    assert summary.drop_rate == pytest.approx(1000 / 32, rel=0.05)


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
                     "speed": 0.5, "friction_angle": 15.0, "froude": 1.4})
    out = fluctuation_table(tmp_path, pd.DataFrame(rows))
    assert len(out["runs"]) == 3 and len(out["pairs"]) == 3
    by = {r["engine"]: r for r in out["runs"]}
    assert by["liggghts"]["mean_drop"] == pytest.approx(60.0) and by["yade"]["mean_drop"] == pytest.approx(20.0)
    pairs = {(p["engine"], p["reference"]): p for p in out["pairs"]}
    assert pairs[("yade", "reference")]["ks_statistic"] == 0.0
    assert pairs[("liggghts", "reference")]["ks_pvalue"] < 1e-6
