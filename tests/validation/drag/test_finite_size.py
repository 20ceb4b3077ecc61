"""The finite-size study's point set and table (validation/drag/finite_size.py): each bed against the
largest measured, slopes over the Froude numbers both ran, the point set picked out of any rows."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from validation.drag import finite_size


def _size_row(froude, force, kappa, area, particles, wall=10.0):
    return {"froude": froude, "mean_force": force, "mean_force_ci": 0.02 * force, "normalised_force": force / 2.0,
            "kappa": kappa, "speed": froude / 3, "box_area": area, "particle_count": particles, "wall_time": wall,
            "steps": 1000, "converged": True}


def test_size_rows_compare_each_bed_with_the_largest():
    beds = {"small": [_size_row(0.5, 9.0, 1.1, 0.5, 100), _size_row(2.0, 12.0, 1.3, 0.5, 100)],
            "large": [_size_row(2.0, 16.0, 1.2, 4.0, 800, wall=80.0), _size_row(0.5, 10.0, 1.0, 4.0, 800, wall=70.0)]}
    rows = pd.DataFrame(finite_size.size_rows("reference", beds)).set_index(["setting", "quantity"])
    assert rows.loc[("small, Fr = 0.5", "mean_drag"), "error"] == pytest.approx(0.1)
    assert rows.loc[("small, Fr = 2", "mean_drag"), "error"] == pytest.approx(0.25)
    assert rows.loc[("small, Fr = 2", "kappa"), "error"] == pytest.approx(1.3 / 1.2 - 1)
    assert rows.loc[("large, Fr = 0.5", "mean_drag"), "error"] == 0.0
    # F̄ = F/2: small slope (6 − 4.5)/1.5 = 1, large (8 − 5)/1.5 = 2
    assert rows.loc[("small, fit over Fr", "fit_slope"), "value"] == pytest.approx(1.0)
    assert rows.loc[("large, fit over Fr", "fit_slope"), "value"] == pytest.approx(2.0)
    assert rows.loc[("small, fit over Fr", "fit_slope"), "error"] == pytest.approx(0.5)
    assert rows.loc[("large, fit over Fr", "fit_slope"), "wall_time"] == 150.0
    assert rows.loc[("small, Fr = 0.5", "mean_drag"), "knob_value"] == 0.5
    assert "large at the same Fr" in rows.loc[("small, Fr = 0.5", "mean_drag"), "reference"]
    # signed, with the first-order 95 % half-width of a/b − 1 from both runs' intervals (2 % each)
    small = rows.loc[("small, Fr = 2", "mean_drag")]
    assert small["difference"] == pytest.approx(12.0 / 16.0 - 1)
    assert small["difference_ci"] == pytest.approx(math.hypot(0.24 / 16.0, 12.0 * 0.32 / 16.0 ** 2))
    assert rows.loc[("small, Fr = 2", "kappa"), "difference"] == pytest.approx(1.3 / 1.2 - 1)
    assert math.isnan(rows.loc[("small, Fr = 2", "kappa"), "difference_ci"])
    assert rows.loc[("small, fit over Fr", "fit_slope"), "difference"] == pytest.approx(-0.5)
    assert rows.loc[("large, Fr = 2", "mean_drag"), "is_reference"] and not small["is_reference"]


def test_size_rows_fit_both_slopes_over_the_froude_numbers_both_beds_ran():
    """A bed that ran more points than the largest is compared over the shared ones only."""
    beds = {"small": [_size_row(0.5, 20.0, 1.0, 0.5, 100), _size_row(1.0, 9.0, 1.1, 0.5, 100),
                      _size_row(2.0, 12.0, 1.3, 0.5, 100)],
            "large": [_size_row(1.0, 10.0, 1.0, 4.0, 800), _size_row(2.0, 16.0, 1.2, 4.0, 800)]}
    rows = pd.DataFrame(finite_size.size_rows("reference", beds)).set_index(["setting", "quantity"])
    small = rows.loc[("small, fit over Fr", "fit_slope")]
    assert small["value"] == pytest.approx((6.0 - 4.5) / 1.0)        # F̄ = F/2 over Fr = 1, 2 only
    assert small["fit_points"] == "1, 2" and small["difference"] == pytest.approx(1.5 / 3.0 - 1)


def test_size_rows_of_one_bed_compare_nothing():
    rows = finite_size.size_rows("reference", {"small": [_size_row(0.5, 9.0, 1.1, 0.5, 100), _size_row(1.0, 10.0, 1.1, 0.5, 100)],
                                        "large": []})
    assert len(rows) == 5 and all(np.isnan(r["error"]) for r in rows)
    assert finite_size.fit_slope([1.0, 1.0], [2.0, 3.0]) != finite_size.fit_slope([1.0, 1.0], [2.0, 3.0])      # nan


def test_size_beds_pick_the_study_point_from_any_rows():
    def row(preset, radius=finite_size.SIZE_RADIUS, froude=1.0, theta=finite_size.SIZE_FRICTION, **extra):
        return {"preset": preset, "radius": radius, "froude": froude, "friction_angle": theta, **extra}

    rows = [row("paper-half"), row("paper-half", froude=2.0 + 1e-9), row("paper-half", froude=1.5),
            row("paper-half", theta=0.0), row("paper-half", radius=0.075), row("paper", box_x=2.0, box_y=1.0),
            row("ci-tiny")]
    beds = finite_size.size_beds(rows)
    assert list(beds) == list(finite_size.SIZE_BEDS) == ["paper-mini", "paper-small", "paper-half", "paper"]  # fewest grains first
    assert [r["froude"] for r in beds["paper-half"]] == [1.0, 2.0 + 1e-9] and beds["paper-mini"] == []
    assert beds["paper-half"][0]["box_area"] == 1.0 and beds["paper"][0]["box_area"] == 2.0   # its own box
    assert [r["radius"] for r in finite_size.size_beds(rows, radius=0.075)["paper-half"]] == [0.075]
    assert finite_size.SIZE_RADIUS == 0.1
