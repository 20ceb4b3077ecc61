"""ReferenceEngine checkpoints: a run that finds its own checkpoint resumes from it with the bits of the
uninterrupted run; a damaged or foreign one is refused (logged, file and why) and the run falls back to the
previous good one or starts from scratch; checkpoint options are not part of the engine's identity."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from adapters.checkpoints import KEEP, CheckpointDirectory
from adapters.errors import EngineTimeout
from adapters.reference import ReferenceEngine

from test_reference_threads import small_bed


def scene():
    return small_bed().with_changes(duration=0.01)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted run, without checkpoints."""
    return ReferenceEngine(progress=False).run(scene(), tmp_path_factory.mktemp("whole"))


def checkpointed(tmp_path, **options):
    """A run writing a checkpoint at every sample (the last two are kept): what a run killed late leaves."""
    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", checkpoint_every=1e-9, **options)
    return engine, engine.run(scene(), tmp_path / "first")


def assert_same(a, b):
    np.testing.assert_array_equal(a.timeseries.to_numpy(), b.timeseries.to_numpy())
    assert list(a.timeseries.columns) == list(b.timeseries.columns)
    for k in ("final_positions", "final_velocities", "final_angular_velocities"):
        np.testing.assert_array_equal(a.snapshots[k], b.snapshots[k], err_msg=k)


def test_a_run_resumes_from_its_last_checkpoint_with_the_same_bits(tmp_path, whole, caplog):
    engine, first = checkpointed(tmp_path)
    assert_same(whole, first)                          # writing checkpoints changes nothing
    files = engine.checkpoints(scene()).files()
    assert len(files) == KEEP
    steps = [int(f.name[5:-4]) for f in files]
    assert 0 < steps[0] < steps[1] < scene().n_steps
    caplog.set_level(logging.INFO, logger="adapters.checkpoints")
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run(scene(), tmp_path / "again")
    assert f"resuming ckpt from step {steps[1]} of {scene().n_steps}" in caplog.text
    assert again.metadata["resumed_from"] == steps[1] and whole.metadata["resumed_from"] == 0
    assert_same(whole, again)


@pytest.mark.parametrize("damage", ["truncated", "flipped"])
def test_a_damaged_newest_checkpoint_falls_back_to_the_one_before(tmp_path, whole, caplog, damage):
    engine, _ = checkpointed(tmp_path)
    older, newest = engine.checkpoints(scene()).files()
    data = bytearray(newest.read_bytes())
    if damage == "truncated":
        data = data[: len(data) - 1000]
    else:
        data[len(data) // 2: len(data) // 2 + 4] = b"\xff\x00\xff\x00"
    newest.write_bytes(bytes(data))
    caplog.set_level(logging.INFO, logger="adapters.checkpoints")
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run(scene(), tmp_path / "again")
    assert f"checkpoint {newest} refused" in caplog.text
    assert again.metadata["resumed_from"] == int(older.name[5:-4])
    assert_same(whole, again)
    assert newest.with_name(newest.name + ".refused").exists()     # never tried again


def test_all_checkpoints_damaged_runs_from_scratch(tmp_path, whole, caplog):
    engine, _ = checkpointed(tmp_path)
    for f in engine.checkpoints(scene()).files():
        f.write_bytes(f.read_bytes()[:100])
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run(scene(), tmp_path / "again")
    assert caplog.text.count("refused") == KEEP
    assert again.metadata["resumed_from"] == 0
    assert_same(whole, again)


def test_a_checkpoint_of_another_run_is_refused(tmp_path, caplog):
    engine, _ = checkpointed(tmp_path)
    other = scene().with_changes(duration=0.012)           # another scene: another owner
    fresh = ReferenceEngine(progress=False).run(other, tmp_path / "fresh")
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run(other, tmp_path / "again")
    assert "made for another run (scene_hash differ)" in caplog.text
    assert again.metadata["resumed_from"] == 0
    assert_same(fresh, again)
    # another thread count is another owner too (its pair order sums forces in another order)
    caplog.clear()
    engine, _ = checkpointed(tmp_path / "t")
    ReferenceEngine(progress=False, threads=2, checkpoint_dir=tmp_path / "t" / "ckpt").run(scene(), tmp_path / "t2")
    assert "differ)" in caplog.text and "threads" in caplog.text


def test_checkpoint_options_leave_the_identity_alone(tmp_path):
    plain = ReferenceEngine().identity()
    assert ReferenceEngine(checkpoint_dir=tmp_path, checkpoint_every=5).identity() == plain
    with pytest.raises(ValueError, match="checkpoint_every = -1"):
        ReferenceEngine(checkpoint_every=-1)


def test_a_resumed_run_keeps_the_time_it_had_used_against_its_timeout(tmp_path):
    """The timeout counts from the first sample over every attempt: a checkpoint that had used 1000 s of a
    500 s timeout times out at the first sample after resuming."""
    engine, _ = checkpointed(tmp_path)
    store = engine.checkpoints(scene())
    state = store.latest()
    state.sampling_time = 1000.0
    store.save(state)
    with pytest.raises(EngineTimeout, match="timed out after 500 s"):
        ReferenceEngine(progress=False, timeout=500, checkpoint_dir=tmp_path / "ckpt").run(scene(), tmp_path / "late")
    # from scratch, the same timeout is far away
    ReferenceEngine(progress=False, timeout=500).run(scene(), tmp_path / "fresh")


def test_only_the_last_two_are_kept_and_leftovers_are_removed(tmp_path):
    engine, _ = checkpointed(tmp_path)
    store = engine.checkpoints(scene())
    state = store.latest()
    (store.path / f".step-{state.step:012d}.npz.abc.tmp").write_bytes(b"half")
    for k in range(3):
        state.step += 1
        store.save(state)
    assert [int(f.name[5:-4]) for f in store.files()] == [state.step - 1, state.step]
    assert store.latest().step == state.step
    assert not list(store.path.glob(".*.tmp"))
    assert isinstance(store, CheckpointDirectory)
    store.remove()
    assert not store.path.exists()


# ------------------------------------------------------------------ a run started from another run's state
def _split(tmp_path, cut_samples=4, threads=1):
    """The state of ``scene()`` at ``cut_samples`` samples, kept in memory by run_from (the run goes one
    sample further, since no state is handed out at a run's last step)."""
    sc = scene()
    k = cut_samples * sc.sample_every
    engine = ReferenceEngine(progress=False, threads=threads)
    _, kept = engine.run_from(sc.with_changes(duration=(k + sc.sample_every) * sc.dt), tmp_path / "chain",
                              keep_steps=[k])
    return sc, k, kept[k]


def test_a_run_started_from_a_kept_state_continues_bit_for_bit(tmp_path, whole):
    from adapters.reference import scene_at

    sc, k, state = _split(tmp_path)
    assert state.step == k and state.history is not None and np.abs(state.history).max() > 0   # springs loaded
    rest = scene_at(sc, state, duration=(sc.n_steps - k) * sc.dt)
    branch, _ = ReferenceEngine(progress=False).run_from(rest, tmp_path / "branch", start=state)
    cut = k // sc.sample_every
    tail = whole.timeseries.iloc[cut:].reset_index(drop=True)
    np.testing.assert_array_equal(branch.timeseries.drop(columns="time").to_numpy(),
                                  tail.drop(columns="time").to_numpy())
    np.testing.assert_allclose(branch.timeseries["time"] + k * sc.dt, tail["time"], rtol=0, atol=1e-12)
    for name in ("final_positions", "final_velocities", "final_angular_velocities"):
        np.testing.assert_array_equal(branch.snapshots[name], whole.snapshots[name], err_msg=name)
    # the same state without its contact history (zero springs, a fresh list): another trajectory
    reset = ReferenceEngine(progress=False).run(rest, tmp_path / "reset")
    assert not np.array_equal(reset.snapshots["final_velocities"], whole.snapshots["final_velocities"])


def test_a_started_run_with_another_contact_model_carries_the_springs(tmp_path):
    """YADE's twist of the springs (twist_rotation) is a small change of law: started from one state with
    its springs, the two runs begin together and part slowly (started_state)."""
    import dataclasses

    from adapters.reference import scene_at, simulate_options, started_state, system_from_scene

    sc, k, state = _split(tmp_path)
    rest = scene_at(sc, state, duration=10 * sc.dt * sc.sample_every)
    twisted = rest.with_changes(contact_model=dataclasses.replace(sc.contact_model, twist_rotation=True))
    other, _ = ReferenceEngine(progress=False).run_from(twisted, tmp_path / "other", start=state)
    same, _ = ReferenceEngine(progress=False).run_from(rest, tmp_path / "same", start=state)
    a, b = other.timeseries.drop(columns="time").to_numpy(), same.timeseries.drop(columns="time").to_numpy()
    assert not np.array_equal(a, b)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-3, atol=1e-3 * np.abs(b[0]).max())
    system = system_from_scene(twisted)
    begun = started_state(system, state, simulate_options(twisted, system, 1))
    assert begun.step == 0 and begun.rows == [] and begun.options["n_steps"] == twisted.n_steps
    assert begun.system != state.system
    for name in ("history", "pair_i", "force", "built_at"):                # the springs carried as they were
        np.testing.assert_array_equal(getattr(begun, name), getattr(state, name), err_msg=name)


def test_run_from_refuses_a_start_state_of_other_threads_and_keep_steps_out_of_the_run(tmp_path):
    from adapters.errors import EngineError
    from adapters.reference import scene_at

    sc, k, state = _split(tmp_path)
    rest = scene_at(sc, state, duration=5 * sc.dt * sc.sample_every)
    with pytest.raises((EngineError, ValueError), match="ordered for 1 threads"):
        ReferenceEngine(progress=False, threads=2).run_from(rest, tmp_path / "t2", start=state)
    with pytest.raises(ValueError, match="keep_steps = 1 … 500: must lie in 1 … 499"):
        ReferenceEngine(progress=False).run_from(sc.with_changes(duration=500 * sc.dt), tmp_path / "k",
                                                 keep_steps=[1, 500])


# ------------------------------------------------------------------ disk faults and stop requests
def _failing_writes(monkeypatch, fail_from: int, code: int):
    """``adapters.checkpoints.atomic_write_bytes`` failing with ``code`` from the ``fail_from``-th call on
    (0: every call), as a full or read-only disk fails it; returns the list of attempted paths."""
    import errno as _errno  # noqa: F401  (codes come from the caller)
    import os

    import adapters.checkpoints as ck

    real, tried = ck.atomic_write_bytes, []

    def write(path, data):
        tried.append(path)
        if len(tried) > fail_from:
            raise OSError(code, os.strerror(code))
        real(path, data)
    monkeypatch.setattr(ck, "atomic_write_bytes", write)
    return tried


@pytest.mark.parametrize("code", ["ENOSPC", "EROFS"])
def test_a_checkpoint_the_disk_refuses_is_skipped_with_a_warning_and_the_run_goes_on(tmp_path, whole, caplog,
                                                                                     monkeypatch, code):
    import errno

    tried = _failing_writes(monkeypatch, 2, getattr(errno, code))
    caplog.set_level(logging.WARNING, logger="adapters.checkpoints")
    engine, run = checkpointed(tmp_path)
    assert_same(whole, run)                           # the run finished, with the bits of the plain run
    failed = tried[2:]
    assert failed, "no checkpoint write failed: the test did not test"
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == len(failed)               # one line per skipped checkpoint, naming its file
    assert str(failed[0]) in warnings[0] and "not written" in warnings[0] and "the run goes on" in warnings[0]
    # the two good checkpoints are kept (a failed write never prunes) and still resume the run
    assert engine.checkpoints(scene()).files() == tried[:2]
    monkeypatch.undo()
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run(scene(), tmp_path / "again")
    assert again.metadata["resumed_from"] == int(tried[1].name[5:-4])
    assert_same(whole, again)


def test_a_stop_request_checkpoints_the_run_at_its_next_step_boundary(tmp_path, whole):
    """request_stop (what a sweep's pool worker does on SIGTERM): the run writes its state and raises
    RunInterrupted, naming the checkpoint; a rerun resumes from that state with the uninterrupted bits."""
    from adapters import checkpoints as ck

    sc = scene()
    stop_at = 3 * sc.sample_every

    def ask(system, samples):                        # stands in for the signal arriving mid-run
        if len(samples) * sc.sample_every == stop_at:
            assert ck.request_stop() and not ck.request_stop()     # asked once; a second ask is refused
        return ""

    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", stop_if=ask)
    with pytest.raises(ck.RunInterrupted) as info:
        engine.run(sc, tmp_path / "first")
    assert info.value.step == stop_at and info.value.checkpoint == tmp_path / "ckpt" / f"step-{stop_at:012d}.npz"
    assert info.value.checkpoint.exists() and not ck.stop_requested() and not ck.request_stop()  # no run now
    # the same engine (its stop_if is part of its identity, so of the checkpoint's owner); past stop_at it
    # asks nothing more
    again = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", stop_if=ask).run(sc, tmp_path / "again")
    assert again.metadata["resumed_from"] == stop_at
    assert_same(whole, again)


def test_a_stop_request_without_checkpoints_still_stops_the_run(tmp_path):
    from adapters import checkpoints as ck

    sc = scene()
    engine = ReferenceEngine(progress=False, stop_if=lambda system, samples: (ck.request_stop(), "")[1])
    with pytest.raises(ck.RunInterrupted, match="no checkpoint written") as info:
        engine.run(sc, tmp_path / "first")
    assert info.value.step == sc.sample_every and info.value.checkpoint is None


# ------------------------------------------------------ run_from's kept states on disk: a killed chain resumes
KEPT_STEPS = [100, 250, 400]                  # of scene()'s 500 steps (samples every 50)
STATE_FIELDS = ("pos", "vel", "omega", "images", "force", "torque", "contacts", "pair_i", "pair_j", "blocks",
                "history", "built_at", "plane_history")


class Killed(Exception):
    """What a kill looks like to the test: the run ends mid-way, after a checkpoint."""


@pytest.fixture(scope="module")
def kept_whole(tmp_path_factory):
    """run_from of scene() keeping KEPT_STEPS in memory (no checkpoint directory): the uninterrupted chain."""
    return ReferenceEngine(progress=False).run_from(scene(), tmp_path_factory.mktemp("kept"), keep_steps=KEPT_STEPS)


def assert_same_state(a, b):
    assert a.step == b.step and a.rows == b.rows
    for name in STATE_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
            assert x.dtype == y.dtype, name


def killed_chain(tmp_path, monkeypatch, after: int):
    """run_from with a checkpoint directory, killed right after its first periodic checkpoint at or past
    step ``after``."""
    real = CheckpointDirectory.save

    def save(self, state):
        path = real(self, state)
        if state.step >= after:
            raise Killed(state.step)
        return path

    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", checkpoint_every=1e-9)
    with monkeypatch.context() as m:
        m.setattr(CheckpointDirectory, "save", save)
        with pytest.raises(Killed):
            engine.run_from(scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    return engine


def test_a_killed_chain_resumes_and_returns_every_kept_state_bit_for_bit(tmp_path, monkeypatch, kept_whole):
    whole, states = kept_whole
    engine = killed_chain(tmp_path, monkeypatch, after=300)
    kept_dir = tmp_path / "ckpt" / "kept"
    assert sorted(p.name for p in kept_dir.iterdir()) == ["step-000000000100.npz", "step-000000000250.npz"]
    again, resumed = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run_from(
        scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    assert again.metadata["resumed_from"] >= 300          # 100 and 250 were read back, not recomputed
    assert sorted(resumed) == KEPT_STEPS
    for step in KEPT_STEPS:
        assert_same_state(resumed[step], states[step])
    assert_same(whole, again)
    # a rerun of the finished chain resumes from its last kept state and hands out the same states
    third, once_more = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run_from(
        scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    assert third.metadata["resumed_from"] >= 400
    for step in KEPT_STEPS:
        assert_same_state(once_more[step], states[step])
    assert engine.checkpoints(scene()).path == tmp_path / "ckpt"


def test_a_damaged_kept_state_is_recomputed_never_used(tmp_path, monkeypatch, kept_whole, caplog):
    whole, states = kept_whole
    killed_chain(tmp_path, monkeypatch, after=450)
    damaged = tmp_path / "ckpt" / "kept" / "step-000000000250.npz"
    data = bytearray(damaged.read_bytes())
    data[len(data) // 2: len(data) // 2 + 4] = b"\xff\x00\xff\x00"
    damaged.write_bytes(bytes(data))
    caplog.set_level(logging.INFO)
    again, resumed = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt").run_from(
        scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    assert f"kept state {damaged} refused: " in caplog.text and "recomputing it" in caplog.text
    assert again.metadata["resumed_from"] == 100          # from the kept state before it, not a later checkpoint
    assert damaged.with_name(damaged.name + ".refused").exists() and damaged.exists()   # rewritten
    for step in KEPT_STEPS:
        assert_same_state(resumed[step], states[step])
    assert_same(whole, again)


def test_kept_states_of_another_start_are_not_resumed(tmp_path, kept_whole):
    """The owner identity of a started chain holds a digest of its start state: the scene's hash does not
    cover the springs it starts from."""
    import dataclasses

    from adapters.reference import scene_at, state_digest

    _, states = kept_whole
    start = states[100]
    rest = scene_at(scene(), start, duration=300 * scene().dt)
    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt")
    _, first = engine.run_from(rest, tmp_path / "a", start=start, keep_steps=[100])
    springless = dataclasses.replace(start, history=np.zeros_like(start.history))
    assert state_digest(springless) != state_digest(start)
    assert state_digest(dataclasses.replace(start, wall_time=5.0)) == state_digest(start)
    res, other = engine.run_from(rest, tmp_path / "b", start=springless, keep_steps=[100])
    assert res.metadata["resumed_from"] == 0               # another owner: its kept files are not this run's
    assert not np.array_equal(other[100].vel, first[100].vel)


def test_a_chain_stopped_on_request_checkpoints_and_resumes(tmp_path, monkeypatch, kept_whole):
    """A pool worker's SIGTERM (request_stop) during run_from: the next step boundary writes a checkpoint
    and raises RunInterrupted naming it; the rerun resumes there with the kept states of the whole run."""
    import reference_engine.checkpoint as rc

    from adapters.checkpoints import RunInterrupted, request_stop

    whole, states = kept_whole
    real = rc.encode

    def encode(state, identity):
        if state.step == 250:
            assert request_stop()
        return real(state, identity)

    engine = ReferenceEngine(progress=False, checkpoint_dir=tmp_path / "ckpt", checkpoint_every=0)
    with monkeypatch.context() as m:
        m.setattr(rc, "encode", encode)
        with pytest.raises(RunInterrupted) as stop:
            engine.run_from(scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    assert stop.value.step == 300 and stop.value.checkpoint == tmp_path / "ckpt" / "step-000000000300.npz"
    again, resumed = engine.run_from(scene(), tmp_path / "chain", keep_steps=KEPT_STEPS)
    assert again.metadata["resumed_from"] == 300
    for step in KEPT_STEPS:
        assert_same_state(resumed[step], states[step])
    assert_same(whole, again)
