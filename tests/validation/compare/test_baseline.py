"""Baselines: ``compare collisions --save-baseline`` / ``--against``; the stored quick-set baseline of each
engine still holds, and a perturbed one is a regression (exit 1)."""
from pathlib import Path

import pandas as pd
import pytest
import yaml

from adapters import get_engine
from validation.checks import TIDY_COLUMNS
from validation.cli import main
from validation.compare.baseline import (BUILTIN_DIR, BaselineError, baseline_record, builtin_baselines,
                                         load_baseline, regression_checks, save_baseline)

# the baselines ship with the package (validation/data/baselines), reachable as builtin:<name>
BASELINES = Path(__file__).resolve().parents[3] / "validation" / "data" / "baselines"


def table(rows):
    return pd.DataFrame([dict(zip(TIDY_COLUMNS, r)) for r in rows], columns=TIDY_COLUMNS)


ROWS = [("reference", "headon", "peak_force", 100.0, 99.0, 0.01, 0.1, True, "clamped", ""),
        ("reference", "headon", "spin", 1e-17, 0.0, 1e-17, 1e-6, True, "clamped", ""),
        ("reference", "t3", "run", float("nan"), float("nan"), float("nan"), None, None, "free", "not realizable")]


def test_a_baseline_round_trips_and_catches_a_change(tmp_path):
    engines = {"reference": get_engine("reference")}
    path = save_baseline(tmp_path / "b.yaml", baseline_record("collisions", True, table(ROWS), engines))
    stored = load_baseline(path, "collisions", True)
    assert stored["engines"]["reference"]["source_fingerprint"] == engines["reference"].identity().source_fingerprint
    assert stored["provenance"]["dragbench"] and stored["figures"][2]["value"] is None
    same = regression_checks(stored, table(ROWS), engines)
    assert [c.passed for c in same] == [True, True, True]
    changed = [list(r) for r in ROWS]
    changed[0][3] = 100.001                  # 1e-5 relative: beyond the 1e-6 default
    changed[1][3] = 3e-17                    # round-off on a vanishing figure: within the absolute floor
    checks = regression_checks(stored, table([tuple(r) for r in changed[:2]]), engines)
    assert [c.passed for c in checks] == [False, True, False]
    assert checks[2].note.startswith("in the baseline, missing from this run")
    assert regression_checks(stored, table(ROWS), {"yade": get_engine("yade")}) == []   # engine not in the baseline


def test_a_mismatched_or_damaged_baseline_is_a_one_line_error(tmp_path):
    path = save_baseline(tmp_path / "b.yaml", baseline_record("collisions", True, table(ROWS),
                                                              {"reference": get_engine("reference")}))
    with pytest.raises(BaselineError, match=r"quick = True: this run has quick = False; run with the same --quick"):
        load_baseline(path, "collisions", False)
    with pytest.raises(BaselineError, match=r"suite = 'collisions': this run is compare contact-law"):
        load_baseline(path, "contact-law", True)
    bad = yaml.safe_load(path.read_text())
    bad["figures"][0]["tolerance"] = -1
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(BaselineError, match=r"figures\[0\].tolerance = -1: must be a number >= 0"):
        load_baseline(tmp_path / "bad.yaml", "collisions", True)


def perturbed(tmp_path, engine: str) -> Path:
    data = yaml.safe_load((BASELINES / f"collisions-quick-{engine}.yaml").read_text())
    fig = next(f for f in data["figures"] if f["quantity"] == "peak_force")
    fig["value"] *= 1 + 1e-4
    path = tmp_path / "perturbed.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_reference_quick_collisions_pass_the_stored_baseline_and_fail_a_perturbed_one(tmp_path, capsys):
    args = ["compare", "collisions", "--quick", "--engines", "reference", "--out", str(tmp_path / "out")]
    assert main(args + ["--against", "builtin:collisions-quick-reference"]) == 0
    assert "0 regressed" in capsys.readouterr().out
    assert main(args + ["--against", str(perturbed(tmp_path, "reference"))]) == 1
    out = capsys.readouterr().out
    assert "1 regressed" in out and "REGRESSION reference baseline/headon-elastic peak_force" in out
    result = pd.read_csv(tmp_path / "out" / "baseline.csv")
    assert result["passed"].eq(False).sum() == 1


def test_baseline_flags_are_checked_before_anything_runs(tmp_path, capsys):
    args = ["compare", "collisions", "--quick", "--engines", "reference", "--out", str(tmp_path / "out")]
    assert main(args + ["--against", str(BASELINES / "collisions-quick-reference.yaml").replace("quick", "full")]) == 2
    assert "unreadable" in capsys.readouterr().err
    assert main(args + ["--against", "builtin:collisions-quick-nobody"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["dragbench compare collisions: error: against = 'builtin:collisions-quick-nobody': no such built-in baseline; "
                   f"allowed: {', '.join(builtin_baselines())}"]
    assert main(args + ["--baseline-tolerance", "1e-3"]) == 2
    assert "applies with --save-baseline only" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("engine", [pytest.param("yade", marks=pytest.mark.yade),
                                    pytest.param("liggghts", marks=pytest.mark.liggghts),
                                    pytest.param("lammps", marks=pytest.mark.lammps)])
def test_each_engine_still_gives_its_stored_quick_collision_figures(tmp_path, capsys, engine):
    stored = BASELINES / f"collisions-quick-{engine}.yaml"
    assert main(["compare", "collisions", "--quick", "--engines", engine, "--out", str(tmp_path / "out"),
                 "--against", str(stored)]) == 0, capsys.readouterr().out
    result = pd.read_csv(tmp_path / "out" / "baseline.csv")
    assert len(result) == len(yaml.safe_load(stored.read_text())["figures"]) and result["passed"].all()


def test_the_built_in_baselines_are_the_shipped_files_one_per_engine():
    assert BUILTIN_DIR == BASELINES
    assert builtin_baselines() == [f"builtin:collisions-quick-{e}" for e in ("lammps", "liggghts", "reference", "yade")]
    for name in builtin_baselines():
        assert load_baseline(name, "collisions", True)["suite"] == "collisions"
    with pytest.raises(BaselineError, match="no such built-in baseline"):
        load_baseline("builtin:../../pyproject", "collisions", True)
