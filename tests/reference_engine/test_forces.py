"""compute_forces against its obvious O(N²) twin (tests/reference_engine/naive.py), option by option."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from reference_engine.forces import compute_forces

from naive import brute_force_pairs, naive_forces
from packings import SPACING, lattice_packing, masses, material_tables, random_motion

RTOL = 1e-10
# (name, lattice cells per axis, periodic axes, big body, planes on the open axes)
GEOMETRIES = {
    "open": ((3, 3, 2), (False, False, False), False, False),
    "open-planes": ((3, 2, 3), (False, False, False), False, True),
    "open-big-body": ((4, 4, 3), (False, False, False), True, True),
    "periodic-x": ((3, 2, 2), (True, False, False), False, True),
    "periodic-xy": ((3, 4, 2), (True, True, False), False, True),
    "periodic-xyz": ((3, 3, 3), (True, True, True), False, False),
}


def planes_for(rng, periodic):
    """A floor z = c (normal +z) and a tilted wall near x = 0 on whichever of those axes is open."""
    a = SPACING
    point, normal = [], []
    if not periodic[2]:
        point.append([0.0, 0.0, rng.uniform(0.0, 0.1 * a)])
        normal.append([0.0, 0.0, 1.0])
    if not periodic[0]:
        nrm = np.array([1.0, rng.uniform(0, 0.2), rng.uniform(0, 0.2)])
        point.append([rng.uniform(0.0, 0.1 * a), 0.0, 0.0])
        normal.append(nrm / np.linalg.norm(nrm))
    return np.array(point, float).reshape(-1, 3), np.array(normal, float).reshape(-1, 3)


def make_case(seed, geometry, n_mat, damping, friction, rotation, ct_choice, non_free, spring_total):
    """All inputs of one compute_forces call, with random pre-set tangential history on every listed pair."""
    rng = np.random.default_rng(seed)
    cells, periodic, big, with_planes = GEOMETRIES[geometry]
    pk = lattice_packing(rng, cells, periodic, big_body=big, non_free_fraction=non_free)
    n = len(pk["radius"])
    tables = material_tables(rng, n_mat)
    mat = rng.integers(0, n_mat, n)
    mass = masses(pk["radius"], tables["density"][mat], pk["role"])
    vel, omega = random_motion(rng, n, pk["role"])
    pair_i, pair_j = brute_force_pairs(pk["pos"], pk["radius"], pk["role"] == 0, pk["lengths"], pk["periodic"],
                                       0.2 * SPACING)
    plane_point, plane_normal = planes_for(rng, periodic) if with_planes else (np.zeros((0, 3)), None)
    if plane_normal is not None and len(plane_normal) == 0:
        plane_normal = None
    n_planes = 0 if plane_normal is None else len(plane_normal)
    plane_mat = rng.integers(0, n_mat, n_planes)
    # history magnitudes from 0 to 2× a typical Coulomb limit, so both sticking and sliding contacts occur
    typical_force = 4 / 3 * np.mean(tables["e_star"]) * math.sqrt(0.25 * SPACING) * (0.05 * SPACING) ** 1.5
    typical_kt = 8 * np.mean(tables["g_star"]) * math.sqrt(0.25 * SPACING * 0.05 * SPACING)
    unit = typical_force * np.mean(tables["mu"]) / (typical_kt if spring_total else 1.0)

    def random_history(rows):
        vec = rng.normal(size=(rows, 3))
        return vec / np.linalg.norm(vec, axis=1, keepdims=True) * rng.uniform(0, 2, (rows, 1)) * unit

    history = random_history(len(pair_i)) if friction else None
    plane_history = random_history(n * n_planes) if (friction and n_planes) else None
    ct_ratio = {"none": None, "zero": 0.0, "random": float(rng.uniform(0.1, 1.5))}[ct_choice]
    return dict(pos=pk["pos"], vel=vel, omega=omega if rotation else None, radius=pk["radius"], mass=mass, mat=mat,
                pair_i=pair_i, pair_j=pair_j, history=history, e_star=tables["e_star"], g_star=tables["g_star"],
                alpha=tables["alpha"] if damping else None, mu=tables["mu"], ct_ratio=ct_ratio,
                lengths=pk["lengths"], periodic=pk["periodic"], plane_point=plane_point, plane_normal=plane_normal,
                plane_mat=plane_mat, plane_history=plane_history, dt=1e-6)


def run_kernel(case, clamp, spring_total, cap_total, **law):
    """compute_forces on copies of the case arrays; returns (force, torque, contacts, history, plane_history)."""
    n = len(case["radius"])
    force = np.full((n, 3), np.nan)          # the kernel must overwrite these
    torque = np.full((n, 3), np.nan) if case["omega"] is not None else None
    contacts = np.full(n, -7, np.int64)
    history = None if case["history"] is None else case["history"].copy()
    plane_history = None if case["plane_history"] is None else case["plane_history"].copy()
    compute_forces(case["pos"], case["vel"], case["omega"], case["radius"], case["mass"], case["mat"],
                   case["pair_i"], case["pair_j"], history, case["e_star"], case["g_star"], case["alpha"], case["mu"],
                   case["ct_ratio"], case["lengths"], case["periodic"], case["plane_point"], case["plane_normal"],
                   case["plane_mat"], plane_history, clamp, spring_total, cap_total, case["dt"], force, torque,
                   contacts, **law)
    return force, torque, contacts, history, plane_history


def run_naive(case, clamp, spring_total, cap_total, **law):
    n_planes = 0 if case["plane_normal"] is None else len(case["plane_normal"])
    history = plane_history = None
    if case["history"] is not None:
        history = {(int(i), int(j)): case["history"][k] for k, (i, j) in enumerate(zip(case["pair_i"], case["pair_j"]))}
        plane_history = {}
        if n_planes:
            plane_history = {(i, q): case["plane_history"][i * n_planes + q]
                             for i in range(len(case["radius"])) for q in range(n_planes)}
    return naive_forces(case["pos"], case["vel"], case["omega"], case["radius"], case["mass"], case["mat"], history,
                        case["e_star"], case["g_star"], case["alpha"], case["mu"], case["ct_ratio"], case["lengths"],
                        case["periodic"], case["plane_point"], case["plane_normal"], case["plane_mat"], plane_history,
                        clamp, spring_total, cap_total, case["dt"], **law)


def assert_matches_naive(case, clamp, spring_total, cap_total, **law):
    """The kernel against the twin on ``case``; ``law``: the Law switches radius_arm and twist."""
    force, torque, contacts, history, plane_history = run_kernel(case, clamp, spring_total, cap_total, **law)
    ref = run_naive(case, clamp, spring_total, cap_total, **law)
    if ref["contacts"].sum() == 0:
        reject()        # no contact at all proves nothing (outside @given this errors, failing the test)
    np.testing.assert_array_equal(contacts, ref["contacts"])
    scale = ref["scale"][:, None] + 1e-300
    err = np.abs(force - ref["force"])
    assert np.all(err <= RTOL * scale), f"force: worst relative error {np.max(err / scale):.3g}"
    if torque is not None:
        tscale = scale * case["radius"][:, None]
        err = np.abs(torque - ref["torque"])
        assert np.all(err <= RTOL * tscale), f"torque: worst relative error {np.max(err / tscale):.3g}"
    if history is not None:
        expected = np.array([ref["history"].get((int(i), int(j)), np.zeros(3))
                             for i, j in zip(case["pair_i"], case["pair_j"])]).reshape(-1, 3)
        hs = max(np.abs(case["history"]).max(initial=0.0), np.abs(case["plane_history"] if case["plane_history"] is not None else 0.0).max(initial=0.0)) + 1e-300
        np.testing.assert_allclose(history, expected, rtol=RTOL, atol=RTOL * hs, err_msg="pair history")
        if plane_history is not None:
            n_planes = len(case["plane_normal"])
            free = np.flatnonzero(np.isfinite(case["mass"]))
            rows = [i * n_planes + q for i in free for q in range(n_planes)]
            expected = np.array([ref["plane_history"].get((i, q), np.zeros(3)) for i in free for q in range(n_planes)])
            np.testing.assert_allclose(plane_history[rows], expected, rtol=RTOL, atol=RTOL * hs,
                                       err_msg="plane history")
    return ref


OPTION_COMBINATIONS = list(itertools.product((True, False), repeat=3))


@pytest.mark.parametrize("clamp,spring_total,cap_total", OPTION_COMBINATIONS,
                         ids=[f"{'clamped' if c else 'free'}-{'total' if s else 'incr'}-cap_{'total' if t else 'elastic'}"
                              for c, s, t in OPTION_COMBINATIONS])
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), geometry=st.sampled_from(sorted(GEOMETRIES)), n_mat=st.integers(1, 2),
       damping=st.booleans(), friction=st.booleans(), rotation=st.booleans(),
       ct_choice=st.sampled_from(["none", "zero", "random"]), non_free=st.sampled_from([0.0, 0.3]))
def test_kernel_matches_naive_twin(clamp, spring_total, cap_total, seed, geometry, n_mat, damping, friction, rotation,
                                   ct_choice, non_free):
    case = make_case(seed, geometry, n_mat, damping, friction, rotation, ct_choice, non_free, spring_total)
    assert_matches_naive(case, clamp, spring_total, cap_total)


@pytest.mark.parametrize("spring_total", [False, True])
@pytest.mark.parametrize("cap_total", [False, True])
def test_twin_comparison_exercises_sticking_and_sliding(spring_total, cap_total):
    """The random cases above reach both branches of the Coulomb cap (otherwise they would prove little)."""
    sliding = sticking = 0
    for seed in range(6):
        case = make_case(seed, "open-planes", 2, True, True, True, "random", 0.3, spring_total)
        ref = assert_matches_naive(case, True, spring_total, cap_total)
        sliding += ref["sliding"]
        sticking += ref["contacts"].sum() // 2 - ref["sliding"]
    assert sliding > 5 and sticking > 5


@pytest.mark.parametrize("spring_total", [False, True])
@pytest.mark.parametrize("radius_arm,twist", [(True, False), (False, True), (True, True)],
                         ids=["radius-arm", "twist", "radius-arm+twist"])
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), geometry=st.sampled_from(sorted(GEOMETRIES)), cap_total=st.booleans(),
       ct_choice=st.sampled_from(["none", "random"]))
def test_contact_point_options_match_the_twin(spring_total, radius_arm, twist, seed, geometry, cap_total, ct_choice):
    """velocity_arm = radius and YADE's twist, pair and plane contacts, against the twin."""
    case = make_case(seed, geometry, 2, True, True, True, ct_choice, 0.3, spring_total)
    assert_matches_naive(case, True, spring_total, cap_total, radius_arm=radius_arm, twist=twist)


@pytest.mark.parametrize("option", ["radius_arm", "twist"])
def test_contact_point_options_change_the_forces_where_they_should(option):
    """Each option changes forces and state of spinning contacts (so the twin comparison above can fail);
    the twist leaves the total-displacement spring as it is, and without rotation neither acts."""
    case = make_case(5, "open-planes", 2, True, True, True, "random", 0.0, False)
    base, changed = run_kernel(case, True, False, False), run_kernel(case, True, False, False, **{option: True})
    assert np.abs(changed[0] - base[0]).max() > 1e-6 * np.abs(base[0]).max()
    assert np.abs(changed[3] - base[3]).max() > 1e-6 * np.abs(base[3]).max()
    if option == "twist":
        total = make_case(5, "open-planes", 2, True, True, True, "random", 0.0, True)
        a, b = run_kernel(total, True, True, False), run_kernel(total, True, True, False, twist=True)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[3], b[3])
    still = make_case(5, "open-planes", 2, True, True, False, "random", 0.0, False)
    np.testing.assert_array_equal(run_kernel(still, True, False, False)[0],
                                  run_kernel(still, True, False, False, **{option: True})[0])


def test_listed_pairs_out_of_contact_get_zero_force_and_zero_history():
    rng = np.random.default_rng(3)
    case = make_case(11, "open", 1, True, True, True, "random", 0.0, False)
    pos, radius = case["pos"], case["radius"]
    apart = np.linalg.norm(pos[case["pair_j"]] - pos[case["pair_i"]], axis=1) >= radius[case["pair_i"]] + radius[case["pair_j"]]
    assert apart.any() and (~apart).any()
    case["history"] = rng.normal(size=case["history"].shape)
    _, _, _, history, _ = run_kernel(case, True, False, False)
    np.testing.assert_array_equal(history[apart], 0.0)
    assert np.all(np.any(history[~apart] != 0.0, axis=1))


ELIDED_TERMS = list(itertools.product((False, True), repeat=4))   # damping, friction, rotation, tangential damping


@pytest.mark.parametrize("damping,friction,rotation,ct", ELIDED_TERMS,
                         ids=["-".join(name if on else f"no_{name}" for name, on in
                                       zip(("damping", "friction", "rotation", "ct"), flags)) for flags in ELIDED_TERMS])
@pytest.mark.parametrize("geometry", ["open-planes", "periodic-xyz"])
def test_every_compiled_variant_matches_the_twin(damping, friction, rotation, ct, geometry):
    """Each of the 2⁵ None/array signatures the kernel compiles, under all 8 flag combinations (fixed seeds)."""
    for k, (clamp, spring_total, cap_total) in enumerate(OPTION_COMBINATIONS):
        case = make_case(1000 + k, geometry, 2, damping, friction, rotation, "random" if ct else "none", 0.3,
                         spring_total)
        assert (case["plane_normal"] is None) == (geometry == "periodic-xyz")
        assert_matches_naive(case, clamp, spring_total, cap_total)


@pytest.mark.parametrize("spring_total,cap_total", [(False, False), (True, False), (False, True)])
def test_runs_of_one_body_longer_than_a_chunk_match_the_twin(spring_total, cap_total):
    """The batched pair loop (forces.pair_block) takes the list CHUNK entries at a time and carries a body's
    partial sums into the next chunk: a big body listed first (so all its pairs form one run of i, longer
    than a chunk) among enough grains that the list spans several chunks, against the twin."""
    from reference_engine.forces import CHUNK

    rng = np.random.default_rng(21)
    a = SPACING
    idx = np.stack(np.meshgrid(*[np.arange(10)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.05 * a, 0.05 * a, idx.shape)
    radius = rng.uniform(0.42 * a, 0.56 * a, len(pos))
    centre, big_r = np.full(3, 5.0 * a), 3.4 * a
    keep = np.linalg.norm(pos - centre, axis=1) > big_r + 0.5 * radius
    pos, radius = np.vstack([centre, pos[keep]]), np.concatenate([[big_r], radius[keep]])
    n = len(pos)
    role = np.zeros(n, np.int64)
    tables = material_tables(rng, 2)
    mat = rng.integers(0, 2, n)
    mass = masses(radius, tables["density"][mat], role)
    vel, omega = random_motion(rng, n, role)
    periodic = np.zeros(3, np.bool_)
    lengths = np.full(3, 10.0 * a)
    pair_i, pair_j = brute_force_pairs(pos, radius, role == 0, lengths, periodic, 0.2 * SPACING)
    assert np.sum(pair_i == 0) > CHUNK and len(pair_i) > 3 * CHUNK
    unit = 1e-3 * a if spring_total else 1e-2 * float(np.mean(tables["e_star"])) * a * a
    history = rng.normal(size=(len(pair_i), 3)) * rng.uniform(0, 1, (len(pair_i), 1)) * unit
    case = dict(pos=pos, vel=vel, omega=omega, radius=radius, mass=mass, mat=mat, pair_i=pair_i, pair_j=pair_j,
                history=history, e_star=tables["e_star"], g_star=tables["g_star"], alpha=tables["alpha"],
                mu=tables["mu"], ct_ratio=0.7, lengths=lengths, periodic=periodic, plane_point=np.zeros((0, 3)),
                plane_normal=None, plane_mat=np.zeros(0, np.int64), plane_history=None, dt=1e-6)
    assert_matches_naive(case, True, spring_total, cap_total)
