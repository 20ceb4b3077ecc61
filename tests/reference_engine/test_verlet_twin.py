"""simulate (compiled velocity Verlet with Verlet lists) against a naive integrator built on the naive forces."""
from __future__ import annotations

import numpy as np
import pytest

from reference_engine import contact
from reference_engine.simulation import make_system, simulate

from naive import naive_run
from packings import SPACING

FREE, FROZEN, KINEMATIC = 0, 1, 2


def jammed_box(seed, periodic):
    """18 grains in light contact (overlaps up to 8 % of r) above a floor, one frozen and one kinematic body."""
    rng = np.random.default_rng(seed)
    a = SPACING
    idx = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(2), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * a + rng.uniform(-0.02 * a, 0.02 * a, idx.shape)
    radius = rng.uniform(0.46 * a, 0.5 * a, len(pos))
    role = np.zeros(len(pos), np.int64)
    role[rng.choice(len(pos), 2, replace=False)] = [FROZEN, KINEMATIC]
    vel = rng.uniform(-0.3, 0.3, pos.shape)
    vel[role == FROZEN] = 0.0
    omega = rng.uniform(-300, 300, pos.shape)
    omega[role == FROZEN] = 0.0
    mat = rng.integers(0, 2, len(pos))
    young, nu = np.array([1e8, 3e8]), np.array([0.3, 0.2])
    e_star = np.array([[contact.effective_young(young[p], nu[p], young[q], nu[q]) for q in range(2)] for p in range(2)])
    g_star = np.array([[contact.effective_shear(young[p], nu[p], young[q], nu[q]) for q in range(2)] for p in range(2)])
    return dict(pos=pos, radius=radius, role=role, vel=vel, omega=omega, mat=mat, e_star=e_star, g_star=g_star,
                alpha=np.array([[0.5, 0.3], [0.3, 0.8]]), mu=np.array([[0.4, 0.2], [0.2, 0.6]]),
                density=np.array([2500.0, 4000.0]), lower=np.zeros(3), upper=np.array([3, 3, 2]) * a,
                periodic=np.asarray(periodic, np.bool_))


@pytest.mark.parametrize("spring_total,cap_total,clamp", [(False, False, True), (True, False, False),
                                                         (False, True, False), (True, True, True)])
@pytest.mark.parametrize("periodic", [(True, True, False), (False, False, False)])
def test_simulate_matches_naive_verlet(spring_total, cap_total, clamp, periodic):
    b = jammed_box(7, periodic)
    planes = dict(plane_point=[[0, 0, 0.3e-3]], plane_normal=[[0, 0, 1.0]], plane_material=[1])
    dt, steps = 2e-7, 120
    system = make_system(b["pos"], b["radius"], b["vel"], b["omega"], b["role"], b["mat"], b["density"], b["e_star"],
                         b["g_star"], b["alpha"], b["mu"], gravity=(0, 0, -9.81), ct_ratio=0.8, lower=b["lower"],
                         upper=b["upper"], periodic=periodic, clamp=clamp, spring_total=spring_total,
                         cap_total=cap_total, dt=dt, skin=0.01 * SPACING, **planes)
    tracked = [int(np.flatnonzero(b["role"] == role)[0]) for role in (FREE, FROZEN, KINEMATIC)]
    rows, _, stats = simulate(system, steps, sample_every=10, bodies=tracked, record_coordination=True)
    assert stats["rebuilds"] > 0, "the comparison should cross Verlet-list rebuilds"
    assert min(r["coordination"] for r in rows) > 0.5
    mass = 4 / 3 * np.pi * b["radius"] ** 3 * b["density"][b["mat"]]
    tables = dict(e_star=b["e_star"], g_star=b["g_star"], alpha=b["alpha"], mu=b["mu"], ct_ratio=0.8)
    pos, vel, omega, counts = naive_run(steps, dt, b["pos"], b["vel"], b["omega"], b["radius"], mass, 0.4 * mass * b["radius"] ** 2,
                                b["role"], b["mat"], (0, 0, -9.81), tables, b["upper"] - b["lower"], periodic,
                                np.array(planes["plane_point"]), np.array(planes["plane_normal"]),
                                np.array(planes["plane_material"]), clamp, spring_total, cap_total, True, True)
    d = system.pos - pos
    lengths = b["upper"] - b["lower"]
    for ax in range(3):
        if periodic[ax]:
            d[:, ax] -= lengths[ax] * np.round(d[:, ax] / lengths[ax])
    moved = np.abs(pos - b["pos"]).max()
    assert np.abs(d).max() <= 1e-9 * moved
    np.testing.assert_allclose(system.vel, vel, rtol=0, atol=1e-9 * np.abs(vel).max())
    np.testing.assert_allclose(system.omega, omega, rtol=0, atol=1e-9 * np.abs(omega).max())
    kin = b["role"] == KINEMATIC
    np.testing.assert_array_equal(system.vel[kin], b["vel"][kin])
    np.testing.assert_array_equal(system.pos[b["role"] == FROZEN], b["pos"][b["role"] == FROZEN])
    # the counts a sample records (counted on demand, not by the force pass): pairs and the plane, all roles
    assert rows[-1]["coordination"] == pytest.approx(counts[b["role"] == FREE].mean(), abs=1e-12)
    assert [rows[-1][f"contacts_{k}"] for k in tracked] == [counts[k] for k in tracked]
    assert counts[tracked[1:]].sum() > 0, "the frozen or kinematic body should touch something"


def test_adapter_passes_a_tangential_damping_ratio_of_one_half():
    """An oblique, sticking collision through ReferenceEngine with C_t/C_n = 0.5 against the naive twin with
    the same ratio; the ratio must matter (1.0 or 0 would give a different rebound spin)."""
    from adapters.reference import ReferenceEngine, material_tables
    from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene
    from validation.theory import hertz_impact

    r, rho, young = 1e-3, 2500.0, 1e8
    material = Material(young, 0.3, rho, restitution=0.5, friction_angle=45.0)
    m = 4 / 3 * np.pi * r ** 3 * rho
    t_c = hertz_impact(contact.effective_young(young, 0.3, young, 0.3), r / 2, m / 2, 0.5).contact_time
    dt = t_c / 200
    steps = int(1.5 * t_c / dt)
    pos = np.array([[0.01, 0.01, 0.01], [0.01 + 2.02 * r, 0.01 + 0.3 * r, 0.01]])
    vel = np.array([[0.5, 0.1, 0.0], [-0.5, -0.1, 0.0]])

    def run(ratio, tmp):
        scene = Scene((material,), Particles(pos, [r, r], velocities=vel), Domain((0, 0, 0), (0.02, 0.02, 0.02)),
                      dt, steps * dt, contact_model=ContactModel(tangential_damping_ratio=ratio),
                      recording=Recording(sample_interval=steps * dt))
        res = ReferenceEngine(progress=False).run(scene, tmp)
        return scene, res.snapshots["final_velocities"], res.snapshots["final_angular_velocities"]

    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        scene, v_half, w_half = run(0.5, f"{tmp}/half")
        _, v_one, w_one = run(1.0, f"{tmp}/one")
    tables = {**material_tables(scene), "ct_ratio": 0.5}
    cm = scene.contact_model
    _, v_twin, w_twin, _ = naive_run(steps, dt, pos, vel, np.zeros((2, 3)), np.array([r, r]), np.array([m, m]),
                                  0.4 * m * r ** 2 * np.ones(2), np.zeros(2, int), np.zeros(2, int), None, tables,
                                  np.ones(3), np.zeros(3, bool), np.zeros((0, 3)), None, np.zeros(0, int),
                                  cm.damping_end == "clamped", cm.tangential_spring == "total",
                                  cm.coulomb_cap == "total", True, True)
    assert np.abs(w_twin).max() > 10.0, "the collision must spin the grains up"
    np.testing.assert_allclose(v_half, v_twin, rtol=0, atol=1e-9 * np.abs(vel).max())
    np.testing.assert_allclose(w_half, w_twin, rtol=0, atol=1e-8 * np.abs(w_twin).max())
    assert np.abs(w_one - w_half).max() > 1e-3 * np.abs(w_twin).max(), "the ratio must change the outcome"
