"""Engines state their conventions (adapters.base.EngineConventions): the built-ins' declarations hold what
the checks used to look up by engine name, bad declarations are refused in one line, and an engine that
states nothing gets the defaults with one notice per default, once per engine per process."""
from __future__ import annotations

import logging

import pytest

from adapters.base import Engine, EngineConventions, assumed_conventions, engine_conventions
from adapters.factory import engine_class


def test_the_built_ins_state_the_families_caps_twist_arm_and_precisions_the_checks_compare():
    stated = {n: engine_conventions(engine_class(n)) for n in ("reference", "yade", "liggghts", "lammps")}
    assert {n: c.tangential_springs for n, c in stated.items()} == {
        "reference": ("incremental", "total"), "yade": ("incremental",), "liggghts": ("total",),
        "lammps": ("incremental", "total")}
    assert {n: c.coulomb_caps for n, c in stated.items()} == {
        "reference": ("elastic", "total"), "yade": ("elastic",), "liggghts": ("elastic",), "lammps": ("total",)}
    assert {n: c.twist for n, c in stated.items()} == {
        "reference": (False, True), "yade": (True,), "liggghts": (False,), "lammps": (False,)}
    assert {n: c.velocity_arm for n, c in stated.items()} == {
        "reference": "deformed", "yade": "deformed", "liggghts": "deformed", "lammps": "radius"}
    assert stated["reference"].precisions == ("float64", "float32")
    assert stated["yade"].precisions == ("double", "longdouble", "float128", "mpfr150")
    assert stated["liggghts"].precisions == stated["lammps"].precisions == ("double",)
    # every built-in states every field: nothing assumed
    assert all(not engine_class(n).conventions.unstated() for n in stated)


def test_the_family_adapters_take_their_conventions_from_their_capabilities_tables():
    from adapters.lammps import mapping

    conv = EngineConventions.from_capabilities(mapping.CAPABILITIES)
    assert conv.tangential_springs == mapping.CAPABILITIES["tangential_spring"].realizable
    assert conv.velocity_arm == "radius" and conv.precisions is None          # not in the table: unstated
    assert EngineConventions.from_capabilities(mapping.CAPABILITIES, velocity_arm="deformed").velocity_arm == "deformed"


@pytest.mark.parametrize("field, value, message", [
    ("tangential_springs", ("spring",), r"^conventions\.tangential_springs = \('spring',\): allowed: a tuple of "
                                        r"distinct values from incremental, total \(or empty\)$"),
    ("tangential_springs", "total", r"^conventions\.tangential_springs = 'total': allowed"),
    ("coulomb_caps", ("total", "total"), r"^conventions\.coulomb_caps = \('total', 'total'\): allowed"),
    ("twist", (), r"^conventions\.twist = \(\): allowed: a tuple of distinct values from False, True$"),
    ("twist", (1,), r"^conventions\.twist = \(1,\): allowed"),
    ("velocity_arm", "contact", r"^conventions\.velocity_arm = 'contact': allowed: deformed, radius$"),
    ("precisions", (), r"^conventions\.precisions = \(\): allowed: a non-empty tuple of distinct precision names$"),
])
def test_a_bad_declaration_is_one_line_naming_the_field_the_value_and_what_is_allowed(field, value, message):
    with pytest.raises(ValueError, match=message):
        EngineConventions(**{field: value})


def test_a_declaration_that_is_not_an_engine_conventions_is_refused():
    class Odd:
        name = "odd"
        conventions = {"tangential_springs": ("total",)}

    with pytest.raises(TypeError, match=r"^odd\.conventions = \{.*must be an adapters\.base\.EngineConventions"):
        engine_conventions(Odd)


def test_an_engine_that_states_nothing_gets_the_defaults_with_one_notice_each_once(caplog):
    class Silent(Engine):          # a plug-in that predates conventions
        name = "silent-plugin-conventions-test"

    class Partial(Engine):
        name = "partial-plugin-conventions-test"
        conventions = EngineConventions(tangential_springs=("total",), precisions=("float64",))

    with caplog.at_level(logging.WARNING, logger="adapters.base"):
        first = engine_conventions(Silent)
        engine_conventions(Silent)                  # once per engine per process
        partial = engine_conventions(Partial)
    notices = [r.getMessage() for r in caplog.records]
    assert first == EngineConventions(**EngineConventions.DEFAULTS)
    assert notices[:5] == [
        "silent-plugin-conventions-test states no conventions.tangential_springs: assuming ('incremental', 'total') "
        "(adapters.base.EngineConventions)",
        "silent-plugin-conventions-test states no conventions.coulomb_caps: assuming ('elastic', 'total') "
        "(adapters.base.EngineConventions)",
        "silent-plugin-conventions-test states no conventions.twist: assuming (False,) "
        "(adapters.base.EngineConventions)",
        "silent-plugin-conventions-test states no conventions.velocity_arm: assuming 'deformed' "
        "(adapters.base.EngineConventions)",
        "silent-plugin-conventions-test states no conventions.precisions: assuming ('double',) "
        "(adapters.base.EngineConventions)"]
    assert [n.split(":")[0] for n in notices[5:]] == [
        "partial-plugin-conventions-test states no conventions.coulomb_caps",
        "partial-plugin-conventions-test states no conventions.twist",
        "partial-plugin-conventions-test states no conventions.velocity_arm"]
    assert partial.tangential_springs == ("total",) and partial.precisions == ("float64",)
    assert assumed_conventions(Partial) == ["coulomb_caps = elastic | total", "twist = False",
                                            "velocity_arm = deformed"]
    assert assumed_conventions(engine_class("yade")) == []


def test_the_example_plugin_states_every_convention_and_no_tangential_spring(monkeypatch):
    import sys
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "examples" / "plugin_engine"))
    try:
        from numpy_hertz_engine import NumpyHertzEngine

        assert assumed_conventions(NumpyHertzEngine) == []
        conv = engine_conventions(NumpyHertzEngine)
        assert conv.tangential_springs == () and conv.coulomb_caps == () and conv.precisions == ("float64",)
    finally:
        for module in [m for m in sys.modules if m.split(".")[0] == "numpy_hertz_engine"]:
            del sys.modules[module]


def test_the_cost_studys_precision_knob_reads_the_stated_precisions(monkeypatch, tmp_path, caplog):
    from adapters import factory
    from validation.studies import cost

    assert cost.precisions_of("yade") == ("double", "longdouble", "float128", "mpfr150")
    assert cost.precisions_of("reference") == ("float64", "float32")

    class Plug(Engine):
        name = "plug-precisions-test"
        conventions = EngineConventions(precisions=("single", "double"))

    real = factory.engine_class
    monkeypatch.setattr(factory, "engine_class", lambda n: Plug if n == Plug.name else real(n))
    assert cost.precisions_of(Plug.name) == ("single", "double")
    with caplog.at_level(logging.INFO, logger="validation.studies.cost"):
        assert cost.study_precision(["lammps"], None, tmp_path, tmp_path, True) == []     # one build: skipped
    assert "precision: lammps has one precision build (double); skipped" in caplog.text
