"""Fault injection with fake engine binaries (shell scripts given as ``binary=``): engines that hang, exit 1,
print garbage, die part-way or write NaN.  Each must end in the right typed error, quickly, leaving no
process behind.  No real engine needed; each test takes a few seconds at most."""
from __future__ import annotations

import os
import shutil
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from adapters import get_engine
from adapters.errors import EngineDiverged, EngineError, EngineInputMismatch, EngineTimeout, EngineUnavailable
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene

DATA = Path(__file__).parent / "data"
YADE_RUN = DATA / "yade" / "collision_e05"
LIGGGHTS = DATA / "liggghts"
YADE_VERSION = "Yade version: 2023.02a"
LIGGGHTS_HEADER = "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit unknown)"


def fake(tmp_path: Path, name: str, body: str, header: str) -> str:
    """An executable that prints ``header`` when asked for its version (``--version`` for YADE, the
    ``-in /dev/null`` probe for LIGGGHTS) and otherwise runs ``body`` (sh) in the work directory."""
    path = tmp_path / "bin" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(f"""\
        #!/bin/sh
        case "$*" in
          *--version*|*"-in /dev/null"*) echo '{header}'; exit 0;;
        esac
        """) + textwrap.dedent(body))
    path.chmod(0o755)
    return str(path)


def pair() -> Scene:
    r = 0.025
    return Scene((Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                           velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 Domain((-0.1,) * 3, (0.1,) * 3), dt=1e-5, duration=4e-4,
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075),
                 recording=Recording(bodies=(1,), body_states=True, sample_interval=4e-5))


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


HANG = """\
    sleep 300 &
    echo $! > child.pid
    echo "started"
    wait
    """


@pytest.mark.parametrize("engine,header", [("yade", YADE_VERSION), ("liggghts", LIGGGHTS_HEADER)])
def test_a_hanging_engine_times_out_and_its_whole_process_group_dies(tmp_path, engine, header):
    binary = fake(tmp_path, engine, HANG, header)
    work = tmp_path / "w"
    start = time.monotonic()
    with pytest.raises(EngineTimeout, match=r"timed out after 1\.5 s") as err:
        get_engine(engine, binary=binary, timeout=1.5).run(pair(), work)
    assert time.monotonic() - start < 1.5 + 5.0          # timeout + SIGTERM grace + slack
    assert err.value.timeout == 1.5 and err.value.workdir == work
    child = int((work / "child.pid").read_text())
    deadline = time.monotonic() + 3
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(child), "the engine's child process survived the timeout"


@pytest.mark.parametrize("engine,header", [("yade", YADE_VERSION), ("liggghts", LIGGGHTS_HEADER)])
def test_an_engine_that_exits_1_is_an_engine_error_with_its_log(tmp_path, engine, header):
    binary = fake(tmp_path, engine, 'echo "Segmentation fault in the solver"\nexit 1\n', header)
    with pytest.raises(EngineError, match="exited with status 1") as err:
        get_engine(engine, binary=binary, timeout=10).run(pair(), tmp_path / "w")
    assert type(err.value) is EngineError
    assert "Segmentation fault in the solver" in err.value.log_tail


@pytest.mark.parametrize("engine,header,garbage", [
    ("yade", YADE_VERSION, 'echo "DONE lots" > DONE\necho "step,kinetic_energy\\n1,2" > timeseries.csv\n'),
    ("liggghts", LIGGGHTS_HEADER, 'echo "$(head -c 300 /dev/urandom | base64)"\n'),
])
def test_an_engine_that_prints_garbage_is_an_engine_error(tmp_path, engine, header, garbage):
    binary = fake(tmp_path, engine, garbage, header)
    with pytest.raises(EngineError) as err:
        get_engine(engine, binary=binary, timeout=10).run(pair(), tmp_path / "w")
    # not a timeout or a blow-up: a run that finished nothing, or (LAMMPS family) a log showing no simulation
    # box, which the adapter refuses before reading anything (adapters/lammps_family/parse.py)
    assert type(err.value) in (EngineError, EngineInputMismatch)
    assert ("did not finish" in str(err.value) or "atoms" in str(err.value)
            or "reported no simulation box" in str(err.value))


def test_an_engine_that_dies_part_way_is_an_engine_error(tmp_path):
    """YADE killed after writing half its samples: the status names the signal, nothing is parsed."""
    half = "".join((YADE_RUN / "timeseries.csv").read_text().splitlines(keepends=True)[:7])
    (tmp_path / "half.csv").write_text(half)
    binary = fake(tmp_path, "yade", f"cp {tmp_path / 'half.csv'} timeseries.csv\nkill -9 $$\n", YADE_VERSION)
    with pytest.raises(EngineError, match=r"exited with status -9"):
        get_engine("yade", binary=binary, timeout=10).run(pair(), tmp_path / "w")


def test_yade_writing_nan_is_engine_diverged(tmp_path):
    """The stored YADE run replayed with one force turned into nan."""
    scene = Scene.load(YADE_RUN / "scene")
    rows = (YADE_RUN / "timeseries.csv").read_text().splitlines()
    header = rows[0].split(",")
    k = header.index("fx_0")
    fields = rows[5].split(",")
    fields[k] = "nan"
    rows[5] = ",".join(fields)
    src = tmp_path / "src"
    shutil.copytree(YADE_RUN, src, ignore=shutil.ignore_patterns("scene", "params.json"))
    (src / "timeseries.csv").write_text("\n".join(rows) + "\n")
    binary = fake(tmp_path, "yade", f"cp {src}/DONE {src}/timeseries.csv {src}/contacts.json {src}/snapshots.npz .\n",
                  YADE_VERSION)
    with pytest.raises(EngineDiverged, match=r"non-finite values \(nan/inf\) in \['fx_0'\]"):
        get_engine("yade", binary=binary, timeout=10).run(scene, tmp_path / "w")


def _liggghts_replay(tmp_path: Path, corrupt) -> str:
    """A fake LIGGGHTS replaying the stored collision run (tests/adapters/data/liggghts), its body file
    passed through ``corrupt``."""
    from adapters.liggghts import inputs

    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(LIGGGHTS / "collision_global.txt", src / inputs.GLOBAL_OUTPUT)
    shutil.copy(LIGGGHTS / "collision_snapshots.dump", src / inputs.SNAPSHOT_OUTPUT)
    shutil.copy(LIGGGHTS / "collision_final.dump", src / inputs.FINAL_OUTPUT)
    (src / inputs.body_output_name(1)).write_text(corrupt((LIGGGHTS / "collision_body_1.txt").read_text()))
    return fake(tmp_path, "liggghts", f"cp {src}/* .\ncat {LIGGGHTS / 'collision.log'}\n", LIGGGHTS_HEADER)


def _stored_liggghts_scene() -> Scene:
    r, dt = 0.025, 1e-5
    return Scene(materials=(Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                                     velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=dt, duration=40 * dt,
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075),
                 recording=Recording(bodies=(1,), body_states=True, sample_interval=4 * dt,
                                     snapshot_interval=20 * dt))


def test_liggghts_replay_is_a_valid_run(tmp_path):
    """The replay itself passes, so the NaN test below fails on the NaN alone."""
    result = get_engine("liggghts", binary=_liggghts_replay(tmp_path, lambda t: t), timeout=10).run(
        _stored_liggghts_scene(), tmp_path / "w")
    assert result.metadata["complete"] and np.isfinite(result.timeseries["fx_1"]).all()


@pytest.mark.parametrize("token", ["nan", "inf", "-nan"])
def test_liggghts_writing_nan_is_engine_diverged(tmp_path, token):
    def corrupt(text):
        lines = text.splitlines()
        fields = lines[3].split()
        fields[1] = token                                    # fx of the recorded body
        lines[3] = " ".join(fields)
        return "\n".join(lines) + "\n"

    with pytest.raises(EngineDiverged, match=r"non-finite fx_1"):
        get_engine("liggghts", binary=_liggghts_replay(tmp_path, corrupt), timeout=10).run(
            _stored_liggghts_scene(), tmp_path / "w")


@pytest.mark.parametrize("engine", ["yade", "liggghts"])
def test_a_missing_or_unrunnable_binary_is_unavailable(tmp_path, engine):
    with pytest.raises(EngineUnavailable):
        get_engine(engine, binary=str(tmp_path / "nowhere")).run(pair(), tmp_path / "w")
    script = tmp_path / "not-executable"
    script.write_text("#!/bin/sh\n")
    assert not get_engine(engine, binary=str(script)).info().available


def test_the_reference_engine_times_out_too(tmp_path):
    """In-process: the timeout is checked at every sample (a 2-grain run of 10⁷ steps — ≥ 10 s at the
    kernel's fastest — with a limit of 1 s)."""
    scene = pair().with_changes(duration=100.0, recording=Recording(sample_interval=1e-3))
    start = time.monotonic()
    with pytest.raises(EngineTimeout, match=r"reference engine timed out after 1 s at step \d+ of 10000000"):
        get_engine("reference", timeout=1.0, progress=False).run(scene, tmp_path / "w")
    assert time.monotonic() - start < 60                 # first use may compile the kernels


def test_default_timeout_grows_with_the_work(tmp_path):
    small, big = pair(), pair().with_changes(duration=40.0)
    for name in ("reference", "yade", "liggghts"):
        engine = get_engine(name)
        assert engine.run_timeout(small) == pytest.approx(engine.TIMEOUT_FLOOR + small.n_steps * 2 / engine.MIN_SPEED)
        assert engine.run_timeout(big) > engine.run_timeout(small)
        assert get_engine(name, timeout=7.0).run_timeout(big) == 7.0


def test_a_scene_too_big_for_memory_is_refused_before_anything_runs(tmp_path):
    from adapters.errors import SceneNotSupported

    scene = pair().with_changes(duration=4e-4)
    for name in ("reference", "yade", "liggghts"):
        engine = get_engine(name)
        need = engine.memory_estimate(scene)
        assert need > 2 * engine.BYTES_PER_PARTICLE
        with pytest.raises(SceneNotSupported, match=rf"needs about .* GB on the {name} engine .* GB are available"):
            engine.check_memory(scene, available=need / 2)
        engine.check_memory(scene, available=need * 2)
    many_samples = pair().with_changes(duration=1e6 * 1e-5 * 100, recording=Recording(bodies=(0, 1), body_states=True))
    assert get_engine("reference").memory_estimate(many_samples) > 1e11      # 1e8 samples × 29 columns
    with pytest.raises(SceneNotSupported, match="needs about"):
        get_engine("reference").run(many_samples, tmp_path / "w")
    assert not (tmp_path / "w").exists()


_ASKED: list = []


def _ask_once_at_third_sample(system, samples):
    """A stop request at the third sample of the first run only (a module function: stop_if is part of the
    engine's identity, so of its checkpoints' owner)."""
    from adapters import checkpoints as ck

    if len(samples) == 3 and not _ASKED:
        _ASKED.append(ck.request_stop())
    return ""


def test_a_stop_whose_checkpoint_the_disk_refuses_names_the_newest_one_written(tmp_path, monkeypatch, caplog):
    """Disk full after the first checkpoint, then a stop request (a sweep's SIGTERM): the run still stops,
    with one warning for the refused write, and RunInterrupted names the earlier checkpoint, which resumes it."""
    import errno
    import logging

    from adapters import checkpoints as ck
    from adapters.reference import ReferenceEngine

    scene = pair().with_changes(duration=0.05, recording=Recording(sample_interval=1e-3))
    real, written = ck.atomic_write_bytes, []

    def write(path, data):
        if written:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        written.append(Path(path))
        real(path, data)

    monkeypatch.setattr(ck, "atomic_write_bytes", write)
    _ASKED.clear()
    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", checkpoint_every=1e-9,
                             stop_if=_ask_once_at_third_sample)
    with caplog.at_level(logging.WARNING, logger="adapters.checkpoints"), pytest.raises(ck.RunInterrupted) as info:
        engine.run(scene, tmp_path / "first")
    assert _ASKED == [True] and info.value.step == 3 * scene.sample_every
    assert info.value.checkpoint == written[0] and written[0].exists()      # not the refused one at the stop
    assert any("not written" in r.getMessage() and "No space left on device" in r.getMessage()
               for r in caplog.records)
    monkeypatch.undo()
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", stop_if=_ask_once_at_third_sample)
    result = again.run(scene, tmp_path / "again")
    assert result.metadata["resumed_from"] == int(written[0].name[5:-4]) > 0
    assert result.metadata["steps"] == scene.n_steps
