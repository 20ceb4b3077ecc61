"""The wheel: built by the declared backend with the newest and the oldest allowed setuptools, it holds the
packages, their data files, the py.typed markers, the licence and the entry points."""
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("reference_engine", "adapters", "validation")
#: the oldest setuptools on PyPI that the build requirement admits (77.0.0 was never published there)
OLDEST_SETUPTOOLS = "77.0.1"


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_build_requirement_is_the_first_setuptools_that_reads_an_spdx_license():
    build = pyproject()["build-system"]
    assert build["build-backend"] == "setuptools.build_meta"
    floor = next(r for r in build["requires"] if r.startswith("setuptools"))
    # license = "MIT" (an SPDX expression) and license-files need PEP 639 support: setuptools >= 77
    assert floor == "setuptools>=77" and OLDEST_SETUPTOOLS.startswith("77.")
    assert pyproject()["project"]["license"] == "MIT" and (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_every_package_has_a_py_typed_marker():
    assert all((ROOT / p / "py.typed").is_file() for p in PACKAGES)


def _source_tree(tmp: Path) -> Path:
    """What an sdist would hold, copied, so that the build leaves no build/ or egg-info in the checkout."""
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    for p in PACKAGES:
        shutil.copytree(ROOT / p, src / p, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return src


def _online_or_skip(tmp: Path) -> None:
    """The isolated build fetches setuptools from the package index: skip, saying so, when it cannot."""
    proc = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", "-d", str(tmp / "probe"),
                           f"setuptools=={OLDEST_SETUPTOOLS}"], capture_output=True, text=True, timeout=180)
    if proc.returncode != 0:
        pytest.skip(f"offline: pip cannot fetch setuptools=={OLDEST_SETUPTOOLS} for the isolated build "
                    f"({(proc.stderr.strip().splitlines() or ['no message'])[-1]})")


def _build_wheel(tmp: Path, setuptools_pin: str | None) -> zipfile.ZipFile:
    out = tmp / "wheel"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(_source_tree(tmp))]
    if setuptools_pin:
        constraint = tmp / "build-constraints.txt"
        constraint.write_text(f"setuptools=={setuptools_pin}\n")
        cmd[4:4] = ["--build-constraint", str(constraint)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = out.glob("dragbench-*.whl")
    return zipfile.ZipFile(wheel)


@pytest.mark.slow
@pytest.mark.parametrize("setuptools_pin", [None, OLDEST_SETUPTOOLS], ids=["newest", "oldest-allowed"])
def test_the_wheel_holds_the_packages_data_markers_licence_and_entry_points(tmp_path, setuptools_pin):
    _online_or_skip(tmp_path)
    names = set(_build_wheel(tmp_path, setuptools_pin).namelist())
    wheel = zipfile.ZipFile(next((tmp_path / "wheel").glob("*.whl")))
    data = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "validation" / "data").glob("*.yaml"))
    data += sorted(str(p.relative_to(ROOT)) for p in (ROOT / "validation" / "data" / "baselines").glob("*.yaml"))
    assert any("/baselines/" in d for d in data)
    assert data and set(data) <= names, sorted(set(data) - names)
    assert {f"{p}/py.typed" for p in PACKAGES} <= names
    assert {f"{p}/__init__.py" for p in PACKAGES} <= names
    assert not any(n.startswith(("tests/", "benchmarks/", "docs/")) for n in names)
    info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/METADATA"))
    assert f"{info}/licenses/LICENSE" in names
    metadata = wheel.read(f"{info}/METADATA").decode()
    assert re.search(r"^License-Expression: MIT$", metadata, re.M)
    assert re.search(rf"^Version: {re.escape(pyproject()['project']['version'])}$", metadata, re.M)
    entry_points = wheel.read(f"{info}/entry_points.txt").decode()
    assert "[dragbench.engines]" in entry_points and "dragbench = validation.cli:main" in entry_points
