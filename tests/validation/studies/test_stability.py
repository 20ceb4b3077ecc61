"""Blow-up detection, the partial-output parser, bisection of the critical time step (reference engine and,
sized for CI, YADE and LIGGGHTS on the two-grain case), and the ``dragbench stability`` command."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from adapters.errors import EngineError
from adapters.result import Result
from validation import stability_cli
from validation.studies import stability as st
from validation.studies.cache import MeasurementCache

DATA = Path(__file__).parent / "data"


def _pair_result(scene, ke, x1_shift=0.0):
    n = scene.n_steps // scene.sample_every
    t = np.arange(1, n + 1) * scene.dt
    frame = {"time": t, "kinetic_energy": np.full(n, ke)}
    p = scene.particles.positions
    for b in (0, 1):
        for q, k in zip("xyz", range(3)):
            frame[f"{q}_{b}"] = np.full(n, p[b, k] + (x1_shift if (b == 1 and q == "x") else 0.0))
        for q in ("vx", "vy", "vz", "wx", "wy", "wz", "fx", "fy", "fz"):
            frame[f"{q}_{b}"] = np.zeros(n)
        frame[f"contacts_{b}"] = np.zeros(n, int)
    return Result(pd.DataFrame(frame), {"engine": "synthetic"})


@pytest.fixture(scope="module")
def pair():
    case = st.CASES["pair"]
    scene = case.build(case.guess())
    return case, scene, case.energy_scale(scene)


def test_blowup_reason_quiet_run(pair):
    case, scene, scale = pair
    assert st.blowup_reason(scene, _pair_result(scene, scale), scale, case.criteria) == ""


def test_blowup_reason_kinetic_energy(pair):
    case, scene, scale = pair
    assert "kinetic energy" in st.blowup_reason(scene, _pair_result(scene, 3 * scale), scale, case.criteria)


def test_blowup_reason_non_finite(pair):
    case, scene, scale = pair
    res = _pair_result(scene, scale)
    res.timeseries.loc[3, "vx_0"] = np.nan
    assert "non-finite vx_0" in st.blowup_reason(scene, res, scale, case.criteria)


def test_blowup_reason_overlap(pair):
    case, scene, scale = pair
    r = scene.particles.radii[0]
    gap = scene.particles.positions[1, 0] - scene.particles.positions[0, 0] - 2 * r
    res = _pair_result(scene, scale, x1_shift=-gap - 0.6 * r)      # centres 1.4 r apart: overlap 0.6 r
    assert "overlap" in st.blowup_reason(scene, res, scale, case.criteria)


def test_blowup_reason_incomplete(pair):
    case, scene, scale = pair
    res = _pair_result(scene, scale)
    res.timeseries = res.timeseries.iloc[:-2]
    assert "incomplete" in st.blowup_reason(scene, res, scale, case.criteria)


def test_diverged_error_reads_the_log():
    lost = EngineError("liggghts -in in.dragbench exited with status 1", None,
                       "thermo_modify lost error norm no\nERROR: Lost atoms: original 33 current 31 (thermo.cpp:445)")
    assert st.diverged_error(lost)
    other = EngineError("liggghts -in in.dragbench exited with status 1", None,
                        "ERROR: Unknown command: frobnicate (input.cpp:250)")
    assert not st.diverged_error(other)
    assert not st.diverged_error(EngineError("yade timed out after 15 s", None, "dragbench-driver: built 64 spheres"))
    assert st.diverged_error(EngineError("yade run did not finish: time series has missing values in ['x_3']"))


def test_partial_kinetic_energy_yade():
    from adapters import get_engine

    ke = st.partial_kinetic_energy(get_engine("yade"), DATA / "yade")
    assert len(ke) == 11 and ke[0] == pytest.approx(0.17310486373624617) and ke.max() > 1e7


def test_partial_kinetic_energy_liggghts(tmp_path):
    from adapters import get_engine

    ke = st.partial_kinetic_energy(get_engine("liggghts"), DATA / "liggghts")
    assert len(ke) == 7 and ke[0] == pytest.approx(0.180093532507165)      # incomplete last row dropped
    assert st.partial_kinetic_energy(get_engine("liggghts"), tmp_path) is None
    assert st.partial_kinetic_energy(get_engine("yade"), DATA / "liggghts") is None     # each engine its own files
    assert st.partial_kinetic_energy(get_engine("reference"), DATA / "yade") is None


def test_critical_time_step_reference_pair(tmp_path):
    res = st.critical_time_step(st.CASES["pair"], "reference", tmp_path, rel_tol=0.05)
    assert res.critical_dt is not None and res.unstable_dt is not None
    assert res.critical_dt < res.unstable_dt <= res.critical_dt * 1.05
    tc = st._pair_contact_time()
    # velocity Verlet on a Hertz pair: stable well past the p-wave bound, unstable before one step per contact
    assert res.pwave_dt < res.critical_dt < tc
    stable = [p for p in res.probes if p.stable]
    unstable = [p for p in res.probes if not p.stable]
    assert max(p.dt for p in stable) == res.critical_dt and min(p.dt for p in unstable) == res.unstable_dt
    assert all(p.dt < q.dt for p in stable for q in unstable), "stable and unstable probes interleave"


def test_probe_cache_round_trip(tmp_path):
    cache = MeasurementCache(tmp_path / "cache")
    case = st.CASES["pair"]
    first = st.probe(case, "reference", case.guess(), tmp_path / "w", cache=cache)
    files = list((tmp_path / "cache").rglob("*.json"))
    assert len(files) == 1
    again = st.probe(case, "reference", case.guess(), tmp_path / "w", cache=cache)
    assert again == first


def test_critical_time_step_rejects_bad_tolerance(tmp_path):
    with pytest.raises(ValueError, match="rel_tol"):
        st.critical_time_step(st.CASES["pair"], "reference", tmp_path, rel_tol=1.5)


def _parser():
    p = argparse.ArgumentParser(prog="dragbench")
    sub = p.add_subparsers(dest="command", required=True)
    stability_cli.register(sub)
    return p


def test_stability_cli_json(tmp_path, capsys):
    args = _parser().parse_args(["stability", "--engines", "reference", "--cases", "pair", "--rel-tol", "0.2",
                                 "--json", "--out", str(tmp_path)])
    assert args.func(args) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines() if x.strip()]
    assert len(lines) == 1
    row = lines[0]
    assert {"case", "engine", "critical_dt", "rayleigh_dt", "pwave_dt"} <= set(row)
    assert row["case"] == "pair" and row["engine"] == "reference" and row["critical_dt"] > row["pwave_dt"]
    assert (tmp_path / "stability.md").exists() and (tmp_path / "stability.csv").exists()


def test_stability_cli_rejects_unknown_case():
    with pytest.raises(SystemExit):
        _parser().parse_args(["stability", "--cases", "nonsense"])


# ------------------------------------------------------------------------------------ engines
def _same_as_reference(engine: str, tmp_path):
    """The reference engine's bracket holds on ``engine`` too: stable at its critical Δt, blow-up just above
    its first unstable Δt (all three integrate with velocity Verlet)."""
    case = st.CASES["pair"]
    ref = st.critical_time_step(case, "reference", tmp_path / "ref", rel_tol=0.05)
    below = st.probe(case, engine, ref.critical_dt * 0.97, tmp_path / "below", timeout=60)
    above = st.probe(case, engine, ref.unstable_dt * 1.03, tmp_path / "above", timeout=60)
    assert below.stable, f"{engine} blew up at {below.dt:.4g} s where the reference is stable: {below.reason}"
    assert not above.stable, f"{engine} stable at {above.dt:.4g} s where the reference blows up"


@pytest.mark.yade
def test_yade_critical_time_step_pair(tmp_path):
    _same_as_reference("yade", tmp_path)


@pytest.mark.liggghts
def test_liggghts_critical_time_step_pair(tmp_path):
    _same_as_reference("liggghts", tmp_path)


@pytest.mark.liggghts
def test_liggghts_lost_atoms_counts_as_blowup(tmp_path):
    """The packing far above its critical step: LIGGGHTS ends with 'Lost atoms' (or runs away), never stable."""
    case = st.CASES["packing"]
    pr = st.probe(case, "liggghts", 2.0 * case.guess(), tmp_path / "p", timeout=20)
    assert not pr.stable and pr.evidence in ("engine_error", "run", "partial_output"), pr
