"""Paired engine comparisons on synthetic traces with a known ratio and a known parting time."""
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from scipy.signal import lfilter

from validation.drag.analysis import unpaired_ratio
from validation.drag.statistics import estimate_mean

from validation.drag.paired import (DECORRELATION_FRACTION, ENVELOPE_SAMPLES, compare_pair, decorrelation_time,
                                    match_series, paired_table, ratio_of_means)


def ar1(phi, n, rng):
    e = rng.standard_normal(n)
    e[0] /= math.sqrt(1 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e)


def test_paired_ratio_covers_a_known_ratio_and_is_far_sharper_than_unpaired():
    rng = np.random.default_rng(1)
    covered, gains = 0, []
    reps, n, true = 200, 2000, 1.002
    for _ in range(reps):
        shared = 100 + 20 * ar1(0.95, n, rng)                 # the common trajectory
        b = shared + 0.05 * ar1(0.5, n, rng)
        a = true * shared + 0.05 * ar1(0.5, n, rng)
        r, se, dof, _ = ratio_of_means(a, b)
        ci = se * stats.t.ppf(0.975, dof)
        covered += abs(r - true) <= ci
        ea, eb = estimate_mean(a), estimate_mean(b)
        gains.append(unpaired_ratio(ea.mean, ea.stderr, ea.dof, eb.mean, eb.stderr, eb.dof)[1] / ci)
    assert covered / reps >= 0.93
    assert np.median(gains) > 10


def test_decorrelation_time_finds_where_the_traces_part():
    rng = np.random.default_rng(2)
    t = np.arange(4000) * 1e-3
    a = 50 + 10 * ar1(0.9, 4000, rng)
    b = a.copy()
    b[2500:] = 50 + 10 * ar1(0.9, 1500, rng)                 # independent after t = 2.5 s
    tdec, parted = decorrelation_time(t, a, b, np.std(a))
    assert parted and 2.5 <= tdec <= 2.5 + 2 * ENVELOPE_SAMPLES * 1e-3
    same, parted = decorrelation_time(t, a, a + 1e-6, np.std(a))
    assert not parted and same == pytest.approx(t[-1])


def test_decorrelation_threshold_is_the_stated_fraction_just_inside_and_outside():
    t = np.arange(100) * 1e-3
    a = np.zeros(100)
    for factor, parted in ((0.99, False), (1.01, True)):
        b = np.full(100, factor * DECORRELATION_FRACTION * 2.0)
        assert decorrelation_time(t, a, b, 2.0)[1] is parted


def test_match_series_keeps_common_times():
    t, a, b = match_series([0, 1e-3, 2e-3, 3e-3], [1, 2, 3, 4], [1e-3, 2e-3, 3e-3, 4e-3], [20, 30, 40, 50], 1e-3)
    assert np.allclose(t, [1e-3, 2e-3, 3e-3]) and list(a) == [2, 3, 4] and list(b) == [20, 30, 40]


def test_compare_pair_fields_and_window():
    rng = np.random.default_rng(3)
    t = np.arange(500) * 1e-3
    b = 10 + ar1(0.8, 500, rng)
    a = 1.5 * b
    a[:100] = 0.0                                             # the transient differs wildly: excluded
    c = compare_pair(t, a, b, t_start=t[99])
    assert c.samples == 400
    assert c.paired_ratio == pytest.approx(1.5) and c.paired_ratio_ci < 1e-9
    assert c.trace_correlation == pytest.approx(1.0)
    assert c.rms_difference == pytest.approx(np.sqrt(np.mean((0.5 * b[100:]) ** 2)))
    assert c.decorrelated and c.decorrelation_time == pytest.approx(t[ENVELOPE_SAMPLES - 1])
    with pytest.raises(ValueError, match="need at least 8"):
        compare_pair(t, a, b, t_start=t[-3])


def _job(tmp_path, key, engine, force, transient=0.01):
    d = tmp_path / "jobs" / key / "result"
    d.mkdir(parents=True)
    t = np.arange(len(force)) * 5e-4 + 5e-4
    pd.DataFrame({"time": t, "fx_7": -force}).to_csv(d / "timeseries.csv", index=False)
    return {"key": key, "engine": engine, "intruder": 7, "transient": transient, "bed_key": "b", "radius": 0.05,
            "speed": 0.5, "friction_angle": 15.0}


def test_paired_table_pairs_every_engine_on_the_same_point(tmp_path):
    rng = np.random.default_rng(4)
    base = 100 + 10 * ar1(0.9, 200, rng)
    rows = [_job(tmp_path, "k1", "reference", base), _job(tmp_path, "k2", "yade", 1.01 * base),
            _job(tmp_path, "k3", "liggghts", 0.99 * base)]
    recs = paired_table(tmp_path, pd.DataFrame(rows))
    pairs = {(r["engine"], r["reference"]) for r in recs}
    assert pairs == {("yade", "reference"), ("liggghts", "reference"), ("yade", "liggghts")}
    yade = next(r for r in recs if r["engine"] == "yade" and r["reference"] == "reference")
    assert yade["paired_ratio"] == pytest.approx(1.01) and yade["key"] == "k2" and yade["reference_key"] == "k1"
    assert yade["samples"] == int(np.sum(np.arange(200) * 5e-4 + 5e-4 > 0.01 + 1e-12))


def test_paired_table_skips_a_pair_with_too_few_common_samples(tmp_path):
    rng = np.random.default_rng(5)
    base = 100 + 10 * ar1(0.9, 200, rng)
    rows = [_job(tmp_path, "k1", "reference", base), _job(tmp_path, "k2", "yade", base, transient=0.098)]
    assert paired_table(tmp_path, pd.DataFrame(rows)) == []


def test_precision_builds_of_one_engine_pair_on_one_bed(tiny_cache, tmp_path):
    from validation.drag.paired import precision_comparison
    from validation.drag.presets import preset

    out = precision_comparison(preset("ci-tiny", total_time=0.05), tiny_cache, tmp_path)
    assert (out["engine"], out["precision"], out["reference_precision"]) == ("reference", "float32", "float64")
    assert out["samples"] == 60 and out["trace_correlation"] > 0.99      # still one trajectory after 0.05 s
    assert abs(out["paired_ratio"] - 1) < 0.05 and out["rms_difference"] > 0  # but not bit-identical
