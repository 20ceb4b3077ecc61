"""The runnable examples run, and every public name the README's Python API section uses is documented."""
import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.liggghts
def test_two_engines_example_runs_and_compares(tmp_path):
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "two_engines.py"), str(tmp_path)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [line.split() for line in proc.stdout.splitlines()[1:]]
    assert {(w[1], w[3]) for w in lines} >= {("liggghts", "kinetic_energy"), ("liggghts", "fz_0")}
    ke = next(w for w in lines if w[3] == "kinetic_energy")
    assert float(ke[6]) < 0.05 and float(ke[7]) > 0.99    # relative RMS difference, trace correlation
    for engine in ("reference", "liggghts"):
        assert (tmp_path / engine / "result" / "metadata.json").exists()
        assert (tmp_path / engine / "particles" / f"{engine}.pvd").exists()
        assert (tmp_path / engine / "particles" / f"{engine}.dump").exists()


def readme_api_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_python_api_block_runs_on_the_reference_engine(tmp_path, monkeypatch):
    code = readme_api_block()
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "readme"}
    exec(compile(code.replace('("reference", "liggghts")', '("reference",)'), "README.md", "exec"), namespace)
    ts = namespace["results"]["reference"].timeseries
    # the example must make contacts, or its comparison is of zero forces (NaN ratios, infinite intervals)
    assert ts["contacts_0"].max() >= 1 and (ts["fz_0"].abs() > 0).sum() >= 5
    assert namespace["scene"].duration >= 1.5 * 0.033    # the grains land after ~0.033 s


def test_every_public_name_the_readme_uses_has_a_docstring():
    import importlib

    tree = ast.parse(readme_api_block())
    names = [(node.module, alias.name) for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
             for alias in node.names]
    assert len(names) >= 6
    for module, name in names:
        obj = getattr(importlib.import_module(module), name)
        assert (obj.__doc__ or "").strip(), f"{module}.{name} has no docstring"
    from adapters.base import Engine
    from adapters.result import Result
    for method in (Engine.run, Result.save, Result.load, Result.body_force):
        assert (method.__doc__ or "").strip(), f"{method.__qualname__} has no docstring"
