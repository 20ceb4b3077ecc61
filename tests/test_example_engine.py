"""The worked third-party engine (examples/plugin_engine): installed from its own pyproject.toml, found by
name through the ``dragbench.engines`` entry point, and held to dragbench's collision suite — what it
cannot realize comes out "not realizable", never failed."""
import json
import math
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from adapters import factory, get_engine
from adapters.errors import SceneNotSupported, UnrealizableOption
from adapters.scene import Domain, Material, Particles, Recording, Role, Scene
from validation.collisions import CollisionSpec, collision_scene, run_collision
from validation.compare import chung_ooi
from validation.compare.suite import headon_cases, run_suite_case, suite_checks
from validation.theory import hertz_impact

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "examples" / "plugin_engine"
NAME = "numpy-hertz"


def install(target: Path) -> dict:
    """What ``pip install --no-deps --target TARGET examples/plugin_engine`` leaves, written from the
    package's pyproject.toml: its packages and a ``.dist-info`` with METADATA and entry_points.txt (the
    files importlib.metadata reads).  By hand, offline: the suite's venv has setuptools < 70.1 without
    ``wheel``, so pip cannot build the package there without fetching its build requirements."""
    config = tomllib.loads((PACKAGE / "pyproject.toml").read_text())
    project = config["project"]
    for package in config["tool"]["setuptools"]["packages"]:
        shutil.copytree(PACKAGE / package, target / package, ignore=shutil.ignore_patterns("__pycache__"))
    info = target / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{name} = {value}\n" for name, value in entries.items()) + "\n"
        for group, entries in project["entry-points"].items()))
    return project


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The example package installed in a temporary directory on sys.path (its pyproject's project table)."""
    target = tmp_path_factory.mktemp("site-packages")
    project = install(target)
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(target))
        yield target, project
    for module in [m for m in sys.modules if m.split(".")[0] == "numpy_hertz_engine"]:
        del sys.modules[module]


@pytest.fixture
def engine(installed):
    return get_engine(NAME)


def test_the_factory_finds_the_engine_by_the_name_its_pyproject_declares(installed):
    target, project = installed
    assert factory.registry()[NAME] == project["entry-points"]["dragbench.engines"][NAME]
    engine = get_engine(NAME)
    assert type(engine).__name__ == "NumpyHertzEngine"
    assert Path(sys.modules[type(engine).__module__].__file__).is_relative_to(target)    # the installed copy
    info = engine.info()
    assert info.available and info.version.startswith("dragbench-example-engine 0.1.0")
    assert engine.identity().options == {"precision": "float64"}
    with pytest.raises(ValueError, match=r"^threads = 2: the numpy-hertz engine runs one thread \(allowed: 1\)$"):
        get_engine(NAME, threads=2)
    with pytest.raises(ValueError, match="^skin = 0.1: the numpy-hertz engine does not take it"):
        get_engine(NAME, skin=0.1)


def test_head_on_impacts_match_the_closed_forms_within_the_suite_tolerances(engine, tmp_path):
    tol = chung_ooi.tolerances()
    cases = {case.name: case for case in headon_cases()}
    for name in ("headon-elastic", "headon-damped/free"):
        run = run_suite_case(NAME, engine, cases[name], "incremental", tmp_path / name.replace("/", "-"))
        checks = suite_checks(run)
        assert {c.quantity for c in checks} == {"peak_force", "max_overlap", "contact_time", "restitution"}
        assert all(c.passed for c in checks), [c.message() for c in checks if not c.passed]
        assert {c.tolerance for c in checks if c.quantity != "restitution"} == {tol["hertz"]}
    # the elastic one straight against validation.theory.hertz_impact
    spec = cases["headon-elastic"].spec
    outcome, result = run_collision(spec, engine, tmp_path / "elastic")
    hertz = hertz_impact(*spec.reduced(), spec.normal_speed)
    for quantity in ("peak_force", "max_overlap", "contact_time"):
        assert getattr(outcome, quantity) == pytest.approx(getattr(hertz, quantity), rel=tol["hertz"])
    assert abs(outcome.restitution - 1.0) <= tol["restitution"]
    assert result.metadata["engine"] == NAME and result.metadata["deviations"] == []


def test_what_it_cannot_realize_is_not_realizable_with_a_one_line_reason(engine, tmp_path):
    frictional = collision_scene(CollisionSpec(friction_angle=20.0, angle=30.0))
    with pytest.raises(SceneNotSupported, match=r"^the numpy-hertz engine has no tangential force: "
                                                r"materials\[0\]\.friction_angle = 20 deg \(frictionless scenes only"):
        engine.run(frictional, tmp_path / "frictional")
    assert not (tmp_path / "frictional").exists()          # refused before anything ran
    clamped = collision_scene(CollisionSpec(restitution=0.5))
    with pytest.raises(UnrealizableOption, match=r"^numpy-hertz cannot realize contact_model\.damping_end = "
                                                 r"'clamped': its damping force acts until the overlap ends, "
                                                 r"attractive or not; closest is 'free' \(pass closest=True"):
        engine.check(clamped)
    # the Chung & Ooi quick set and the head-on cases: every check passes or is not realizable
    cases = headon_cases() + chung_ooi.chung_ooi_cases(chung_ooi.load_data(), quick=True)
    checks = [c for case in cases
              for c in suite_checks(run_suite_case(NAME, engine, case, "incremental", tmp_path / "suite"))]
    refused = {c.case: c.note for c in checks if c.quantity == "run"}
    assert all(c.passed for c in checks if c.quantity != "run"), [c.message() for c in checks if c.passed is False]
    assert {c.passed for c in checks if c.quantity == "run"} == {None}
    assert {case for case in refused if "damping_end = 'clamped'" in refused[case]} == {
        "headon-damped/clamped", "frozen-grain/clamped", "co-t3/al_oxide/e=0.5/clamped"}
    frictional_cases = {case.name for case in cases if case.frictional}
    assert len(frictional_cases) >= 5
    assert {case for case in refused if "no tangential force" in refused[case]} == frictional_cases
    assert all(note.startswith("not realizable: ") and "\n" not in note for note in refused.values())
    assert {"co-t1/glass", "co-t2/al_alloy", "headon-elastic"} <= {c.case for c in checks if c.passed}


def test_closest_runs_the_free_end_rule_and_records_the_deviation(installed, tmp_path):
    spec = CollisionSpec(restitution=0.5, steps_per_contact=1000.0)
    outcome, result = run_collision(spec, get_engine(NAME, closest=True), tmp_path)
    assert result.metadata["contact_model"]["damping_end"] == "free"
    assert result.metadata["deviations"] == [
        "contact_model.damping_end: requested 'clamped', numpy-hertz ran 'free' "
        "(its damping force acts until the overlap ends, attractive or not)"]
    assert outcome.restitution == pytest.approx(0.5, abs=chung_ooi.tolerances()["restitution"])


def test_the_damping_constant_gives_the_free_rule_restitution_asked_for(installed):
    from numpy_hertz_engine import physics

    from reference_engine.damping import restitution_from_alpha

    for e in (0.1, 0.5, 0.9):
        assert restitution_from_alpha(physics.damping_alpha(e), "free") == pytest.approx(e, abs=1e-4)
    assert physics.damping_alpha(1.0) == 0.0
    with pytest.raises(ValueError, match=r"^restitution = 0\.0: allowed range is \(0, 1\]$"):
        physics.damping_alpha(0.0)
    # Hertz: F = (4/3) E* √R* δ^{3/2}; identical materials E* = E / (2 (1 − ν²))
    e_star = physics.effective_modulus(1e9, 0.3, 1e9, 0.3)
    assert e_star == pytest.approx(1e9 / (2 * (1 - 0.09)), rel=1e-15)
    k = physics.hertz_stiffness(e_star, physics.effective_radius(0.01, 0.02))
    assert physics.normal_force(k, 0.0, 1e-4, 0.0) == pytest.approx(4 / 3 * e_star * math.sqrt(0.02 / 3) * 1e-6)
    assert physics.effective_mass(2.0, math.inf) == 2.0 and physics.effective_radius(0.01, math.inf) == 0.01


def _pair_scene(x0: float, periodic: bool = False, image: float = 0.0, roles=(Role.FREE, Role.FREE)) -> Scene:
    """Two spheres of radius 0.01 m on the x axis two steps of travel apart, body 0 at ``x0`` moving at 0.5 m/s
    towards body 1, which is placed ``image`` m along x from there (a periodic image)."""
    grain = Material(young=1e8, poisson=0.3, density=2500.0)
    spec = CollisionSpec(young=grain.young, poisson=grain.poisson, density=grain.density, radius=0.01, speed=0.5)
    x1 = x0 + 0.02 + 2 * spec.speed * spec.time_step + image
    return Scene((grain,), Particles([[x0, 0, 0], [x1, 0, 0]], [0.01, 0.01], role=list(roles),
                                     velocities=[[spec.speed, 0, 0], [0, 0, 0]]),
                 Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1), periodic=(periodic, False, False)),
                 dt=spec.time_step, duration=4 * spec.hertz().contact_time,
                 recording=Recording(bodies=(0, 1), body_states=True, coordination=False))


def test_a_periodic_axis_pairs_by_minimum_image(engine, tmp_path):
    inside = engine.run(_pair_scene(-0.02), tmp_path / "inside").timeseries
    across = engine.run(_pair_scene(0.085, periodic=True, image=-0.2), tmp_path / "across").timeseries
    assert inside["contacts_0"].max() == 1 and inside["vx_1"].iloc[-1] == pytest.approx(0.5, rel=1e-6)
    np.testing.assert_allclose(across["fx_0"], inside["fx_0"], rtol=0, atol=1e-6 * inside["fx_0"].abs().max())
    np.testing.assert_allclose(across["x_1"] - across["x_0"], inside["x_1"] - inside["x_0"] - 0.2, atol=1e-12)


def test_a_kinematic_body_keeps_its_velocity_and_an_elastic_rebound_from_it_is_twice_as_fast(engine, tmp_path):
    ts = engine.run(_pair_scene(-0.02, roles=(Role.KINEMATIC, Role.FREE)), tmp_path).timeseries
    np.testing.assert_allclose(ts["vx_0"], 0.5, rtol=0, atol=0)
    np.testing.assert_allclose(ts["x_0"], -0.02 + 0.5 * ts["time"], rtol=0, atol=1e-12)
    assert ts["contacts_1"].max() == 1 and ts["vx_1"].iloc[-1] == pytest.approx(1.0, rel=1e-6)    # 2V off a wall


def test_a_scene_beyond_its_pair_search_is_refused_before_it_runs(engine):
    side = 8      # 8 × 8 × 7 = 448 > MAX_PARTICLES
    grid = np.stack(np.meshgrid(*(np.arange(n) * 0.03 for n in (side, side, 7)), indexing="ij"), -1).reshape(-1, 3)
    scene = Scene((Material(1e7, 0.3, 2500.0),), Particles(grid, np.full(len(grid), 0.01)),
                  Domain((-0.1, -0.1, -0.1), (0.3, 0.3, 0.3)), dt=1e-6, duration=1e-5)
    with pytest.raises(SceneNotSupported, match=r"has 448 particles; the numpy-hertz engine tries every pair at "
                                                r"every step and takes at most 400$"):
        engine.check(scene)


def _environment(target: Path) -> dict:
    """The environment of a subprocess that sees the installed package and this checkout."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT), os.environ.get("PYTHONPATH", "")])}


def test_dragbench_collide_runs_it_from_the_command_line(installed, tmp_path):
    env = _environment(installed[0])
    cli = [sys.executable, "-c", "import sys; from validation.cli import main; sys.exit(main())", "collide"]
    proc = subprocess.run([*cli, "--engine", NAME, "--json", "--out", str(tmp_path / "c")], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads(proc.stdout)
    assert record["engine"] == NAME and record["peak_force"] == pytest.approx(record["hertz"]["peak_force"], rel=1e-3)
    proc = subprocess.run([*cli, "--engine", NAME, "--friction-angle", "20", "--angle", "30", "--out",
                           str(tmp_path / "f")], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "dragbench collide: error: the numpy-hertz engine has no tangential force: materials[0].friction_angle "
        "= 20 deg (frictionless scenes only, friction_angle = 0)"]


def test_the_pytest_plugin_runs_its_checks_and_skips_what_it_cannot_realize(installed, tmp_path):
    import xml.etree.ElementTree as ET

    # only the plugin named here: once dragbench's own pytest11 entry point is installed, autoloading it
    # beside -p would register the module twice ("Plugin already registered under a different name")
    env = {**_environment(installed[0]), "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"}
    junit = tmp_path / "junit.xml"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "-p", "validation.pytest_plugin", "--dragbench-engine", NAME,
                           "--dragbench-families", "collisions,hard-cases",
                           "--junitxml", str(junit), "--rootdir", str(tmp_path)],
                          cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]
    cases = list(ET.parse(junit).getroot().iter("testcase"))
    skipped = {case.get("name"): case.find("skipped").get("message") for case in cases
               if case.find("skipped") is not None}
    assert not [case for case in cases if case.find("failure") is not None or case.find("error") is not None]
    assert {case.get("classname") for case in cases} == {f"dragbench.{NAME}.collisions", f"dragbench.{NAME}.hard-cases"}
    assert "headon-elastic[peak_force|clamped]" in {case.get("name") for case in cases} - set(skipped)
    assert "co-t4/theta=60[run|clamped/incremental/elastic-cap]" in skipped and len(skipped) >= 10
    assert all("not realizable: " in message and "\n" not in message for message in skipped.values())


def test_certify_runs_every_family_and_what_it_cannot_realize_is_not_realizable(installed, tmp_path):
    """The whole quick scorecard of a frictionless engine: nothing fails, and the frictional stability case
    and the (frictional, 423-grain) drag branches are not realizable rather than failed or a crash."""
    env = _environment(installed[0])
    cli = [sys.executable, "-c", "import sys; from validation.cli import main; sys.exit(main())", "certify"]
    proc = subprocess.run([*cli, "--engine", NAME, "--level", "quick", "--out", str(tmp_path / "card")],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    card = json.loads((tmp_path / "card" / "scorecard.json").read_text())
    families = {f["family"]: f for f in card["families"]}
    assert card["passed"] is True and all(f["failed"] == 0 for f in families.values())
    assert families["stability"]["passed"] >= 1 and families["stability"]["not_realizable"] >= 1
    assert families["drag-branches"]["not_realizable"] == 1 and families["drag-branches"]["passed"] == 0
