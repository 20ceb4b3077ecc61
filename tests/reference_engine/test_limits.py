"""Limits that hold whatever the scene: the deadline is looked at every DEADLINE_EVERY steps however coarse
the sampling, and grains falling out of an open domain are told apart from a numerical blow-up."""
from __future__ import annotations

import numpy as np
import pytest

from adapters.reference import system_from_scene
from adapters.scene import Domain, Material, Particles, Plane, Scene
from reference_engine.simulation import (DEADLINE_EVERY, BlowUp, LeftDomain, kinetic_energy, left_domain_reason,
                                         simulate)

R = 1e-3


def pair_scene(duration=2.0, dt=1e-5, gravity=(0.0, 0.0, -9.81), planes=(), periodic=(True, True, False)):
    """Two grains 10 mm apart (never touching) in a 20 mm box open at top and bottom, no floor."""
    return Scene((Material(1e7, 0.3, 2500.0),), Particles(np.array([[-0.005, 0.0, 0.0], [0.005, 0.0, 0.0]]),
                                                          np.array([R, R])),
                 Domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01), periodic), dt=dt, duration=duration,
                 gravity=gravity, planes=planes, name="pair")


def test_the_deadline_is_looked_at_every_deadline_every_steps_whatever_the_sampling():
    """Sampled once at the end (sample_every = n_steps), the run still stops at the third look."""
    looks = []

    def deadline():
        looks.append(1)
        return "timeout" if len(looks) == 3 else ""

    n = 10 * DEADLINE_EVERY + 500
    # check_every = 0: no blow-up checks, so the deadline's own chunks are the only ones
    rows, _, stats = simulate(system_from_scene(pair_scene()), n, sample_every=n, check_every=0, deadline=deadline)
    assert (stats["steps"], stats["stopped"], rows) == (3 * DEADLINE_EVERY, "timeout", [])
    looks.clear()
    rows, _, stats = simulate(system_from_scene(pair_scene()), n, sample_every=n, check_every=0,
                              deadline=lambda: looks.append(1))
    assert len(looks) == 10 and stats["steps"] == n and stats["stopped"] == "" and len(rows) == 1
    looks.clear()                                   # other chunk boundaries (blow-up checks) are looks as well
    simulate(system_from_scene(pair_scene()), n, sample_every=n, check_every=400, deadline=lambda: looks.append(1))
    assert len(looks) == len(set(range(400, n, 400)) | set(range(DEADLINE_EVERY, n, DEADLINE_EVERY)))


def test_the_deadlines_extra_chunks_leave_the_run_bit_for_bit_unchanged():
    scene = pair_scene(gravity=(0.3, 0.0, -9.81))
    n = 2 * DEADLINE_EVERY + 37
    runs = []
    for deadline in (None, lambda: ""):
        system = system_from_scene(scene)
        simulate(system, n, sample_every=n, deadline=deadline)
        runs.append((system.pos.copy(), system.vel.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_grains_falling_out_of_an_open_floor_are_left_domain_not_a_blow_up():
    """The issue's scene: 2 grains, box open at the bottom, gravity, no floor.  Their kinetic energy passes
    100 × the scene's energy scale after falling ~100 box heights (t ≈ 0.64 s); that fall explains it."""
    with pytest.raises(LeftDomain, match=r"2 of 2 free grains left the domain through a non-periodic face "
                                         r"\(2 through z_min\).*not a blow-up") as err:
        simulate(system_from_scene(pair_scene()), pair_scene().n_steps, sample_every=10_000)
    assert err.value.faces == {"z_min": 2}
    assert 0.5 < err.value.time < 1.0
    assert "blew up" not in str(err.value)


def test_the_same_scene_with_a_floor_runs_to_the_end():
    floor = pair_scene(duration=0.05, planes=(Plane((0.0, 0.0, -0.01), (0.0, 0.0, 1.0)),))
    rows, _, stats = simulate(system_from_scene(floor), floor.n_steps, sample_every=1000)
    assert stats["steps"] == floor.n_steps


def test_energy_no_fall_explains_is_still_a_blow_up():
    """left_domain_reason: grains beyond the floor moving at the speed their fall gives are explained;
    the same grains 100× faster (energy from nowhere), or grains inside the box, are not."""
    scene = pair_scene()
    system = system_from_scene(scene)
    m = float(system.mass[0])
    scale = 2 * m * 9.81 * 0.02                   # energy_scale of the scene at rest: a fall of the box height
    limit = 100 * scale
    depth = 5.0                                    # 5 m below the box
    system.pos[:, 2] = -0.01 - depth
    system.vel[:, 2] = -np.sqrt(2 * 9.81 * (depth + 0.02))
    assert kinetic_energy(system) > limit
    reason, faces = left_domain_reason(system, limit, 100.0)
    assert faces == {"z_min": 2} and "left the domain" in reason
    system.vel[:, 2] *= 100
    assert left_domain_reason(system, limit, 100.0) == ("", {})
    inside = system_from_scene(scene)
    inside.vel[:, 2] = -1e3
    assert left_domain_reason(inside, limit, 100.0) == ("", {})
    periodic = system_from_scene(pair_scene(periodic=(True, True, True)))
    periodic.pos[:, 2] = -0.01 - depth
    periodic.vel[:, 2] = -np.sqrt(2 * 9.81 * (depth + 0.02))
    assert left_domain_reason(periodic, limit, 100.0) == ("", {})       # a periodic face is not open


def test_left_domain_is_a_blow_up_subclass_with_its_own_wording():
    exc = LeftDomain(10, 1e-4, "2 of 2 free grains left the domain", {"z_min": 2})
    assert isinstance(exc, BlowUp) and str(exc).startswith("reference engine stopped at step 10")


def test_a_checkpoint_of_a_coarse_sampled_run_carries_the_time_its_timeout_has_used():
    """sampling_time (what a resumed run's timeout starts from) counts from the first chunk, not the first
    sample: a run sampled only at its end used to save 0 s, so each resume got a whole new timeout."""
    from reference_engine.checkpoint import Checkpointing

    states = []
    n = 4 * DEADLINE_EVERY
    simulate(system_from_scene(pair_scene()), n, sample_every=n, deadline=lambda: "",
             checkpoint=Checkpointing(states.append, every_steps=DEADLINE_EVERY))
    assert [s.step for s in states] == [1000, 2000, 3000] and all(s.rows == [] for s in states)
    assert 0 < states[0].sampling_time < states[-1].sampling_time <= states[-1].wall_time
