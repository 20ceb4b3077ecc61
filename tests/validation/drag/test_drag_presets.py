"""Presets: the paper's Table I values, the scaled presets' checks."""
import math

import numpy as np
import pytest

from validation.drag.presets import PRESETS, DragSetup, froude, preset


def test_paper_preset_is_table_one():
    p = preset("paper")
    assert (p.young, p.poisson, p.restitution, p.density) == (1e9, 0.3, 0.5, 2700.0)
    assert (p.grain_radius, p.radius_spread, p.gravity, p.dt) == (0.025, 0.1, 9.8, 1e-5)
    assert (p.box_x, p.box_y, p.intruder_height, p.intruder_depth) == (2.0, 2.0, 0.6, 0.7)
    assert (p.settle_time, p.total_time) == (1.0, 10.0) and p.average_time == 9.0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_validates_and_clears_its_periodic_image(name):
    p = preset(name)
    assert p.periodic_clearance() >= (2 * p.intruder_radius + 8 * p.grain_radius) * (1 - 1e-9)


def test_paper_mini_caps_travel_below_the_box_length():
    for v in (0.1, 0.5, 1.0, 1.7):
        p = preset("paper-mini", speed=v)
        travel = v * p.duration
        assert travel <= 0.9 * p.box_x + v * 1e-9 or p.average_time == p.min_average_time
        assert p.average_time <= p.total_time - p.settle_time


def test_validate_refuses_an_intruder_too_wide_for_the_transverse_period():
    with pytest.raises(ValueError, match="box_y = 0.5: the intruder"):
        preset("paper-mini", intruder_radius=0.1)


def test_validate_refuses_box_not_matching_the_base_lattice():
    with pytest.raises(ValueError, match="box_x = 1.01"):
        preset("paper-mini", box_x=1.01)


@pytest.mark.parametrize("change, message", [
    ({"young": -5.0}, r"^young = -5.0: must be > 0$"),
    ({"poisson": 0.6}, r"^poisson = 0.6: allowed range is \(-1, 0.5\)$"),
    ({"restitution": 0.0}, r"^restitution = 0.0: allowed range is \(0, 1\]$"),
    ({"friction_angle": 95.0}, r"^friction_angle = 95.0: allowed range is \[0, 90\) degrees$"),
    ({"bed_settle_time": 1e-7}, r"^bed_settle_time = 1e-07: must be at least one time step"),
    ({"ke_threshold": -1.0}, r"^ke_threshold = -1.0: must be a finite number >= 0$"),
    ({"max_travel_fraction": float("nan")}, r"^max_travel_fraction = nan: must be a finite number >= 0$"),
    ({"packing_guess": 0.8}, r"^packing_guess = 0.8: allowed range is \(0, 0.7405\)"),
    ({"seed": -1}, r"^seed = -1: must be a whole number"),
    ({"seed": 1.5}, r"^seed = 1.5: must be a whole number"),
])
def test_validate_names_the_field_before_any_bed_is_built(change, message):
    """Fields that only the bed's Scene (or numpy's RNG) used to refuse, once the sweep had started."""
    with pytest.raises(ValueError, match=message):
        preset("ci-tiny", **change)


def test_validate_holds_dt_to_the_p_wave_bound_of_the_smallest_grain():
    from adapters.scene import Material, pwave_time_step

    p = preset("paper")
    grain = Material(young=p.young, poisson=p.poisson, density=p.density)
    r_min = p.grain_radius * (1 - p.radius_spread)
    bound = pwave_time_step((grain,), np.array([r_min]), np.array([0]))
    assert bound == pytest.approx(r_min / math.sqrt(p.young * 0.7 / (p.density * 1.3 * 0.4)))
    assert preset("paper", dt=0.99 * bound).dt == 0.99 * bound
    with pytest.raises(ValueError, match=r"^dt = .*exceeds the p-wave stability bound .*allowed: dt <= "):
        preset("paper", dt=1.01 * bound)
    # a stiffer grain lowers the bound: the check follows the material, not a fixed number
    with pytest.raises(ValueError, match=r"^dt = 1e-05: exceeds"):
        preset("paper", young=1e12)


def test_unknown_preset():
    with pytest.raises(ValueError, match="preset = 'huge'"):
        preset("huge")


def test_froude_and_weight():
    p = DragSetup(intruder_radius=0.1, speed=1.0)
    assert p.froude == pytest.approx(froude(1.0, 0.1)) == pytest.approx(2 / math.sqrt(0.98))
    assert p.grain_weight == pytest.approx(4 / 3 * math.pi * 0.025 ** 3 * 2700 * 9.8)


def test_bed_key_ignores_speed_but_not_friction():
    a = preset("ci-tiny")
    assert a.bed_key() == a.with_(speed=2.0).bed_key()
    assert a.bed_key() != a.with_(friction_angle=0.0).bed_key()


def test_transient_lasts_until_the_intruder_has_travelled_several_grain_diameters_and_r():
    slow = preset("paper-mini", speed=froude_speed(0.25, 0.075))
    assert slow.transient_travel == pytest.approx(max(4 * 2 * slow.grain_radius, slow.intruder_radius))
    assert slow.transient_travel >= slow.intruder_radius and slow.transient_travel >= 3 * 2 * slow.grain_radius
    assert slow.transient == pytest.approx(slow.transient_travel / slow.speed)
    assert slow.transient > slow.settle_time
    assert slow.duration == pytest.approx(slow.transient + slow.average_time)
    fast = preset("paper-mini", speed=3.0)             # 0.2 m in 0.067 s: the 0.2 s minimum wins
    assert fast.transient == fast.settle_time == 0.2


def test_paper_keeps_its_one_second_where_that_is_longer():
    p = preset("paper", speed=2.0)                     # 1.25 m of travel takes 0.625 s < 1 s
    assert p.transient == 1.0
    slow = preset("paper", speed=0.1)
    assert slow.transient == pytest.approx(1.25 / 0.1)


def test_paper_depth_beds_share_the_transient_measured_on_the_store():
    # 1.25 m: where the pooled stored paper runs stop changing (presets module docstring, *Transient by travel*)
    for name in ("paper", "paper-half", "paper-small"):
        assert preset(name).transient_travel == pytest.approx(1.25)
        assert preset(name).transient == pytest.approx(1.25)          # v = 1 m/s
    assert preset("paper-mini").transient_travel == pytest.approx(0.2)   # its records are too short to measure


def test_transient_rule_off_and_bad_values():
    p = preset("ci-tiny")
    assert p.transient_travel == 0.0 and p.transient == p.settle_time
    with pytest.raises(ValueError, match="transient_diameters = -1"):
        preset("paper-mini", transient_diameters=-1.0)


def test_bed_key_ignores_the_transient():
    a = preset("paper-mini")
    assert a.bed_key() == a.with_(transient_diameters=10.0).bed_key()


def froude_speed(fr: float, radius: float, g: float = 9.8) -> float:
    return fr * math.sqrt(g * radius) / 2


def test_yade2013_restitution_map_realizes_e_055_for_05_with_the_clamped_rule():
    from validation.drag.presets import drag_restitution

    assert drag_restitution(0.5, "exact", "clamped") == 0.5
    assert drag_restitution(0.5, "yade2013", "clamped") == pytest.approx(0.5503, abs=2e-4)
    # with the free end rule √5 β(e) is exact: no change
    assert drag_restitution(0.5, "yade2013", "free") == pytest.approx(0.5, abs=1e-4)
    with pytest.raises(ValueError, match="restitution_map = 'yade'"):
        preset("ci-tiny", restitution_map="yade")
    assert preset("ci-tiny", restitution_map="yade2013").bed_key() == preset("ci-tiny").bed_key()


def test_bed_key_keeps_beds_settled_before_the_contact_point_options_and_tells_them_apart():
    import dataclasses
    a = preset("ci-tiny")
    assert set(a.bed_key()["contact_model"]) == {"damping_end", "tangential_spring", "coulomb_cap",
                                                 "tangential_damping_ratio"}
    twisted = a.with_(contact_model=dataclasses.replace(a.contact_model, twist_rotation=True))
    assert twisted.bed_key() != a.bed_key() and twisted.bed_key()["contact_model"]["twist_rotation"] is True


def test_finite_size_beds_differ_only_in_lateral_size_and_all_hold_the_paper_intruder():
    """paper-small, paper-half and paper: same depth, run times and grains; the box alone changes, and each
    gives R = 0.1 m its periodic clearance (a smaller square box is refused)."""
    beds = [preset(name, intruder_radius=0.1) for name in ("paper-small", "paper-half", "paper")]
    boxes = [b.box_x * b.box_y for b in beds]
    assert boxes == sorted(boxes) and len(set(boxes)) == 3
    for b in beds:
        rest = {k: v for k, v in b.bed_key().items() if k not in ("box_x", "box_y")}
        assert rest == {k: v for k, v in beds[-1].bed_key().items() if k not in ("box_x", "box_y")}
        assert (b.duration, b.transient) == (beds[-1].duration, beds[-1].transient)
    with pytest.raises(ValueError, match="box_y = 0.55"):
        preset("paper-small", intruder_radius=0.1, box_x=0.55, box_y=0.55)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_lets_its_largest_grain_pass_under_the_intruder(name):
    """2 grain diameters between the intruder's bottom and the frozen base's top (at 2r̄), more than the
    largest grain's diameter 2r̄(1 + spread)."""
    p = preset(name)
    assert p.base_clearance() >= 4 * p.grain_radius * (1 - 1e-9)
    assert p.base_clearance() > 2 * p.grain_radius * (1 + p.radius_spread)


def test_validate_measures_the_intruder_height_from_the_frozen_base_top():
    """The old rule measured from z = 0 and let ci-tiny sit its intruder 1 grain diameter above the base's
    top (intruder_height = 0.15 m), where the 0.6 m box's drag run diverged."""
    with pytest.raises(ValueError, match=r"^intruder_height = 0.15: the intruder \(R = 0.05\) must sit >= 2 grain "
                                         r"diameters above the frozen base's top at 2 r̄ = 0.05 m; allowed: "
                                         r"intruder_height >= R \+ 6 r̄ = 0.2 m$"):
        preset("ci-tiny", intruder_height=0.15)
    assert preset("ci-tiny", intruder_height=0.2).base_clearance() == pytest.approx(0.1)
    with pytest.raises(ValueError, match=r"^intruder_height = 0.3: .* >= R \+ 6 r̄ = 0.35 m$"):
        preset("paper-mini", intruder_radius=0.2, box_y=1.0)


@pytest.mark.slow
def test_ci_tiny_in_a_larger_box_drags_to_the_end_without_crushing_a_grain(tmp_path):
    """ci-tiny in a 0.6 m box for 0.52 s on the reference engine (≈ 20 s): with the intruder 1 grain diameter
    above the base (intruder_height = 0.15 m) a grain under it was crushed to an overlap of 0.505 r at
    t = 0.27 s (EngineDiverged), the drag rising to 29 kN; at 2 diameters the run ends with a drag peak of
    832 N against a mean of 252 N and overlaps below 0.03 r (measured, seed 20131210)."""
    from scipy.spatial import cKDTree

    from adapters import get_engine
    from validation.drag.bed import drag_scene, prepare_bed

    setup = preset("ci-tiny", box_x=0.6, box_y=0.6, total_time=0.52)
    bed = prepare_bed(setup, tmp_path / "cache")
    scene = drag_scene(bed, setup)
    result = get_engine("reference", progress=False).run(scene, tmp_path / "run")
    ts = result.timeseries
    assert ts["time"].iloc[-1] == pytest.approx(0.52)
    drag = -ts[f"fx_{bed.intruder}"].to_numpy()
    assert drag.max() < 10 * drag[ts["time"].to_numpy() > setup.settle_time].mean()
    pos, r = result.snapshots["final_positions"], scene.particles.radii
    box = (setup.box_x, setup.box_y)
    wrapped = np.column_stack([pos[:, 0] % box[0], pos[:, 1] % box[1], pos[:, 2]])
    pairs = cKDTree(wrapped, boxsize=[box[0], box[1], 1e6]).query_pairs(2 * r.max(), output_type="ndarray")
    d = wrapped[pairs[:, 1]] - wrapped[pairs[:, 0]]
    for a in (0, 1):
        d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    overlap = (r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(d, axis=1)) / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])
    assert overlap.max() < 0.1
