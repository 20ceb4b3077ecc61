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
