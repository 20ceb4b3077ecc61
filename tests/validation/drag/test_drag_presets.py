"""Presets: the paper's Table I values, the scaled presets' checks."""
import math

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
