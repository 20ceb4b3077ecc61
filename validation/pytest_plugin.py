"""The dragbench pytest plugin: an engine's own CI runs every dragbench check on it as pytest tests.

Registered as the ``pytest11`` entry point ``dragbench`` (or loaded with ``-p validation.pytest_plugin``), it
does nothing unless ``--dragbench-engine NAME`` is given.  Then it adds, per check family of
:mod:`validation.certify`, one collector ``dragbench.NAME.FAMILY`` (the JUnit class name) whose collection runs
that family (as ``dragbench certify`` does) and yields one test per check: a failed check fails its test with the
check's message, a combination the engine cannot realize is skipped with the engine's reason, informative rows are
not tests.  ``--junitxml`` then gives the CI system one test case per check.  Options:

- ``--dragbench-engine NAME``: a built-in engine or one registered through the ``dragbench.engines`` entry point;
- ``--dragbench-level quick|full`` (default quick);
- ``--dragbench-families a,b``: a subset of :data:`validation.certify.FAMILIES` (default all);
- ``--dragbench-out DIR``: where the engine runs and the scorecard go (default: pytest's temporary directory).

Load it by its entry-point name (``-p dragbench``) or by autoloading; ``-p validation.pytest_plugin`` only
where the entry point is not installed or autoloading is off (``PYTEST_DISABLE_PLUGIN_AUTOLOAD=1``): pytest
refuses the same module registered under two names.

The ``dragbench_engine`` fixture gives an engine's own tests the Engine object of ``--dragbench-engine``
(skipped without it).
"""
from __future__ import annotations

from pathlib import Path

import pytest

LEVELS = ("quick", "full")


def pytest_addoption(parser) -> None:
    group = parser.getgroup("dragbench", "dragbench engine checks")
    group.addoption("--dragbench-engine", default=None, metavar="NAME",
                    help="run dragbench's check families on engine NAME (one test per check)")
    group.addoption("--dragbench-level", default="quick", choices=LEVELS,
                    help="quick: the reduced case sets; full: every case (default: quick)")
    group.addoption("--dragbench-families", default=None, metavar="LIST",
                    help="comma-separated check families (default: all)")
    group.addoption("--dragbench-out", default=None, metavar="DIR",
                    help="engine runs and scorecard directory (default: a pytest temporary directory)")


def _families(config) -> list[str]:
    from .certify import FAMILIES

    text = config.getoption("dragbench_families")
    if not text:
        return list(FAMILIES)
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in FAMILIES]
    if bad:
        raise pytest.UsageError(f"--dragbench-families = {text!r}: {bad[0]!r} is not one of {', '.join(FAMILIES)}")
    return names


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "dragbench: a dragbench check run on --dragbench-engine")
    name = config.getoption("dragbench_engine", None)
    if name:
        from adapters.factory import registry

        engines = registry()
        if name not in engines:
            raise pytest.UsageError(f"--dragbench-engine = {name!r}: allowed: {', '.join(engines)}")
        _families(config)


@pytest.fixture(scope="session")
def dragbench_engine(request):
    """The Engine of ``--dragbench-engine`` (the test is skipped without the option)."""
    name = request.config.getoption("dragbench_engine")
    if not name:
        pytest.skip("no --dragbench-engine given")
    from adapters import get_engine

    return get_engine(name)


class CheckFailed(Exception):
    """A dragbench check that did not pass (its message is the check's one line)."""


class DragbenchCheck(pytest.Item):
    """One dragbench check: passes, fails with the check's message, or is skipped (not realizable)."""

    def __init__(self, *, entry, **kwargs):
        super().__init__(**kwargs)
        self.entry = entry
        self.add_marker("dragbench")

    def runtest(self) -> None:
        outcome = self.entry.outcome
        if outcome == "failed":
            raise CheckFailed(self.entry.check.message())
        if outcome == "not realizable":
            pytest.skip(self.entry.check.note)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, CheckFailed):
            return f"dragbench check failed: {excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, None, f"dragbench {self.entry.family}: {self.entry.key}"


def _test_name(entry) -> str:
    c = entry.check
    inner = c.quantity + (f"|{c.model}" if c.model else "")
    return f"{c.case}[{inner}]".replace(" ", "_")


class DragbenchFamily(pytest.Collector):
    """One check family on the engine: collecting it runs the family (validation.certify.certify)."""

    def __init__(self, *, engine: str, family: str, level: str, out: Path, **kwargs):
        super().__init__(**kwargs)
        self.engine, self.family, self.level, self.out = engine, family, level, out

    def collect(self):
        from .certify import certify, write_scorecard

        card = certify(self.engine, self.level, self.out, families=[self.family])
        write_scorecard(card, self.out / "scorecard")
        seen: dict[str, int] = {}
        for entry in card.entries:
            if entry.outcome == "informative":
                continue
            name = _test_name(entry)
            seen[name] = seen.get(name, 0) + 1
            if seen[name] > 1:
                name = f"{name}#{seen[name]}"
            yield DragbenchCheck.from_parent(self, name=name, entry=entry)


def pytest_collection_modifyitems(session, config, items) -> None:
    name = config.getoption("dragbench_engine")
    if not name:
        return                      # inert without --dragbench-engine
    level = config.getoption("dragbench_level")
    root = config.getoption("dragbench_out")
    if not root:
        import tempfile

        factory = getattr(config, "_tmp_path_factory", None)     # pytest's tmp_path plugin, when enabled
        root = factory.mktemp("dragbench") if factory is not None else tempfile.mkdtemp(prefix="dragbench-")
    root = Path(root)
    for family in _families(config):
        if name == "reference" and family == "drag-branches":
            continue                # the reference engine is the partner of every paired branch
        node = f"dragbench.{name}.{family}"          # the node id is the JUnit class name, no file path before it
        collector = DragbenchFamily.from_parent(session, name=node, nodeid=node, engine=name, family=family,
                                                level=level, out=root / family)
        items.extend(collector.collect())
