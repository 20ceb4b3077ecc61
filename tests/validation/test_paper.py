"""The paper's parameters come from one data file with provenance."""
from __future__ import annotations

import dataclasses

import pytest

from validation.collisions import CollisionSpec
from validation.paper import DATA_FILE, PAPER, load_paper


def test_table1_values_and_provenance():
    assert (PAPER.young, PAPER.poisson, PAPER.restitution, PAPER.density) == (1e9, 0.3, 0.5, 2700.0)
    assert PAPER.grain_radius == 0.025 and PAPER.intruder_radii == (0.05, 0.075, 0.1, 0.125)
    assert PAPER.friction_angles == (0.0, 7.5, 15.0, 30.0) and PAPER.highest_speed == 2.5
    text = DATA_FILE.read_text()
    assert "Phys. Rev. E 88, 062203 (2013), Table I" in text and "provenance" in text


def test_collision_defaults_are_the_paper_grains():
    spec = CollisionSpec()
    assert (spec.young, spec.poisson, spec.density, spec.radius) == (PAPER.young, PAPER.poisson, PAPER.density,
                                                                   PAPER.grain_radius)


def test_a_file_missing_a_value_is_refused(tmp_path):
    bad = tmp_path / "t.yaml"
    bad.write_text("\n".join(l for l in DATA_FILE.read_text().splitlines() if not l.startswith("density")))
    with pytest.raises(ValueError, match="missing density"):
        load_paper(bad)
    assert dataclasses.is_dataclass(PAPER)
