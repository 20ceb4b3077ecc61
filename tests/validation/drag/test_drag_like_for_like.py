"""Like-for-like: where an engine ran a closest model, the reference engine reruns that model on the same bed."""
import json

import pandas as pd
import pytest

from adapters import factory
from validation.drag.analysis import cross_engine
from validation.drag.presets import preset
from validation.drag.sweep import grid, run_sweep

# with YADE's twist of the springs, which its branch partner always runs (branches.partner_models)
CLOSEST = {"damping_end": "clamped", "tangential_spring": "total", "coulomb_cap": "elastic",
           "tangential_damping_ratio": 0.5, "twist_rotation": True}


class ClosestModelEngine:
    """The reference engine dressed as an engine that could only run ``CLOSEST`` (as its metadata says)."""

    def __init__(self, inner):
        self.inner = inner

    def info(self):
        return self.inner.info()

    def identity(self):
        import dataclasses

        return dataclasses.replace(self.inner.identity(), name="closest-model test engine")

    def run(self, scene, workdir):
        from adapters.scene import ContactModel

        result = self.inner.run(scene.with_changes(contact_model=ContactModel(**CLOSEST)), workdir)
        result.metadata["contact_model"] = dict(CLOSEST)
        result.metadata["deviations"] = ["contact_model.tangential_spring: requested 'incremental', ran 'total'"]
        return result


def test_a_closest_model_engine_gets_a_reference_run_of_its_realized_model(tiny_cache, tmp_path, monkeypatch):
    real = factory.batch_engine
    monkeypatch.setattr(factory, "batch_engine",
                        lambda name, **opts: ClosestModelEngine(real("reference", progress=False))
                        if name == "yade" else real(name, **opts))
    setups = grid(preset("ci-tiny"), [0.05], [0.5], [15.0])
    out = run_sweep(setups, ["reference", "yade"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert not out.failed and len(out.rows) == 3 and len(out.ran) == 3
    by = {r["engine"]: r for r in out.rows}
    lfl = by["reference (yade model)"]
    assert lfl["code"] == "reference" and lfl["bed_key"] == by["reference"]["bed_key"]
    assert json.loads(lfl["realized_model"]) == CLOSEST                 # the reference engine ran that model
    assert json.loads(by["reference"]["realized_model"])["tangential_spring"] == "incremental"
    # the same model on the same bed in the same code: identical drag; the requested model differs
    assert lfl["mean_force"] == by["yade"]["mean_force"]
    assert lfl["mean_force"] != by["reference"]["mean_force"]
    kinds = {(r["engine"], r["reference"]): r["comparison"] for r in cross_engine(pd.DataFrame(out.rows)).to_dict("records")}
    # the code is the job's engine name ("yade" here, whatever runs underneath)
    assert kinds == {("yade", "reference"): "two codes, two models",
                     ("yade", "reference (yade model)"): "same model, two codes",
                     ("reference (yade model)", "reference"): "same code, two models"}
    again = run_sweep(setups, ["reference", "yade"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert again.ran == [] and len(again.rows) == 3                      # the extra job is cached too


def test_no_extra_job_without_deviations(tiny_cache, tmp_path):
    setups = grid(preset("ci-tiny"), [0.05], [0.5], [15.0])
    out = run_sweep(setups, ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert [r["engine"] for r in out.rows] == ["reference"]


def test_cli_json_lines_give_every_engine_pair_unpaired_and_paired(tiny_cache, tmp_path, monkeypatch, capsys):
    import argparse

    from validation import drag_cli

    from validation.drag import branches as branches_module

    real = factory.batch_engine
    monkeypatch.setattr(factory, "batch_engine",
                        lambda name, **opts: ClosestModelEngine(real("reference", progress=False))
                        if name == "yade" else real(name, **opts))
    # the stand-in has no run_from: it cannot take the chain's springs, so its branches run reset-then-skip,
    # as LIGGGHTS' and LAMMPS' do (the real YADE carries them: tests/adapters/test_yade_history.py)
    monkeypatch.setattr(branches_module, "HISTORY_ENGINES", ("reference",))
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference,yade", "--radii", "0.05",
                              "--speeds", "0.5", "--friction", "15", "--workers", "0", "--out", str(tmp_path),
                              "--cache", str(tiny_cache), "--json"])
    assert args.func(args) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert not any("Infinity" in line or "NaN" in line for line in lines)     # strict JSON
    records = [json.loads(line) for line in lines]
    pairs = [r for r in records if r.get("record") == "engine_pair"]
    assert {(p["engine"], p["reference"]) for p in pairs} == {
        ("yade", "reference"), ("yade", "reference (yade model)"), ("reference (yade model)", "reference")}
    for p in pairs:
        assert {"ratio", "ratio_ci", "paired_ratio", "paired_ratio_ci", "trace_correlation", "decorrelation_time",
                "rms_difference", "verdict"} <= set(p)
    same = next(p for p in pairs if p["reference"] == "reference (yade model)")
    assert same["paired_ratio"] == 1.0 and same["verdict"] == "equivalent within ±2 %" and same["interval_gain"] is None
    assert len([r for r in records if r.get("status") in ("done", "cached")]) == 3
    # ci-tiny's main job also runs paired branches by default: one record per engine pair, strict JSON
    branches = [r for r in records if r.get("record") == "branch_pair"]
    # the stand-in "yade" runs reset-then-skip (not in HISTORY_ENGINES here): against the reference engine's zero-spring
    # branches, and those against its branches with carried springs
    assert {(b["engine"], b["reference"]) for b in branches} == {
        ("yade", "reference (reset)"), ("yade", "reference (yade model)"), ("reference (reset)", "reference")}
    lfl = next(b for b in branches if b["reference"] == "reference (yade model)")
    assert lfl["comparison"] == "same model, two codes (reference with twist_rotation = true)" and lfl["branches"] == 8
    assert lfl["ratio"] == pytest.approx(1.0, abs=1e-12) and lfl["verdict"] == "equivalent within ±2 %"
    cross_model = next(b for b in branches if b["reference"] == "reference (reset)")
    assert cross_model["comparison"] == "two codes, two models"
    report = (tmp_path / "report" / "report.md").read_text()
    top = report.split("## Paper claims")[0]
    assert "## Verdicts" in top and "paired branches" in top and "yade vs reference (yade model)" in top
