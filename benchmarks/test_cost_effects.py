"""pytest-benchmark: reference-engine cost per step with each effect on/off and per neighbour-list skin.

Run: ``python -m pytest benchmarks/test_cost_effects.py --benchmark-only`` (not collected by the test suite:
``testpaths = tests``).  The scene is the hard-case intruder bed (361 grains, HCP, kinematic intruder at
2.5 m/s; no settling needed), so the numbers compare like with like; ``dragbench cost --study effects``
measures the same switches on the settled ci-tiny bed, and prices them in mean drag by paired branches
(validation/studies/drag_cost.py).
"""
from __future__ import annotations

import pytest

from validation.studies.cost import EFFECT_VARIANTS, effect_timings
from validation.studies.hard_cases import fast_intruder

SCENE = fast_intruder().scene
R = 0.025
# effect_timings reads a variant's "drop" (effect names) and "skin" [m]: the effects study's own variants
VARIANTS = {**{name: {"drop": drop} for name, drop in EFFECT_VARIANTS.items()},
            **{f"skin {f:g} r": {"skin": f * R} for f in (0.05, 0.2, 0.8)}}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_cost_per_step(benchmark, variant):
    timings = benchmark.pedantic(effect_timings, args=(SCENE, 400, {variant: VARIANTS[variant]}),
                                 kwargs={"repeats": 1}, rounds=3, iterations=1)
    t = timings[variant]
    benchmark.extra_info.update(wall_per_step=t["wall_per_step"], pairs=t["pairs"], rebuilds=t["rebuilds"])
    assert t["wall_per_step"] > 0
