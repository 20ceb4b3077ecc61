"""Drag-level prices by paired branches (validation/studies/drag_cost.py) on the ci-tiny bed: each knob resolves
to a paired 95 % interval <= 1 %, a planted friction difference (15° vs 16°) is called different, identical
settings (skin, threads) come out equivalent; the price list's interval rule, Δt rounding, the unpaired
interval, resuming from the branch cache and ``dragbench cost --study dt --preset ci-tiny --quick --json``.

One chain per priced group on one session bed; the whole module runs in about 1–2 minutes on a loaded machine."""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pandas as pd
import pytest

from validation.drag.branches import PRESET_BRANCHES, BranchPlan
from validation.drag.presets import preset
from validation.studies import cost
from validation.studies import drag_cost as dc
from validation.studies.cache import MeasurementCache

SETUP = preset("ci-tiny")
PLAN = PRESET_BRANCHES["ci-tiny"]


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    from validation.drag.bed import drag_scene, prepare_bed

    cache = tmp_path_factory.mktemp("bed")
    return cache, drag_scene(prepare_bed(SETUP, cache), SETUP)


def _by_label(priced):
    return {p.setting.label: p for p in priced["settings"]}


@pytest.fixture(scope="module")
def dt_priced(bed, tmp_path_factory):
    cache_dir, scene = bed
    settings = dc.dt_settings(scene, SETUP.sample_interval, (0.025, 0.05, 0.1), None)
    root = tmp_path_factory.mktemp("dt-cache")
    return {**dc.price_settings(SETUP, cache_dir, tmp_path_factory.mktemp("dt"), settings, PLAN,
                                MeasurementCache(root)), "cache_root": root}


@pytest.fixture(scope="module")
def mixed_priced(bed, tmp_path_factory):
    """float64 (reference) against float32, the skin at 0.4 r̄ (reset-then-skip) and friction 16° (planted)."""
    cache_dir, scene = bed
    settings = dc.precision_settings()
    effects = {s.label: s for s in dc.effect_settings(scene, control_friction=16.0, threads=())}
    settings += [effects["skin 0.4 r"], effects["control: friction 16 deg"]]
    return dc.price_settings(SETUP, cache_dir, tmp_path_factory.mktemp("mixed"), settings, PLAN)


def test_each_drag_knob_resolves_to_a_paired_interval_within_one_percent(dt_priced, mixed_priced):
    for priced in (dt_priced, mixed_priced):
        for p in priced["settings"]:
            assert not p.failed, p.setting.label
            d, ci, _ = p.differences["mean_drag"]
            # the planted control is other physics, so its branches decorrelate: ±1.7 % on the ci-tiny bed
            # (measured); its job is to be detected (next test)
            bound = 0.025 if p.setting.knob == "friction" else 0.01
            assert p.branches == PLAN.count and 0 <= ci <= bound, (p.setting.label, d, ci)
            assert p.cpu_per_sim_s > 0 and p.wall_per_sim_s > 0
            assert set(p.differences) == set(dc.QUANTITIES)
    # Δt carries the chain's springs: its window starts at the restart; the skin runs reset-then-skip
    assert all(p.window_start == 0.0 for p in dt_priced["settings"])
    assert _by_label(mixed_priced)["skin 0.4 r"].window_start == pytest.approx(PLAN.skip)
    assert _by_label(mixed_priced)["skin 0.4 r"].partner == "float64 (reset)"


def test_a_planted_friction_difference_is_detected(mixed_priced):
    d, ci, verdict = _by_label(mixed_priced)["control: friction 16 deg"].differences["mean_drag"]
    assert verdict.startswith("different") and abs(d) > ci, (d, ci, verdict)


def test_an_identical_setting_comes_out_equivalent(mixed_priced):
    d, ci, verdict = _by_label(mixed_priced)["skin 0.4 r"].differences["mean_drag"]
    assert verdict == "equivalent within ±2 %" and abs(d) <= max(ci, 1e-12), (d, ci)


def test_threads_are_round_off_only(bed, tmp_path):
    """2 threads against 1 on three short branches (a 2-thread kernel crawls on a loaded machine)."""
    cache_dir, scene = bed
    threads = [s for s in dc.effect_settings(scene, threads=(2,)) if s.knob == "threads"]
    plan = BranchPlan(count=3, span=0.03, window=0.005, skip=0.0)
    priced = dc.price_settings(SETUP, cache_dir, tmp_path, [dc.Setting("1 thread", "threads", 1), *threads], plan)
    (p,) = priced["settings"]
    d, ci, verdict = p.differences["mean_drag"]
    assert p.partner == "1 thread (reset)" and verdict == "equivalent within ±2 %" and abs(d) < 1e-9


def test_a_cached_study_resumes_without_running_the_chain(bed, dt_priced, tmp_path, monkeypatch):
    from validation.drag import branches

    cache_dir, scene = bed
    settings = dc.dt_settings(scene, SETUP.sample_interval, (0.025, 0.05, 0.1), None)
    root = dt_priced["cache_root"]
    monkeypatch.setattr(branches, "branch_points", lambda *a, **k: pytest.fail("ran the chain again"))
    again = dc.price_settings(SETUP, cache_dir, tmp_path, settings, PLAN, MeasurementCache(root))
    assert again["cached"]
    assert [p.differences for p in again["settings"]] == [p.differences for p in dt_priced["settings"]]


def test_dt_settings_make_whole_samples_and_stop_at_the_stable_limit(bed):
    _, scene = bed
    ray = scene.rayleigh_time_step
    settings = dc.dt_settings(scene, SETUP.sample_interval, (0.025, 0.1, 0.4, 0.8), 0.3)
    for s in settings:
        n = SETUP.sample_interval / s.value
        assert n == pytest.approx(round(n), abs=1e-9)
        assert s.value <= 0.3 * ray * (1 + 1e-9)
    assert settings[0].value == pytest.approx(0.025 * ray, rel=0.02)
    assert "stability limit" in settings[-1].label and len(settings) == 4       # 0.4 and 0.8 are above it
    # the preset's own Δt (1e-5 s, 50 steps per sample) is a setting of its own beside the rounded 0.05
    assert [s.label for s in settings if "preset" in s.label] == ["dt 0.0494 x Rayleigh (preset)"]
    # Hertz: t_c ∝ v^{-1/5}, so the steps per contact at 4× the speed are 4^{-1/5} of those at 1×
    spc = [dc.steps_per_contact(scene, v, SETUP.intruder_radius, 1e-5) for v in (0.5, 2.0)]
    assert spc[1] / spc[0] == pytest.approx(4 ** -0.2, rel=1e-9) and 50 < spc[0] < 500


def test_unpaired_difference_is_first_order_in_both_intervals():
    d, ci = dc.unpaired_difference(102.0, 3.0, 100.0, 4.0)
    assert d == pytest.approx(0.02) and ci == pytest.approx(math.hypot(0.03, 102 * 4 / 1e4))
    assert math.isnan(dc.unpaired_difference(1.0, 1.0, 0.0, 1.0)[0])


def _price_frame(rows):
    base = {c: None for c in cost.COLUMNS}
    return pd.DataFrame([{**base, "study": "dt", "engine": "reference", "quantity": "mean_drag", "paired": True,
                          "wall_per_sim_s": 1.0, "cost_ratio": 1.0, **r} for r in rows], columns=cost.COLUMNS)


def test_cheapest_counts_the_whole_interval():
    f = _price_frame([
        dict(setting="ref", difference=0.0, difference_ci=0.0, verdict="reference", cpu_per_sim_s=10.0),
        dict(setting="a", difference=0.001, difference_ci=0.002, verdict="equivalent within ±2 %", cpu_per_sim_s=5.0,
             cost_ratio=0.5, cost_ratio_hi=0.6),
        # |Δ| inside ±0.5 % but its interval reaches beyond: within 1 % only
        dict(setting="b", difference=0.004, difference_ci=0.003, verdict="different but within 2 %", cpu_per_sim_s=2.0,
             cost_ratio=0.2, cost_ratio_hi=0.3),
        dict(setting="c", difference=0.0, difference_ci=0.02, verdict="undecided", cpu_per_sim_s=1.0,
             cost_ratio=0.1, cost_ratio_hi=0.2),
        # inside both bands and cheapest on its median, but its cost ratio's interval reaches above 1: noise
        dict(setting="d", difference=0.0, difference_ci=0.0, verdict="equivalent within ±2 %", cpu_per_sim_s=0.5,
             cost_ratio=0.95, cost_ratio_hi=1.1),
    ])
    best = {c["target"]: c for c in dc.cheapest_within(f)}
    assert best[0.005]["cheapest_setting"] == "a" and best[0.005]["speedup"] == pytest.approx(2.0)
    assert best[0.01]["cheapest_setting"] == "b"
    # nothing shown cheaper: the reference itself
    only_noise = f[f["setting"].isin(["ref", "d"])]
    assert {c["cheapest_setting"] for c in dc.cheapest_within(only_noise)} == {"ref"}
    prices = dc.price_list(f).set_index("setting")
    assert prices.loc["b", "within_1%"] and not prices.loc["b", "within_0.5%"] and not prices.loc["c", "within_1%"]
    # cost.cheapest reports the same, beside the per-quantity targets of the other rows
    rows = cost.cheapest(f)
    assert set(rows["cheapest_setting"]) == {"a", "b"} and set(rows["target"]) == {0.005, 0.01}


def test_price_figure_and_markdown(tmp_path):
    f = _price_frame([dict(setting="ref", difference=0.0, difference_ci=0.0, verdict="reference", cpu_per_sim_s=4.0),
                      dict(setting="x", difference=-0.002, difference_ci=0.001, verdict="different but within 2 %",
                           cpu_per_sim_s=2.0)])
    assert dc.price_figure(f, tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    text = dc.price_markdown(f)
    assert "| dt | x | yes | -0.200 % | ±0.100 % |" in text and "| dt | ±0.5 % | ref |" in text
    assert dc.price_markdown(_price_frame([])) == "" and dc.price_figure(_price_frame([]), tmp_path / "q.png") is None


def test_cost_cli_dt_prints_the_drag_rows_and_the_cheapest(tmp_path, capsys, monkeypatch):
    """``dragbench cost --study dt --preset ci-tiny --quick --json`` (the stability limit fixed at 0.15 of the
    Rayleigh time: the finder has its own tests, tests/validation/studies/test_stability.py)."""
    from validation import cost_cli

    monkeypatch.setattr(cost, "stable_fraction", lambda *a, **k: 0.15)
    p = argparse.ArgumentParser(prog="dragbench")
    cost_cli.register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["cost", "--study", "dt", "--engines", "reference", "--preset", "ci-tiny", "--quick",
                         "--out", str(tmp_path), "--json"])
    assert args.func(args) == 0
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    drag = [r for r in out if r["record"] == "setting" and r["quantity"] == "mean_drag"]
    # 0.025 (the reference), the preset's 1e-5 s, 0.1, the stable limit (0.2 lies above the limit fixed here)
    assert [r["setting"] for r in drag][0].startswith("dt 0.0249 x Rayleigh") and len(drag) == 4
    assert all(r["paired"] and r["difference_ci"] <= 0.01 for r in drag)
    assert "stability limit" in drag[-1]["setting"] and "steps per contact" in drag[-1]["notes"]
    best = [r for r in out if r["record"] == "cheapest" and r.get("rule")]
    assert [b["target"] for b in best] == [0.005, 0.01] and all(b["cheapest_setting"] != "none met" for b in best)
    md = (tmp_path / "cost_dt.md").read_text()
    assert "## Price list" in md and (tmp_path / "plots" / "price_list_dt.png").exists()
    with pytest.raises(SystemExit):
        p.parse_args(["cost", "--study", "dt", "--preset", "paper-huge"])
    assert p.parse_args(["cost", "--study", "dt", "--preset", "paper"]).preset == "paper"
    # the paper presets are accepted (not run here): their own duration, the default plan over 1 m of travel
    setup = cost._drag_setup(True, "paper-half")
    assert setup.name == "paper-half" and cost._branch_plan(setup) == BranchPlan()
    with pytest.raises(ValueError, match="preset = 'paper-mini': allowed: ci-tiny, paper-half, paper"):
        cost.run_study("dt", ["reference"], tmp_path / "x", preset="paper-mini")
