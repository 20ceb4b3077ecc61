"""dragbench certify (validation/certify.py, certify_cli.py) and the pytest plugin (validation/pytest_plugin.py)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from collections import Counter
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from validation import certify as lib
from validation import certify_cli
from validation.checks import Check
from validation.cli import main
from validation.studies.stability import StabilityResult

ROOT = Path(__file__).resolve().parents[2]
#: the Jenkins/Ant-style JUnit schema CI servers read (its provenance in the file)
JUNIT_XSD = Path(__file__).resolve().parent / "data" / "junit.xsd"


def junit_schema():
    import xmlschema

    return xmlschema.XMLSchema(str(JUNIT_XSD))

# the reference engine with Young's modulus × 1.1, registered as a third-party engine would be: an entry point
# of the dragbench.engines group in a dist-info on sys.path
PLANTED = '''
import dataclasses

from adapters.reference import ReferenceEngine


class StiffReference(ReferenceEngine):
    """The reference engine with a planted stiffness error: every material's E × 1.1."""
    name = "stiffref"

    def run(self, scene, workdir):
        mats = tuple(dataclasses.replace(m, young=1.1 * m.young) for m in scene.materials)
        return super().run(dataclasses.replace(scene, materials=mats), workdir)
'''


@pytest.fixture
def planted(tmp_path, monkeypatch) -> Path:
    site = tmp_path / "site"
    (site / "planted-0.1.dist-info").mkdir(parents=True)
    (site / "planted_stiff.py").write_text(PLANTED)
    (site / "planted-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: planted\nVersion: 0.1\n")
    (site / "planted-0.1.dist-info" / "entry_points.txt").write_text(
        "[dragbench.engines]\nstiffref = planted_stiff:StiffReference\n")
    monkeypatch.syspath_prepend(str(site))
    return site


def _card(entries, **kw) -> lib.Scorecard:
    fams = list(dict.fromkeys(e.family for e in entries))
    return lib.Scorecard("e", "quick", list(entries), families=fams, **kw)


PASS = lib.Entry("collisions", Check.of("e", "headon", "peak_force", 1.001, 1.0, 1e-2, note="Hertz closed form"))
FAIL = lib.Entry("collisions", Check.of("e", "headon", "contact_time", 1.05, 1.0, 1e-2, note="Hertz closed form"))
NOT_REAL = lib.Entry("hard-cases", Check.not_realizable("e", "low_restitution", "", "e = 0.05 refused"))
INFO = lib.Entry("drag-branches", Check("e", "ci-tiny", "drag ratio", 1.04, 1.0, 0.04, 0.02, None, "",
                                        "undecided"), 0.07)


def test_the_cli_spells_the_levels_and_families_of_the_library():
    assert certify_cli.LEVELS == lib.LEVELS and certify_cli.FAMILIES == lib.FAMILIES


def test_margin_is_error_over_tolerance_and_outcome_names_the_four_kinds():
    assert lib.margin(PASS.check) == pytest.approx(0.1)
    assert lib.margin(FAIL.check) == pytest.approx(5.0)
    assert lib.margin(Check.requirement("e", "c", "finite", True, "ok")) == 0.0
    assert lib.margin(Check.requirement("e", "c", "finite", False, "nan")) == float("inf")
    assert lib.margin(NOT_REAL.check) != lib.margin(NOT_REAL.check)          # NaN
    assert lib.margin(INFO.check) == pytest.approx(2.0)                      # an undecided ratio keeps its margin
    assert [e.outcome for e in (PASS, FAIL, NOT_REAL, INFO)] == ["passed", "failed", "not realizable", "informative"]


def _stability(critical, unstable=None, status_unknown=False):
    return StabilityResult("pair", "e", critical, unstable, 2e-4, 3e-5, 0.05, "run" if unstable else "", [],
                           unknown_dt=1e-3 if status_unknown else None)


def test_stability_needs_a_bracket_and_fails_below_the_reference_engines_critical_step():
    reference = _stability(4.0e-4, 4.2e-4)
    own = lib.stability_checks("reference", reference)
    assert [(c.quantity, c.passed) for c in own] == [("critical dt bracketed", True),
                                                      ("critical dt / Rayleigh dt", None)]
    assert own[1].value == pytest.approx(2.0)
    same = lib.stability_checks("e", _stability(3.9e-4, 4.1e-4), reference)[-1]       # brackets overlap
    assert same.quantity == "critical dt vs reference" and same.passed is True
    assert same.value == pytest.approx(0.975)
    low = lib.stability_checks("e", _stability(3.0e-4, 3.2e-4), reference)[-1]        # blew up where ref is stable
    assert low.passed is False and low.rel_error == pytest.approx(0.2)
    (none,) = lib.stability_checks("e", _stability(None, 1e-6), reference)
    assert none.quantity == "critical dt bracketed" and none.passed is False
    (unknown,) = lib.stability_checks("e", _stability(None, status_unknown=True), reference)
    assert unknown.passed is None and unknown.quantity == "run"


def test_paired_branches_pass_by_their_verdict_with_the_interval_and_the_cpu_ratio():
    def comparison(verdict, ratio):
        return {"engine": "e", "reference": "reference (reset)", "ratio": ratio, "ratio_ci": 0.01, "branches": 8,
                "verdict": verdict, "comparison": "same model, two codes"}

    study = {"preset": "ci-tiny", "cpu_time": {"e": 3.0, "reference": 2.0, "reference (reset)": 2.0},
             "comparisons": [comparison("equivalent within ±2 %", 1.001), comparison("different beyond 2 %", 1.05),
                             comparison("undecided", 1.02), {**comparison("undecided", 1.0), "engine": "other"}]}
    entries = lib.branch_checks("e", study)
    assert [e.check.passed for e in entries] == [True, False, None, None]
    assert entries[1].interval == 0.01 and entries[1].check.tolerance == 0.02
    assert entries[-1].check.quantity == "cpu time / reference cpu time" and entries[-1].check.value == 1.5


def test_the_junit_xml_has_one_testcase_per_check_failures_and_skips_and_no_informative_rows():
    card = _card([PASS, FAIL, NOT_REAL, INFO])
    root = ET.fromstring(card.junit())
    assert root.tag == "testsuites"
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == ("3", "1", "0")
    assert set(root.attrib) <= {"name", "time", "tests", "failures", "disabled", "errors"}     # junit-10.xsd
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert sum(int(s.get("skipped")) for s in suites.values()) == 1
    assert set(suites) == {"dragbench.collisions", "dragbench.hard-cases", "dragbench.drag-branches"}
    coll = suites["dragbench.collisions"]
    assert (coll.get("tests"), coll.get("failures")) == ("2", "1") and len(coll.findall("testcase")) == 2
    (failure,) = coll.iter("failure")
    assert "contact_time" in failure.get("message") and "margin 5" in failure.get("message")
    assert len(suites["dragbench.hard-cases"].find("testcase").findall("skipped")) == 1
    assert suites["dragbench.drag-branches"].findall("testcase") == []


def test_the_junit_xml_validates_against_the_junit_schema_ci_servers_read():
    schema = junit_schema()
    xml = _card([PASS, FAIL, NOT_REAL, INFO], wall_time={"collisions": 1.5}).junit()
    schema.validate(xml.decode())
    # the schema has teeth: a suite without its test count, or a count that is not a whole number, is refused
    root = ET.fromstring(xml)
    suite = root.find("testsuite")
    del suite.attrib["tests"]
    assert not schema.is_valid(ET.tostring(root, encoding="unicode"))
    suite.set("tests", "2")
    suite.set("failures", "one")
    assert not schema.is_valid(ET.tostring(root, encoding="unicode"))
    root.find("testsuite").set("failures", "1")
    root.set("skipped", "1")                      # testsuites takes no skipped count
    assert not schema.is_valid(ET.tostring(root, encoding="unicode"))


def test_the_markdown_starts_with_the_model_and_deviations_and_names_each_failure():
    card = _card([PASS, FAIL, NOT_REAL, INFO], models=["tangential_spring = total"], deviations=["damping ignored"])
    lines = card.markdown().splitlines()
    assert lines[2].startswith("- Realized contact model") and "total" in lines[2]
    assert lines[3] == "- Deviations from the requested scenes: damping ignored"
    text = card.markdown()
    assert "| collisions | 1 | 1 | 0 | 5 |" in text and "headon contact_time" in text and "Hertz closed form" in text
    assert "| drag-branches | 0 | 0 | 0 | 2 ± 3.5 |" in text and "undecided" in text
    assert "- hard-cases: low_restitution: not realizable: e = 0.05 refused" in text
    assert not card.passed and _card([PASS, INFO]).passed and not _card([INFO]).passed


def test_changes_lists_each_check_whose_outcome_differs_from_the_stored_card():
    stored = _card([PASS, FAIL, NOT_REAL]).to_json()
    now = _card([PASS, lib.Entry("collisions", Check.of("e", "headon", "contact_time", 1.0, 1.0, 1e-2)), INFO])
    assert lib.changes(stored, now) == [
        "collisions · headon · contact_time: failed -> passed",
        "drag-branches · ci-tiny · drag ratio: absent -> informative",
        "hard-cases · low_restitution · run: not realizable -> absent"]
    assert lib.changes(json.loads(json.dumps(stored)), _card([PASS, FAIL, NOT_REAL])) == []


def test_bad_input_is_one_line_before_anything_runs(tmp_path, capsys):
    assert main(["certify", "--engine", "nosuch", "--out", str(tmp_path / "o")]) == 2
    assert "engine = 'nosuch': allowed: reference" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("[1]")
    assert main(["certify", "--engine", "reference", "--against", str(tmp_path / "bad.json"),
                 "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o" / "runs").exists()
    with pytest.raises(SystemExit):
        main(["certify", "--engine", "reference", "--families", "collisions,nope"])


def test_certify_reference_quick_exits_0_with_the_scorecard_files_and_json_lines(tmp_path, capsys):
    out = tmp_path / "card"
    assert main(["certify", "--engine", "reference", "--out", str(out), "--json"]) == 0
    stdout = capsys.readouterr().out
    records = [json.loads(line) for line in stdout.splitlines()]
    for name in lib.SCORECARD_FILES:
        assert (out / name).stat().st_size > 0, name
    card = json.loads((out / "scorecard.json").read_text())
    assert card["passed"] and len(records) == len(card["checks"])
    fams = {r["family"]: r for r in card["families"]}
    assert set(fams) == {"collisions", "contact-law", "hard-cases", "stability"}     # the partner runs no branches
    assert all(r["passed"] > 0 and r["failed"] == 0 for r in fams.values())
    assert card["models"] and card["runs"] > 0
    junit_schema().validate(str(out / "scorecard.xml"))
    root = ET.parse(out / "scorecard.xml").getroot()
    assert int(root.get("tests")) == sum(r["passed"] + r["failed"] + r["not_realizable"] for r in fams.values())
    # against itself nothing changed; against a card with one outcome flipped, that check is listed
    assert main(["certify", "--engine", "reference", "--families", "stability", "--out", str(tmp_path / "again"),
                 "--against", str(out)]) == 0
    said = capsys.readouterr().out
    assert "check(s) changed outcome" in said and "stability · pair" not in said
    card["checks"] = [{**c, "outcome": "failed"} if c["key"] == "stability · pair · critical dt bracketed" else c
                      for c in card["checks"]]
    (tmp_path / "flipped.json").write_text(json.dumps(card))
    main(["certify", "--engine", "reference", "--families", "stability", "--out", str(tmp_path / "again"),
          "--against", str(tmp_path / "flipped.json")])
    assert "CHANGED stability · pair · critical dt bracketed: failed -> passed" in capsys.readouterr().out


def test_a_planted_stiffness_error_fails_certify_and_its_scorecard_names_the_checks(planted, tmp_path, capsys):
    out = tmp_path / "card"
    assert main(["certify", "--engine", "stiffref", "--families", "collisions,contact-law,hard-cases",
                 "--out", str(out)]) == 1
    card = json.loads((out / "scorecard.json").read_text())
    fams = {r["family"]: r for r in card["families"]}
    assert all(fams[f]["failed"] > 0 and fams[f]["worst_margin"] > 1 for f in fams), fams
    failed = {c["key"] for c in card["checks"] if c["outcome"] == "failed"}
    assert "collisions · headon-elastic · peak_force · clamped" in failed
    assert "contact-law · normal-elastic · normal_elastic · clamped" in failed
    md = (out / "scorecard.md").read_text()
    assert "Hertz closed form" in md and "(vs reference)" in md and "margin" in md
    assert "FAILED headon-elastic peak_force" in capsys.readouterr().out
    xml = ET.parse(out / "scorecard.xml").getroot()
    assert int(xml.get("failures")) == sum(r["failed"] for r in fams.values()) == len(list(xml.iter("failure")))


def _pytest(args, cwd: Path, extra_path: str = "") -> subprocess.CompletedProcess:
    # the plugin is loaded explicitly, autoloading off: the same whether or not the pytest11 entry point is installed
    env = {**os.environ, "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1",
           "PYTHONPATH": os.pathsep.join(p for p in (extra_path, str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "validation.pytest_plugin", "-p", "no:cacheprovider",
                           "-q", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def _junit_counts(path: Path) -> tuple[int, int, int, list]:
    root = ET.parse(path).getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    cases = suite.findall("testcase")
    failures = [c for c in cases if c.find("failure") is not None]
    skipped = [c for c in cases if c.find("skipped") is not None]
    assert int(suite.get("tests")) == len(cases)
    assert int(suite.get("failures")) == len(failures) and int(suite.get("skipped")) == len(skipped)
    assert int(suite.get("errors")) == 0
    return len(cases), len(failures), len(skipped), cases


def test_the_pytest_plugin_runs_one_test_per_check_on_the_reference_engine(tmp_path):
    proc = _pytest(["--dragbench-engine", "reference", "--dragbench-out", str(tmp_path / "runs"),
                    f"--junitxml={tmp_path / 'junit.xml'}"], tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    junit_schema().validate(str(tmp_path / "junit.xml"))          # pytest's own --junitxml, the plugin's ids
    tests, failures, skipped, cases = _junit_counts(tmp_path / "junit.xml")
    assert failures == 0
    classes = Counter(c.get("classname") for c in cases)
    assert set(classes) == {f"dragbench.reference.{f}" for f in ("collisions", "contact-law", "hard-cases",
                                                                  "stability")}
    assert len({(c.get("classname"), c.get("name")) for c in cases}) == tests        # one id per check
    stored = json.loads((tmp_path / "runs" / "collisions" / "scorecard" / "scorecard.json").read_text())
    assert classes["dragbench.reference.collisions"] == sum(c["outcome"] != "informative" for c in stored["checks"])


def test_the_pytest_plugin_fails_the_planted_engine_and_is_inert_without_the_option(planted, tmp_path):
    proc = _pytest(["--dragbench-engine", "stiffref", "--dragbench-families", "hard-cases",
                    f"--junitxml={tmp_path / 'junit.xml'}"], tmp_path, str(planted))
    assert proc.returncode == 1, proc.stdout[-2000:] + proc.stderr[-2000:]
    tests, failures, _, cases = _junit_counts(tmp_path / "junit.xml")
    assert failures > 0 and "dragbench check failed: stiffref stiff peak_force" in proc.stdout
    assert all(c.get("classname") == "dragbench.stiffref.hard-cases" for c in cases)
    (tmp_path / "own").mkdir()
    (tmp_path / "own" / "test_own.py").write_text(textwrap.dedent("""
        def test_mine(dragbench_engine):
            assert dragbench_engine is not None

        def test_other():
            pass
    """))
    inert = _pytest(["-rs", "test_own.py"], tmp_path / "own")
    assert inert.returncode == 0 and "1 passed, 1 skipped" in inert.stdout, inert.stdout
    assert "no --dragbench-engine given" in inert.stdout


def test_the_closest_model_warning_of_runs_certify_does_not_make_reaches_the_deviations():
    import logging

    handler = lib._ClosestModelLog("liggghts")
    logger = logging.getLogger("adapters.liggghts")
    logger.addHandler(handler)
    try:
        logger.warning("%s ran the closest contact model: %s", "liggghts", "a: requested 1; b: requested 2")
        logger.warning("%s ran the closest contact model: %s", "lammps", "c: requested 3")
    finally:
        logger.removeHandler(handler)
    assert dict(handler.deviations) == {"a: requested 1": 1, "b: requested 2": 1}
