"""The collision suite and the contact-law checks read each engine's stated conventions
(adapters.base.EngineConventions), never its name: a plug-in stating the total family is checked in that
family, one stating a cap, a twist or an arm gets those, one stating no tangential spring has every
frictional check not realizable without a run, and one stating nothing gets the defaults with a notice and a
scorecard line saying so.  The engines here record the scenes they are given and refuse them, so the tests
see what each check asked of them without running a simulation."""
from __future__ import annotations

import logging

from adapters.base import EngineConventions
from adapters.errors import UnrealizableOption
from validation.compare.contact_law import LAW_CASES, run_contact_law
from validation.compare.suite import iter_suite, suite_cases


class Recorder:
    """A plug-in engine that states ``conventions`` and refuses every scene it is given, keeping it."""

    def __init__(self, name: str, conventions: EngineConventions | None = None):
        self.name, self.conventions, self.scenes = name, conventions, []

    def run(self, scene, workdir):
        self.scenes.append(scene)
        raise UnrealizableOption(self.name, "contact_model.damping_end", scene.contact_model.damping_end,
                                 "recorded only")


def _law(engine, tmp_path):
    out = run_contact_law({engine.name: engine}, workdir=tmp_path, cases=LAW_CASES)
    rows = out.table[out.table.engine == engine.name]
    ran = set(rows[rows.note.str.contains("recorded only")].case)
    declared = rows[rows.note.str.contains("states")]
    return ran, declared


def test_a_plugin_stating_the_total_family_is_checked_in_that_family_only(tmp_path):
    engine = Recorder("total-plugin", EngineConventions(tangential_springs=("total",)))
    ran, declared = _law(engine, tmp_path)
    frictional = {c.name for c in LAW_CASES if c.frictional and c.tangential_spring == "total" and not c.twist}
    assert frictional <= ran and not {c for c in ran if "/incremental" in c}
    assert declared.empty
    springs = {s.contact_model.tangential_spring for s in engine.scenes if s.materials[0].friction_angle > 0}
    assert springs == {"total"}


def test_a_stated_cap_twist_and_arm_choose_the_cases_and_their_options(tmp_path):
    engine = Recorder("lammps-like-plugin", EngineConventions(tangential_springs=("incremental",),
                                                              coulomb_caps=("elastic",), twist=(True,),
                                                              velocity_arm="radius"))
    ran, declared = _law(engine, tmp_path)
    # the damped cycles with the total cap: not realizable by declaration, never run
    total_cap = {c.name for c in LAW_CASES if c.damped_tangential and c.coulomb_cap == "total"
                 and c.tangential_spring == "incremental"}
    assert set(declared.case) == total_cap and not total_cap & ran
    assert declared.note.str.contains("states coulomb_caps = elastic: the total cap is not among them").all()
    # the spinning cycle only with the twist it states, with its arm in the case name and the scene
    assert "tangential-cycle-spinning/incremental/twist/radius-arm" in ran
    assert not {c for c in ran if "no-twist" in c}
    frictional = [s for s in engine.scenes if s.materials[0].friction_angle > 0]
    assert frictional and all(s.contact_model.velocity_arm == "radius" for s in frictional)


def test_a_plugin_stating_no_tangential_spring_has_its_frictional_checks_not_realizable_unrun(tmp_path):
    engine = Recorder("frictionless-plugin", EngineConventions(tangential_springs=(), coulomb_caps=()))
    ran, declared = _law(engine, tmp_path)
    assert ran == {"normal-elastic", "normal-damped/clamped", "normal-damped/free"}
    assert {c.name for c in LAW_CASES if c.frictional and not c.twist} == set(declared.case)
    assert declared.note.str.contains(r"states no tangential spring \(conventions.tangential_springs = \(\)\)").all()
    # the collision suite: every family of each frictional case listed, none run
    cases = suite_cases(quick=True)
    before = len(engine.scenes)
    runs = [run for run, _ in iter_suite({engine.name: engine}, tmp_path / "suite", cases)]
    frictional = [r for r in runs if r.case.frictional]
    assert frictional and all(r.values is None and "states no tangential spring" in r.reason for r in frictional)
    assert {r.family for r in frictional} == {"incremental", "total"}
    assert len(engine.scenes) - before == sum(not r.case.frictional for r in runs)


def test_the_suite_runs_frictional_cases_in_the_stated_family_with_the_stated_arm(tmp_path):
    engine = Recorder("total-radius-plugin", EngineConventions(tangential_springs=("total",), velocity_arm="radius"))
    runs = [run for run, _ in iter_suite({engine.name: engine}, tmp_path, suite_cases(quick=True))]
    frictional = [r for r in runs if r.case.frictional]
    assert frictional and {r.family for r in frictional} == {"total"}
    assert all(r.spec.velocity_arm == "radius" for r in frictional)
    assert all(r.spec.velocity_arm == "deformed" for r in runs if not r.case.frictional)


def test_an_engine_stating_nothing_is_checked_with_the_defaults_notices_them_and_its_scorecard_lists_them(
        tmp_path, caplog):
    from validation.certify import certify

    engine = Recorder("silent-plugin-checks-test")
    with caplog.at_level(logging.WARNING, logger="adapters.base"):
        card = certify(engine.name, families=["contact-law"], out=tmp_path, engine=engine, reference=object())
    notices = [r.getMessage() for r in caplog.records if r.getMessage().startswith(engine.name + " states no")]
    assert len(notices) == 5                   # one per field, however many checks read them
    ran = {e.check.case for e in card.entries if "recorded only" in e.check.note}
    assert {"tangential-cycle/incremental", "tangential-cycle/total"} <= ran            # both families
    assert card.assumed == ["tangential_springs = incremental | total", "coulomb_caps = elastic | total",
                            "twist = False", "velocity_arm = deformed", "precisions = double"]
    lines = card.markdown().splitlines()
    assert lines[2].startswith("- Conventions assumed (the engine states none") and "twist = False" in lines[2]
    assert lines[3].startswith("- Realized contact model")
    assert card.to_json()["assumed_conventions"] == card.assumed
