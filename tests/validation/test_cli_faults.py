"""Fault injection through the ``dragbench`` command line: fake engine binaries first on PATH (named as the
installed ones: yade, liggghts, lmp) that hang, exit 1, print garbage or write NaN, run through
``dragbench collide/run/drag/compare/cost --timeout 2``.  Each fault must end in its typed outcome and exit
status (4 for a failed run of a one-run command; 1, with the report written, for a command that records the
failure and goes on), quickly, leaving no engine process behind.  No real engine runs, except the reference
engine where a command needs a settled bed."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "adapters" / "data"
LIGGGHTS_DATA = DATA / "liggghts"

#: what each fake prints when probed for its version (``--version`` for YADE, ``-in /dev/null`` otherwise)
HEADERS = {
    "yade": "Yade version: 2023.02a",
    "liggghts": "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit unknown)",
    "lmp": "LAMMPS (2 Aug 2023)",
}

#: a hung engine: a child that would outlive its parent if the process group were not killed
HANG = """\
    sleep 300 &
    echo $! >> "$MARKS/child.pids"
    wait
    """
EXIT_1 = 'echo "Segmentation fault in the solver"\nexit 1\n'
GARBAGE = 'head -c 300 /dev/urandom | base64\necho "DONE lots" > DONE\nprintf "step,kinetic_energy\\n1,2\\n" > timeseries.csv\n'


def fake_engines(tmp_path: Path, bodies: dict[str, str]) -> Path:
    """A directory of fake engine executables (binary name → sh body run in the engine's work directory);
    each answers the version probe with the real engine's header."""
    bindir = tmp_path / "fakebin"
    bindir.mkdir(exist_ok=True)
    for name, body in bodies.items():
        path = bindir / name
        path.write_text(textwrap.dedent(f"""\
            #!/bin/sh
            case "$*" in
              *--version*|*"-in /dev/null"*) echo '{HEADERS[name]}'; exit 0;;
            esac
            """) + textwrap.dedent(body))
        path.chmod(0o755)
    return bindir


def dragbench(tmp_path: Path, bindir: Path | None, *argv: str, limit: float = 240.0):
    """Run ``python -m validation.cli ARGV`` with the fakes first on PATH; (status, stdout, stderr, seconds)."""
    marks = tmp_path / "marks"
    marks.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("DRAGBENCH_")}
    env.update(PYTHONPATH=str(ROOT), MARKS=str(marks),
               PATH=os.pathsep.join(([str(bindir)] if bindir else []) + [os.environ.get("PATH", "")]))
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "validation.cli", *argv], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=limit)
    return proc.returncode, proc.stdout, proc.stderr, time.monotonic() - start


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def assert_no_child_left(tmp_path: Path) -> None:
    path = tmp_path / "marks" / "child.pids"
    pids = [int(p) for p in path.read_text().split()] if path.exists() else []
    deadline = time.monotonic() + 5
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in pids), "a hung engine's child survived"


def errors(stderr: str) -> list[str]:
    """The stderr lines that are not logging (WARNING/INFO lines of the libraries) or tqdm bars."""
    lines = (part for line in stderr.splitlines() for part in line.split("\r"))
    return [line for line in lines if line.strip() and not line.startswith(("WARNING ", "INFO ", "DEBUG "))
            and not re.match(r"^[\w-]+:\s+\d+%\|", line.strip())]


# ------------------------------------------------------------------------------------------- one-run commands
@pytest.mark.parametrize("engine,binary,body,kind,needle", [
    pytest.param("yade", "yade", HANG, " (EngineTimeout)", "timed out after 2 s", id="yade-hangs"),
    pytest.param("liggghts", "liggghts", HANG, " (EngineTimeout)", "timed out after 2 s", id="liggghts-hangs"),
    pytest.param("lammps", "lmp", HANG, " (EngineTimeout)", "timed out after 2 s", id="lammps-hangs"),
    pytest.param("yade", "yade", EXIT_1, "", "exited with status 1", id="yade-exits-1"),
    pytest.param("liggghts", "liggghts", EXIT_1, "", "exited with status 1", id="liggghts-exits-1"),
    pytest.param("yade", "yade", GARBAGE, "", "did not finish", id="yade-garbage"),
    pytest.param("liggghts", "liggghts", GARBAGE, "", "liggghts", id="liggghts-garbage"),
])
def test_collide_on_a_faulty_engine_is_one_line_and_status_4(tmp_path, engine, binary, body, kind, needle):
    bindir = fake_engines(tmp_path, {binary: body})
    rc, out, err, took = dragbench(tmp_path, bindir, "collide", "--engine", engine, "--timeout", "2",
                                   "--out", str(tmp_path / "out"))
    lines = errors(err)
    assert rc == 4, err
    assert out == "" and len(lines) == 1, err
    assert lines[0].startswith(f"dragbench collide: engine failed{kind}: ") and needle in lines[0], lines[0]
    assert took < 30
    assert_no_child_left(tmp_path)


#: the stored LIGGGHTS collision run (tests/adapters/data/liggghts) as a scene file, so that a fake LIGGGHTS
#: can replay its output (with one value corrupted) for ``dragbench run``
STORED_LIGGGHTS_SCENE = """\
dt = 1e-5
duration = 4e-4
[[materials]]
young = 1e9
poisson = 0.3
density = 2700.0
restitution = 0.5
[particles]
positions = [[-0.025001, 0.0, 0.0], [0.025001, 0.0, 0.0]]
radii = [0.025, 0.025]
velocities = [[0.25, 0.0, 0.0], [-0.25, 0.0, 0.0]]
[domain]
lower = [-0.1, -0.1, -0.1]
upper = [0.1, 0.1, 0.1]
[contact_model]
damping_end = "clamped"
tangential_spring = "total"
coulomb_cap = "elastic"
tangential_damping_ratio = 0.9075
[recording]
bodies = [1]
body_states = true
sample_interval = 4e-5
snapshot_interval = 2e-4
"""


def _liggghts_replay(tmp_path: Path, token: str | None) -> Path:
    """A fake LIGGGHTS that copies the stored run's output into its work directory, fx of body 1 at one
    sample replaced by ``token`` (None: unchanged)."""
    from adapters.liggghts import inputs

    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(LIGGGHTS_DATA / "collision_global.txt", src / inputs.GLOBAL_OUTPUT)
    shutil.copy(LIGGGHTS_DATA / "collision_snapshots.dump", src / inputs.SNAPSHOT_OUTPUT)
    shutil.copy(LIGGGHTS_DATA / "collision_final.dump", src / inputs.FINAL_OUTPUT)
    lines = (LIGGGHTS_DATA / "collision_body_1.txt").read_text().splitlines()
    if token is not None:
        fields = lines[3].split()
        fields[1] = token
        lines[3] = " ".join(fields)
    (src / inputs.body_output_name(1)).write_text("\n".join(lines) + "\n")
    return fake_engines(tmp_path, {"liggghts": f"cp {src}/* .\ncat {LIGGGHTS_DATA / 'collision.log'}\n"})


@pytest.mark.parametrize("token,status,needle", [(None, 0, ""), ("nan", 4, "non-finite fx_1"),
                                                 ("inf", 4, "non-finite fx_1")])
def test_an_engine_writing_nan_is_a_failed_run_never_a_result(tmp_path, token, status, needle):
    """``dragbench run`` on the stored LIGGGHTS run replayed: as stored it is a result (so the failure below
    is the NaN alone); with a NaN or inf force it is EngineDiverged, status 4, and no result is written."""
    scene = tmp_path / "pair.toml"
    scene.write_text(STORED_LIGGGHTS_SCENE)
    bindir = _liggghts_replay(tmp_path, token)
    out = tmp_path / "out"
    rc, stdout, err, _ = dragbench(tmp_path, bindir, "run", str(scene), "--engines", "liggghts", "--timeout", "2",
                                   "--export", "none", "--out", str(out))
    assert rc == status, err
    if status == 0:
        assert (out / "liggghts" / "result").is_dir()
        return
    lines = errors(err)
    assert len(lines) == 1 and needle in lines[0], err
    assert lines[0].startswith("dragbench run: engine failed (EngineDiverged): "), lines[0]
    assert not (out / "liggghts" / "result").exists()


# ------------------------------------------------------------------------------------------- record and go on
def test_compare_records_each_failed_engine_goes_on_and_writes_the_report(tmp_path):
    """LIGGGHTS exits 1 and LAMMPS prints garbage on every case: each run is a failed 'run' check naming the
    error, the suite goes on from one engine to the next, the report is written, exit status 1."""
    bindir = fake_engines(tmp_path, {"liggghts": EXIT_1, "lmp": GARBAGE})
    out = tmp_path / "out"
    rc, stdout, err, took = dragbench(tmp_path, bindir, "compare", "collisions", "--quick", "--engines",
                                      "liggghts,lammps", "--timeout", "2", "--json", "--out", str(out))
    assert rc == 1, err
    records = [json.loads(line) for line in stdout.splitlines()]
    runs = [r for r in records if r["quantity"] == "run"]
    assert {r["engine"] for r in runs} == {"liggghts", "lammps"}
    assert all(r["passed"] is False and r["note"].startswith("engine error: EngineError: ") for r in runs)
    assert any("exited with status 1" in r["note"] for r in runs if r["engine"] == "liggghts")
    cases = {r["case"] for r in runs}
    assert len(cases) > 1 and all({"liggghts", "lammps"} <= {r["engine"] for r in runs if r["case"] == c}
                                  for c in cases), "a failure stopped the suite"
    assert (out / "collisions.csv").exists() and (out / "collisions.md").exists(), sorted(os.listdir(out))
    assert "checks passed" in err and took < 120


def test_cost_records_a_hung_engine_and_goes_on(tmp_path):
    """YADE hangs: --timeout 2 stops it, the failure is recorded (frame.attrs['failures'] → a JSON record and
    one stderr line), LIGGGHTS (exit 1) is recorded too, the report is written, exit status 1."""
    bindir = fake_engines(tmp_path, {"yade": HANG, "liggghts": EXIT_1})
    out = tmp_path / "out"
    rc, stdout, err, took = dragbench(tmp_path, bindir, "cost", "--study", "stiffness", "--quick", "--engines",
                                      "yade,liggghts", "--timeout", "2", "--json", "--out", str(out))
    assert rc == 1, err
    failures = [json.loads(line) for line in stdout.splitlines() if '"record": "failure"' in line]
    assert [(f["engine"], f["error_type"]) for f in failures] == [("yade", "EngineTimeout"),
                                                                  ("liggghts", "EngineError")]
    assert "timed out after 2 s" in failures[0]["error"]
    lines = [line for line in errors(err) if line.startswith("dragbench cost: FAILED")]
    assert len(lines) == 2 and "yade (EngineTimeout)" in lines[0]
    assert any(out.glob("*.csv")), sorted(os.listdir(out))
    assert took < 90
    assert_no_child_left(tmp_path)


def test_hard_cases_record_a_hung_and_a_crashing_engine_as_failed_runs(tmp_path):
    """YADE hangs, LIGGGHTS exits 1: each case is one failed 'run' check naming the error type, the table is
    written, exit status 1."""
    bindir = fake_engines(tmp_path, {"yade": HANG, "liggghts": EXIT_1})
    out = tmp_path / "out"
    rc, stdout, err, took = dragbench(tmp_path, bindir, "hard-cases", "--engines", "yade,liggghts", "--cases",
                                      "stiff,grazing", "--timeout", "2", "--json", "--out", str(out))
    assert rc == 1, err
    runs = [json.loads(line) for line in stdout.splitlines()]
    assert [(r["engine"], r["case"], r["quantity"], r["passed"]) for r in runs] == [
        (e, c, "run", False) for e in ("yade", "liggghts") for c in ("stiff", "grazing")]
    assert all(r["note"].startswith("engine error: EngineTimeout: ") for r in runs[:2])
    assert all(r["note"].startswith("engine error: EngineError: ") for r in runs[2:])
    assert (out / "hard_cases.csv").exists() and took < 60
    assert_no_child_left(tmp_path)


@pytest.fixture(scope="module")
def settled_bed(tmp_path_factory):
    """A bed cache holding the settled ci-tiny bed (the reference engine, a few seconds)."""
    from validation.drag.bed import prepare_bed
    from validation.drag.presets import preset

    cache = tmp_path_factory.mktemp("bed-cache")
    prepare_bed(preset("ci-tiny"), cache)
    return cache


def test_drag_with_a_hung_engine_fails_the_job_and_exits_1(tmp_path, settled_bed):
    """A hung YADE under ``dragbench drag --timeout 2``: the job is a failed job (EngineTimeout) within
    seconds, not a stalled sweep; the sweep ends with exit status 1 and a rerun retries the job."""
    bindir = fake_engines(tmp_path, {"yade": HANG})
    out = tmp_path / "out"
    argv = ("drag", "--engines", "yade", "--timeout", "2", "--workers", "1", "--cache", str(settled_bed),
            "--json", "--no-report", "--out", str(out))
    rc, stdout, err, took = dragbench(tmp_path, bindir, *argv)
    assert rc == 1, err
    jobs = [json.loads(line) for line in stdout.splitlines()]
    assert [j["status"] for j in jobs] == ["failed"] and "timed out after 2 s" in jobs[0]["error"]
    assert took < 60
    assert_no_child_left(tmp_path)
    assert len(list((out / "failed").glob("*.json"))) == 1 and not list((out / "jobs").glob("*"))


def test_a_scene_error_in_a_worker_is_the_same_one_line_error_status_2(tmp_path, monkeypatch, capsys):
    """A SceneError raised inside a pool worker while it settles the bed (the path of ``--friction 90`` before
    the flag was checked) crosses the process boundary intact: one line naming the field, exit status 2, no
    BrokenProcessPool.  The workers are forked, so the patched prepare_bed is theirs; it refuses to run in
    this process, so the test fails if the error was raised here instead."""
    from adapters.scene import SceneError
    from validation.cli import main
    from validation.drag import sweep

    parent = os.getpid()

    def refuse(setup, cache_dir, checkpoints=None, checkpoint_every=None):
        if os.getpid() == parent:
            raise RuntimeError("the bed was settled in the main process, not in a worker")
        raise SceneError("material.friction_angle", 90.0, "allowed range is [0, 90) degrees")

    monkeypatch.setattr(sweep, "prepare_bed", refuse)
    rc = main(["drag", "--workers", "2", "--no-report", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    lines = errors(err)
    assert rc == 2, err
    assert lines == ["dragbench drag: error: material.friction_angle = 90.0: allowed range is [0, 90) degrees"]


def test_drag_friction_90_is_refused_by_its_flag_before_anything_runs(tmp_path, capsys):
    from validation.cli import main

    with pytest.raises(SystemExit) as info:
        main(["drag", "--friction", "90", "--workers", "2", "--out", str(tmp_path / "o")])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "dragbench drag: error: argument --friction: '90': allowed range is [0, 90) deg"]
    assert not (tmp_path / "o").exists()
