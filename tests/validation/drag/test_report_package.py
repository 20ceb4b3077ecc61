"""The drag report as a package: one function per paper claim, one writer for every figure."""
import ast
import inspect

import numpy as np
import pandas as pd

from validation.drag.analysis import analyse
from validation.drag.report import CLAIMS, claims
from validation.drag.report import figures
from validation.paper import PAPER_CLAIMS


def _table() -> pd.DataFrame:
    """A frictional (plateau, then linear) and a frictionless (√Fr) curve that follow the paper, as in
    test_drag_report.py."""
    rng = np.random.default_rng(1)
    fr = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0])
    rows = []
    for th in (0.0, 15.0):
        f = np.where(fr < 1, 60.0, 60 + 15 * (fr - 1)) if th > 0 else 20 + 25 * np.sqrt(fr)
        f = f + rng.normal(0, 0.05, len(fr))
        v = fr * np.sqrt(9.8 * 0.075) / 2
        for k in range(len(fr)):
            rows.append({"engine": "reference", "friction_angle": th, "radius": 0.075, "froude": fr[k], "speed": v[k],
                         "normalised_force": f[k], "kappa": 1 + fr[k] / 5, "power_per_contact": 2 + 3 * v[k],
                         "bed_key": f"b{th}", "mean_force": f[k], "mean_force_ci": 1.0, "normalised_force_ci": 1.0,
                         "normalised_stderr": 0.51, "contacts": 5.0, "wall_time": 1.0, "converged": True})
    return pd.DataFrame(rows)


def test_one_claim_function_per_paper_claim_in_the_papers_order():
    """A claim added to validation/data/paper_figures.yaml without its function (or a function named for no
    claim) fails here."""
    assert [f.__name__ for f in CLAIMS] == list(PAPER_CLAIMS)


def test_each_claim_function_states_its_own_claim_and_the_report_lists_them_in_order():
    df = _table()
    analysis = analyse(df)
    stated = [f(df, analysis) for f in CLAIMS]
    assert all(c is not None for c in stated)                     # this table gives every claim a fit
    for f, c in zip(CLAIMS, stated):
        assert c.paper == PAPER_CLAIMS[f.__name__].summary(), f.__name__
    every = claims(df, analysis)
    assert every[:len(CLAIMS)] == stated
    assert [c.claim for c in every[len(CLAIMS):]] and all(c.claim.startswith("(method)") for c in every[len(CLAIMS):])


def test_a_claim_without_a_fit_is_not_tested_or_not_stated():
    """An empty analysis: the claims that always appear say "not tested", the others are left out (None)."""
    empty = {"groups": [], "power": [], "kappa": []}
    said = {f.__name__: f(pd.DataFrame(), empty) for f in CLAIMS}
    assert {k for k, c in said.items() if c is not None} == {"linear_above", "plateau", "frictionless_sqrt"}
    assert all(c.verdict == "not tested" for c in said.values() if c is not None)


def test_every_figure_is_written_by_the_one_atomic_writer():
    """figures.save is the only caller of adapters.files.write_figure, and nothing calls savefig itself."""
    tree = ast.parse(inspect.getsource(figures))
    callers = []
    for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef)):
        for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call)):
            name = getattr(call.func, "id", None) or getattr(call.func, "attr", None)
            if name in ("write_figure", "savefig"):
                callers.append((fn.name, name))
    assert callers == [("save", "write_figure")]


def test_a_sweep_whose_every_job_failed_gets_a_report_naming_its_failures(tmp_path):
    """No finished job: no table, no figure, no claims.json — and report.md says so and lists the failure
    (Figs. 4/5 once raised KeyError on the empty table, so the sweep had no report at all)."""
    import json

    from validation.drag.report import build_report

    (tmp_path / "jobs").mkdir()
    (tmp_path / "failed").mkdir()
    (tmp_path / "failed" / "a.json").write_text(json.dumps(
        {"engine": "yade", "radius": 0.1, "speed": 0.5, "friction_angle": 15, "error": "boom\ntraceback",
         "workdir": "/w"}))
    text = build_report(tmp_path).read_text()
    assert "No finished jobs under this directory." in text
    assert "- yade R=0.1 v=0.5 θ=15: boom (work directory /w)" in text
    assert not list((tmp_path / "report").glob("*.png")) and not (tmp_path / "report" / "claims.json").exists()
