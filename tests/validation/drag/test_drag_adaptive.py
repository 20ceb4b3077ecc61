"""The adaptive stop condition on synthetic drag rows with a known mean and correlation."""
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from validation.drag.adaptive import TargetInterval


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
    # one check earlier the target was not met
    earlier = TargetInterval(3, t_start=0.5, target=0.03, cadence=200)
    assert earlier(rows[:k - 200]) == "" and not (earlier.last.converged and earlier.last.ci95 < 0.03 * earlier.last.mean)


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
    assert cond(rows_from(np.full(100, 10.0))).startswith("target interval reached")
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
    assert stop(None, rows[:100]).startswith(TARGET_REASON)   # white noise, σ/√100 ≪ 1 % of 100 N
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
    # one check earlier the target was not met (the run did not stop late)
    earlier = estimate_mean(drag[:-40])
    assert not (earlier.converged and earlier.ci95 < 0.8 * abs(earlier.mean))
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
