"""The adaptive stop condition on synthetic drag rows with a known mean and correlation."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from validation.drag.adaptive import TargetInterval, stop_count, target_met
from validation.drag.statistics import estimate_mean


def rows_from(drag, dt=1e-3, intruder=3):
    return [{"time": (k + 1) * dt, f"fx_{intruder}": -f} for k, f in enumerate(drag)]


def ar1(phi, n, seed):
    e = np.random.default_rng(seed).standard_normal(n)
    e[0] /= math.sqrt(1 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e)


def run_until_stopped(cond, rows):
    for k in range(1, len(rows) + 1):
        reason = cond(rows[:k])
        if reason:
            return k, reason
    return None, ""


def test_stops_once_the_half_width_is_below_the_target_and_not_before():
    drag = 200 + 20 * ar1(0.9, 20000, seed=1)
    rows = rows_from(drag)
    cond = TargetInterval(3, t_start=0.5, target=0.03, cadence=200)
    k, reason = run_until_stopped(cond, rows)
    assert k is not None and "target interval reached" in reason and k % 200 == 0
    est = cond.last
    assert est.converged and est.ci95 < 0.03 * est.mean
    assert abs(est.mean - 200) < 3 * est.ci95
    # the target held at this check and at the one before; one check earlier it had not held twice
    assert cond.met(rows, k)[0] and cond.met(rows, k - 200)[0]
    assert not (cond.met(rows, k - 200)[0] and cond.met(rows, k - 400)[0])
    assert k == stop_count(drag[500:], 0.03, 200, transient=500)   # the array form stops at the same sample


def test_a_tighter_target_runs_longer_and_transient_samples_are_ignored():
    drag = np.concatenate([np.full(500, 5000.0), 200 + 20 * ar1(0.9, 30000, seed=2)])
    rows = rows_from(drag)
    loose, _ = run_until_stopped(TargetInterval(3, 0.5, 0.04, cadence=250), rows)
    tight, _ = run_until_stopped(TargetInterval(3, 0.5, 0.02, cadence=250), rows)
    assert loose is not None and tight is not None and tight > 2 * loose


def test_checks_only_at_the_cadence_and_refuses_bad_targets():
    cond = TargetInterval(3, 0.0, 0.5, cadence=100, min_samples=8)
    rows = rows_from(np.full(99, 10.0))
    assert cond(rows) == "" and cond.last is None          # 99 samples: no check yet
    assert cond(rows_from(np.full(100, 10.0))) == ""       # met at the first check: not yet twice
    assert cond.last is not None and cond.met(rows_from(np.full(100, 10.0)), 100)[0]
    assert cond(rows_from(np.full(200, 10.0))).startswith("target interval reached")
    with pytest.raises(ValueError, match="target = 0"):
        TargetInterval(3, 0.0, 0.0)


# ------------------------------------------------------------------- wired into the sweep (item: --target-ci)
import argparse
import json

import pandas as pd

from adapters.errors import EngineError
from adapters.result import Result
from validation import drag_cli
from validation.drag.adaptive import TARGET_REASON, RunTarget
from validation.drag.presets import preset
from validation.drag.report import build_report
from validation.drag.statistics import estimate_mean
from validation.drag.sweep import check_complete, run_sweep


class _Scene:
    n_steps, sample_every = 1000, 10


def _result(samples, **metadata):
    ts = pd.DataFrame({"time": np.arange(1, samples + 1) * 1e-4, "fx_3": np.ones(samples),
                       "kinetic_energy": np.ones(samples)})
    return Result(ts, {"engine": "reference", **metadata})


def test_check_complete_accepts_an_early_stop_only_when_the_target_stopped_it():
    check_complete(_result(100, steps=1000, complete=True), _Scene())
    check_complete(_result(40, steps=400, complete=False, stopped=f"{TARGET_REASON}: 1 ± 0.01"), _Scene())
    with pytest.raises(EngineError, match="40 of 100"):
        check_complete(_result(40, steps=400, complete=False, stopped="timeout"), _Scene())
    with pytest.raises(EngineError, match="incomplete"):       # samples missing even for a target stop
        check_complete(_result(39, steps=400, complete=False, stopped=f"{TARGET_REASON}: 1 ± 0.01"), _Scene())
    with pytest.raises(EngineError):
        check_complete(_result(100, steps=1000, complete=False), _Scene())


def test_run_target_checks_the_samples_the_engine_passes_at_its_cadence():
    rng = np.random.default_rng(7)
    rows = [{"time": (k + 1) * 1e-3, "fx_3": -100.0 + rng.normal()} for k in range(400)]
    stop = RunTarget(TargetInterval(3, 0.0, 0.01, cadence=100))
    assert stop(None, rows[:99]) == ""                     # before the first check: no work, no stop
    assert stop(None, rows[:100]) == ""                    # white noise, σ/√100 ≪ 1 % of 100 N: met once …
    assert stop(None, rows[:200]).startswith(TARGET_REASON)   # … and at the next check: stop
    fresh = RunTarget(TargetInterval(3, 0.0, 0.01, cadence=100))
    assert fresh(None, rows[:200]).startswith(TARGET_REASON)  # a resumed run recomputes the check before
    strict = RunTarget(TargetInterval(3, 0.0, 1e-5, cadence=100))
    assert strict(None, rows) == ""                        # 1e-5 of the mean is out of reach


def test_setup_validates_the_target_and_keeps_the_bed():
    with pytest.raises(ValueError, match="target_ci = 1.5"):
        preset("ci-tiny", target_ci=1.5)
    with pytest.raises(ValueError, match="target_check = 0.0"):
        preset("ci-tiny", target_check=0.0)
    assert preset("ci-tiny", target_ci=0.03).bed_key() == preset("ci-tiny").bed_key()


def test_a_reference_run_stops_at_the_target_and_the_sweep_keeps_it(tiny_cache, tmp_path):
    # ci-tiny's drag fluctuates by about its mean: over 0.5 s its 95 % half-width is ≈ 1.2 × the mean, and a
    # loose target (± 80 %) is reached near 1 s, well before the 2 s the set-up allows
    setup = preset("ci-tiny", total_time=2.0, target_ci=0.8, target_check=0.02)
    out = run_sweep([setup], ["reference"], tmp_path, workers=0, cache_dir=tiny_cache, like_for_like=False)
    assert not out.failed and len(out.rows) == 1
    (row,) = out.rows
    assert row["target_applied"] and row["target_reached"]
    assert row["simulated_time"] < row["planned_time"] - 0.02
    assert row["achieved_ci"] < 0.8 and row["converged"]
    # the row counts the steps run, not those the scene allowed (the cost tables divide wall time by them)
    assert row["steps"] == round(row["simulated_time"] / setup.dt) < row["planned_steps"] == round(
        setup.duration / setup.dt)
    # the run stopped at a check (every 0.02 s = 40 samples) and its row measures exactly what was recorded
    (job,) = (tmp_path / "jobs").iterdir()
    ts = pd.read_csv(job / "result" / "timeseries.csv")
    assert len(ts) % 40 == 0 and abs(ts["time"].iloc[-1] - row["simulated_time"]) < 1e-12
    drag = -ts[f"fx_{row['intruder']}"].to_numpy()[ts["time"].to_numpy() > setup.transient]
    est = estimate_mean(drag)
    assert est.mean == pytest.approx(row["mean_force"]) and est.ci95 == pytest.approx(row["mean_force_ci"])
    # the target held at the last two checks, and not at both of the two before (the run did not stop late)
    assert target_met(drag, 0.8)[0] and target_met(drag[:-40], 0.8)[0]
    assert not (target_met(drag[:-40], 0.8)[0] and target_met(drag[:-80], 0.8)[0])
    text = build_report(tmp_path, tiny_cache).read_text()
    assert "## Adaptive run length" in text and "reference-only" in text


def test_cli_target_flag_reaches_every_setup_and_the_json():
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["drag", "--preset", "ci-tiny", "--speeds", "0.5,1", "--target-ci", "0.03"])
    assert [s.target_ci for s in drag_cli.setups_from_args(args)] == [0.03, 0.03]
    with pytest.raises(ValueError, match="target_ci = -0.1"):
        drag_cli.setups_from_args(parser.parse_args(["drag", "--target-ci", "-0.1"]))
    row = {"key": "k", "engine": "yade", "radius": 0.05, "speed": 0.5, "friction_angle": 15, "froude": 1.4,
           "mean_force": 1.0, "mean_force_ci": 0.1, "contacts": 3, "coordination": 4, "kappa": 1.2,
           "target_ci": 0.03, "target_applied": False, "target_reached": False, "achieved_ci": 0.1,
           "simulated_time": 0.07, "planned_time": 0.07}
    summary = drag_cli.job_summary(row)
    assert summary["target_applied"] is False and summary["achieved_ci"] == 0.1
    assert "reference-only" in drag_cli.target_note(row)
    json.dumps(summary, allow_nan=False)


# ------------------------------------------------- a stop that does not pick its luck: coverage at stop time
def ar_batch(coeffs, n, reps, seed, burn=500):
    """``reps`` AR(p) series x_t = Σ φ_k x_{t−k} + ε_t, ε ~ N(0, 1), true mean 0 (started ``burn`` samples early)."""
    e = np.random.default_rng(seed).standard_normal((reps, n + burn))
    return lfilter([1.0], np.r_[1.0, -np.asarray(coeffs)], e, axis=1)[:, burn:]


def block_bootstrap(x, n, reps, seed, block):
    """Circular block-bootstrap surrogates of ``x`` (Politis & Romano 1992): ``reps`` series of ``n`` samples
    made of blocks of ``block`` consecutive samples from uniform random starts; their true mean is mean(x)."""
    starts = np.random.default_rng(seed).integers(0, len(x), (reps, -(-n // block)))
    idx = (starts[:, :, None] + np.arange(block)) % len(x)
    return x[idx].reshape(reps, -1)[:, :n]


def at_stop(series, mean, target, cadence):
    """(coverage, mean bias in standard errors, runs stopped) of the interval a run reports when the adaptive
    rule stops it: the fixed-length estimate (estimate_mean over the whole window, as measure_run reports)."""
    covered, z = [], []
    for x in series:
        count = stop_count(x, target, cadence)
        if count is None:
            continue
        est = estimate_mean(x[:count])
        covered.append(abs(est.mean - mean) <= est.ci95)
        z.append((est.mean - mean) / est.stderr)
    return float(np.mean(covered)), float(np.mean(z)), len(z)


STORED = Path(__file__).parent / "data" / "drag_paper_t15_fr05.csv"     # provenance in its header


@pytest.mark.parametrize("coeffs, target, cadence", [((0.8,), 0.06, 50), ((0.5, 0.3), 0.08, 50)],
                         ids=["AR1", "AR2"])
def test_the_interval_at_stop_time_covers_on_autoregressive_series(coeffs, target, cadence):
    # stops fall at ≈ 40–60 τ, just past the 30 τ convergence floor, where picking a lucky σ would show
    cov, bias, stopped = at_stop(10.0 + ar_batch(coeffs, 4000, 600, seed=len(coeffs)), 10.0, target, cadence)
    assert stopped >= 590
    assert cov >= 0.95
    assert abs(bias) <= 0.1


@pytest.mark.parametrize("target", [0.025, 0.035])
def test_the_interval_at_stop_time_covers_on_surrogates_of_a_stored_run(target):
    x = np.loadtxt(STORED)
    assert len(x) == 1025
    cov, bias, stopped = at_stop(block_bootstrap(x, 3000, 400, seed=4, block=64), float(x.mean()), target, 50)
    assert stopped >= 390
    assert cov >= 0.95
    assert abs(bias) <= 0.1


def test_one_lucky_check_does_not_stop_a_run():
    # the target holds at exactly one check (a low-scatter stretch), not at the next: no stop there
    rng = np.random.default_rng(3)
    noisy, calm = 100 + 30 * rng.standard_normal(200), 100 + 0.3 * rng.standard_normal(100)
    drag = np.concatenate([calm, noisy, noisy])
    assert target_met(drag[:100], 0.01)[0] and not target_met(drag[:200], 0.01)[0]
    assert stop_count(drag, 0.01, 100) != 100
