"""Engines as plug-ins: a package on sys.path that declares a ``dragbench.engines`` entry point is an engine."""
import sys
import textwrap

import pytest

from adapters import factory, get_engine


@pytest.fixture
def plugin_on_path(tmp_path, monkeypatch):
    """An installed distribution (a .dist-info with entry_points.txt, as pip writes it) whose engine is the
    reference engine under another name with a float32 default."""
    (tmp_path / "dragbench_plugin_demo.py").write_text(textwrap.dedent('''
        from adapters.reference import ReferenceEngine

        class SinglePrecisionEngine(ReferenceEngine):
            """The reference kernels in float32, registered by a third-party package."""
            name = "single"

            def __init__(self, precision="float32", threads=1, closest=False, timeout=None):
                super().__init__(precision=precision, threads=threads, closest=closest, timeout=timeout)
        '''))
    info = tmp_path / "dragbench_plugin_demo-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dragbench-plugin-demo\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[dragbench.engines]\nsingle = dragbench_plugin_demo:SinglePrecisionEngine\n"
                                           "yade = dragbench_plugin_demo:SinglePrecisionEngine\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    sys.modules.pop("dragbench_plugin_demo", None)


def test_a_plugin_entry_point_adds_an_engine_and_cannot_take_a_builtin_name(plugin_on_path, caplog):
    with caplog.at_level("WARNING"):
        names = factory.registry()
    assert list(names)[:4] == ["reference", "yade", "liggghts", "lammps"] and "single" in names
    assert names["yade"] == "adapters.yade:YadeEngine" and "entry point yade" in caplog.text
    engine = get_engine("single", threads=1)
    assert type(engine).__name__ == "SinglePrecisionEngine" and engine.identity().options["precision"] == "float32"
    assert engine.info().available
    with pytest.raises(ValueError, match=r"^engine = 'double': allowed: reference, yade, liggghts, lammps, single"):
        get_engine("double")


def test_without_package_metadata_the_builtins_come_from_the_registry(monkeypatch):
    monkeypatch.setattr(factory, "_entry_points", lambda: {})
    assert factory.registry() == factory.REGISTRY
    assert type(get_engine("reference")).__name__ == "ReferenceEngine"


def test_the_builtins_are_declared_as_entry_points_in_pyproject():
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"]
    assert project["entry-points"]["dragbench.engines"] == factory.REGISTRY
