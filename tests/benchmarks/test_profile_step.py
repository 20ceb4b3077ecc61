"""The step profile's pass runner (benchmarks/profile_step.py) runs the real pair loop, cut short: all four
passes give the state ``forces.pair_forces`` gives, bit for bit, and fewer passes add no force."""
import numpy as np
import pytest

from benchmarks.profile_step import pass_runner
from reference_engine import neighbours
from reference_engine import simulation as sim
from reference_engine.forces import pair_forces
from reference_engine.state import Box


def state(bodies, pairs):
    parts = [bodies.force] + [x for x in (bodies.torque, pairs.history) if x is not None]
    return [p.copy() for p in parts]


@pytest.mark.parametrize("friction", [True, False])
def test_four_passes_are_the_pair_loop_and_fewer_add_no_force(friction, jittered_bed):
    s = jittered_bed(3, friction)
    n = len(s.radius)
    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    assert len(pi) > 3 * 64, "the list should span several chunks"

    def fresh():
        torque = np.zeros((n, 3)) if s.omega is not None else None
        history = np.zeros((len(pi), 3)) if s.friction else None
        bodies = sim._bodies(s, np.zeros((n, 3)), torque, np.zeros(n, np.int64))
        return bodies, sim._pairs(s, pi, pj, history, 1, s.pos.copy())

    law, box = sim._law(s), Box(s.lengths, s.periodic)
    first_passes = pass_runner()
    expected_bodies, expected_pairs = fresh()
    pair_forces(expected_bodies, expected_pairs, law, box)
    assert np.any(expected_bodies.force)
    bodies, pairs = fresh()
    first_passes(4, bodies, pairs, law, box)
    for got, want in zip(state(bodies, pairs), state(expected_bodies, expected_pairs)):
        np.testing.assert_array_equal(got, want)
    for passes in (1, 2, 3):
        bodies, pairs = fresh()
        first_passes(passes, bodies, pairs, law, box)
        assert not np.any(bodies.force)
