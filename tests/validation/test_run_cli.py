"""``dragbench run SCENE.toml``: particle files written by LIGGGHTS and YADE, run on every engine, exported
and read back with real readers (VTK, MDAnalysis)."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from adapters import Result
from validation.cli import main
from validation.scene_file import load_scene_file

DATA = Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("particle_readers",
                                               Path(__file__).parents[1] / "adapters" / "particle_readers.py")
readers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readers)


def check_exports(out: Path, engine: str, scene) -> Result:
    """The engine's exported .pvd/.vtu and .dump agree with its saved Result (positions, radii, steps)."""
    result = Result.load(out / engine / "result")
    snaps = result.snapshots
    series = readers.read_pvd(out / engine / "particles" / f"{engine}.pvd")
    every = round(scene.recording.snapshot_interval / scene.dt)
    assert [round(t / scene.dt) for t, _ in series] == list(range(0, scene.n_steps + 1, every))
    assert series[-1][1]["step"] == result.metadata["steps"] == scene.n_steps
    for (_, frame), x in zip(series[1:], snaps["positions"]):
        np.testing.assert_array_equal(frame["points"], x)
        np.testing.assert_array_equal(frame["radius"], scene.particles.radii)
    np.testing.assert_array_equal(series[-1][1]["points"], snaps["final_positions"])
    np.testing.assert_array_equal(series[-1][1]["angular_velocity"], snaps["final_angular_velocities"])
    for b in scene.recording.bodies:                  # the geometric count is the engine's own count
        assert series[-1][1]["contacts"][b] == result.timeseries[f"contacts_{b}"].iloc[-1]
    dump = readers.read_dump(out / engine / "particles" / f"{engine}.dump", scene.domain.lower)
    assert [f["step"] for f in dump] == [round(t / scene.dt) for t, _ in series]
    np.testing.assert_allclose(dump[-1]["positions"], snaps["final_positions"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(dump[-1]["radius"], scene.particles.radii, rtol=1e-7)
    return result


@pytest.mark.yade
@pytest.mark.liggghts
@pytest.mark.parametrize("scene_file", ["pile_liggghts.toml", "pile_yade.toml"])
def test_engine_written_piles_run_on_three_engines_and_export(tmp_path, capsys, scene_file):
    pytest.importorskip("vtkmodules", reason="pip install vtk (the test extra)")
    pytest.importorskip("MDAnalysis", reason="pip install MDAnalysis (the test extra)")
    out = tmp_path / "out"
    status = main(["run", str(DATA / scene_file), "--engines", "reference,yade,liggghts", "--closest",
                   "--out", str(out), "--json"])
    assert status == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    runs = [r for r in records if "kind" not in r]
    comparisons = [r for r in records if r.get("kind") == "comparison"]
    assert [r["engine"] for r in runs] == ["reference", "yade", "liggghts"]
    scene = load_scene_file(DATA / scene_file)
    results = {e: check_exports(out, e, scene) for e in ("reference", "yade", "liggghts")}
    assert {(c["engine"], c["quantity"]) for c in comparisons} == {
        (e, q) for e in ("yade", "liggghts") for q in ("kinetic_energy", "coordination", "fx_16", "fy_16", "fz_16",
                                                      "contacts_16")}
    ke = {c["engine"]: c for c in comparisons if c["quantity"] == "kinetic_energy"}
    # the same grains fall on the same floor: kinetic energies agree to a few per cent, traces correlate
    assert all(c["relative_rms"] < 0.05 and c["trace_correlation"] > 0.99 for c in ke.values()), ke
    assert results["reference"].timeseries["coordination"].max() > 0               # the grains have landed


def test_snapshots_flag_tolerance_and_bad_input(tmp_path, capsys):
    scene = tmp_path / "pair.toml"
    scene.write_text("""dt = 1e-5
duration = 2e-3
[[materials]]
young = 1e7
poisson = 0.3
density = 2500.0
restitution = 0.5
[particles]
positions = [[0.0, 0.0, 0.0], [0.0205, 0.0, 0.0]]
radii = [0.01, 0.01]
velocities = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]
[domain]
lower = [-1.0, -1.0, -1.0]
upper = [1.0, 1.0, 1.0]
[recording]
bodies = [0]
""")
    out = tmp_path / "out"
    assert main(["run", str(scene), "--engines", "reference", "--out", str(out), "--snapshots", "5e-4"]) == 0
    files = sorted(p.name for p in (out / "reference" / "particles").iterdir())
    assert files == ["reference.dump", "reference.pvd"] + [f"reference_{s:06d}.vtu" for s in (0, 50, 100, 150, 200)]
    assert main(["run", str(scene), "--engines", "reference", "--out", str(out), "--snapshots", "-1"]) == 2
    assert "snapshots = -1.0: must be a time interval > 0 s" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(scene.read_text().replace("density = 2500.0", "density = 'heavy'"))
    assert main(["run", str(bad), "--engines", "reference", "--out", str(out)]) == 2
    assert f"{bad}: materials[0].density = 'heavy': must be a number" in capsys.readouterr().err


@pytest.mark.liggghts
def test_tolerance_turns_a_difference_into_a_failure(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", str(DATA / "pile_liggghts.toml"), "--engines", "reference,liggghts", "--closest", "--out",
            str(out), "--export", "none"]
    assert main(args + ["--tolerance", "1e-9"]) == 1
    assert "FAILED" in capsys.readouterr().out
    assert main(args + ["--tolerance", "10"]) == 0
    assert not (out / "reference" / "particles").exists()
