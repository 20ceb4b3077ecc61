"""Drag-level prices of the engine knobs (validation/studies/drag_cost.py): each engine against the reference engine
running the model it realizes, MPI ranks, an engine that is not installed as a row; and the unpaired knobs of the
``size`` study (averaging window, bed size) with the first-order interval of two independent means.

The real-engine tests run LIGGGHTS on the ci-tiny bed with short plans (about 30–60 s on a loaded machine) and are
skipped where it is not installed."""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pandas as pd
import pytest

from validation.drag.branches import BranchPlan
from validation.drag.presets import preset
from validation.studies import cost
from validation.studies import drag_cost as dc

SETUP = preset("ci-tiny")
#: 4 branch points 0.015 s apart, 10 ms skipped (the ci-tiny re-loading time), 30 ms windows
SHORT = BranchPlan(count=4, span=0.0225, window=0.03, skip=0.01)


def _liggghts() -> str:
    return dc.engine_availability("liggghts")


needs_liggghts = pytest.mark.skipif(bool(_liggghts()), reason=f"LIGGGHTS: {_liggghts()}")


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    from validation.drag.bed import drag_scene, prepare_bed

    cache = tmp_path_factory.mktemp("bed")
    return cache, drag_scene(prepare_bed(SETUP, cache), SETUP)


def _missing(monkeypatch, *names):
    """Make ``names`` look not installed (their reason as Engine.info gives one)."""
    real = dc.engine_availability
    monkeypatch.setattr(dc, "engine_availability",
                        lambda e: "not available: lmp not found on PATH" if e in names else real(e))


def test_engine_settings_pair_each_engine_with_its_realized_model(bed, monkeypatch):
    _, scene = bed
    monkeypatch.setattr(dc, "realized_model", lambda e, s: {"tangential_spring": "total"} if e == "liggghts" else None)
    monkeypatch.setattr(dc, "engine_availability", lambda e: "" if e != "yade" else "not available: no yade")
    settings = {s.label: s for s in dc.engine_settings(scene, ["reference", "liggghts", "lammps", "yade"])}
    assert list(settings) == ["reference", "reference (liggghts model)", "liggghts", "lammps", "yade"]
    assert settings["reference"].history and settings["reference"].engine == "reference"
    model = settings["reference (liggghts model)"]
    # the reference engine with the realized model (ContactModel fields, defaults filled), paired with the
    # zero-spring reference; the engine itself paired with that partner; both reset-then-skip
    assert model.model["tangential_spring"] == "total" and model.partner == "reference (reset)" and not model.history
    assert settings["liggghts"].partner == "reference (liggghts model)" and settings["liggghts"].engine == "liggghts"
    # an engine that realizes the scene's model is paired with the zero-spring reference directly
    assert settings["lammps"].partner == "reference (reset)" and not settings["lammps"].history
    assert settings["yade"].unavailable == "not available: no yade"
    # --mpi-ranks: the engines that take ranks run at that many (a setting of its own: another cache key)
    ranked = {s.label: s for s in dc.engine_settings(scene, ["liggghts", "lammps", "yade"], mpi=2)}
    assert ranked["liggghts"].options == ranked["lammps"].options == {"mpi_ranks": 2}
    assert ranked["liggghts"].key() != settings["liggghts"].key() and "2 MPI ranks" in ranked["lammps"].notes


def test_realized_models_are_the_adapters_own(bed):
    from adapters.lammps.mapping import realized_contact_model as lammps_model
    from adapters.liggghts.mapping import realized_contact_model as liggghts_model
    from validation.drag.branches import partner_models

    _, scene = bed
    assert dc.realized_model("liggghts", scene) == liggghts_model(scene, closest=True)[0] != scene.contact_model.to_dict()
    lmp = lammps_model(scene, closest=True)[0]
    assert dc.realized_model("lammps", scene) == (None if lmp == scene.contact_model.to_dict() else lmp)
    assert dc.realized_model("yade", scene) == partner_models(scene, ["yade"])["yade"]
    assert dc.realized_model("reference", scene) is None


def test_a_setting_must_be_paired_with_another_setting(bed, tmp_path):
    cache_dir, _ = bed
    settings = [dc.Setting("reference", "engine", math.nan),
                dc.Setting("x", "engine", math.nan, history=False, partner="nowhere")]
    with pytest.raises(ValueError, match="'x' is paired with 'nowhere', which is not another setting"):
        dc.price_settings(SETUP, cache_dir, tmp_path, settings, SHORT)
    with pytest.raises(ValueError, match="runs on liggghts, which cannot start from the chain's springs"):
        dc.price_settings(SETUP, cache_dir, tmp_path, [settings[0], dc.Setting("l", "engine", 1.0, engine="liggghts")],
                          SHORT)


@needs_liggghts
def test_liggghts_prices_the_same_answer_against_its_model_on_the_reference_engine(bed, tmp_path, monkeypatch):
    """LIGGGHTS against the reference engine running LIGGGHTS' realized model, reset-then-skip, on 4 branches; a
    LAMMPS that is not installed is a row that runs nothing."""
    cache_dir, scene = bed
    _missing(monkeypatch, "lammps")
    settings = dc.engine_settings(scene, ["reference", "liggghts", "lammps"])
    priced = dc.price_settings(SETUP, cache_dir, tmp_path, settings, SHORT)
    by = {p.setting.label: p for p in priced["settings"]}
    assert set(by) == {"reference (liggghts model)", "liggghts", "lammps"}      # the zero-spring reference: a partner
    lig = by["liggghts"]
    assert not lig.failed and lig.partner == "reference (liggghts model)" and lig.window_start == pytest.approx(0.01)
    d, ci, verdict = lig.differences["mean_drag"]
    # the same model in two codes: resolved well inside ±1 % and inside the ±2 % band (measured: +0.05 ± 0.06 %
    # over 8 branches on the old ci-tiny bed, +0.10 ± 0.10 % here, a 95 % interval that just misses 1)
    assert ci <= 0.01 and abs(d) + ci <= 0.02, (d, ci, verdict)
    assert verdict in ("equivalent within ±2 %", "different but within 2 %"), verdict
    # its CPU time is the LIGGGHTS process's (a child: RUSAGE_CHILDREN), measured beside its partner's
    assert lig.cpu_per_sim_s > 0 and math.isfinite(lig.cost_ratio) and lig.cost_ratio_hi >= lig.cost_ratio
    assert by["lammps"].failed == "not available: lmp not found on PATH" and by["lammps"].branches == 0
    rows = pd.DataFrame(dc.priced_rows("engines", priced, SETUP), columns=cost.COLUMNS)
    drag = rows[rows["quantity"] == "mean_drag"].set_index("setting")
    assert drag.loc["liggghts", "engine"] == "liggghts" and drag.loc["reference", "verdict"] == "reference"
    assert drag.loc["lammps", "verdict"] == "not available: lmp not found on PATH"
    assert "load " in drag.loc["liggghts", "notes"] and "on " in drag.loc["liggghts", "notes"]
    # the price list has the engine's row and names the one not priced; cheapest looks at LIGGGHTS beside the
    # reference engine's settings (it has no reference row of its own)
    prices = dc.price_list(rows)
    assert "liggghts" in set(prices["setting"]) and "lammps" not in set(prices["setting"])
    assert prices.set_index("setting").loc["liggghts", "against"] == "reference (liggghts model)"
    assert "Not priced: engines lammps (not available: lmp not found on PATH)" in dc.price_markdown(rows)
    best = dc.cheapest_within(rows)
    assert {b["engine"] for b in best} == {"reference"} and all(b["settings_tried"] == 3 for b in best)


@needs_liggghts
def test_one_rank_against_one_rank_is_equivalent(bed, tmp_path):
    """The identical setting of the MPI knob: 1 rank against 1 rank (run again) is the same run, ratio 1 exactly."""
    cache_dir, _ = bed
    plan = BranchPlan(count=3, span=0.015, window=0.01, skip=0.0)
    priced = dc.price_settings(SETUP, cache_dir, tmp_path, dc.mpi_settings("liggghts", (1, 1)), plan)
    (p,) = priced["settings"]
    assert p.setting.label == "liggghts, 1 rank (again)" and p.partner == "liggghts, 1 rank"
    d, ci, verdict = p.differences["mean_drag"]
    assert d == 0.0 and ci == 0.0 and verdict == "equivalent within ±2 %"


def test_mpi_study_names_an_engine_that_is_not_installed(tmp_path, monkeypatch, capsys):
    """``dragbench cost --study mpi --json`` with LIGGGHTS and LAMMPS missing: one row per rank each, "not
    available: <reason>", exit 0 (nothing failed); engines that take no ranks are left out."""
    from validation import cost_cli

    _missing(monkeypatch, "liggghts", "lammps")
    p = argparse.ArgumentParser(prog="dragbench")
    cost_cli.register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["cost", "--study", "mpi", "--engines", "reference,liggghts,lammps", "--quick",
                         "--out", str(tmp_path), "--json"])
    assert args.func(args) == 0
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    rows = [r for r in out if r["record"] == "setting"]
    assert [(r["engine"], r["setting"]) for r in rows] == [
        ("liggghts", "liggghts, 1 rank"), ("liggghts", "liggghts, 2 ranks"),
        ("lammps", "lammps, 1 rank"), ("lammps", "lammps, 2 ranks")]
    assert all(r["verdict"] == "not available: lmp not found on PATH" for r in rows)
    assert not [r for r in out if r["record"] == "failure"]


def test_cheapest_keeps_each_engines_own_reference_apart():
    """MPI rows (each engine with its own reference row) are ranked per engine; an engine row without one joins
    the reference engine's settings."""
    base = {c: None for c in cost.COLUMNS}

    def row(**r):
        return {**base, "quantity": "mean_drag", "paired": True, "wall_per_sim_s": 1.0, "cost_ratio": 1.0,
                "cost_ratio_hi": 1.0, **r}

    f = pd.DataFrame([
        row(study="mpi", engine="liggghts", setting="liggghts, 1 rank", difference=0.0, difference_ci=0.0,
            verdict="reference", cpu_per_sim_s=10.0),
        row(study="mpi", engine="liggghts", setting="liggghts, 2 ranks", difference=0.0, difference_ci=0.0,
            verdict="equivalent within ±2 %", cpu_per_sim_s=30.0, cost_ratio=3.0, cost_ratio_hi=3.5),
        row(study="mpi", engine="lammps", setting="lammps, 1 rank", difference=0.0, difference_ci=0.0,
            verdict="reference", cpu_per_sim_s=12.0),
        row(study="engines", engine="reference", setting="reference", difference=0.0, difference_ci=0.0,
            verdict="reference", cpu_per_sim_s=4.0),
        row(study="engines", engine="lammps", setting="lammps", difference=0.001, difference_ci=0.001,
            verdict="equivalent within ±2 %", cpu_per_sim_s=2.0, cost_ratio=0.5, cost_ratio_hi=0.7),
    ], columns=cost.COLUMNS)
    best = {(b["study"], b["engine"], b["target"]): b for b in dc.cheapest_within(f)}
    assert set(best) == {(s, e, t) for s, e in (("mpi", "liggghts"), ("mpi", "lammps"), ("engines", "reference"))
                         for t in dc.PRICE_TARGETS}
    assert best[("mpi", "liggghts", 0.005)]["cheapest_setting"] == "liggghts, 1 rank"
    assert best[("engines", "reference", 0.005)]["cheapest_setting"] == "lammps"
    assert best[("engines", "reference", 0.005)]["cheapest_engine"] == "lammps"


def _run(mean: float, ci: float, steps: int, cpu: float = 2.0) -> dict:
    return {"mean_drag": mean, "ci95": ci, "wall_time": 2 * cpu, "cpu_time": cpu, "steps": steps, "particles": 423,
            "pairs": None, "simulated_time": steps * 1e-5}


def test_unpaired_size_rows_carry_the_first_order_two_sample_interval():
    cuts = {0.4: {0.1: _run(100.0, 4.0, 12000), 0.2: _run(103.0, 2.0, 22000)},
            0.6: {0.1: _run(101.0, 3.0, 12000, cpu=4.0), 0.2: _run(102.0, 1.0, 22000, cpu=8.0)}}
    rows = {(r["knob"], r["setting"]): r for r in cost.unpaired_size_rows("reference", cuts)}
    ref = rows[("window", "box 0.6 m, T = 0.2 s")]
    assert ref["verdict"] == "reference" and ref["paired"] is False and ref["difference_ci"] == 0.0
    win = rows[("window", "box 0.6 m, T = 0.1 s")]
    assert win["difference"] == pytest.approx(101 / 102 - 1)
    assert win["difference_ci"] == pytest.approx(math.hypot(3 / 102, 101 * 1 / 102 ** 2))
    assert win["paired"] is False and "unpaired" in win["notes"] and "unpaired" in win["reference"]
    # a shorter window costs its run's CPU per simulated second of the reference's run: the price list sees it
    assert win["cpu_per_sim_s"] == pytest.approx(4.0 / 0.22) and win["cost_ratio"] == pytest.approx(0.5)
    box = rows[("box", "box 0.4 m, T = 0.2 s")]
    assert box["difference"] == pytest.approx(103 / 102 - 1)
    assert box["difference_ci"] == pytest.approx(dc.unpaired_difference(103.0, 2.0, 102.0, 1.0)[1])
    assert box["cost_ratio"] == pytest.approx(2.0 / 8.0) and box["knob_value"] == 0.4
    # only the window of the smaller box matching the reference's: no cross-knob rows
    assert ("window", "box 0.4 m, T = 0.1 s") not in rows and len(rows) == 3
    assert cost.unpaired_size_rows("reference", {}) == []
    assert win["verdict"] == dc.unpaired_verdict(101.0, 3.0, 102.0, 1.0) == "undecided"


def test_an_unpaired_difference_beyond_first_order_is_unresolved():
    """A mean whose own interval is wider than FIRST_ORDER_LIMIT of it (ci-tiny's spiky drag: a 0.2 s window
    ±84 %) gets no verdict from the first-order interval; within the limit it gets the two-sample verdict."""
    assert dc.unpaired_verdict(101.5, 0.5, 102.0, 0.5) == "equivalent within ±2 %"
    far = dc.unpaired_verdict(190.0, 64.0, 7368.0, 6163.0)
    assert far.startswith("unresolved: first order") and "reference ±83.6%" in far
    assert dc.unpaired_verdict(1.0, math.nan, 1.0, 0.1) == "unpaired, no interval"
    rows = cost._drag_rows("size", "reference", "window", "w", 0.1, _run(190.0, 64.0, 3000),
                           {**_run(7368.0, 6163.0, 22000), "label": "ref"})
    assert rows[0]["verdict"].startswith("unresolved") and rows[0]["difference_ci"] == pytest.approx(
        dc.unpaired_difference(190.0, 64.0, 7368.0, 6163.0)[1])


def test_window_measurements_are_cut_from_one_run():
    setup = SETUP
    t = np.arange(1, 2201) * 1e-4
    drag = 50.0 + np.sin(t * 900.0)
    meas = {"time_series": t.tolist(), "drag_series": drag.tolist(), "wall_time": 4.4, "cpu_time": 2.2,
            "steps": 22000, "particles": 423}
    cuts = cost.window_measurements(meas, setup, [0.025, 0.05, 0.1])
    assert sorted(cuts) == [0.025, 0.05, 0.1]
    for w, m in cuts.items():
        keep = (t > setup.settle_time) & (t <= setup.settle_time + w + 1e-12)
        assert m["mean_drag"] == pytest.approx(drag[keep].mean())
        assert m["steps"] == round((setup.settle_time + w) / setup.dt)
        assert m["cpu_time"] == pytest.approx(2.2 * m["steps"] / 22000)


def test_size_study_prices_the_averaging_window_unpaired(tmp_path):
    """``run_study("size", quick=True)``: one 0.22 s ci-tiny run, its shorter windows against its longest, each
    unpaired with the two-sample interval of its own measurement and the reference's."""
    frame = cost.run_study("size", ["reference"], tmp_path, quick=True)
    drag = frame[frame["quantity"] == "mean_drag"].set_index("setting")
    ref = drag[drag["verdict"] == "reference"]
    assert len(ref) == 1 and ref.index[0] == "box 0.4 m, T = 0.2 s" and not ref["paired"].iloc[0]
    shorter = drag[drag["verdict"] != "reference"]
    assert len(shorter) >= 2 and not shorter["paired"].any() and (shorter["knob"] == "window").all()
    # the interval of each: from its own window's block-averaged interval and the reference's
    cut = frame[frame["quantity"] == "drag_interval"].set_index("setting")
    r_mean, r_ci = cut.loc[ref.index[0], "value"], cut.loc[ref.index[0], "error"] * cut.loc[ref.index[0], "value"]
    for label, row in shorter.iterrows():
        m, ci = cut.loc[label, "value"], cut.loc[label, "error"] * cut.loc[label, "value"]
        assert row["difference_ci"] == pytest.approx(dc.unpaired_difference(m, ci, r_mean, r_ci)[1], rel=1e-9)
        assert 0 < row["cost_ratio"] < 1                   # a shorter run
    assert "size" in set(dc.price_list(frame)["study"])


def test_a_joint_study_without_an_engine_to_price_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(ValueError, match="engines = reference: the engines study needs an engine beside the reference"):
        cost.run_study("engines", ["reference"], tmp_path)
    with pytest.raises(ValueError, match="engines = reference,yade: the mpi study needs an engine that takes MPI ranks"):
        cost.run_study("mpi", ["reference", "yade"], tmp_path)
    assert not (tmp_path / "work").exists()
