"""The one engine factory and engine identities: options checked per engine, identities that change with
the code, the options and the binary, and the one cache-key rule."""
from __future__ import annotations

import json
import shutil

import pytest

import adapters
from adapters import ENGINE_NAMES, EngineIdentity, cache_key, get_engine
from adapters import factory, identity
from adapters.liggghts import LiggghtsEngine
from adapters.reference import ReferenceEngine
from adapters.yade import YadeEngine


def test_registry_names_every_engine_once():
    assert ENGINE_NAMES == tuple(factory.REGISTRY)
    assert {"reference", "yade", "liggghts"} <= set(ENGINE_NAMES)
    assert isinstance(get_engine("reference"), ReferenceEngine)
    assert isinstance(get_engine("yade"), YadeEngine)
    assert isinstance(get_engine("liggghts"), LiggghtsEngine)


def test_unknown_engine_names_the_allowed_ones():
    with pytest.raises(ValueError, match=r"^engine = 'lamps': allowed: reference, yade, liggghts"):
        get_engine("lamps")


@pytest.mark.parametrize("name,option,value", [("reference", "mpi_ranks", 2), ("reference", "binary", "x"),
                                               ("yade", "mpi_ranks", 4), ("yade", "skin", 0.1),
                                               ("liggghts", "threads", 2), ("liggghts", "stop_if", print)])
def test_an_option_the_engine_does_not_take_is_one_line_naming_it(name, option, value):
    with pytest.raises(ValueError) as err:
        get_engine(name, **{option: value})
    msg = str(err.value)
    assert msg.startswith(f"{option} = {value!r}: the {name} engine does not take it (takes: ")
    assert "\n" not in msg


def test_the_old_option_name_says_what_it_is_called_now():
    with pytest.raises(ValueError, match="allow_closest = True: .* it is now called closest"):
        get_engine("yade", allow_closest=True)


@pytest.mark.parametrize("name", ["reference", "yade", "liggghts"])
def test_closest_is_accepted_by_every_engine(name):
    assert get_engine(name, closest=True).closest is True


def test_batch_options_per_engine():
    """A batch run: the closest model, no bar; ranks, checkpoints and the stop condition only where taken."""
    from adapters.factory import batch_options

    assert batch_options("reference") == {"closest": True, "progress": False}
    assert batch_options("reference", mpi_ranks=4) == {"closest": True, "progress": False}    # takes no mpi_ranks
    assert batch_options("yade") == {"closest": True, "progress": False}      # a log line every 30 s, no bar
    assert batch_options("liggghts", mpi_ranks=4) == {"closest": True, "progress": False, "mpi_ranks": 4}
    assert "mpi_ranks" not in batch_options("liggghts", mpi_ranks=1)
    assert batch_options("yade", timeout=5.0, checkpoint_every=60, stop_if=print) == {
        "closest": True, "progress": False, "timeout": 5.0}
    assert batch_options("reference", checkpoint_every=60, stop_if=print, precision="float32") == {
        "closest": True, "progress": False, "checkpoint_every": 60.0, "stop_if": print, "precision": "float32"}
    with pytest.raises(ValueError, match="engine = 'nonesuch'"):
        batch_options("nonesuch")


def test_batch_engine_is_get_engine_with_the_batch_options_and_they_are_a_fixed_point():
    from adapters.factory import batch_engine, batch_options

    for name, given in [("reference", {"timeout": 5.0, "checkpoint_every": 0}), ("liggghts", {"mpi_ranks": 2})]:
        opts = batch_options(name, **given)
        assert batch_options(name, **opts) == opts              # a sweep's job file rebuilds the same engine
        assert batch_engine(name, **given).identity() == get_engine(name, **opts).identity()
    ref = batch_engine("reference", timeout=5.0, stop_if=print, progress=True)
    assert (ref.closest, ref.timeout, ref.stop_if, ref.progress) == (True, 5.0, print, True)
    with pytest.raises(ValueError, match="^skin = 0.1: the yade engine does not take it"):
        batch_engine("yade", skin=0.1)              # other options pass through to the factory's check


def test_none_means_the_engine_default_and_values_reach_the_engine():
    ref = get_engine("reference", precision=None, threads=None, timeout=None)
    assert (ref.precision, ref.threads, ref.timeout) == ("float64", 1, None)
    ref = get_engine("reference", precision="float32", threads=2, timeout=5.0, skin=1e-4, progress=False)
    assert (ref.precision, ref.threads, ref.timeout, ref.skin) == ("float32", 2, 5.0, 1e-4)
    lig = get_engine("liggghts", mpi_ranks=2, processors=(2, 1, 1), binary="my-liggghts")
    assert (lig.mpi_ranks, lig.processors, lig.profile.binary) == (2, (2, 1, 1), "my-liggghts")
    yade = get_engine("yade", precision="longdouble", threads=3)
    assert (yade.precision, yade.threads, yade.profile.binary) == ("longdouble", 3, "yade-longdouble")


@pytest.mark.parametrize("name,kwargs,word", [("reference", dict(timeout=0), "timeout"),
                                              ("yade", dict(timeout=float("nan")), "timeout"),
                                              ("liggghts", dict(timeout=-1), "timeout"),
                                              ("liggghts", dict(precision="float128"), "precision"),
                                              ("yade", dict(precision="quad"), "precision"),
                                              ("liggghts", dict(mpi_ranks=0), "mpi_ranks")])
def test_bad_values_are_refused_naming_the_option(name, kwargs, word):
    with pytest.raises(ValueError, match=f"^{word} = "):
        get_engine(name, **kwargs)


def test_binaries_come_from_the_environment(monkeypatch):
    monkeypatch.setenv("DRAGBENCH_YADE", "/opt/yade-src/bin/yade")
    monkeypatch.setenv("DRAGBENCH_YADE_LONGDOUBLE", "/opt/yade-src/bin/yade-ld")
    monkeypatch.setenv("DRAGBENCH_LIGGGHTS", "/opt/liggghts-src/lmp_auto")
    assert get_engine("yade").profile.binary == "/opt/yade-src/bin/yade"
    assert get_engine("yade", precision="longdouble").profile.binary == "/opt/yade-src/bin/yade-ld"
    assert get_engine("liggghts").profile.binary == "/opt/liggghts-src/lmp_auto"
    # an explicit binary wins over the environment
    assert get_engine("liggghts", binary="liggghts").profile.binary == "liggghts"


def test_binary_version_is_read_from_the_configured_binary(tmp_path, monkeypatch):
    fake = tmp_path / "yade-fake"
    fake.write_text("#!/bin/sh\necho 'Yade version: 2099.01a'\n")
    fake.chmod(0o755)
    info = get_engine("yade", binary=str(fake)).info()
    assert info.available and info.version == "2099.01a"
    assert get_engine("yade", binary=str(fake)).identity().options["binary"] == str(fake)


# ------------------------------------------------------------------------------------------ identity
def test_identity_is_frozen_and_json_able():
    ident = get_engine("reference").identity()
    assert isinstance(ident, EngineIdentity) and ident.name == "reference" and ident.version
    assert len(ident.source_fingerprint) == 16
    with pytest.raises(Exception):
        ident.name = "x"
    assert EngineIdentity.from_dict(json.loads(json.dumps(ident.to_dict()))) == ident


def test_identity_options_hold_result_relevant_options_not_timeouts():
    a = get_engine("liggghts", closest=True, mpi_ranks=2).identity()
    b = get_engine("liggghts", closest=True, mpi_ranks=2, timeout=30.0).identity()
    assert a == b
    assert a.options["closest"] is True and a.options["mpi_ranks"] == 2 and "timeout" not in a.options
    assert get_engine("liggghts", mpi_ranks=1).identity() != a
    assert get_engine("reference", precision="float32").identity() != get_engine("reference").identity()
    assert get_engine("yade", threads=2).identity().options["threads"] == 2


def test_every_engine_fingerprints_its_own_sources_and_the_shared_ones():
    ref = get_engine("reference").source_paths()
    assert any(p.name == "reference_engine" for p in ref) and any(p.name == "reference.py" for p in ref)
    assert [p.name for p in get_engine("yade").source_paths()] == ["yade"]
    assert [p.name for p in get_engine("liggghts").source_paths()] == ["liggghts", "lammps_family"]
    assert [p.name for p in get_engine("lammps").source_paths()] == ["lammps", "lammps_family"]
    assert {p.name for p in identity.COMMON_SOURCES} >= {"base.py", "scene.py", "result.py"}


def test_fingerprint_changes_when_a_source_changes(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    first = identity.source_fingerprint([pkg])
    assert identity.source_fingerprint([pkg]) == first
    (pkg / "a.py").write_text("x = 2\n")
    assert identity.source_fingerprint([pkg]) != first
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "b.py").write_text("")
    assert identity.source_fingerprint([pkg]) != first


def test_editing_an_adapter_changes_its_identity_and_only_its_own(tmp_path, monkeypatch):
    """A temp copy of the YADE adapter, edited: YADE's identity changes, LIGGGHTS' does not."""
    copy = tmp_path / "yade"
    shutil.copytree(get_engine("yade").source_paths()[0], copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(YadeEngine, "source_paths", lambda self: (copy,))
    before_yade, before_lig = get_engine("yade").identity(), get_engine("liggghts").identity()
    with open(copy / "mapping.py", "a") as fh:
        fh.write("\n# an edit\n")
    assert get_engine("yade").identity().source_fingerprint != before_yade.source_fingerprint
    assert get_engine("liggghts").identity() == before_lig


# ------------------------------------------------------------------------------------------ cache_key
def test_cache_key_depends_on_kind_identity_and_every_part():
    ident = EngineIdentity("e", "1", {"closest": True}, "abc")
    k = cache_key("job", ident, scene="s", n=1)
    assert k == cache_key("job", EngineIdentity("e", "1", {"closest": True}, "abc"), n=1, scene="s")
    assert len(k) == 24
    assert k != cache_key("bed", ident, scene="s", n=1)
    assert k != cache_key("job", None, scene="s", n=1)
    assert k != cache_key("job", EngineIdentity("e", "2", {"closest": True}, "abc"), scene="s", n=1)
    assert k != cache_key("job", EngineIdentity("e", "1", {"closest": False}, "abc"), scene="s", n=1)
    assert k != cache_key("job", EngineIdentity("e", "1", {"closest": True}, "abd"), scene="s", n=1)
    assert k != cache_key("job", ident, scene="s", n=2)


def test_cache_key_refuses_a_missing_kind_or_a_foreign_identity():
    with pytest.raises(ValueError, match="^kind = ''"):
        cache_key("", None)
    with pytest.raises(TypeError, match="identity = "):
        cache_key("job", {"name": "e"})


def test_package_reexports():
    assert adapters.get_engine is factory.get_engine and adapters.cache_key is identity.cache_key
    assert not hasattr(adapters.base.Engine, "available")


# ------------------------------------------------------------------------------------------ test hook
def _root_conftest():
    """tests/conftest.py as a module (``import conftest`` may name another directory's conftest)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("dragbench_tests_conftest", Path(__file__).parents[1] / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_conftest_hook_skips_with_the_engines_own_reason(monkeypatch, tmp_path):
    conftest = _root_conftest()
    monkeypatch.setenv("DRAGBENCH_LIGGGHTS", str(tmp_path / "no-liggghts-here"))
    try:
        reason = conftest.engine_unavailable("liggghts")
        assert reason.startswith("liggghts: ") and "apt-get install -y liggghts" in reason
        assert conftest.engine_unavailable("nonesuch").startswith("the nonesuch engine is not registered")
    finally:
        conftest.engine_unavailable.cache_clear()


def test_conftest_hook_lets_an_adapter_import_error_fail(monkeypatch):
    conftest = _root_conftest()
    monkeypatch.setitem(factory.REGISTRY, "broken", "adapters.no_such_adapter_module:Engine")
    monkeypatch.setattr(factory, "ENGINE_NAMES", tuple(factory.REGISTRY))
    monkeypatch.setattr(adapters, "ENGINE_NAMES", tuple(factory.REGISTRY))
    try:
        with pytest.raises(ImportError):
            conftest.engine_unavailable("broken")
    finally:
        conftest.engine_unavailable.cache_clear()
