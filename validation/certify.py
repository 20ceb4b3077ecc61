"""``dragbench certify``'s library: every check family on one engine, and the scorecard that sums them up.

A family is one of the project's existing check runners, called as its own command calls it (no second copy):

- ``collisions``: the two-particle suite and Chung & Ooi (2011) tests 1–8 (:func:`validation.compare.suite.run_suite`,
  as ``dragbench compare collisions``), against closed forms and, for an engine other than the reference, the
  reference engine's run of the same case (``(vs reference)`` rows);
- ``contact-law``: one contact term by term against its closed form
  (:func:`validation.compare.contact_law.run_contact_law`);
- ``hard-cases``: :data:`validation.studies.hard_cases.HARD_CASES` through :func:`validation.studies.hard_cases.case_checks`;
- ``stability``: the critical Δt by bisection (:func:`validation.studies.stability.critical_time_step`): found
  (bracketed), and for an engine other than the reference not below the reference engine's beyond the
  bisection's resolution (:func:`stability_checks`); its ratio to the Rayleigh step informative;
- ``drag-branches``: paired branches against the reference engine on ``ci-tiny``
  (:func:`validation.drag.branches.paired_branches`) judged by :func:`validation.drag.analysis.pair_verdict`
  (equivalent or different within ±2 % passes, different beyond fails, undecided is informative), and the
  engine's CPU time against the reference engine's on the same branches (informative).  Not run for the
  reference engine, which is the partner.

``quick`` is the reduced case set the commands offer (``--quick`` of compare; :data:`QUICK_HARD_CASES`,
:data:`QUICK_STABILITY`); ``full`` is everything.  Every row is the project's one check record
(:class:`validation.checks.Check`); a :class:`Scorecard` writes ``scorecard.md``, ``scorecard.json``, JUnit XML
``scorecard.xml`` and ``scorecard.png`` atomically (:mod:`adapters.files`).

The checks read what the engine states of its conventions (tangential families, Coulomb caps, twist,
contact-point arm, precisions: :class:`adapters.base.EngineConventions`); each one it leaves unstated is
assumed at its default with a log notice, and listed on the scorecard's first line.
"""
from __future__ import annotations

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable
from xml.etree import ElementTree as ET

from .checks import Check

log = logging.getLogger(__name__)

__all__ = ["FAMILIES", "LEVELS", "QUICK_HARD_CASES", "QUICK_STABILITY", "Entry", "Scorecard", "certify",
           "margin", "outcome", "changes", "load_scorecard", "write_scorecard", "SCORECARD_FILES"]

FAMILIES = ("collisions", "contact-law", "hard-cases", "stability", "drag-branches")
LEVELS = ("quick", "full")
#: the hard cases of the quick level: the three collision-based ones (seconds each on every engine)
QUICK_HARD_CASES = ("stiff", "high_speed", "low_restitution")
#: the stability cases of the quick level: the two-grain ones (the bed cases take minutes on external engines)
QUICK_STABILITY = ("pair", "oblique")
STABILITY_REL_TOL = 0.05      #: the bracket width of ``dragbench stability``'s default
STABILITY_TIMEOUT = 60.0      #: per probe, ``dragbench stability``'s default
DRAG_PRESET = "ci-tiny"
#: families whose informative rows (a paired ratio left undecided, the throughput) the scorecard lists
INFORMATIVE_SHOWN = ("drag-branches", "stability")
SCORECARD_FILES = ("scorecard.md", "scorecard.json", "scorecard.xml", "scorecard.png")


@dataclass(frozen=True)
class Entry:
    """One row of a scorecard: a check of ``family``, with a 95 % half-width ``interval`` on its value when
    the value is an estimate (the paired drag ratio)."""
    family: str
    check: Check
    interval: float | None = None

    @property
    def key(self) -> str:
        c = self.check
        return " · ".join(p for p in (self.family, c.case, c.quantity, c.model) if p)

    @property
    def outcome(self) -> str:
        return outcome(self.check)


def outcome(check: Check) -> str:
    """``passed``, ``failed``, ``not realizable`` (quantity run, no verdict) or ``informative``."""
    if check.passed is True:
        return "passed"
    if check.passed is False:
        return "failed"
    return "not realizable" if check.quantity == "run" else "informative"


def margin(check: Check) -> float:
    """error / tolerance: ≤ 1 passes, > 1 fails (0 for a yes/no check that holds, ∞ for one that does not);
    NaN for a row without a tolerance or a not-realizable one (an undecided paired ratio keeps its margin)."""
    if check.tolerance is None or (check.passed is None and check.quantity == "run"):
        return float("nan")
    if check.tolerance > 0:
        return float(check.rel_error / check.tolerance) if math.isfinite(check.rel_error) else float("inf")
    return 0.0 if check.passed else float("inf")


# ------------------------------------------------------------------------------------------------ families
class _Recording:
    """The engine, passing every call through, that keeps the realized contact model and the deviations of
    each run (the result's metadata, adapters/base.py ``run_metadata``) for the scorecard's first lines."""

    def __init__(self, engine):
        self._engine = engine
        self.models: Counter = Counter()      #: the realized ContactModel dicts, as item tuples
        self.deviations: Counter = Counter()

    def __getattr__(self, name):
        return getattr(self._engine, name)

    def run(self, scene, workdir):
        result = self._engine.run(scene, workdir)
        meta = getattr(result, "metadata", {}) or {}
        model = meta.get("contact_model")
        if model:
            self.models[_model_items(model)] += 1
        for d in meta.get("deviations") or ():
            self.deviations[str(d)] += 1
        return result


class _ClosestModelLog(logging.Handler):
    """The deviations of runs that certify does not make itself (the drag branches build their own engines,
    ``adapters.factory.batch_engine``, with the closest model): the adapters' "<engine> ran the closest
    contact model: a; b" warning (adapters/lammps_family/engine.py), the deviations of ``engine`` counted."""
    MARK = " ran the closest contact model: "

    def __init__(self, engine: str):
        super().__init__(logging.DEBUG)
        self.engine = engine
        self.deviations: Counter = Counter()

    def emit(self, record: logging.LogRecord) -> None:
        who, mark, what = record.getMessage().partition(self.MARK)
        if mark and who == self.engine:
            self.deviations.update(d for d in what.split("; ") if d)


def _model_items(model) -> tuple:
    if not isinstance(model, dict):
        model = model.to_dict() if hasattr(model, "to_dict") else {"model": model}
    return tuple((k, v if isinstance(v, (str, int, float, bool)) else str(v)) for k, v in model.items())


def realized_fields(models: Counter) -> list[str]:
    """``field = a | b`` per contact-model field, the values in the order of the runs that realized most."""
    fields: dict[str, list] = {}
    for items, _ in models.most_common():
        for k, v in items:
            fields.setdefault(k, [])
            if v not in fields[k]:
                fields[k].append(v)
    return [f"{k} = {' | '.join(str(v) for v in vs)}" for k, vs in fields.items()]


def _collisions(name, engine, reference, workdir: Path, quick: bool) -> list[Entry]:
    from .compare.suite import run_suite

    engines = {name: engine} if reference is None else {"reference": reference, name: engine}
    outcome_ = run_suite(engines, workdir, quick=quick, precisions=not quick)
    return [Entry("collisions", c) for c in outcome_.records if _mine(c, name)]


def _contact_law(name, engine, reference, workdir: Path, quick: bool) -> list[Entry]:
    from .compare.contact_law import run_contact_law

    outcome_ = run_contact_law({name: engine}, workdir=workdir, quick=quick)
    return [Entry("contact-law", c) for c in outcome_.records if _mine(c, name)]


def _hard_cases(name, engine, reference, workdir: Path, quick: bool) -> list[Entry]:
    from .studies.hard_cases import HARD_CASES, case_checks

    cases = QUICK_HARD_CASES if quick else tuple(HARD_CASES)
    return [Entry("hard-cases", c) for case in cases for c in case_checks(name, engine, case, workdir)]


def stability_checks(engine: str, res, partner=None) -> list[Check]:
    """The checks of one bisection (:class:`~validation.studies.stability.StabilityResult`):

    - ``critical dt bracketed``: a stable and an unstable Δt found within the probe budget (a search stopped
      by a probe's timeout without evidence, status unknown, is one not-realizable row instead);
    - ``critical dt / Rayleigh dt``: informative (the Rayleigh step, Li et al. 2005, is no stability bound for
      an impact: the reference engine's intruder case blows up at 0.6 Δt_R);
    - with ``partner`` (the reference engine's bisection of the same case) ``critical dt vs reference``:
      value Δt_c / Δt_c,ref; fails when the engine blew up at a Δt no larger than one the reference engine
      ran stably (unstable Δt < Δt_c,ref; error 1 − unstable Δt / Δt_c,ref, tolerance 0): both brackets are
      ``rel_tol`` wide, so a failure is a lower threshold beyond the bisection's resolution."""
    if res.status == "unknown":
        return [Check.not_realizable(engine, res.case, "", f"a probe at dt = {res.unknown_dt:.4g} s timed out "
                                                           "without evidence of a blow-up")]
    bracketed = res.critical_dt is not None and res.unstable_dt is not None
    found = (f"stable at {res.critical_dt:.4g} s, unstable at {res.unstable_dt:.4g} s ({res.unstable_evidence})"
             if bracketed else f"no bracket within the probe budget (stable {res.critical_dt}, unstable "
                               f"{res.unstable_dt})")
    out = [Check.requirement(engine, res.case, "critical dt bracketed", bracketed, found)]
    if not bracketed:
        return out
    out.append(Check(engine, res.case, "critical dt / Rayleigh dt", res.critical_dt / res.rayleigh_dt, 1.0,
                     abs(res.critical_dt / res.rayleigh_dt - 1.0), None, None, "",
                     f"Rayleigh dt {res.rayleigh_dt:.4g} s (informative)"))
    if partner is not None and partner.critical_dt:
        shortfall = max(0.0, 1.0 - res.unstable_dt / partner.critical_dt)
        out.append(Check(engine, res.case, "critical dt vs reference", res.critical_dt / partner.critical_dt, 1.0,
                         shortfall, 0.0, shortfall == 0.0, "",
                         f"the reference engine is stable at {partner.critical_dt:.4g} s; this engine {found}"))
    return out


def _stability(name, engine, reference, workdir: Path, quick: bool) -> list[Entry]:
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption

    from .studies.cache import MeasurementCache
    from .studies.stability import CASES, critical_time_step

    cache = MeasurementCache(workdir / "cache")

    def bisect(engine_name: str, case: str):
        return critical_time_step(CASES[case], engine_name, workdir / "work" / engine_name / case,
                                  rel_tol=STABILITY_REL_TOL, timeout=STABILITY_TIMEOUT, cache=cache)

    entries = []
    for case in (QUICK_STABILITY if quick else tuple(CASES)):
        try:
            res = bisect(name, case)
            partner = bisect("reference", case) if reference is not None else None
            checks = stability_checks(name, res, partner)
        except (SceneNotSupported, UnrealizableOption) as exc:
            # a case the engine declares it cannot run (a frictional pair for a frictionless engine)
            checks = [Check.not_realizable(name, case, "", (str(exc).strip().splitlines() or [""])[0])]
        except (EngineError, EngineUnavailable) as exc:
            checks = [Check.engine_failed(name, case, exc)]
        entries += [Entry("stability", c) for c in checks]
    return entries


def branch_checks(engine: str, study: dict) -> list[Entry]:
    """The entries of one paired-branch study: per comparison of ``engine`` the ratio of branch means against
    1 within the detectable difference (validation.drag.analysis.DETECTABLE_DIFFERENCE), passed by its
    :func:`~validation.drag.analysis.pair_verdict`, with its 95 % half-width as the interval; and the CPU
    time of ``engine`` over the reference engine's on the same branches (informative)."""
    from .drag.analysis import DETECTABLE_DIFFERENCE

    out = []
    for c in study["comparisons"]:
        if c["engine"] != engine:
            continue
        verdict = c["verdict"]
        passed = None if verdict == "undecided" else not verdict.startswith("different beyond")
        ratio, ci = float(c["ratio"]), float(c["ratio_ci"])
        out.append(Entry("drag-branches", Check(
            engine, study["preset"], "drag ratio", ratio, 1.0, abs(ratio - 1.0), DETECTABLE_DIFFERENCE, passed,
            c.get("comparison", ""), f"vs {c['reference']} over {c['branches']} branches: {verdict} "
                                     f"(95 % half-width {ci:.3g})"), ci))
    cpu = study.get("cpu_time", {})
    if engine in cpu and "reference" in cpu and cpu["reference"] > 0:
        ratio = cpu[engine] / cpu["reference"]
        out.append(Entry("drag-branches", Check(
            engine, study["preset"], "cpu time / reference cpu time", ratio, 1.0, ratio - 1.0, None, None, "",
            f"{cpu[engine]:.3g} s against the reference engine's {cpu['reference']:.3g} s on the same branches: "
            "the engines' own wall times, each run on one core beside the other (the study's cpu_time record; "
            "informative)")))
    return out


def _drag_branches(name, engine, reference, workdir: Path, quick: bool) -> list[Entry]:
    if reference is None:
        return []                 # the reference engine is the partner itself
    from .drag.branches import PRESET_BRANCHES, paired_branches
    from .drag.presets import preset

    from adapters.errors import SceneNotSupported, UnrealizableOption

    try:
        study = paired_branches(preset(DRAG_PRESET), workdir / "cache", workdir / "branches", [name],
                                PRESET_BRANCHES[DRAG_PRESET])
    except (SceneNotSupported, UnrealizableOption) as exc:
        # the engine declares the drag scene beyond it (friction, its particle count): not realizable
        return [Entry("drag-branches", Check.not_realizable(name, DRAG_PRESET, "",
                                                            (str(exc).strip().splitlines() or [""])[0]))]
    except Exception as exc:  # noqa: BLE001 - one failed study is one failed check, the scorecard is written
        return [Entry("drag-branches", Check.engine_failed(name, DRAG_PRESET, exc))]
    return branch_checks(name, study)


_RUNNERS: dict[str, Callable] = {"collisions": _collisions, "contact-law": _contact_law, "hard-cases": _hard_cases,
                                 "stability": _stability, "drag-branches": _drag_branches}


def _mine(check: Check, name: str) -> bool:
    """A row of the certified engine (its precision builds ``<name>-<precision>`` included)."""
    return check.engine == name or check.engine.startswith(f"{name}-")


# ------------------------------------------------------------------------------------------------ scorecard
@dataclass
class Scorecard:
    engine: str
    level: str
    entries: list[Entry] = field(default_factory=list)
    models: list[str] = field(default_factory=list)        #: realized contact models, most runs first
    deviations: list[str] = field(default_factory=list)
    wall_time: dict[str, float] = field(default_factory=dict)    #: family → seconds
    families: list[str] = field(default_factory=list)
    runs: int = 0                 #: engine runs whose realized model was recorded
    #: ``field = default`` of each convention the engine leaves unstated (adapters.base.assumed_conventions)
    assumed: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[Entry]:
        return [e for e in self.entries if e.outcome == "failed"]

    @property
    def passed(self) -> bool:
        """No check failed and at least one passed."""
        return not self.failed and any(e.outcome == "passed" for e in self.entries)

    def keyed(self) -> dict[str, Entry]:
        """Entries by a unique key (``#2``, ``#3`` on repeats of the same family · case · quantity · model)."""
        out, seen = {}, Counter()
        for e in self.entries:
            seen[e.key] += 1
            out[e.key if seen[e.key] == 1 else f"{e.key} #{seen[e.key]}"] = e
        return out

    def family_rows(self) -> list[dict]:
        rows = []
        for fam in self.families:
            es = [e for e in self.entries if e.family == fam]
            counts = Counter(e.outcome for e in es)
            margins = [(margin(e.check), e) for e in es if e.outcome in ("passed", "failed")]
            if not margins:          # no verdict (an undecided paired ratio): its margin all the same
                margins = [(m, e) for e in es if (m := margin(e.check)) == m]
            worst = max(margins, key=lambda m: m[0], default=(float("nan"), None))
            rows.append({"family": fam, "passed": counts["passed"], "failed": counts["failed"],
                         "not_realizable": counts["not realizable"], "worst_margin": worst[0],
                         "worst": worst[1].key if worst[1] is not None else "",
                         "worst_interval": _margin_interval(worst[1]) if worst[1] is not None else None,
                         "worst_failure": _failure_text(worst[1]) if worst[1] is not None
                         and worst[1].outcome == "failed" else "",
                         "failures": [_failure_text(e) for e in es if e.outcome == "failed"],
                         "informative": [_failure_text(e) for e in es if e.outcome == "informative"
                                         and e.family in INFORMATIVE_SHOWN],
                         "wall_time": self.wall_time.get(fam, float("nan"))})
        return rows

    def header_lines(self) -> list[str]:
        models = "; ".join(self.models) or "none recorded (no run reported its model)"
        devs = "; ".join(self.deviations) or "none"
        assumed = ([f"Conventions assumed (the engine states none; adapters.base.EngineConventions): "
                    f"{'; '.join(self.assumed)}"] if self.assumed else [])
        return [*assumed, f"Realized contact model (over {self.runs} runs): {models}",
                f"Deviations from the requested scenes: {devs}"]

    def to_json(self) -> dict:
        return {"engine": self.engine, "level": self.level, "passed": self.passed, "models": self.models,
                "runs": self.runs, "assumed_conventions": self.assumed,
                "deviations": self.deviations, "wall_time": self.wall_time, "families": self.family_rows(),
                "checks": [{"key": k, "family": e.family, "outcome": e.outcome, "margin": _finite(margin(e.check)),
                            "interval": e.interval, **e.check.to_json()} for k, e in self.keyed().items()]}

    def markdown(self) -> str:
        lines = [f"# dragbench certify: {self.engine} ({self.level})", ""]
        lines += [f"- {h}" for h in self.header_lines()]
        total = Counter(e.outcome for e in self.entries)
        lines += [f"- Verdict: {'PASSED' if self.passed else 'FAILED'}: {total['passed']} passed, "
                  f"{total['failed']} failed, {total['not realizable']} not realizable", "",
                  "Margin: error / tolerance of the check closest to (or furthest past) its tolerance; ≤ 1 passes.",
                  "", "| family | passed | failed | not realizable | worst margin | what failed (against) | time [s] |",
                  "|---|---:|---:|---:|---:|---|---:|"]
        rows = self.family_rows()
        for r in rows:
            # the worst failure in the table, every failure in the list below it
            failed = (r["worst_failure"] + (f" (+{len(r['failures']) - 1} more)" if len(r["failures"]) > 1 else "")
                      if r["failures"] else "—")
            wm = "—" if r["worst_margin"] != r["worst_margin"] else f"{r['worst_margin']:.3g}"
            if r["worst_interval"] is not None:
                wm += f" ± {r['worst_interval']:.2g}"
            lines.append(f"| {r['family']} | {r['passed']} | {r['failed']} | {r['not_realizable']} | {wm} | "
                         f"{failed.replace('|', chr(92) + '|')} | {r['wall_time']:.1f} |")
        failures = [f"- {r['family']}: {line}" for r in rows for line in r["failures"]]
        if failures:
            lines += ["", "Failed checks (against the closed form, data file or partner named):", "", *failures]
        refused = [f"- {e.family}: {e.check.case}: {e.check.note}" for e in self.entries
                   if e.outcome == "not realizable"]
        if refused:
            lines += ["", "Not realizable (the engine's reason):", "", *refused]
        notes = [f"- {r['family']}: {line}" for r in self.family_rows() for line in r["informative"]]
        if self.engine == "reference" and "drag-branches" not in self.families:
            notes.append("- drag-branches: not run: the reference engine is the partner of every paired branch")
        if notes:
            lines += ["", "Informative (no verdict):", "", *notes]
        return "\n".join(lines) + "\n"

    def junit(self) -> bytes:
        """JUnit XML: a ``testsuites`` root, one ``testsuite`` per family, one ``testcase`` per check (failures
        as ``<failure>``, not-realizable rows as ``<skipped>``; informative rows are not checks)."""
        root = ET.Element("testsuites", name=f"dragbench certify {self.engine} {self.level}")
        totals = Counter()
        for fam in self.families:
            es = [e for e in self.entries if e.family == fam and e.outcome != "informative"]
            counts = Counter(e.outcome for e in es)
            suite = ET.SubElement(root, "testsuite", name=f"dragbench.{fam}", tests=str(len(es)),
                                  failures=str(counts["failed"]), errors="0", skipped=str(counts["not realizable"]),
                                  time=f"{self.wall_time.get(fam, 0.0):.3f}")
            for key, e in self.keyed().items():
                if e.family != fam or e.outcome == "informative":
                    continue
                case = ET.SubElement(suite, "testcase", classname=f"dragbench.{self.engine}.{fam}", name=key,
                                     time="0")
                if e.outcome == "failed":
                    ET.SubElement(case, "failure", message=_failure_text(e), type="CheckFailed").text = \
                        e.check.message()
                elif e.outcome == "not realizable":
                    ET.SubElement(case, "skipped", message=e.check.note)
            totals.update(tests=len(es), failures=counts["failed"], skipped=counts["not realizable"])
        # testsuites takes no skipped count in the JUnit schema CI servers read (Jenkins junit-10.xsd): the
        # suites carry theirs
        root.set("tests", str(totals["tests"]))
        root.set("failures", str(totals["failures"]))
        root.set("errors", "0")
        root.set("time", f"{sum(self.wall_time.get(f, 0.0) for f in self.families):.3f}")
        return ET.tostring(root, encoding="utf-8", xml_declaration=True)

    def figure(self):
        """Bars per family: worst margin (error / tolerance, log scale; red: a check failed, green: all passed,
        grey: no verdict), with an error bar where the worst check's value has an interval (the paired drag
        ratio's 95 % half-width over the tolerance), the tolerance at 1; the counts on each bar."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        rows = self.family_rows()
        fig, ax = plt.subplots(figsize=(7, 3.6))
        xs = list(range(len(rows)))
        floor = 1e-3      # a margin of 0 (a one-sided check with room to spare) is drawn at the floor
        vals = [min(max(r["worst_margin"], floor), 1e4) if r["worst_margin"] == r["worst_margin"] else floor
                for r in rows]
        errs = [r["worst_interval"] or 0.0 for r in rows]
        lower = [min(e, v - floor) for e, v in zip(errs, vals)]       # a log axis has no room below 0
        colors = ["tab:red" if r["failed"] else "tab:green" if r["passed"] else "tab:gray" for r in rows]
        ax.bar(xs, vals, color=colors)
        shown = [i for i, e in enumerate(errs) if e > 0]
        if shown:
            ax.errorbar([xs[i] for i in shown], [vals[i] for i in shown],
                        yerr=[[lower[i] for i in shown], [errs[i] for i in shown]], fmt="none", ecolor="k",
                        capsize=4, label="95 % interval")
        ax.axhline(1.0, color="k", lw=0.8, ls="--", label="tolerance")
        ax.set_yscale("log")
        ax.set_ylim(floor / 2, max(max(vals + [1.0]) * 10, 10.0))      # room above the tolerance for the legend
        ax.set_xticks(list(xs), [r["family"] for r in rows])
        for x, r, v in zip(xs, rows, vals):
            ax.annotate(f"{r['passed']} ok, {r['failed']} failed, {r['not_realizable']} n/r", (x, v), ha="center",
                        va="bottom", fontsize=7)
        ax.set_ylabel("worst error / tolerance")
        ax.set_title(f"dragbench certify {self.engine} ({self.level}): {'passed' if self.passed else 'FAILED'}")
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        return fig


def _margin_interval(e: Entry) -> float | None:
    """The interval of an entry's margin: its value's half-width over the tolerance."""
    if e.interval is None or not e.check.tolerance:
        return None
    return float(e.interval / e.check.tolerance)


def _failure_text(e: Entry) -> str:
    """One line of a failed (or informative) row, with what it was checked against and its margin."""
    c = e.check
    if e.family == "contact-law" and c.quantity != "run" and c.passed is False:
        from .compare.contact_law import failure_line

        return f"{c.case} {c.quantity}: {failure_line(c)} against the closed form"
    if c.passed is None and c.quantity != "run":
        interval = f" ± {e.interval:.3g}" if e.interval is not None else ""
        return f"{c.case} {c.quantity} = {c.value:.4g}{interval}: {c.note}"
    basis = f" ({c.note.split(';')[0]})" if c.note else ""        # the closed form, data file or partner
    against = "" if c.quantity == "run" else f" vs {c.reference:.6g}{basis}"
    if c.quantity == "run" or (c.tolerance == 0.0 and c.reference == 1.0 and c.value in (0.0, 1.0)):
        return f"{c.case} {c.quantity}: {c.note}"
    return (f"{c.case} {c.quantity}{' [' + c.model + ']' if c.model else ''} = {c.value:.6g}{against}, "
            f"margin {margin(c):.3g}")


def _finite(x: float):
    return x if math.isfinite(x) else None


# ------------------------------------------------------------------------------------------------ running
def certify(name: str, level: str = "quick", out: str | Path = "certify", families=None, engine=None,
            reference=None, on_entry: Callable[[Entry], None] | None = None) -> Scorecard:
    """Every family (or ``families``) on engine ``name`` at ``level``; each Entry goes to ``on_entry`` as its
    family finishes.  ``engine``/``reference``: the Engine objects (default: from the factory)."""
    from adapters import get_engine
    from adapters.base import assumed_conventions

    if level not in LEVELS:
        raise ValueError(f"level = {level!r}: allowed: {', '.join(LEVELS)}")
    families = list(FAMILIES if families is None else families)
    for fam in families:
        if fam not in FAMILIES:
            raise ValueError(f"family = {fam!r}: allowed: {', '.join(FAMILIES)}")
    if name == "reference":
        families = [f for f in families if f != "drag-branches"]
    recording = _Recording(engine if engine is not None else get_engine(name))
    if name != "reference" and reference is None:
        reference = get_engine("reference")
    card = Scorecard(name, level, families=families, assumed=assumed_conventions(recording))
    sink = on_entry or (lambda e: None)
    out = Path(out)
    closest = _ClosestModelLog(name)
    logging.getLogger("adapters").addHandler(closest)
    try:
        for fam in families:
            started = time.perf_counter()
            entries = _RUNNERS[fam](name, recording, reference if name != "reference" else None,
                                    out / "runs" / fam, level == "quick")
            for e in entries:
                sink(e)
            card.entries += entries
            card.wall_time[fam] = time.perf_counter() - started
            log.info("certify %s %s: %d rows in %.1f s", name, fam, len(entries), card.wall_time[fam])
    finally:
        logging.getLogger("adapters").removeHandler(closest)
    card.models = realized_fields(recording.models)
    card.runs = sum(recording.models.values())
    card.deviations = list(dict.fromkeys(d for d, _ in (recording.deviations + closest.deviations).most_common()))
    return card


def write_scorecard(card: Scorecard, out: str | Path) -> list[Path]:
    """scorecard.md, .json, .xml and .png under ``out``, each written atomically."""
    from adapters.files import atomic_write_bytes, atomic_write_json, write_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f for f in SCORECARD_FILES]
    atomic_write_bytes(paths[0], card.markdown().encode())
    atomic_write_json(paths[1], card.to_json())
    atomic_write_bytes(paths[2], card.junit())
    import matplotlib.pyplot as plt

    fig = card.figure()
    write_figure(fig, paths[3], dpi=110)
    plt.close(fig)
    return paths


def load_scorecard(path: str | Path) -> dict:
    """A stored scorecard.json (a directory holding one, or the file); ValueError naming it when it is not one."""
    import json

    path = Path(path)
    if path.is_dir():
        path = path / "scorecard.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"against = {str(path)!r}: not a readable scorecard.json ({type(exc).__name__})") from None
    if not isinstance(data, dict) or not isinstance(data.get("checks"), list):
        raise ValueError(f"against = {str(path)!r}: not a scorecard (no 'checks' list)")
    return data


def changes(stored: dict, card: Scorecard) -> list[str]:
    """One line per check whose outcome differs from the stored scorecard's (appeared, gone, or changed)."""
    before = {c["key"]: c["outcome"] for c in stored["checks"]}
    now = {k: e.outcome for k, e in card.keyed().items()}
    lines = []
    for key in sorted(before.keys() | now.keys()):
        a, b = before.get(key, "absent"), now.get(key, "absent")
        if a != b:
            lines.append(f"{key}: {a} -> {b}")
    return lines
