"""Pairs.in_contact: the pair pass forgets the tangential state of exactly the contacts that opened.

The flags (one byte per listed pair, reference_engine.state.contact_flags) let the select pass skip reading the
state of pairs that were already apart; these tests hold the flagged pass to the pass without flags (which
reads every pair apart and zeroes any state it finds) while grains move so that contacts open and close."""
import numpy as np
import pytest

from reference_engine import neighbours
from reference_engine import simulation as sim
from reference_engine.forces import count_contacts, pair_forces, pair_forces_threaded
from reference_engine.state import Box, contact_flags


def test_contact_flags_mark_the_rows_with_a_state():
    history = np.array([[0.0, 0.0, 0.0], [0.0, -1e-300, 0.0], [2.0, 0.0, 0.0]])
    assert contact_flags(history).tolist() == [0, 1, 1] and contact_flags(history).dtype == np.uint8
    assert contact_flags(None) is None


@pytest.mark.parametrize("threads", [1, 2])
def test_flagged_pass_forgets_exactly_what_the_unflagged_one_does_while_contacts_open_and_close(threads,
                                                                                              jittered_bed):
    s = jittered_bed(5, skin=0.2e-3)
    n = len(s.radius)
    rng = np.random.default_rng(8)
    pi, pj = neighbours.build_pairs(s.pos, s.radius, s.movable, s.large, s.lengths, s.lower, s.periodic, s.skin)
    # a state on every listed pair, the pairs apart included: the first pass must forget theirs
    start = rng.normal(scale=1e-6, size=(len(pi), 3))
    flagged = sim._pairs(s, pi, pj, start.copy(), threads, s.pos.copy())
    plain = flagged._replace(history=flagged.history.copy(), in_contact=None)
    assert flagged.in_contact is not None and np.all(flagged.in_contact == 1)
    law, box = sim._law(s), Box(s.lengths, s.periodic)
    kernel = pair_forces_threaded if threads > 1 else pair_forces
    base = s.pos.copy()
    opened = closed = 0
    touching_before = None
    for step in range(12):
        # each grain wanders within ±3 % of a spacing around its place: contacts open and close from step to step
        s.pos[:] = base + rng.uniform(-0.03e-3, 0.03e-3, base.shape)
        results = []
        for pairs in (flagged, plain):
            bodies = sim._bodies(s, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64))
            kernel(bodies, pairs, law, box)
            count_contacts(bodies, pairs, None, box)
            results.append((bodies.force.copy(), bodies.torque.copy(), bodies.contacts.copy(), pairs.history.copy()))
        for got, want in zip(*results):
            np.testing.assert_array_equal(got, want)
        sep = s.pos[pj] - s.pos[pi]
        sep[:, :2] -= s.lengths[:2] * np.round(sep[:, :2] / s.lengths[:2])      # nearest image in x and y
        d = np.linalg.norm(sep, axis=1)
        touching = d < s.radius[pi] + s.radius[pj]
        # the flags say which pairs touch now (list order of the structure: slab blocks on 2 threads)
        order = np.lexsort((flagged.j, flagged.i))
        key_order = np.lexsort((pj, pi))
        np.testing.assert_array_equal(flagged.in_contact[order].astype(bool), touching[key_order])
        # the invariant the pass rests on: a pair with a state has its flag set (a contact may carry a zero
        # state: a Coulomb limit of 0 where the clamp leaves no normal force)
        assert np.all(flagged.in_contact[np.any(flagged.history != 0, axis=1)] == 1)
        if touching_before is not None:
            opened += int(np.sum(touching_before & ~touching))
            closed += int(np.sum(~touching_before & touching))
        touching_before = touching
    assert opened > 0 and closed > 0, "the positions should open and close contacts"
