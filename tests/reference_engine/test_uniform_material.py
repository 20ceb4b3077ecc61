"""One material: the pair loop computes each contact's K_n, 8G*√R*, α√(m*K_n) and μ from its two bodies
(``Pairs.material``, ``Pairs.alpha``) instead of reading the four constants stored per list entry — bit for bit the same
forces, torques, counts and tangential states (reference_engine/forces.py: gather_constants,
batch_constants), on 1 and 2 threads, damped and elastic, in float64 and float32, with frozen bodies (m = ∞)
among the grains."""
import numpy as np
import pytest

from reference_engine import neighbours
from reference_engine import simulation as sim
from reference_engine.contact import effective_shear, effective_young
from reference_engine.forces import (count_contacts, listed_constants, listed_normal_stiffness, pair_constants,
                                     pair_forces, pair_forces_threaded)
from reference_engine.state import Box


def moving_bed(seed, damped, dtype, friction=True):
    """6 × 6 × 4 overlapping grains on a jittered lattice, moving and spinning, the bottom layer frozen."""
    rng = np.random.default_rng(seed)
    a = 1e-3
    idx = np.stack(np.meshgrid(np.arange(6), np.arange(6), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.05 * a, 0.05 * a, idx.shape)
    n = len(pos)
    role = np.where(idx[:, 2] == 0, 1, 0)                   # frozen: m* is the free body's mass
    e, g = effective_young(1e8, 0.3, 1e8, 0.3), effective_shear(1e8, 0.3, 1e8, 0.3)
    return sim.make_system(pos, rng.uniform(0.46 * a, 0.56 * a, n), rng.uniform(-0.5, 0.5, (n, 3)),
                           rng.uniform(-500, 500, (n, 3)), role, np.zeros(n, np.int64), [2500.0], [[e]], [[g]],
                           [[0.4]] if damped else None, [[0.5 if friction else 0.0]], ct_ratio=0.5 if damped else None,
                           upper=(6 * a, 6 * a, 4 * a), periodic=(True, True, False), dtype=dtype)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("damped", [True, False])
@pytest.mark.parametrize("threads", [1, 2])
def test_constants_from_the_bodies_give_the_bits_of_the_stored_ones(threads, damped, dtype):
    s = moving_bed(3, damped, dtype)
    n = len(s.radius)
    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    history = np.random.default_rng(4).normal(scale=1e-6, size=(len(pi), 3)).astype(dtype)
    uniform = sim._pairs(s, pi, pj, history.copy(), threads, s.pos.copy())
    assert uniform.material is not None and uniform.kn is None and uniform.mu is None
    assert (uniform.alpha is None) == (not damped)
    kn, kt, cn, mu = pair_constants(uniform.i, uniform.j, s.radius, s.mass_eff, s.mat, s.e_star, s.g_star,
                                    s.alpha, s.mu)
    stored = uniform._replace(kn=kn, kt=kt, cn=cn, mu=mu, material=None, alpha=None, history=uniform.history.copy(),
                              in_contact=uniform.in_contact.copy())
    law, box = sim._law(s), Box(s.lengths, s.periodic)
    kernel = pair_forces_threaded if threads > 1 else pair_forces
    results = []
    for pairs in (uniform, stored):
        bodies = sim._bodies(s, np.zeros((n, 3), dtype), np.zeros((n, 3), dtype), np.zeros(n, np.int64))
        for _ in range(3):                                   # the states carry over: three passes
            kernel(bodies, pairs, law, box)
        count_contacts(bodies, pairs, None, box)
        results.append((bodies.force, bodies.torque, bodies.contacts, pairs.history, pairs.in_contact))
    assert results[0][2].sum() > 0 and np.any(results[0][2][s.role == 1] > 0)       # frozen bodies in contact
    for got, want in zip(*results):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(listed_normal_stiffness(uniform, s.radius), kn.astype(np.float64), rtol=1e-6)


def test_several_materials_keep_the_stored_constants():
    s = moving_bed(5, True, np.float64)
    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    two = np.full((2, 2), s.e_star[0, 0])
    kn, kt, cn, mu, material, alpha = listed_constants(pi.astype(np.int32), pj.astype(np.int32), s.radius,
                                                       s.mass_eff, s.mat, two, two, two, two)
    assert material is None and alpha is None and kn.shape == kt.shape == cn.shape == mu.shape == (len(pi),)
    kn, kt, cn, mu, material, alpha = listed_constants(pi, pj, s.radius, s.mass_eff, s.mat, s.e_star, s.g_star,
                                                       None, s.mu)
    assert kn is None and alpha is None
    assert material.tolist() == [s.e_star[0, 0], s.g_star[0, 0], s.mu[0, 0]]
