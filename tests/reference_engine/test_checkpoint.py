"""Checkpoint and resume: N steps in one go and N/2 steps + save + load into a NEW System + N/2 steps give the
same bits (rows, snapshots, final state, tangential and plane history, pair order)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference_engine import contact
from reference_engine.checkpoint import (Checkpointing, CheckpointMismatch, DamagedCheckpoint, RunState, decode,
                                         encode)
from reference_engine.simulation import make_system, simulate

from packings import SPACING

FREE, FROZEN, KINEMATIC = 0, 1, 2
STEPS, SAMPLE = 3000, 40
IDENTITY = {"scene": "test-bed", "engine": "reference test"}


def bed(variant: str):
    """A loose bed periodic in x and y on a floor plane: 48 grains, one frozen and one kinematic grain
    driven through it (across the periodic x boundary), so that the list is rebuilt every few dozen steps.  ``variant``:
    frictional (friction, rotation, damping, tangential damping), frictionless, elastic (friction, no damping)."""
    rng = np.random.default_rng(11)
    a = SPACING
    idx = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(3), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.02 * a, 0.02 * a, idx.shape)
    radius = rng.uniform(0.47 * a, 0.5 * a, len(pos))
    role = np.zeros(len(pos), np.int64)
    role[[5, 40]] = [FROZEN, KINEMATIC]
    vel = rng.uniform(-0.05, 0.05, pos.shape)
    vel[40] = (1.0, 0.2, 0.0)                   # the intruder crosses the periodic x boundary in the run
    omega = rng.uniform(-50, 50, pos.shape)
    young, nu = 1e8, 0.3
    e_star = [[contact.effective_young(young, nu, young, nu)]]
    g_star = [[contact.effective_shear(young, nu, young, nu)]]
    mu = [[0.0]] if variant == "frictionless" else [[0.5]]
    alpha = None if variant == "elastic" else [[0.6]]
    return make_system(pos, radius, vel, omega, role, np.zeros(len(pos), np.int64), [2500.0], e_star, g_star, alpha,
                       mu, gravity=(0, 0, -9.81), ct_ratio=None if variant == "elastic" else 0.7,
                       lower=(0, 0, 0), upper=(4 * a, 4 * a, 8 * a), periodic=(True, True, False),
                       plane_point=[[0, 0, 0.03 * a]], plane_normal=[[0, 0, 1.0]], plane_material=[0],
                       dt=1e-6, skin=0.04 * a)


def run(variant, threads, **kw):
    system = bed(variant)
    rows, snaps, stats = simulate(system, STEPS, sample_every=SAMPLE, bodies=(40, 3), body_states=True,
                                  snapshot_every=500, threads=threads, check_every=250, progress=False, **kw)
    return system, rows, snaps, stats


def assert_same_state(a: RunState, b: RunState):
    for name in ("pos", "vel", "omega", "images", "force", "torque", "contacts", "pair_i", "pair_j", "blocks",
                 "history", "built_at", "plane_history"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.step, a.rebuilds, a.rows, a.limit_ke) == (b.step, b.rebuilds, b.rows, b.limit_ke)


def assert_same_run(system_a, out_a, system_b, out_b):
    rows_a, snaps_a, stats_a = out_a
    rows_b, snaps_b, stats_b = out_b
    assert rows_a == rows_b                              # dict equality of Python floats: the same bits
    assert sorted(snaps_a) == sorted(snaps_b)
    for k in snaps_a:
        np.testing.assert_array_equal(snaps_a[k], snaps_b[k], err_msg=k)
    for name in ("pos", "vel", "omega", "images"):
        x, y = getattr(system_a, name), getattr(system_b, name)
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert (stats_a["rebuilds"], stats_a["steps"], stats_a["pairs"]) == \
        (stats_b["rebuilds"], stats_b["steps"], stats_b["pairs"])


@pytest.mark.parametrize("variant,threads", [("frictional", 1), ("frictional", 2), ("frictionless", 1),
                                             ("elastic", 1)])
@pytest.mark.parametrize("split", [STEPS // 2 - SAMPLE // 2 - 17, STEPS // 2 - STEPS // 2 % SAMPLE],
                         ids=["between-samples", "at-a-sample"])
def test_resumed_run_is_bit_identical(variant, threads, split):
    whole_system, *whole = run(variant, threads)
    assert min(r["contacts_3"] for r in whole[0]) >= 0 and whole[2]["rebuilds"] >= 4

    # the same run, handing out its state every ``split`` steps: writing checkpoints changes nothing
    states = []
    saving_system, *saving = run(variant, threads, checkpoint=Checkpointing(states.append, every_steps=split))
    assert_same_run(whole_system, whole, saving_system, saving)
    first = states[0]
    assert first.step == split and len(first.rows) == split // SAMPLE
    assert 0 < first.rebuilds < whole[2]["rebuilds"], "rebuilds on both sides of the split"
    assert (first.history is None) == (variant == "frictionless") == (first.omega is None)
    assert (first.plane_history is None) == (variant == "frictionless")
    if threads > 1:
        assert len(first.blocks) == threads + 2

    # through the file format, into a NEW system built from the initial scene
    restored = decode(encode(first, IDENTITY), IDENTITY, "test")
    assert_same_state(first, restored)
    later = []
    resumed_system, *resumed = run(variant, threads, resume=restored,
                                   checkpoint=Checkpointing(later.append, every_steps=split))
    assert_same_run(whole_system, whole, resumed_system, resumed)
    assert resumed[2]["resumed_from"] == split
    # the state at a later checkpoint, tangential history and pair order included, is the uninterrupted one's
    assert len(later) == len(states) - 1 >= 1
    for a, b in zip(states[1:], later):
        assert_same_state(a, b)


def test_plane_history_travels():
    """Resumed from a state in which grains slide on the floor plane (a nonzero plane history)."""
    whole_system, *whole = run("frictional", 1)
    states = []
    run("frictional", 1, checkpoint=Checkpointing(states.append, every_steps=250))
    touching = [s for s in states if s.plane_history.any()]
    assert touching, "some state should have a grain in frictional contact with the plane"
    resumed_system, *resumed = run("frictional", 1, resume=decode(encode(touching[0], IDENTITY), IDENTITY))
    assert_same_run(whole_system, whole, resumed_system, resumed)


def test_a_state_of_another_run_is_refused_before_anything_runs():
    states = []
    run("elastic", 1, checkpoint=Checkpointing(states.append, every_steps=1000))
    state = states[0]
    system = bed("elastic")
    before = system.pos.copy()
    with pytest.raises(CheckpointMismatch, match="sample_every"):
        simulate(system, STEPS, sample_every=SAMPLE + 1, bodies=(40, 3), body_states=True, snapshot_every=500,
                 check_every=250, progress=False, resume=state)
    with pytest.raises(CheckpointMismatch, match="another system"):
        run("frictional", 1, resume=state)
    np.testing.assert_array_equal(system.pos, before)     # nothing was overwritten


def test_the_timeout_clock_and_wall_time_carry_over():
    states = []
    *_, stats = run("elastic", 1, checkpoint=Checkpointing(states.append, every_steps=1000))
    state = states[0]
    assert 0 < state.sampling_time <= state.wall_time
    state.wall_time += 1000.0
    *_, resumed = run("elastic", 1, resume=state)
    assert resumed["wall_time"] > 1000.0


def test_the_seconds_cadence_writes_at_step_boundaries():
    states = []
    run("elastic", 1, checkpoint=Checkpointing(states.append, every_seconds=1e-9))
    # due at every chunk boundary (samples, snapshots, checks), never at the run's last step
    assert states and all(s.step % SAMPLE == 0 or s.step % 250 == 0 or s.step % 500 == 0 for s in states)
    assert max(s.step for s in states) < STEPS


def test_bad_cadences_are_refused():
    with pytest.raises(ValueError, match="every_steps"):
        Checkpointing(print, every_steps=-1)
    with pytest.raises(ValueError, match="every_seconds"):
        Checkpointing(print, every_seconds=math.nan)


@pytest.fixture(scope="module")
def saved() -> bytes:
    states = []
    run("frictional", 1, checkpoint=Checkpointing(states.append, every_steps=1000))
    return encode(states[0], IDENTITY)


@pytest.mark.parametrize("damage", ["truncated", "flipped", "empty", "garbage"])
def test_a_damaged_file_is_refused(saved, damage):
    data = bytearray(saved)
    if damage == "truncated":
        data = data[: len(data) // 2]
    elif damage == "flipped":
        for k in range(len(data) // 3, len(data) // 3 + 8):
            data[k] ^= 0xFF
    elif damage == "empty":
        data = b""
    else:
        data = b"PK\x03\x04" + bytes(range(256)) * 4
    with pytest.raises(DamagedCheckpoint) as info:
        decode(bytes(data), IDENTITY, "ckpt.npz")
    assert info.value.name == "ckpt.npz" and info.value.why


def test_an_edit_that_keeps_the_zip_sound_fails_the_digest(saved):
    import io
    with np.load(io.BytesIO(saved)) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["vel"][3, 0] += 1e-9
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    with pytest.raises(DamagedCheckpoint, match="digest mismatch"):
        decode(buf.getvalue(), IDENTITY, "edited.npz")


def test_a_foreign_file_is_refused_naming_what_differs(saved):
    with pytest.raises(DamagedCheckpoint, match=r"another run \(scene differ\)"):
        decode(saved, {**IDENTITY, "scene": "another bed"}, "foreign.npz")
    assert decode(saved, None).step == 1000             # None: any owner (inspection)
