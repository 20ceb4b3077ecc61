"""The cost-study runner: collision errors shrink with Δt, caching reuses runs, windowed intervals, the
cheapest-setting rule, the Pareto front, the report files and the ``dragbench cost`` command."""
from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from adapters import factory, get_engine
from adapters.factory import batch_engine
from validation import cost_cli
from validation.collisions import CollisionSpec, collision_scene
from validation.drag import finite_size
from validation.studies import cost
from validation.studies.cache import MeasurementCache
from validation.studies.report import pareto_front, write_cost_report

PAPER = CollisionSpec(**cost.PAPER)


def _errors(spec, engine="reference", precision=None, tmp=None):
    scene = collision_scene(spec)
    res = batch_engine(engine, precision=precision).run(scene, tmp)
    return cost.collision_errors(spec, res.timeseries, scene)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_collision_errors_shrink_with_dt(tmp_path, precision):
    coarse = _errors(dataclasses.replace(PAPER, dt=PAPER.hertz().contact_time / 10), precision=precision, tmp=tmp_path / "c")
    fine = _errors(dataclasses.replace(PAPER, steps_per_contact=200), precision=precision, tmp=tmp_path / "f")
    for q in ("err_peak_force", "err_contact_time", "err_restitution"):
        assert fine[q] < coarse[q], q
    assert fine["err_peak_force"] < 1e-3 and coarse["err_peak_force"] > 1e-3


def test_softened_collision_measured_against_the_true_material(tmp_path):
    soft = dataclasses.replace(PAPER, young=PAPER.young / 10, steps_per_contact=100)
    scene = collision_scene(soft)
    res = get_engine("reference").run(scene, tmp_path)
    own = cost.collision_errors(soft, res.timeseries, scene)
    true = cost.collision_errors(soft, res.timeseries, scene, truth=PAPER)
    # Hertz: t_c ∝ E^{-2/5}, so E/10 lengthens the contact by 10^{0.4} = 2.51
    assert own["err_contact_time"] < 1e-3
    assert true["err_contact_time"] == pytest.approx(10 ** 0.4 - 1, rel=1e-2)
    assert true["err_restitution"] < 1e-3           # e does not depend on E


def test_run_cached_reuses_the_measurement(tmp_path, monkeypatch):
    cache = MeasurementCache(tmp_path / "cache")
    spec = dataclasses.replace(PAPER, steps_per_contact=50)
    first = cost._collision(cache, tmp_path / "work", spec, "reference")
    assert first["wall_time"] > 0 and first["steps"] == collision_scene(spec).n_steps

    def boom(*a, **k):
        raise AssertionError("ran the engine although the measurement was cached")

    from adapters.reference import ReferenceEngine
    monkeypatch.setattr(ReferenceEngine, "run", boom)
    assert cost._collision(cache, tmp_path / "work", spec, "reference") == first
    with pytest.raises(AssertionError, match="cached"):
        cost._collision(cache, tmp_path / "work", dataclasses.replace(spec, steps_per_contact=51), "reference")


def test_cached_measurements_are_keyed_by_the_engine_identity(tmp_path, monkeypatch):
    """An edited kernel (its source fingerprint) or another precision is measured afresh."""
    from adapters.reference import ReferenceEngine

    cache = MeasurementCache(tmp_path / "cache")
    spec = dataclasses.replace(PAPER, steps_per_contact=30)
    cost._collision(cache, tmp_path / "work", spec, "reference")
    runs = []
    real = ReferenceEngine.run
    monkeypatch.setattr(ReferenceEngine, "run", lambda self, *a: runs.append(self.precision) or real(self, *a))
    cost._collision(cache, tmp_path / "work", spec, "reference")
    assert runs == []
    cost._collision(cache, tmp_path / "work", spec, "reference", precision="float32")
    assert runs == ["float32"]
    real_identity = ReferenceEngine.identity
    monkeypatch.setattr(ReferenceEngine, "identity", lambda self: dataclasses.replace(
        real_identity(self), source_fingerprint="edited"))
    cost._collision(cache, tmp_path / "work", spec, "reference")
    assert runs == ["float32", "float64"]


def test_effect_variants_drop_only_their_effects():
    from adapters.scene import Effect

    for name, drop in cost.EFFECT_VARIANTS.items():
        assert {Effect(e) for e in drop} <= set(Effect), name
    assert cost.EFFECT_VARIANTS["all effects"] == ()


def test_windowed_intervals_shrink_like_one_over_root_t():
    rng = np.random.default_rng(5)
    t = np.arange(1, 40001) * 1e-4
    drag = 10 + rng.normal(0, 1, len(t))
    ivs = cost.windowed_intervals(t, drag, 0.0, [0.25, 1.0, 4.0])
    ci = np.array([iv["ci95"] for iv in ivs])
    assert np.all(np.diff(ci) < 0)
    assert ci[0] / ci[2] == pytest.approx(4.0, rel=0.3)       # 16× the window: a quarter of the interval
    assert all(abs(iv["mean"] - 10) < 3 * iv["ci95"] for iv in ivs)


def _frame(rows):
    return pd.DataFrame([{**{c: None for c in cost.COLUMNS}, **r} for r in rows], columns=cost.COLUMNS)


def test_cheapest_picks_the_least_time_within_target():
    f = _frame([
        dict(study="dt", engine="reference", quantity="mean_drag", setting="a", error=0.03, wall_time=1.0),
        dict(study="dt", engine="reference", quantity="mean_drag", setting="b", error=0.01, wall_time=3.0),
        dict(study="dt", engine="reference", quantity="mean_drag", setting="c", error=0.001, wall_time=9.0),
        dict(study="dt", engine="yade", quantity="restitution_damped", setting="x", error=0.01, wall_time=1.0),
        dict(study="precision", engine="yade", quantity="mean_drag", setting="p", error=0.01, wall_time=1.0,
             reference="yade run (relative error; reference 95 % interval ±40.00%)"),
    ])
    f["steps"], f["particles"] = 100, 10
    f.loc[f["setting"] == "b", "steps"] = 50       # dt study: ranked by particle-steps, then wall time
    best = cost.cheapest(f).set_index(["study", "engine", "quantity"])
    assert best.loc[("dt", "reference", "mean_drag"), "cheapest_setting"] == "b"
    assert best.loc[("dt", "yade", "restitution_damped"), "cheapest_setting"] == "none met"
    noisy = best.loc[("precision", "yade", "mean_drag")]
    assert noisy["reference_interval"] == pytest.approx(0.4) and not noisy["resolved"]


def test_pareto_front():
    costs = np.array([1.0, 2.0, 3.0, 4.0, 2.5])
    errs = np.array([1.0, 0.5, 0.6, 0.1, 0.5])
    assert pareto_front(costs, errs).tolist() == [0, 1, 3]


def test_write_cost_report(tmp_path):
    f = _frame([
        dict(study="dt", engine="reference", knob="dt", quantity="peak_force", setting=s, error=e, wall_time=w,
             value=1.0, reference="closed form", steps=10, particles=2, notes="")
        for s, e, w in (("0.1", 1e-4, 2.0), ("0.4", 5e-3, 1.0), ("0.8", 3e-2, 0.5))])
    paths = write_cost_report(f, "dt", tmp_path, "dragbench cost --study dt")
    assert pd.read_csv(paths["csv"]).shape[0] == 3
    text = paths["summary"].read_text()
    assert "| reference | peak_force | 0.01 | 0.4 |" in text
    assert len(paths["plots"]) == 1 and paths["plots"][0].read_bytes()[:4] == b"\x89PNG"


def _parser():
    p = argparse.ArgumentParser(prog="dragbench")
    sub = p.add_subparsers(dest="command", required=True)
    cost_cli.register(sub)
    return p


def test_cost_cli_parses():
    args = _parser().parse_args(["cost", "--study", "precision", "--engines", "reference,yade", "--quick"])
    assert args.study == "precision" and args.engines == ["reference", "yade"] and args.quick
    with pytest.raises(SystemExit):
        _parser().parse_args(["cost", "--study", "colour"])
    with pytest.raises(SystemExit):
        _parser().parse_args(["cost", "--study", "dt", "--engines", "abaqus"])


def test_cost_cli_effects_end_to_end(tmp_path, capsys):
    """Effect cost on the reference engine: real timings on the settled ci-tiny bed (about 20 s)."""
    args = _parser().parse_args(["cost", "--study", "effects", "--engines", "reference", "--quick", "--out",
                                 str(tmp_path), "--json"])
    assert args.func(args) == 0
    table = pd.read_csv(tmp_path / "cost_effects.csv")
    per = table[table["quantity"] == "wall_per_step"].set_index("setting")["value"]
    assert {"all effects", "no friction history", "no damping", "no rotation", "skin 0.2 r"} <= set(per.index)
    assert (per > 0).all()
    # a neighbour-list skin changes the cost, never the physics
    skins = table[(table["knob"] == "skin") & (table["quantity"] == "wall_per_step")]
    assert skins["error"].max() < 1e-9
    # the pair list grows with the skin; rebuilds get rarer
    pairs = skins.sort_values("knob_value")["pairs"].to_numpy()
    assert np.all(np.diff(pairs) > 0)
    out = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["setting"] for r in out if r["record"] == "setting"] == list(table["setting"])
    # the per-step timings name no cheapest effect; the drag-level price list names, per target, the cheapest
    # setting whose whole paired interval lies inside the band, never the planted control (friction +1°)
    cheapest = [r for r in out if r["record"] == "cheapest"]
    assert [c["target"] for c in cheapest] == [0.005, 0.01] and all(c["rule"] for c in cheapest)
    assert not any("control" in c["cheapest_setting"] for c in cheapest)
    priced = table[(table["quantity"] == "mean_drag") & (table["paired"] == True)].set_index("setting")  # noqa: E712
    assert priced.loc["skin 0.4 r", "verdict"] == "equivalent within ±2 %"
    assert priced.loc["control: friction 16 deg", "verdict"].startswith("different")
    assert "2 threads" not in priced.index                        # --quick: threads by the full study only
    md = (tmp_path / "cost_effects.md").read_text()
    assert "Cost per step, relative to all effects on" in md and "## Price list" in md


@pytest.mark.parametrize("damage", ["truncate", "edit", "misplace"])
def test_a_damaged_cache_entry_is_moved_aside_and_recomputed(tmp_path, damage, caplog):
    cache = MeasurementCache(tmp_path / "cache")
    cache.put("ab" * 12, {"mean_drag": 1.5})
    path = cache.path("ab" * 12)
    if damage == "truncate":
        path.write_text(path.read_text()[:20])
    elif damage == "edit":
        path.write_text(path.read_text().replace("1.5", "2.5"))
    else:
        other = cache.path("cd" * 12)
        other.parent.mkdir(parents=True)
        path.rename(other)
        path = other
    key = path.stem
    with caplog.at_level("WARNING"):
        assert cache.get(key) is None
    assert str(path) in caplog.text and len(caplog.records) == 1
    assert not path.exists() and list(path.parent.glob(f"{path.name}.damaged-*"))
    assert cache.put(key, {"mean_drag": 1.5}) and cache.get(key) == {"mean_drag": 1.5}


def test_a_failing_engine_is_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    """YADE given as a binary that exits 1: its failure is recorded, the reference rows are still there."""
    fake = tmp_path / "yade"
    fake.write_text("#!/bin/sh\ncase \"$*\" in *--version*) echo 'Yade version: 2023.02a'; exit 0;; esac\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("DRAGBENCH_YADE", str(fake))
    monkeypatch.setattr(cost, "study_dt", lambda engines, cache, work, bed_dir, quick, options=None, preset="ci-tiny": [
        row for e in engines for row in cost._collision_rows(
            "dt", e, "dt", "t_c/30", 1.0, PAPER, cost._collision(cache, work, dataclasses.replace(
                PAPER, steps_per_contact=30), e, options=options))])
    monkeypatch.setitem(cost._RUNNERS, "dt", cost.study_dt)
    frame = cost.run_study("dt", ["yade", "reference"], tmp_path / "out")
    assert set(frame["engine"]) == {"reference"} and len(frame) > 0
    assert [(f["engine"], f["error_type"]) for f in frame.attrs["failures"]] == [("yade", "EngineError")]
    assert "exited with status 1" in frame.attrs["failures"][0]["error"]


def test_engine_options_reach_every_run_of_the_study(tmp_path, monkeypatch):
    """run_study(engine_options={'timeout': ...}) builds every engine of the study with that timeout (the
    engines that take it), and the cached results' keys do not depend on it."""
    made = []
    real = factory.batch_engine

    def spy(name, **options):
        made.append((name, options.get("timeout")))
        return real(name, **options)

    monkeypatch.setattr(factory, "batch_engine", spy)
    spec = dataclasses.replace(PAPER, steps_per_contact=30)
    monkeypatch.setitem(cost._RUNNERS, "dt", lambda engines, cache, work, bed_dir, quick, options=None, preset="ci-tiny": [
        row for e in engines for row in cost._collision_rows(
            "dt", e, "dt", "t_c/30", 1.0, PAPER, cost._collision(cache, work, spec, e, options=options))])
    first = cost.run_study("dt", ["reference"], tmp_path / "out", engine_options={"timeout": 123.0})
    assert made == [("reference", 123.0)] and not first.attrs["failures"]
    entries = sorted((tmp_path / "out" / "cache" / "measurements").rglob("*"))
    again = cost.run_study("dt", ["reference"], tmp_path / "out")     # a cache hit: same key without a timeout
    assert made[-1] == ("reference", None)
    assert sorted((tmp_path / "out" / "cache" / "measurements").rglob("*")) == entries
    assert again["value"].tolist() == first["value"].tolist()


# ------------------------------------------------------------------------------------------- drag-size study
def test_drag_size_study_runs_sweep_jobs_and_reuses_them(tmp_path, monkeypatch):
    """Two Froude numbers on one ci-tiny bed through the study's sweep (a bed settling and two short runs)."""
    from validation.drag import sweep as sweepmod
    from validation.drag.presets import PRESETS

    monkeypatch.setattr(finite_size, "SIZE_BEDS", {"ci-tiny": PRESETS["ci-tiny"]})
    monkeypatch.setattr(finite_size, "SIZE_RADIUS", 0.05)
    monkeypatch.setattr(finite_size, "SIZE_FROUDE", (0.5, 1.0))
    frame = cost.run_study("drag-size", ["reference"], tmp_path, quick=True)
    assert not frame.attrs["failures"]
    drag = frame[frame["quantity"] == "mean_drag"]
    assert len(drag) == 2 and (drag["value"] > 0).all() and (drag["wall_time"] > 0).all()
    assert set(frame["quantity"]) == {"mean_drag", "kappa", "fit_slope"}
    assert len(list((tmp_path / "drag-size" / "ci-tiny" / "jobs").iterdir())) == 2     # ordinary sweep jobs
    real_run = sweepmod.run_job
    monkeypatch.setattr(sweepmod, "run_job", lambda *a: pytest.fail(f"reran a finished job {a[0]['key']}") or real_run(*a))
    again = cost.run_study("drag-size", ["reference"], tmp_path, quick=True)
    assert np.allclose(again["value"].astype(float), frame["value"].astype(float), equal_nan=True)
    paths = write_cost_report(frame, "drag-size", tmp_path, "dragbench cost --study drag-size --quick")
    assert "ci-tiny, Fr = 0.5" in pd.read_csv(paths["csv"])["setting"].tolist()


def test_drag_size_skips_a_bed_that_cannot_hold_the_intruder(tmp_path, monkeypatch):
    from validation.drag import sweep as sweepmod

    assert "box_y = 0.5" in finite_size.size_point_refused("paper-mini")
    assert finite_size.size_point_refused("paper-half") is None and finite_size.size_point_refused("paper-mini", 0.075) is None
    ran = []

    class Result:
        failed = []

        def __init__(self, setups):
            self.rows = [{"preset": s.name, "radius": s.intruder_radius, "froude": 2 * s.speed / math.sqrt(9.8 * 0.1),
                          "friction_angle": s.friction_angle, "mean_force": 10.0, "mean_force_ci": 1.0,
                          "normalised_force": 5.0, "kappa": 1.1, "speed": s.speed, "particle_count": 11300,
                          "wall_time": 3.0, "steps": 100} for s in setups]

    monkeypatch.setattr(sweepmod, "run_sweep", lambda setups, engines, out, **kw: ran.append(setups[0].name)
                        or Result(setups))
    frame = cost.run_study("drag-size", ["reference"], tmp_path, quick=True)
    assert ran == ["paper-small"]            # quick: the smallest bed that holds R = 0.1 m, not paper-mini
    assert set(frame["setting"]) == {"paper-small, Fr = 0.5", "paper-small, Fr = 1", "paper-small, Fr = 2",
                                     "paper-small, fit over Fr"}
    monkeypatch.setattr(finite_size, "SIZE_BEDS", {"paper-mini": finite_size.SIZE_BEDS["paper-mini"]})
    with pytest.raises(ValueError, match="no bed of paper-mini holds R = 0.1 m"):
        cost.run_study("drag-size", ["reference"], tmp_path)
