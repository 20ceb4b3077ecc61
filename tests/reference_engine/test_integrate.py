"""Velocity-Verlet runs of small periodic granular gases: conservation laws, dissipation, list rebuilds."""
from __future__ import annotations

import numpy as np
import pytest

from reference_engine import contact
from reference_engine.integrate import transfer_history
from reference_engine.simulation import kinetic_energy, make_system, simulate
from validation.theory import hertz_impact

from packings import elastic_energy, gas

YOUNG, POISSON, DENSITY = 1e8, 0.3, 2500.0
E_STAR = contact.effective_young(YOUNG, POISSON, YOUNG, POISSON)
G_STAR = contact.effective_shear(YOUNG, POISSON, YOUNG, POISSON)
ENERGY_TOLERANCE = 1e-4      # elastic, frictionless, dt = t_c/100: measured drift ~1e-5 over ~230 contact times


def gas_system(seed, *, alpha=None, mu=0.0, spin=0.0, ct_ratio=None, spring_total=False, cap_total=False,
               steps_per_contact=100, skin=None, speed=1.0):
    rng = np.random.default_rng(seed)
    g = gas(rng, (3, 3, 3), speed)
    n = len(g["radius"])
    r = g["radius"].min()
    m = 4 / 3 * np.pi * r ** 3 * DENSITY
    t_c = hertz_impact(E_STAR, r / 2, m / 2, 2 * speed).contact_time
    omega = rng.uniform(-spin, spin, (n, 3))
    system = make_system(g["pos"], g["radius"], g["vel"], omega, np.zeros(n), np.zeros(n), [DENSITY], [[E_STAR]],
                         [[G_STAR]], None if alpha is None else [[alpha]], [[mu]], ct_ratio=ct_ratio,
                         lower=g["lower"], upper=g["upper"], periodic=(True, True, True), spring_total=spring_total,
                         cap_total=cap_total, dt=t_c / steps_per_contact, skin=skin, rotation=spin > 0 or mu > 0)
    return system, t_c


def total_energy(system, rows, snaps):
    """KE (translational + rotational, recorded) + Hertz elastic energy at the snapshot positions."""
    ke = np.array([r["kinetic_energy"] for r in rows])
    u = np.array([elastic_energy(p, system.radius, system.e_star, system.mat, system.lengths, system.periodic)
                  for p in snaps["positions"]])
    return ke + u, ke


@pytest.mark.parametrize("spring_total,cap_total", [(False, False), (True, True)])
def test_linear_momentum_is_conserved_to_round_off(spring_total, cap_total):
    system, _ = gas_system(1, alpha=0.6, mu=0.5, spin=300.0, ct_ratio=1.0, spring_total=spring_total,
                           cap_total=cap_total)
    p0 = system.mass[:, None] * system.vel
    scale = np.abs(p0).sum()
    rows, _, stats = simulate(system, 4000, sample_every=200, record_ke=True, record_coordination=True)
    assert max(r["coordination"] for r in rows) > 0, "the gas must collide"
    assert stats["rebuilds"] > 0
    drift = (system.mass[:, None] * system.vel).sum(axis=0) - p0.sum(axis=0)
    assert np.all(np.abs(drift) <= 1e-12 * scale), f"momentum drift {drift / scale}"


def test_elastic_frictionless_energy_is_conserved():
    system, t_c = gas_system(0)
    assert system.omega is None and system.alpha is None and not system.friction
    e0 = kinetic_energy(system)
    n = int(230 * t_c / system.dt)
    rows, snaps, _ = simulate(system, n, sample_every=50, snapshot_every=50)
    energy, ke = total_energy(system, rows, snaps)
    assert np.max(np.abs(ke / e0 - 1)) > 0.05, "collisions must exchange energy"
    assert np.max(np.abs(energy / e0 - 1)) <= ENERGY_TOLERANCE


def test_damped_frictionless_energy_never_increases():
    system, t_c = gas_system(2, alpha=0.5)
    e0 = kinetic_energy(system)
    rows, snaps, _ = simulate(system, int(100 * t_c / system.dt), sample_every=20, snapshot_every=20)
    energy, _ = total_energy(system, rows, snaps)
    energy = np.concatenate([[e0], energy])
    assert np.max(np.diff(energy)) <= ENERGY_TOLERANCE * e0 * 0.1
    assert energy[-1] < 0.8 * e0


@pytest.mark.parametrize("spring_total,cap_total", [(False, False), (True, False), (False, True), (True, True)])
def test_damped_frictional_energy_does_not_grow(spring_total, cap_total):
    """KE + normal elastic energy stays below the initial energy (the tangential springs store the rest)."""
    system, t_c = gas_system(3, alpha=0.5, mu=0.4, spin=500.0, ct_ratio=0.9, spring_total=spring_total,
                             cap_total=cap_total)
    e0 = kinetic_energy(system)
    rows, snaps, _ = simulate(system, int(100 * t_c / system.dt), sample_every=20, snapshot_every=20)
    energy, _ = total_energy(system, rows, snaps)
    assert np.max(energy) <= e0 * (1 + ENERGY_TOLERANCE)
    assert energy[-1] < 0.8 * e0


def test_list_rebuilds_carry_the_tangential_history():
    """A tiny skin (a rebuild every few steps, mid-contact) gives the same run as a skin that never rebuilds."""
    a, b = (gas_system(4, alpha=0.3, mu=0.5, spin=500.0, ct_ratio=1.0, skin=s)[0] for s in (1e-6, 6e-3))
    rows, _, stats_a = simulate(a, 2000, sample_every=10)
    _, _, stats_b = simulate(b, 2000, sample_every=10)
    assert stats_a["rebuilds"] > 1000 and stats_b["rebuilds"] == 0
    assert sum(r["coordination"] > 0 for r in rows) > 50, "contacts must persist across rebuilds"
    d = a.pos - b.pos
    d -= a.lengths * np.round(d / a.lengths)           # rebuilds wrap positions into the box
    assert np.max(np.abs(d)) <= 1e-9 * a.radius.max()
    np.testing.assert_allclose(a.vel, b.vel, rtol=0, atol=1e-8 * np.abs(b.vel).max())
    np.testing.assert_allclose(a.omega, b.omega, rtol=0, atol=1e-8 * np.abs(b.omega).max())
    # and the history matters: dropping it at each rebuild would change the run
    c = gas_system(4, alpha=0.3, mu=0.0, spin=500.0, ct_ratio=1.0, skin=6e-3)[0]
    simulate(c, 2000, sample_every=2000)
    assert np.abs(c.vel - b.vel).max() > 1e-3 * np.abs(b.vel).max()


def test_transfer_history_keeps_persisting_pairs():
    n = 10
    old_i, old_j = np.array([0, 0, 2, 3, 7]), np.array([1, 5, 3, 9, 8])
    old_h = np.arange(15, dtype=float).reshape(5, 3) + 1.0
    new_i, new_j = np.array([0, 1, 2, 3, 6, 7]), np.array([5, 2, 3, 9, 7, 8])
    new_h = transfer_history(old_i, old_j, old_h, new_i, new_j, n)
    expected = np.array([old_h[1], [0, 0, 0], old_h[2], old_h[3], [0, 0, 0], old_h[4]])
    np.testing.assert_array_equal(new_h, expected)
    assert new_h.dtype == old_h.dtype
    empty = transfer_history(old_i[:0], old_j[:0], old_h[:0], new_i, new_j, n)
    assert empty.shape == (6, 3) and not empty.any()


def test_unwrapped_positions_follow_the_integral_of_velocity_across_periodic_boundaries():
    """A grain thrown along a periodic axis against gravity along that axis crosses the boundary forwards,
    turns and crosses it backwards nine times; the unwrapped centre must follow x0 + v0 t − ½ g t² (velocity
    Verlet is exact for constant acceleration), so a wrong image counter (sign, or missed wrap) shows."""
    length, v0, g, dt, steps = 0.1, 2.0, 20.0, 1e-4, 4000
    x0 = np.array([0.05, 0.05, 0.05])
    e_star = contact.effective_young(1e8, 0.3, 1e8, 0.3)
    g_star = contact.effective_shear(1e8, 0.3, 1e8, 0.3)
    system = make_system([x0], [0.005], [[v0, 0.0, 0.0]], np.zeros((1, 3)), [0], [0], [2500.0], [[e_star]],
                         [[g_star]], None, [[0.0]], gravity=(-g, 0.0, 0.0), lower=(0, 0, 0),
                         upper=(length, length, length), periodic=(True, True, True), dt=dt, skin=1e-3)
    rows, _, stats = simulate(system, steps, sample_every=50, bodies=(0,), body_states=True)
    t = np.array([r["time"] for r in rows])
    x = np.array([r["x_0"] for r in rows])
    expected = x0[0] + v0 * t - 0.5 * g * t ** 2
    assert expected.max() - x0[0] > 0.9 * length and x0[0] - expected.min() > 7 * length, "must cross both ways"
    assert stats["rebuilds"] > 100
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(system.unwrapped_positions()[0, 0], expected[-1], rtol=0, atol=1e-9)
    assert 0.0 <= system.pos[0, 0] < length, "the stored position stays wrapped into the box"


def _head_on(dt_factor, speed=1.0):
    """Two grains r = 1 mm approaching at ``speed`` each, Δt = ``dt_factor`` × the Hertz contact time / 50."""
    from validation.theory import hertz_impact

    r, rho = 1e-3, 2500.0
    e_star = contact.effective_young(1e8, 0.3, 1e8, 0.3)
    g_star = contact.effective_shear(1e8, 0.3, 1e8, 0.3)
    m = 4 / 3 * np.pi * r ** 3 * rho
    t_c = hertz_impact(e_star, r / 2, m / 2, 2 * speed).contact_time
    system = make_system([[0.0, 0.0, 0.0], [2.1 * r, 0.0, 0.0]], [r, r], [[speed, 0, 0], [-speed, 0, 0]],
                         np.zeros((2, 3)), [0, 0], [0, 0], [rho], [[e_star]], [[g_star]], [[0.3]], [[0.0]],
                         lower=(-0.01, -0.01, -0.01), upper=(0.01, 0.01, 0.01), dt=dt_factor * t_c / 50)
    return system, int(3 * t_c / system.dt) + 50


def test_a_stable_collision_does_not_trip_the_blow_up_check():
    system, steps = _head_on(1.0)
    rows, _, stats = simulate(system, steps, sample_every=10, check_every=1)
    assert stats["steps"] == steps and max(r["coordination"] for r in rows) > 0


def test_a_time_step_far_above_the_contact_time_raises_blow_up():
    from reference_engine.simulation import BlowUp

    system, _ = _head_on(60.0, speed=5.0)        # Δt > contact time: the grains run deep into each other
    with pytest.raises(BlowUp) as err:
        simulate(system, 2000, sample_every=100, check_every=1)
    assert err.value.step < 2000 and ("overlap" in err.value.reason or "kinetic energy" in err.value.reason)


def test_a_non_finite_state_raises_blow_up_at_the_next_check():
    from reference_engine.simulation import BlowUp

    system, _ = _head_on(1.0)
    system.vel[1, 2] = np.nan
    with pytest.raises(BlowUp, match="non-finite (position|velocity) of body") as err:
        simulate(system, 100, sample_every=10, check_every=25)
    assert err.value.step == 25


@pytest.mark.slow
def test_a_cold_kernel_cache_says_it_is_compiling_and_a_warm_one_does_not(tmp_path):
    """Cold start, in fresh processes sharing an empty Numba cache: the first run logs the WARNING, the second
    (kernels now cached, found by their exact signature) runs silently."""
    import os
    import subprocess
    import sys

    snippet = ("import logging; logging.basicConfig(level=logging.WARNING);"
               "from reference_engine.warmup import Combination, tiny_system;"
               "from reference_engine.simulation import simulate;"
               "simulate(tiny_system(Combination(False, False, False, False, False, False)), 5, progress=False)")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    runs = [subprocess.run([sys.executable, "-c", snippet], env=env, capture_output=True, text=True, check=True)
            for _ in range(2)]
    assert "compiling reference-engine kernels" in runs[0].stderr
    assert "compiling reference-engine kernels" not in runs[1].stderr, runs[1].stderr
