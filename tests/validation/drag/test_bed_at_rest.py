"""A bed not at rest is never used silently: settled further up to a second cap, then refused for drag runs."""
import pytest

from validation.drag import bed as bedmod
from validation.drag.bed import (BedNotAtRest, SETTLE_EXTENSION, Bed, bed_at_rest, drag_scene,
                                 prepare_bed, require_at_rest)
from validation.drag.presets import preset


def _info(ke, threshold, **more):
    return {"key": "b0d", "ke_per_grain": ke, "ke_threshold": threshold, "settle_time": 1.5, **more}


def test_a_bed_above_its_threshold_is_refused_naming_bed_ke_ratio_and_cap(tiny_cache):
    s = preset("ci-tiny")
    # the session's bed, whatever key today's sources give it
    settled = bedmod.load_bed(next(d for d in (tiny_cache / "beds").iterdir() if not d.name.startswith(".")))
    # the stored paper beds at θ = 0°: KE 5.75e-5 J against a threshold of 4.33e-6 J at the 1.5 s cap
    moving = Bed(settled.scene, settled.intruder, _info(5.752e-5, 4.3295e-6, setup={"bed_settle_time": 1.5}))
    assert not bed_at_rest(moving)
    with pytest.raises(BedNotAtRest, match=r"bed b0d: not at rest .* = 13\.3 × its threshold 4\.33e-06 J .*cap \(1\.5 s\)"):
        drag_scene(moving, s)
    resting = Bed(settled.scene, settled.intruder, _info(4.2e-6, 4.3295e-6, settle_cap=3.0))
    assert bed_at_rest(resting)
    require_at_rest(resting)
    drag_scene(resting, s)
    with pytest.raises(BedNotAtRest, match="recorded no kinetic energy"):
        require_at_rest(Bed(settled.scene, settled.intruder, {"key": "old"}))


def test_a_settle_too_short_to_settle_is_stored_but_refused_for_drag_runs(tmp_path, monkeypatch):
    """Cap 0.05 s (the grains are still falling) plus the extension: KE far above the threshold."""
    monkeypatch.setattr(bedmod, "MAX_SETTLES", 1)          # one settle: the depth correction is not under test
    s = preset("ci-tiny", bed_settle_time=0.05)
    bed = prepare_bed(s, tmp_path)
    info = bed.info
    assert not info["at_rest"] and info["stopped"] == ""
    assert info["extension_time"] == pytest.approx(SETTLE_EXTENSION * 0.05)
    assert info["settle_time"] == pytest.approx(0.05 * (1 + SETTLE_EXTENSION))
    assert info["settle_cap"] == pytest.approx(0.05 * (1 + SETTLE_EXTENSION))
    assert info["ke_per_grain"] > 10 * info["ke_threshold"]
    with pytest.raises(BedNotAtRest, match=rf"bed {bed.key}: not at rest .*cap \(0\.1 s\)"):
        drag_scene(bed, s)
    # the sweep refuses it before any drag job is made
    from validation.drag.sweep import plan
    with pytest.raises(BedNotAtRest):
        plan([s], ["reference"], tmp_path / "out", tmp_path)


def test_a_settle_that_hits_its_first_cap_is_settled_further_until_at_rest(tmp_path, monkeypatch):
    """ci-tiny needs ≈ 0.46 s to fall below its threshold: a 0.3 s cap reaches it only by the extension."""
    monkeypatch.setattr(bedmod, "MAX_SETTLES", 1)
    s = preset("ci-tiny", bed_settle_time=0.3)
    bed = prepare_bed(s, tmp_path)
    info = bed.info
    assert info["at_rest"] and info["stopped"].startswith("KE per grain")
    assert 0.0 < info["extension_time"] < SETTLE_EXTENSION * 0.3
    assert 0.3 < info["settle_time"] < 0.3 * (1 + SETTLE_EXTENSION)
    assert info["ke_per_grain"] < info["ke_threshold"]
    assert drag_scene(bed, s).particles.count == bed.scene.particles.count
