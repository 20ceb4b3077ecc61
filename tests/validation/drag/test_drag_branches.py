"""Paired branches: the branch-level ratio estimator, its shrinkage, and the plumbing on a ci-tiny bed."""
import json
import math

import numpy as np
import pytest
from scipy import stats

from adapters import factory
from validation.drag.branches import compare_branches, paired_branches, shrinkage
from validation.drag.presets import preset


def test_branch_ratio_covers_a_known_ratio_with_k_minus_one_dof():
    rng = np.random.default_rng(0)
    true, covered, reps = 0.99, 0, 400
    for _ in range(reps):
        b = rng.normal(200, 40, 8)                      # branch-to-branch spread of the steady state
        a = true * b + rng.normal(0, 0.5, 8)            # paired: tiny per-branch code difference
        c = compare_branches(a, b)
        covered += abs(c.ratio - true) <= c.ratio_ci
        assert c.ratio_ci < 0.05 * c.unpaired_ratio_ci
    assert covered / reps >= 0.93


def test_branch_statistics_formulae():
    a, b = np.array([101.0, 203.0, 148.0]), np.array([100.0, 200.0, 150.0])
    c = compare_branches(a, b)
    r = a.sum() / b.sum()
    t = stats.t.ppf(0.975, 2)
    assert c.ratio == pytest.approx(r)
    assert c.ratio_ci == pytest.approx(t * np.std(a - r * b, ddof=1) / math.sqrt(3) / b.mean())
    assert c.difference == pytest.approx(np.mean(a - b))
    assert [s["branches"] for s in shrinkage(a, b)] == [2, 3]
    with pytest.raises(ValueError, match="at least 2"):
        compare_branches([1.0], [1.0])


def _fake_yade(monkeypatch, name="yade"):
    """A second "engine" ``name`` that is the reference engine itself (with contact history where ``name``
    carries it, :data:`validation.drag.branches.HISTORY_ENGINES`)."""
    real = factory.batch_engine
    monkeypatch.setattr(factory, "batch_engine",
                        lambda engine, **opts: real("reference", **{**opts, "progress": False}) if engine == name
                        else real(engine, **opts))


def test_paired_branches_on_a_tiny_bed(tiny_cache, tmp_path, monkeypatch):
    # "liggghts" (the reference engine, run reset-then-skip) against the reference engine's reset branches:
    # every branch pair is identical, ratio 1 exactly
    from validation.drag.branches import BranchPlan, load_branch_traces

    _fake_yade(monkeypatch, "liggghts")
    setup = preset("ci-tiny")
    model = {"damping_end": "clamped", "tangential_spring": "total", "coulomb_cap": "elastic",
             "tangential_damping_ratio": 0.5}
    plan = BranchPlan(count=3, span=0.01, window=0.01, skip=0.005)          # 0.01 s apart at 0.5 m/s
    out = paired_branches(setup, tiny_cache, tmp_path, ["liggghts"], plan, models={"liggghts": model})
    assert out["branch_times"] == pytest.approx([setup.transient, setup.transient + 0.01, setup.transient + 0.02])
    assert out["spacing"] == pytest.approx(0.01) and out["skip"] == pytest.approx(0.005)
    assert out["history"] == {"reference": True, "reference (reset)": False, "liggghts": False,
                              "reference (liggghts model)": False}
    notes = out["contact_history"]                       # which engine does which, and why, in the record
    assert notes["reference"].startswith("carried") and "run_from" in notes["reference"]
    assert notes["liggghts"].startswith("reset-then-skip") and "restart" in notes["liggghts"]
    assert notes["reference (reset)"].startswith("reset-then-skip")
    c, lfl, check = out["comparisons"]
    assert c["engine"] == "liggghts" and c["reference"] == "reference (reset)" and c["branches"] == 3
    assert c["window_start"] == pytest.approx(0.005) and not c["history"]
    assert lfl["reference"] == "reference (liggghts model)" and lfl["ratio"] != pytest.approx(1.0, abs=1e-9)
    assert c["ratio"] == pytest.approx(1.0, abs=1e-12) and c["ratio_ci"] == pytest.approx(0.0, abs=1e-9)
    assert check["engine"] == "reference (reset)" and check["reference"] == "reference"
    assert check["comparison"] == "one code, zero springs against carried springs"
    means = out["branch_means"]["reference"]
    assert len(set(np.round(means, 6))) == 3               # the branches start from different states
    assert json.loads((tmp_path / "branches.json").read_text())["count"] == 3
    assert set(out["cpu_time"]) == {"reference", "reference (reset)", "liggghts", "reference (liggghts model)"}
    # the traces, by time since the restart, give back the branch means; the ratio by 5 ms bins
    traces = load_branch_traces(tmp_path, out)
    assert len(traces["liggghts"]) == 3 and traces["liggghts"][0]["t"][0] == pytest.approx(setup.sample_interval)
    skip_n, win_n = 10, 20                                  # 0.005 s and 0.01 s at 0.5 ms
    assert [float(np.mean(r["drag"][skip_n:skip_n + win_n])) for r in traces["liggghts"]] == \
        pytest.approx(out["branch_means"]["liggghts"], rel=1e-12)
    assert [b["t_end"] for b in c["ratio_by_time"]] == pytest.approx([0.005, 0.01, 0.015])
    # a slow engine on the first branches only: compared with the reference's first ones
    few = paired_branches(setup, tiny_cache, tmp_path / "few", ["liggghts"],
                          BranchPlan(count=3, span=0.01, window=0.01), counts={"liggghts": 2})
    (c2, _) = few["comparisons"]
    assert c2["branches"] == 2 and len(few["branch_means"]["liggghts"]) == 2
    assert len(few["branch_means"]["reference (reset)"]) == 3
    assert c2["ratio"] == pytest.approx(1.0, abs=1e-12)


def test_yade_branches_carry_the_chains_springs(tiny_cache, tmp_path, monkeypatch):
    # "yade" (the reference engine under YADE's name) starts from the chain's states with their springs, as
    # YadeEngine.run_from does: no zero-spring partner, windows from the restart, the chain continued exactly
    from adapters.scene import ContactModel
    from validation.drag.bed import drag_scene, prepare_bed
    from validation.drag.branches import (YADE_TOTAL_SPRING, BranchPlan, _history_note, carried_engines)

    _fake_yade(monkeypatch)
    setup = preset("ci-tiny")
    out = paired_branches(setup, tiny_cache, tmp_path, ["yade"], BranchPlan(count=3, span=0.01, window=0.01,
                                                                            skip=0.005), counts={"yade": 2})
    assert out["history"] == {"reference": True, "yade": True, "reference (yade model)": True}
    assert out["skip"] == 0.0 and "reference (reset)" not in out["branch_means"]
    notes = out["contact_history"]
    assert notes["yade"].startswith("carried") and "shearElastic" in notes["yade"]
    c, lfl = out["comparisons"]
    assert (c["engine"], c["reference"], c["branches"], c["window_start"], c["history"]) == \
        ("yade", "reference", 2, 0.0, True)
    assert c["ratio"] == pytest.approx(1.0, abs=1e-12)          # the chain continued bit for bit
    # YADE's like-for-like partner, when none is given, runs twist_rotation = true from the same springs
    assert lfl["reference"] == "reference (yade model)" and lfl["history"]
    assert lfl["comparison"] == "same model, two codes (reference with twist_rotation = true)"
    assert [b["t_end"] for b in lfl["ratio_by_time"]] == pytest.approx([0.005, 0.01])
    # a chain whose springs are displacements (total spring) is not handed to YADE: reset-then-skip, said so
    scene = drag_scene(prepare_bed(setup, tiny_cache), setup)
    assert carried_engines(scene) == ("reference", "yade")
    total = scene.with_changes(contact_model=ContactModel(tangential_spring="total"))
    assert carried_engines(total) == ("reference",)
    assert _history_note("yade", "yade", False) == YADE_TOTAL_SPRING


def test_branch_study_is_cached_by_engines_setup_and_plan(tiny_cache, tmp_path, monkeypatch):
    from validation.drag.branches import BranchPlan, branch_study, load_branch_studies

    _fake_yade(monkeypatch)
    setup, plan = preset("ci-tiny"), BranchPlan(count=2, span=0.005, window=0.01)
    first = branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, plan)
    assert not first["cached"] and first["count"] == 2
    assert first["comparisons"][0]["verdict"] == "equivalent within ±2 %"
    (study,) = (tmp_path / "branches").iterdir()
    assert sorted(p.name for p in study.iterdir()) == ["branches.json", "traces.npz"]   # work dirs removed
    again = branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, plan)
    assert again["cached"] and again["key"] == first["key"]
    other = branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, BranchPlan(count=3, span=0.01, window=0.01))
    assert other["key"] != first["key"] and len(load_branch_studies(tmp_path)) == 2
    assert branch_study(setup, ["yade"], tmp_path, tiny_cache, plan) is None     # no reference: nothing to pair
    with pytest.raises(ValueError, match="branches = 1"):
        BranchPlan(count=1).validate()


def test_cli_branch_plan_follows_the_preset_and_the_flag():
    import argparse

    from validation import drag_cli

    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    def plan(*flags):
        args = parser.parse_args(["drag", *flags])
        return drag_cli.branch_plan(args, drag_cli.setups_from_args(args))

    assert plan().count == 8                                         # ci-tiny's default
    assert plan("--branches", "0") is None
    assert plan("--preset", "paper-mini") is None
    assert plan("--preset", "paper-mini", "--branches", "4").count == 4
    with pytest.raises(ValueError, match="branches = 1"):
        plan("--branches", "1")


def test_branch_study_passes_the_timeout_to_every_engine_run(tiny_cache, tmp_path, monkeypatch):
    """`dragbench drag --timeout` bounds the branch runs too: a run past it fails the study with
    EngineTimeout, and the timeout does not change the study's key."""
    from adapters.errors import EngineTimeout
    from validation.drag.branches import BranchPlan, branch_study

    seen = []
    real = factory.batch_engine

    def spy(name, **opts):
        seen.append((name, opts.get("timeout")))
        return real("reference", **{**opts, "progress": False}) if name == "yade" else real(name, **opts)

    monkeypatch.setattr(factory, "batch_engine", spy)
    setup, plan = preset("ci-tiny"), BranchPlan(count=2, span=0.005, window=0.01)
    with pytest.raises(EngineTimeout):
        branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, plan, timeout=1e-9)
    assert ("reference", 1e-9) in seen
    seen.clear()
    done = branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, plan, timeout=600.0)
    assert {t for _, t in seen if t is not None} == {600.0} and {n for n, _ in seen} == {"reference", "yade"}
    plain = branch_study(setup, ["reference", "yade"], tmp_path, tiny_cache, plan)
    assert plain["cached"] and plain["key"] == done["key"]
