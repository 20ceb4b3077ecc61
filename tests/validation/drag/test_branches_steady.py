"""Paired branches that measure steady state: window means by exact sample index, the ratio against time since
the restart, stored and sealed traces, the superseded rule, YADE's twist_rotation partner, and reference-engine
branches with carried springs against reset-then-skip branches on the ci-tiny bed."""
import json
import math

import numpy as np
import pytest

from validation.drag.branches import (BranchPlan, branch_comparison_kind, branch_means, compare_branches,
                                      load_branch_traces, paired_branches, partner_models, ratio_by_time, superseded,
                                      window_mean,
                                      window_slice)
from validation.drag.presets import preset

DS = 5e-4                                  # ci-tiny's sample interval [s]


def trace(values, with_zero=False):
    """A branch trace: sample m at m·Δs since the restart (m = 1, 2, …), optionally also m = 0."""
    values = np.asarray(values, float)
    t = (np.arange(len(values)) + 1) * DS
    if with_zero:
        return {"t": np.concatenate(([0.0], t)), "drag": np.concatenate(([1e6], values))}
    return {"t": t, "drag": values}


@pytest.mark.parametrize("with_zero", [False, True])
def test_window_mean_takes_exactly_the_samples_after_the_skip(with_zero):
    # drag = 100 + i at sample i + 1: the window (10Δs, 30Δs] holds samples 11 … 30, i = 10 … 29, mean 119.5
    r = trace(100.0 + np.arange(60), with_zero)
    assert window_mean(r["t"], r["drag"], 10 * DS, 20 * DS, DS) == 119.5
    idx = window_slice(r["t"], 10 * DS, 20 * DS, DS)
    assert list(r["t"][idx] / DS) == pytest.approx(list(range(11, 31)))
    assert window_mean(r["t"], r["drag"], 0.0, 20 * DS, DS) == 109.5          # from the first sample on


def test_branch_means_of_known_means_a_window_one_sample_late_is_another_mean():
    # per branch: a re-loading ramp over the first 10 samples, then exactly the branch's steady value for 20,
    # then a value far off: only the window (10Δs, 30Δs] gives the known means
    known = np.array([200.0, 180.0, 230.0, 210.0])
    runs = [trace(np.concatenate((np.linspace(0, m, 10, endpoint=False), np.full(20, m), np.full(10, 5 * m))))
            for m in known]
    np.testing.assert_array_equal(branch_means(runs, 10 * DS, 20 * DS, DS), known)
    late = branch_means(runs, 11 * DS, 20 * DS, DS)
    early = branch_means(runs, 9 * DS, 20 * DS, DS)
    assert np.all(late > known) and np.all(early < known)
    # the paired ratio of two engines whose steady values are 1 % apart: exactly 1.01 from the right window
    other = [trace(np.concatenate((np.linspace(0, 1.01 * m, 10, endpoint=False), np.full(20, 1.01 * m), np.zeros(10))))
             for m in known]
    c = compare_branches(branch_means(other, 10 * DS, 20 * DS, DS), branch_means(runs, 10 * DS, 20 * DS, DS))
    assert c.ratio == pytest.approx(1.01, abs=1e-14) and c.ratio_ci == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("start, length, match", [
    (10.5 * DS, 20 * DS, "window start = .*whole number"),
    (10 * DS, 0.3 * DS, "window length = .*whole number"),
    (10 * DS, 0.0, "at least one sample"),
    (30 * DS, 20 * DS, "holds 10 of its 20 samples"),
])
def test_a_window_off_the_sample_grid_or_past_the_trace_is_refused(start, length, match):
    r = trace(np.ones(40))
    with pytest.raises(ValueError, match=match):
        window_mean(r["t"], r["drag"], start, length, DS)


def test_ratio_by_time_shows_a_reloading_excess_that_decays():
    # engine a runs 1 % high for its first 10 ms (springs re-loading), then as b: bins of 5 ms
    rng = np.random.default_rng(4)
    b_runs, a_runs = [], []
    for _ in range(12):
        base = 200 + rng.normal(0, 5, 60)
        b_runs.append(trace(base))
        a_runs.append(trace(base * np.where(np.arange(60) < 20, 1.01, 1.0)))
    rows = ratio_by_time(a_runs, b_runs, 60 * DS, DS)
    assert [r["t_end"] for r in rows] == pytest.approx([0.005 * (j + 1) for j in range(6)])
    assert [r["ratio"] for r in rows[:2]] == pytest.approx([1.01, 1.01], abs=1e-12)
    assert [r["ratio"] for r in rows[2:]] == pytest.approx([1.0] * 4, abs=1e-12)


def test_branch_plan_spaces_points_by_travel_and_checks_its_fields():
    plan = BranchPlan(count=8, span=1.0, window=0.03)
    assert plan.spacing(0.25) == pytest.approx(1.0 / 7 / 0.25)
    with pytest.raises(ValueError, match="branch span = 0: must be a finite travel"):
        BranchPlan(span=0).validate()
    with pytest.raises(ValueError, match="branch skip = -0.1"):
        BranchPlan(skip=-0.1).validate()
    with pytest.raises(ValueError, match="speed = 0"):
        plan.spacing(0.0)


def test_superseded_names_windows_in_the_transient_and_young_springs():
    paper = preset("paper").with_(speed=0.2474873734, friction_angle=15.0)
    old = {"preset": "paper", "radius": 0.1, "speed": paper.speed, "friction_angle": 15.0, "skip": 0.0,
           "branch_times": [paper.transient - 0.5 + 0.05 * k for k in range(8)]}
    why = superseded(old)
    assert "inside the paper transient" in why and "zero springs and no re-loading time skipped" in why
    new = {**old, "branch_times": [paper.transient + 0.5 * k for k in range(8)], "skip": 0.025,
           "history": {"reference": True, "reference (reset)": False, "liggghts": False}}
    assert superseded(new) == ""
    assert superseded({**new, "skip": 0.0}) == "branches started with zero springs and no re-loading time skipped"
    assert superseded({**new, "history": {"reference": True, "reference (yade model)": True}, "skip": 0.0}) == ""


def test_the_stored_campaign_branch_studies_inside_the_transient_are_superseded_and_the_reruns_are_not():
    from pathlib import Path

    from validation.drag.branches import load_branch_studies

    store = Path(__file__).resolve().parents[3] / "results" / "campaign"
    studies = load_branch_studies(store)
    if not studies:
        pytest.skip("no branch studies in results/campaign")
    old = [st for st in studies if not st["key"].endswith("-steady")]
    reruns = [st for st in studies if st["key"].endswith("-steady")]     # scripts/paper_branches.py STEADY_SUFFIX
    assert old and all("zero springs" in st["superseded"] for st in old)
    assert reruns and all(st["superseded"] == "" for st in reruns)
    for st in reruns:        # steady state: every branch point after the preset's transient
        assert min(st["branch_times"]) >= st["transient"] - 1e-9


def test_yade_partner_runs_twist_rotation_and_is_labelled_so(tiny_cache):
    from adapters.yade import partner_contact_model
    from validation.drag.bed import drag_scene, prepare_bed

    setup = preset("ci-tiny")
    scene = drag_scene(prepare_bed(setup, tiny_cache), setup)
    model = partner_contact_model(scene)
    assert model["twist_rotation"] is True
    # the model a sweep job realized (no twist_rotation field) gets the twist too; other engines keep theirs
    given = {"yade": {"tangential_spring": "incremental"}, "liggghts": {"tangential_spring": "total"}}
    paired = partner_models(scene, ["reference", "yade", "liggghts"], given)
    assert paired["yade"] == {"tangential_spring": "incremental", "twist_rotation": True}
    assert paired["liggghts"] == given["liggghts"] and "twist_rotation" not in given["yade"]
    assert partner_models(scene, ["reference", "liggghts"], given)["yade"] == given["yade"]   # no YADE: as given
    kind = branch_comparison_kind("yade", "reference (yade model)", {"yade": model})
    assert kind == "same model, two codes (reference with twist_rotation = true)"
    assert branch_comparison_kind("yade", "reference (reset)", {"yade": model}) == "two codes, two models"
    assert branch_comparison_kind("liggghts", "reference (liggghts model)", {"liggghts": {}}) == "same model, two codes"


def test_history_and_reset_then_skip_branches_agree_on_the_tiny_bed(tiny_cache, tmp_path):
    """Reference-engine branches that carry the chain's springs and branches that start from zero springs and
    skip the re-loading time measure the same steady-state drag: the ratio's 95 % interval contains 1."""
    setup = preset("ci-tiny")
    plan = BranchPlan(count=6, span=0.075, window=0.02, skip=0.025)       # 0.025 s apart at 0.5 m/s
    out = paired_branches(setup, tiny_cache, tmp_path, [], plan, reset_check=True)
    (check,) = out["comparisons"]
    assert check["engine"] == "reference (reset)" and check["reference"] == "reference" and check["branches"] == 6
    assert check["window_start"] == pytest.approx(0.025)
    assert abs(check["ratio"] - 1.0) <= check["ratio_ci"], check
    assert check["ratio_ci"] < 0.05
    # the traces are sealed: the file's SHA-256 is checked when read
    traces = load_branch_traces(tmp_path, out)
    assert set(traces) == {"reference", "reference (reset)"} and len(traces["reference"]) == 6
    data = bytearray((tmp_path / "traces.npz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "traces.npz").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="SHA-256 differs"):
        load_branch_traces(tmp_path, out)
    assert json.loads((tmp_path / "branches.json").read_text())["traces"]["sha256"] == out["traces"]["sha256"]


def test_the_store_copies_a_study_with_its_traces_and_leaves_out_damaged_traces(tmp_path):
    from validation.drag.branches import _encode_traces
    from validation.drag.store import add_jobs

    out, store = tmp_path / "out", tmp_path / "store"
    runs = {"reference": [trace(np.ones(4)), trace(2 * np.ones(4))]}
    data = _encode_traces(runs)
    import hashlib

    for key, payload in (("good", data), ("bad", data[:-7])):
        d = out / "branches" / key
        d.mkdir(parents=True)
        (d / "traces.npz").write_bytes(payload)
        (d / "branches.json").write_text(json.dumps({
            "key": key, "preset": "ci-tiny", "radius": 0.05, "speed": 0.5, "friction_angle": 15.0,
            "comparisons": [], "traces": {"file": "traces.npz", "sha256": hashlib.sha256(data).hexdigest(),
                                          "labels": ["reference"]}}))
    outcome = add_jobs(out, store)
    assert outcome.branches_added == ["good"] and outcome.branches_damaged == ["bad"]
    stored = json.loads((store / "branches" / "good" / "branches.json").read_text())
    got = load_branch_traces(store / "branches" / "good", stored)
    assert [float(r["drag"].mean()) for r in got["reference"]] == [1.0, 2.0]
    assert math.isclose(got["reference"][1]["t"][-1], 4 * DS)


@pytest.mark.yade
def test_yade_branches_carry_the_chains_springs_on_the_tiny_bed(tiny_cache, tmp_path):
    """Real YADE from the chain's states with its springs (YadeEngine.run_from) against the reference engine
    running YADE's model from the same states: the first samples agree to 1e-8 of the drag (measured ≤ 1e-8;
    a spring lost or a capped spring given a viscous part by round-off makes it 0.5–1.3 %), so the two codes
    share one trajectory from the restart — no re-loading transient, the 5 ms bins agree to 1e-6."""
    setup = preset("ci-tiny")
    out = paired_branches(setup, tiny_cache, tmp_path, ["yade"], BranchPlan(count=2, span=0.005, window=0.005))
    assert out["history"] == {"reference": True, "yade": True, "reference (yade model)": True}
    assert out["skip"] == 0.0 and out["contact_history"]["yade"].startswith("carried")
    traces = load_branch_traces(tmp_path, out)
    for yade, partner in zip(traces["yade"], traces["reference (yade model)"]):
        scale = float(np.mean(np.abs(partner["drag"])))
        assert np.abs(yade["drag"][:3] - partner["drag"][:3]).max() <= 1e-8 * scale
    (lfl,) = [c for c in out["comparisons"] if c["reference"] == "reference (yade model)"]
    assert lfl["history"] and lfl["window_start"] == 0.0
    assert [abs(b["ratio"] - 1.0) for b in lfl["ratio_by_time"]] == pytest.approx([0.0], abs=1e-6)
    for run in (tmp_path / "yade-0", tmp_path / "yade-1"):
        assert "history: preset" in (run / "yade.log").read_text()
