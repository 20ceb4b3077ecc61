"""LIGGGHTS output parsers and result assembly on stored outputs (tests/adapters/data/liggghts/, made by
regenerate.py there from real LIGGGHTS 3.8.0 runs).  No LIGGGHTS needed.  What both LAMMPS-family engines
share is tested on both engines' outputs in test_lammps_family.py."""
from __future__ import annotations

from adapters.base import METADATA_KEYS
from adapters.liggghts import LiggghtsEngine, parse
from lammps_family import LIGGGHTS


def test_version_from_header():
    assert parse.parse_version(LIGGGHTS.text("collision.log")) == "3.8.0"
    assert parse.parse_version("LAMMPS (29 Sep 2021)\n") is None


def test_read_results_builds_the_result_from_stored_outputs(tmp_path):
    scene = LIGGGHTS.scene()
    meta = LIGGGHTS.result(tmp_path).metadata
    assert meta["version"] == "3.8.0" and meta["steps"] == 40 and meta["wall_time"] == 0.5
    assert meta["contact_model"]["damping_end"] == "clamped"
    assert set(METADATA_KEYS) <= set(meta), set(METADATA_KEYS) - set(meta)
    assert meta["complete"] is True and meta["scene_name"] == scene.name
    assert meta["effects"] == sorted(e.value for e in scene.effects)
    assert meta["source_fingerprint"] == LiggghtsEngine().identity().source_fingerprint
    assert meta["liggghts_settings"] == {"limitForce": "on", "tangential_damping": "on"}
