"""Start-up: a plain ``dragbench collide`` (and the reference engine's import path) must not import the heavy
libraries it does not use — pandas, matplotlib, tqdm, and scipy's solvers, statistics and k-d trees — since
their imports were most of its start-up time (benchmarks/README.md, "Start-up and memory").  scipy itself is not on the list:
Numba imports ``scipy.linalg`` to find BLAS.  Checked in a fresh interpreter, so nothing this test process
imported counts; timings live in benchmarks/startup.py, not here."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from validation import cli

ROOT = Path(__file__).resolve().parents[1]
#: packages a default collide must not import (reference_engine.damping imports the scipy solvers only to
#: solve for α; validation.drag.statistics brings scipy.stats; adapters.scene.near_pairs needs a k-d tree
#: only for large scenes)
HEAVY = ("pandas", "matplotlib", "tqdm", "scipy.integrate", "scipy.optimize", "scipy.stats", "scipy.spatial")


def loaded_heavy(code: str, tmp_path: Path) -> list[str]:
    """The HEAVY packages in sys.modules after running ``code`` in a fresh interpreter."""
    probe = code + ("\nimport json, sys\n"
                    f"print(json.dumps([h for h in {list(HEAVY)!r} if h in sys.modules]))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_the_collide_command_path_imports_no_heavy_library(tmp_path):
    code = ("import adapters, adapters.reference, reference_engine.damping, reference_engine.simulation, "
            "validation.collide_cli, validation.collisions, validation.theory\n"
            "from validation.cli import build_parser\nbuild_parser(['collide'])")
    assert loaded_heavy(code, tmp_path) == []


@pytest.mark.parametrize("extra", [[], ["--plane"], ["--plane", "--plane-material", "grain"]],
                         ids=["pair", "plane", "grain-plane"])
def test_a_default_collide_run_imports_no_heavy_library(tmp_path, extra):
    """The whole default ``dragbench collide`` on the reference engine: scene, run, Result, analysis."""
    code = ("import contextlib, io\nfrom validation.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main(['collide', '--engine', 'reference', *{extra!r}, '--out', {str(tmp_path / 'out')!r}]) == 0")
    assert loaded_heavy(code, tmp_path) == []


def test_a_reference_result_builds_its_dataframe_on_demand(tmp_path):
    """The Result's rows become the same DataFrame when it is read, after the run imported no pandas."""
    code = ("from validation.collisions import CollisionSpec, collision_scene\n"
            "from adapters import get_engine\n"
            f"res = get_engine('reference', progress=False).run(collision_scene(CollisionSpec()), {str(tmp_path)!r})\n"
            "import sys\nassert 'pandas' not in sys.modules\n"
            "ts = res.timeseries\nassert 'pandas' in sys.modules and type(ts).__name__ == 'DataFrame'\n"
            "import numpy as np\n"
            "assert list(ts.columns) == list(res.series) and len(ts) > 100\n"
            "assert all(np.array_equal(ts[c].to_numpy(), res.series[c]) for c in ts.columns)\n"
            "assert ts['contacts_0'].dtype == np.int64 and ts['fx_0'].dtype == np.float64")
    assert "pandas" in loaded_heavy(code, tmp_path)


def test_every_sub_command_is_mapped_to_the_module_that_registers_it():
    """validation.cli imports only the named command's module; a command missing from COMMANDS (or mapped to
    the wrong module) would vanish from its own run."""
    import argparse
    import importlib

    for module in dict.fromkeys(cli.COMMANDS.values()):
        parser = argparse.ArgumentParser()
        sub = parser.add_subparsers()
        importlib.import_module(module).register(sub)
        for name in sub.choices:
            assert cli.COMMANDS.get(name) == module, f"{name} (registered by {module})"
    names = [a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)][0].choices
    assert list(names) == list(cli.COMMANDS)


@pytest.mark.parametrize("command", [None, *cli.COMMANDS])
def test_every_help_works_in_a_fresh_process(command, tmp_path):
    argv = [command, "--help"] if command else ["--help"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-m", "validation.cli", *argv], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.startswith(f"usage: dragbench {command or ''}".rstrip())
    if command is None:
        assert all(name in res.stdout for name in cli.COMMANDS)


def test_the_command_is_the_first_argument_that_is_not_an_option():
    assert cli.command_modules(["-vv", "collide", "--speed", "1"]) == ["validation.collide_cli"]
    assert cli.command_modules(["engines"]) == ["validation.collide_cli"]
    assert cli.command_modules(["--help"]) == list(dict.fromkeys(cli.COMMANDS.values()))
    assert cli.command_modules(["frobnicate"]) == list(dict.fromkeys(cli.COMMANDS.values()))
