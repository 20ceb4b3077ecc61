"""Progress of the subprocess engines, read from their logs while they run (adapters/base.py ``run_logged`` with
a ``LogProgress``): the log parsers on stored real logs (tests/adapters/data/progress, see its regenerate.py),
fake engines on the command line that print progress slowly, garbage, or never stop, and one real run per
engine.  The fake-engine tests take a few seconds each; the real ones about as long."""
from __future__ import annotations

import logging
import math
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from adapters import get_engine
from adapters import progress
from adapters.base import run_logged
from adapters.progress import LogProgress, progress_every
from adapters.errors import EngineError, EngineTimeout
from adapters.lammps_family import parse as family_parse
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene
from adapters.yade import parse as yade_parse
from test_faults import LIGGGHTS_HEADER, YADE_VERSION, alive, fake, pair

DATA = Path(__file__).parent / "data" / "progress"
STORED_STEPS = 400                  #: the stored runs' length (regenerate.py)
LINE = re.compile(r"^(?P<label>.+): step (?P<step>\d+) of (?P<n>\d+) \(t = (?P<t>\S+) s\), (?P<rate>\S+) steps/s, "
                  r"ETA (?P<eta>\S+) s$")
PARSERS = {"liggghts": family_parse.latest_step, "lammps": family_parse.latest_step, "yade": yade_parse.latest_step}


def progress_lines(caplog) -> list[dict]:
    """The progress lines logged by run_logged, parsed."""
    out = []
    for rec in caplog.records:
        if rec.name == "reference_engine.progress" and (m := LINE.match(rec.getMessage())):
            out.append({k: (v if k == "label" else float(v)) for k, v in m.groupdict().items()})
    return out


@pytest.fixture
def quick_polls(monkeypatch):
    """Logs read every 0.05 s and a progress line at every new step (instead of every 30 s)."""
    monkeypatch.setattr(progress, "POLL", 0.05)
    monkeypatch.setattr(progress, "LOG_EVERY", 0.0)


# ------------------------------------------------------------------------------------- parsers, stored logs
@pytest.mark.parametrize("engine", sorted(PARSERS))
def test_the_parser_reads_every_progress_line_of_a_real_log(engine):
    text = (DATA / f"{engine}.log").read_text()
    latest = PARSERS[engine]
    assert latest(text) == STORED_STEPS
    every = progress_every(STORED_STEPS)
    # the log read line by line, as a running engine appends it: each progress line is seen, in order
    seen = [s for line in text.splitlines(keepends=True) if (s := latest(line)) is not None]
    first = 0 if engine != "yade" else every         # LAMMPS-family thermo prints the set-up (step 0) too
    assert seen == list(range(first, STORED_STEPS + 1, every))


@pytest.mark.parametrize("engine", sorted(PARSERS))
def test_the_parser_finds_nothing_in_a_log_without_progress(engine):
    latest = PARSERS[engine]
    header = (DATA / f"{engine}.log").read_text().splitlines()[:5]      # banner, no progress yet
    for text in ["\n".join(header), "", "\x00\x1b[2J\ufffd 12 abc\n", "step 12 of 40\n", "1 2\n", "4 2 1.0 7\n"]:
        assert latest(text) is None


def test_a_lammps_family_row_with_a_blown_up_energy_still_counts():
    assert family_parse.latest_step("      84        2         -nan \n      88        2   inf\n") == 88


# ------------------------------------------------------------------------------------- fake engines
THERMO_SLOWLY = """\
    for s in 0 4 8 12 16 20 24 28 32 36 40; do printf '%8d %8d %14s\\n' $s 2 0.0110446; sleep 0.15; done
    """
DRIVER_SLOWLY = """\
    echo "dragbench-driver: built 2 spheres, 0 walls, periodic=False, dt=1e-05, n_steps=40"
    for s in 4 8 12 16 20 24 28 32 36 40; do echo "dragbench-driver: step $s of 40 (t = 0 s)"; sleep 0.15; done
    """
FAKES = {"liggghts": (LIGGGHTS_HEADER, THERMO_SLOWLY), "yade": (YADE_VERSION, DRIVER_SLOWLY)}


@pytest.mark.parametrize("engine", sorted(FAKES))
def test_a_slow_engine_shows_increasing_steps_and_an_eta(tmp_path, caplog, monkeypatch, quick_polls, engine):
    """The fake is found on PATH under the engine's own name, as the real one is."""
    import os

    header, body = FAKES[engine]
    binary = Path(fake(tmp_path, engine, body, header))
    monkeypatch.setenv("PATH", f"{binary.parent}{os.pathsep}{os.environ['PATH']}")
    for var in ("DRAGBENCH_LIGGGHTS", "DRAGBENCH_YADE"):
        monkeypatch.delenv(var, raising=False)
    eng = get_engine(engine, timeout=30, progress=False)
    assert eng.identity_options()["binary"] == str(binary)
    with caplog.at_level(logging.INFO), pytest.raises(EngineError) as err:
        eng.run(pair(), tmp_path / "w")
    # the fake writes no outputs: the result handling is what it always was
    assert type(err.value) is EngineError and ("did not finish" in str(err.value) or "atoms" in str(err.value))
    lines = progress_lines(caplog)
    assert len(lines) >= 3, [r.getMessage() for r in caplog.records]
    steps = [x["step"] for x in lines]
    assert steps == sorted(set(steps)) and steps[-1] <= 40
    for x in lines:
        assert x["label"] == f"{engine} scene" and x["n"] == 40
        assert x["t"] == pytest.approx(x["step"] * 1e-5, rel=1e-5)
        # the fake does 4 steps per 0.15 s: ≈ 27 steps/s; the ETA is what is left at that rate
        assert 5 < x["rate"] < 60
        assert math.isfinite(x["eta"]) and x["eta"] == pytest.approx((40 - x["step"]) / x["rate"], abs=0.51)


GARBAGE = """\
    for k in 1 2 3 4; do head -c 1500 /dev/urandom; echo; head -c 300 /dev/urandom | base64; sleep 0.2; done
    """


@pytest.mark.parametrize("engine", sorted(FAKES))
def test_an_engine_printing_garbage_shows_no_progress_and_fails_as_before(tmp_path, caplog, quick_polls, engine):
    header, _ = FAKES[engine]
    binary = fake(tmp_path, engine, GARBAGE, header)
    with caplog.at_level(logging.INFO), pytest.raises(EngineError) as err:
        get_engine(engine, binary=binary, timeout=30, progress=False).run(pair(), tmp_path / "w")
    assert type(err.value) is EngineError and ("did not finish" in str(err.value) or "atoms" in str(err.value))
    assert progress_lines(caplog) == []
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING and "progress" in r.getMessage()]


ENDLESS = """\
    echo $$ > engine.pid
    s=0; while true; do echo "   $s   2   0.5"; s=$((s+4)); sleep 0.1; done
    """


def test_the_timeout_fires_while_the_log_is_polled(tmp_path, caplog, quick_polls):
    binary = fake(tmp_path, "liggghts", ENDLESS, LIGGGHTS_HEADER)
    work = tmp_path / "w"
    start = time.monotonic()
    with caplog.at_level(logging.INFO), \
            pytest.raises(EngineTimeout, match=r"timed out after 1\.5 s") as err:
        get_engine("liggghts", binary=binary, timeout=1.5, progress=False).run(pair(), work)
    assert time.monotonic() - start < 1.5 + 5.0
    assert err.value.timeout == 1.5
    assert len(progress_lines(caplog)) >= 3          # it was watched until the end
    pid = int((work / "engine.pid").read_text())
    deadline = time.monotonic() + 3
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(pid)


def test_a_parser_that_fails_is_reported_once_and_the_run_goes_on(tmp_path, caplog):
    calls = []

    def broken(text):
        calls.append(text)
        raise ValueError("no such column")

    spec = LogProgress(broken, 10, 1e-3, "broken", poll=0.05, log_every=0.0)
    argv = ["sh", "-c", "for s in 1 2 3 4 5; do echo $s 2 0.5; sleep 0.1; done"]
    with caplog.at_level(logging.INFO):
        wall = run_logged(argv, tmp_path, "x.log", timeout=30, progress=spec)
    assert wall > 0.4 and len(calls) == 1
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == ["broken: progress not shown: reading the log failed (ValueError: no such column)"]
    assert (tmp_path / "x.log").read_text().split("\n")[:5] == [f"{s} 2 0.5" for s in range(1, 6)]


def test_only_complete_lines_reach_the_parser(tmp_path):
    seen = []
    spec = LogProgress(lambda text: seen.append(text), 100, 1e-3, "split", poll=0.05)
    argv = ["sh", "-c", "printf '  12  2'; sleep 0.4; printf '  0.5\\n  16  2  0.4\\n'; sleep 0.2"]
    run_logged(argv, tmp_path, "x.log", timeout=30, progress=spec)
    assert "".join(seen) == "  12  2  0.5\n  16  2  0.4\n"
    assert all(chunk.endswith("\n") for chunk in seen)
    assert family_parse.latest_step("".join(seen)) == 16


@pytest.mark.parametrize("option,n_steps,bar", [(None, 40, False), (None, 3 * 10**7, True), (True, 40, True),
                                                (False, 3 * 10**7, False)])
def test_a_bar_when_asked_or_for_long_runs(option, n_steps, bar):
    """Without the option, a bar for more than 5e7 particle-steps, as the reference engine."""
    scene = pair().with_changes(duration=n_steps * 1e-5)
    spec = progress.log_progress(get_engine("liggghts", progress=option), scene, family_parse.latest_step)
    assert spec.bar is bar and spec.n_steps == scene.n_steps == n_steps and spec.dt == scene.dt


def test_progress_is_not_part_of_an_engine_identity():
    for name in ("liggghts", "lammps", "yade"):
        assert get_engine(name, progress=False).identity_options() == get_engine(name).identity_options()


# ------------------------------------------------------------------------------------- real engines
def long_pair(n_steps: int) -> Scene:
    """Two spheres colliding head-on, then flying apart, for ``n_steps`` steps (a second or two of wall time)."""
    r, dt = 0.025, 1e-5
    return Scene((Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                           velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 Domain((-0.1,) * 3, (0.1,) * 3), dt=dt, duration=n_steps * dt,
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075),
                 recording=Recording(bodies=(1,), sample_interval=n_steps * dt / 10), name="long-pair")


@pytest.mark.parametrize("engine,n_steps", [
    pytest.param("liggghts", 4_000_000, marks=pytest.mark.liggghts),
    pytest.param("lammps", 4_000_000, marks=pytest.mark.lammps),
    pytest.param("yade", 400_000, marks=pytest.mark.yade),
])
def test_a_real_engine_reports_its_progress_while_it_runs(tmp_path, caplog, quick_polls, engine, n_steps):
    eng = get_engine(engine, closest=True, progress=False)
    if not eng.info().available:
        pytest.skip(eng.info().reason)
    with caplog.at_level(logging.INFO):
        result = eng.run(long_pair(n_steps), tmp_path / "w")
    assert result.metadata["steps"] == n_steps
    lines = progress_lines(caplog)
    assert len(lines) >= 2, [r.getMessage() for r in caplog.records]
    steps = [x["step"] for x in lines]
    assert steps == sorted(set(steps)) and steps[-1] <= n_steps
    assert all(x["step"] % progress_every(n_steps) == 0 and x["rate"] > 0 for x in lines)
    log = next(p for p in (tmp_path / "w").iterdir() if p.suffix == ".log")
    assert PARSERS[engine](log.read_text(errors="replace")) == n_steps


def test_the_stored_logs_are_real_runs_with_the_adapters_cadence():
    """The thermo cadence the LAMMPS-family inputs ask for, as the stored logs were made."""
    for name in ("liggghts", "lammps"):
        text = (DATA / f"{name}.log").read_text()
        assert f"thermo {progress_every(STORED_STEPS)}" in text and "flush yes" in text


def test_the_cadence_is_one_percent_and_at_most_2000_steps():
    assert [progress_every(n) for n in (1, 40, 400, 30_000, 200_000, 10**6)] == [1, 1, 4, 300, 2000, 2000]


def test_how_progress_is_shown_is_part_of_no_engine_fingerprint():
    """Tuning the progress code never invalidates a cache: adapters/progress.py is in no engine's sources."""
    from adapters.identity import COMMON_SOURCES, _files

    module = Path(progress.__file__).resolve()
    for name in ("reference", "liggghts", "lammps", "yade"):
        files = {Path(f).resolve() for f in _files(tuple(get_engine(name).source_paths()) + COMMON_SOURCES)}
        assert module not in files and files


# ------------------------------------------------------------------------------------- progress that moves
def test_the_first_line_comes_after_a_few_seconds_then_the_usual_cadence(tmp_path, caplog, monkeypatch):
    """A run shorter than LOG_EVERY used to show no line at all; now one after FIRST_LINE s (here 0.3 s of a
    1.6 s fake run), and the next only LOG_EVERY s later (here never)."""
    monkeypatch.setattr(progress, "POLL", 0.05)
    monkeypatch.setattr(progress, "FIRST_LINE", 0.3)
    monkeypatch.setattr(progress, "LOG_EVERY", 100.0)
    header, body = FAKES["liggghts"]
    binary = fake(tmp_path, "liggghts", body, header)
    with caplog.at_level(logging.INFO), pytest.raises(EngineError):
        get_engine("liggghts", binary=binary, timeout=30, progress=False).run(pair(), tmp_path / "w")
    lines = progress_lines(caplog)
    assert len(lines) == 1 and 4 <= lines[0]["step"] < 40, [r.getMessage() for r in caplog.records]


def test_the_line_buffering_environment_is_stdbufs(tmp_path):
    import os
    import shutil

    env = progress.line_buffered_env()
    if shutil.which("stdbuf") is None:
        assert env == {}
        return
    assert env["_STDBUF_O"] == "L" and "libstdbuf" in env["LD_PRELOAD"]
    # a C-stdio program writing to a file under it flushes at each newline: the first line is there at once
    out = tmp_path / "out"
    script = 'BEGIN { print "first"; system("sleep 2"); print "second" }'
    with open(out, "wb") as fh:
        proc = subprocess.Popen(["awk", script], stdout=fh, env={**os.environ, **env})
        try:
            deadline = time.monotonic() + 1.5
            while time.monotonic() < deadline and not out.read_bytes():
                time.sleep(0.05)
            assert out.read_bytes() == b"first\n"
        finally:
            proc.wait(timeout=10)
    assert out.read_bytes() == b"first\nsecond\n"


def test_the_closest_model_warning_is_given_once_per_engine_and_model(caplog):
    from adapters.lammps_family import engine as family

    family._WARNED_CLOSEST.clear()
    logger = logging.getLogger("adapters.liggghts")
    with caplog.at_level(logging.DEBUG, logger="adapters.liggghts"):
        for _ in range(8):                                   # eight branches of one sweep
            family._warn_closest_once(logger, "liggghts", ["coulomb_cap: total -> elastic"])
        family._warn_closest_once(logger, "lammps", ["coulomb_cap: total -> elastic"])
        family._warn_closest_once(logger, "liggghts", ["damping_end: free -> clamped"])
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warned == ["liggghts ran the closest contact model: coulomb_cap: total -> elastic",
                      "lammps ran the closest contact model: coulomb_cap: total -> elastic",
                      "liggghts ran the closest contact model: damping_end: free -> clamped"]
    assert sum(r.levelno == logging.DEBUG for r in caplog.records) == 7


def lattice_pile(n_side: int, n_steps: int) -> Scene:
    """n_side³ grains on a cubic lattice falling onto a floor, periodic in x and y: many particles per step,
    so the thermo rows come slowly (a 4 kB block of them takes most of the run)."""
    from adapters.scene import Plane

    r, gap, dt = 0.005, 0.0125, 1e-5
    g = (np.arange(n_side) + 0.5) * gap
    pos = np.column_stack([a.ravel() for a in np.meshgrid(g, g, g, indexing="ij")])
    side = n_side * gap
    return Scene((Material(1e7, 0.3, 2500.0, restitution=0.5),), Particles(pos, np.full(len(pos), r)),
                 Domain((0.0, 0.0, 0.0), (side, side, 2 * side), periodic=(True, True, False)), dt=dt,
                 duration=n_steps * dt, gravity=(0.0, 0.0, -9.81), planes=(Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),),
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075), name="lattice-pile")


@pytest.mark.liggghts
def test_a_liggghts_run_of_seconds_shows_its_progress_as_it_goes(tmp_path, caplog, quick_polls):
    """1728 grains × 40 000 steps (≈ 10–20 s): block-buffered, every row reached the log at the end in one or
    two 4 kB blocks; line-buffered, the rows come as they are printed."""
    eng = get_engine("liggghts", closest=True, progress=False)
    if not eng.info().available:
        pytest.skip(eng.info().reason)
    seen = []

    class Clock(logging.Handler):
        def emit(self, record):
            if record.name == "reference_engine.progress" and LINE.match(record.getMessage()):
                seen.append(time.perf_counter())

    handler = Clock()
    logging.getLogger("reference_engine.progress").addHandler(handler)
    try:
        start = time.perf_counter()
        with caplog.at_level(logging.INFO):
            result = eng.run(lattice_pile(12, 40_000), tmp_path / "w")
        wall = time.perf_counter() - start
    finally:
        logging.getLogger("reference_engine.progress").removeHandler(handler)
    steps = [x["step"] for x in progress_lines(caplog)]
    assert result.metadata["steps"] == 40_000 and len(steps) >= 3, steps
    assert steps == sorted(set(steps))
    # the updates are spread over the run, not bunched at its end: one in its first half
    assert seen[0] - start < 0.5 * wall, (seen[0] - start, wall)
