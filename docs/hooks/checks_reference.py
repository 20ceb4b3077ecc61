"""MkDocs hook: the checks reference (docs/checks.md), generated from the validation modules' registries.

Nothing here restates a tolerance: every row is read from the code that asserts it.

- collision checks: :func:`validation.compare.suite.suite_cases` (each case's ``expectations``: closed form,
  basis, tolerance; ``cross_engine`` and ``cross_tolerance`` for the engine-against-engine rows); the why of
  the tolerances is the provenance comment of ``validation/data/chung_ooi_2011.yaml``, which the suite reads;
- contact-law checks: :data:`validation.compare.contact_law.LAW_CASES`, each run through
  :func:`validation.compare.contact_law.compare_law_run` on a blank curve, so the quantities, their scale and
  :data:`~validation.compare.contact_law.TOLERANCES` come from the function that makes the real rows;
- hard cases: :data:`validation.studies.hard_cases.HARD_CASES` (each case built, for ``hard_because``) and
  the expectations each one states in the module's docstring (a registry name without one is an error);
- critical time step: :data:`validation.studies.stability.CASES` and each case's blow-up ``criteria``.

``mkdocs build`` calls :func:`on_page_markdown`, which replaces :data:`PLACEHOLDER` in checks.md;
``python docs/hooks/checks_reference.py`` prints the generated Markdown.
"""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLACEHOLDER = "<!-- checks-reference -->"


def _num(x: float) -> str:
    """A figure as the tables print it (6 significant digits)."""
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.6g}"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _on_path() -> None:
    if str(ROOT) not in sys.path:        # mkdocs runs the hook from the repository root, maybe uninstalled
        sys.path.insert(0, str(ROOT))


def collision_rows() -> list[dict]:
    """One row per (case, quantity) asserted against a closed form or data file, and per cross-engine quantity."""
    _on_path()
    from validation.compare.suite import suite_cases

    rows = []
    for case in suite_cases():
        for quantity, e in case.expectations.items():
            rows.append({"case": case.name, "group": case.group, "quantity": quantity,
                         "against": f"{_num(e.reference)} ({e.basis})" if e.basis else _num(e.reference),
                         "tolerance": f"{e.tolerance:g} {'absolute' if e.absolute else 'relative'}"})
        for quantity in case.cross_engine:
            tol = case.cross_tolerance
            rows.append({"case": case.name, "group": case.group, "quantity": quantity,
                         "against": "the reference engine, same case and tangential family",
                         "tolerance": "informative (reported, not asserted)" if tol is None else f"{tol:g} relative"})
    return rows


def collision_tolerance_notes() -> str:
    """Why the collision tolerances are what they are: the data file's provenance comment, as it stands."""
    text = (ROOT / "validation" / "data" / "chung_ooi_2011.yaml").read_text()
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    note = " ".join(lines)
    start = note.find("tolerances (this project's choices")
    if start < 0:
        raise ValueError("validation/data/chung_ooi_2011.yaml: no 'tolerances (this project's choices' note")
    return note[start:]


def _blank_curve(samples: int = 8):
    """A curve with every column compare_law_run reads, half its samples sliding, all differences zero."""
    import numpy as np
    import pandas as pd

    one = np.ones(samples)
    cols = {c: one.copy() for c in ("fn", "fn_cf", "fn_damping_cf", "ft_x", "ft_y", "ft_z",
                                     "ft_x_cf", "ft_y_cf", "ft_z_cf", "delta", "delta_recorded")}
    cols["sliding_cf"] = np.arange(samples) % 2 == 1
    return pd.DataFrame(cols)


def contact_law_rows() -> list[dict]:
    """One row per (contact-law case, term): what is compared, over which scale, and the tolerance."""
    _on_path()
    from validation.compare.contact_law import LAW_CASES, ContactLawSpec, compare_law_run

    spec, rows = ContactLawSpec(), []
    for case in LAW_CASES:
        for c in compare_law_run("reference", spec, case, _blank_curve(), mu=0.3):
            rows.append({"case": c.case, "model": c.model, "quantity": c.quantity, "compared": c.note,
                         "tolerance": f"{c.tolerance:g} of the scale"})
    return rows


def _docstring_expectations(doc: str) -> dict[str, str]:
    """``name``: text bullets of the hard-case module's docstring, by name."""
    out = {}
    body = doc.split("Cases (", 1)[1].split("Rejected at input", 1)[0]
    for m in re.finditer(r"``(\w+)``(?: \(:func:`\w+`\))?: (.*?)(?=\n- |;\n\s+``\w+``|\Z)", body, re.S):
        out[m.group(1)] = " ".join(m.group(2).split())
    return out


def hard_case_rows() -> list[dict]:
    """One row per registered hard case: what is hard about it and what its checks expect."""
    _on_path()
    from validation.studies import hard_cases

    stated = _docstring_expectations(hard_cases.__doc__)
    rows = []
    for name, build in hard_cases.HARD_CASES.items():
        if name not in stated:
            raise ValueError(f"hard case {name!r} is registered but validation/studies/hard_cases.py's docstring "
                             "states no expectations for it")
        rows.append({"case": name, "hard": build().hard_because, "expects": stated[name]})
    return rows


def stability_rows() -> list[dict]:
    """One row per critical-time-step case: the scene and the blow-up criteria its bisection uses."""
    _on_path()
    from validation.studies.stability import CASES

    return [{"case": name, "scene": c.description,
             "criteria": f"kinetic energy above {c.criteria.ke_factor:g} × the case's energy scale, or an overlap "
                         f"above {c.criteria.overlap_fraction:g} of the smaller radius"} for name, c in CASES.items()]


def _table(rows: list[dict], columns: list[tuple[str, str]]) -> list[str]:
    out = ["| " + " | ".join(_cell(title) for _, title in columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(_cell(r[key]) for key, _ in columns) + " |" for r in rows]
    return out


def markdown() -> str:
    """The whole generated reference."""
    _on_path()
    from adapters.base import engine_conventions
    from adapters.factory import REGISTRY, engine_class

    # the built-in engines' stated conventions (adapters.base.EngineConventions), as the checks read them
    stated = {name: engine_conventions(engine_class(name)) for name in REGISTRY}
    coll, law, hard = collision_rows(), contact_law_rows(), hard_case_rows()
    families = ", ".join(e + " " + "/".join(c.tangential_springs) for e, c in stated.items())
    twisting = [e for e, c in stated.items() if c.twist == (True,)]
    asserted = [r for r in coll if not r["tolerance"].startswith("informative")]
    lines = [f"## Collision checks ({len(coll)} rows over {len({r['case'] for r in coll})} cases)", "",
             "`dragbench compare collisions` (`validation/compare/suite.py`): every engine runs each case; a row "
             "passes when |measured − reference| (relative, or absolute where marked) is within the tolerance. "
             f"{len(asserted)} rows are asserted, the rest reported. Rows *against the reference engine* compare "
             "an engine with the reference engine running the same case with the same tangential family "
             f"(families per engine: {families}). `--quick` "
             "runs a subset.", "",
             f"Why these tolerances (from `validation/data/chung_ooi_2011.yaml`): {collision_tolerance_notes()}", ""]
    lines += _table(coll, [("case", "case"), ("group", "group"), ("quantity", "quantity"),
                           ("against", "closed form or partner"), ("tolerance", "tolerance")])
    lines += ["", f"## Contact-law checks ({len(law)} rows over {len(set(r['case'] for r in law))} cases)", "",
              "`dragbench compare contact-law` (`validation/compare/contact_law.py`): one contact driven through "
              "prescribed kinematics, each term against its closed form on the same kinematics; the error is "
              "max |engine − closed form| over the samples named, divided by the scale named. Each engine runs "
              "the cases of its tangential families; the spinning cycle's 'twist' closed form is run by "
              f"{', '.join(twisting)} (and the reference engine), the 'no-twist' one by the others.", ""]
    lines += _table(law, [("case", "case"), ("model", "model"), ("quantity", "term"),
                          ("compared", "compared (max |Δ| over the scale)"), ("tolerance", "tolerance")])
    lines += ["", f"## Hard cases ({len(hard)})", "",
              "`dragbench hard-cases` (`validation/studies/hard_cases.py`): scenes every engine must survive; a "
              "case passes when none of its checks fails, and every case also checks that every value is finite.",
              ""]
    lines += _table(hard, [("case", "case"), ("hard", "what is hard"), ("expects", "checks and tolerances")])
    stab = stability_rows()
    lines += ["", f"## Critical time step ({len(stab)} cases)", "",
              "`dragbench stability` (`validation/studies/stability.py`): the largest stable Δt of each case by "
              "bisection on every engine; a run counts as blown up by either criterion (a timed-out run with no "
              "evidence either way is *unknown*, not stable).", ""]
    lines += _table(stab, [("case", "case"), ("scene", "scene"), ("criteria", "blow-up criteria")])
    return "\n".join(lines) + "\n"


def on_page_markdown(markdown_text: str, page, config, files) -> str:
    """MkDocs hook: fill the placeholder of the checks page."""
    if PLACEHOLDER not in markdown_text:
        return markdown_text
    return markdown_text.replace(PLACEHOLDER, markdown())


if __name__ == "__main__":
    print(markdown())
