"""The collision-suite case: a CollisionSpec, how to build and measure it, and what to expect.

Shared by the suite's own cases (:mod:`validation.compare.suite`) and the Chung & Ooi benchmarks
(:mod:`validation.compare.chung_ooi`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

from adapters.scene import Scene

from ..checks import Check, Expectation
from ..collisions import CollisionSpec, analyse_collision, collision_scene
from ..theory import ImpactReduction

__all__ = ["SuiteCase", "impact_curve", "model_label"]


def impact_curve(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> pd.DataFrame:
    """time, overlap and normal force on body 0 (along −x) of a recorded impact, for figures."""
    t = ts["time"].to_numpy()
    x0 = ts["x_0"].to_numpy()
    if scene.planes:
        overlap = spec.radius - (scene.planes[0].point[0] - x0)
    else:
        d = np.hypot(ts["x_1"].to_numpy() - x0, ts["y_1"].to_numpy() - ts["y_0"].to_numpy())
        overlap = spec.radius + spec.r2 - d
    return pd.DataFrame({"time": t, "overlap": overlap, "force": -ts["fx_0"].to_numpy(),
                         "tangential_force": -ts["fy_0"].to_numpy()})


def model_label(spec: CollisionSpec, frictional: bool) -> str:
    """The model column of a case's rows: end rule, and for frictional cases spring family and cap."""
    return f"{spec.damping_end}/{spec.tangential_spring}/{spec.coulomb_cap}-cap" if frictional else spec.damping_end


@dataclass(frozen=True)
class SuiteCase:
    """One collision: its spec, how to build and analyse it, what to expect, and what to compare across engines.

    ``reduction`` is the closed-form impact the expectations come from where there is one; the figures draw
    its curve, so a figure shows exactly the reference its check uses."""
    name: str
    spec: CollisionSpec
    expectations: dict[str, Expectation] = field(default_factory=dict)
    build: Callable[[CollisionSpec], Scene] | None = None
    analyse: Callable[[CollisionSpec, Scene, pd.DataFrame], dict[str, float]] | None = None
    frictional: bool = False
    cross_engine: tuple[str, ...] = ()      #: quantities compared with the reference engine of the same family
    cross_tolerance: float | None = 5e-3    #: None: the comparison is reported (informative), not asserted
    group: str = ""                         #: for figures: headon, layer, t1, t2, t3, t4, t7
    params: dict = field(default_factory=dict)
    curve: Callable[[CollisionSpec, Scene, pd.DataFrame], pd.DataFrame] | None = None   #: default impact_curve
    reduction: ImpactReduction | None = None

    def scene(self, spec: CollisionSpec | None = None) -> Scene:
        """The Scene of ``spec`` (default the case's own) through ``build`` or :func:`collision_scene`."""
        spec = spec or self.spec
        return self.build(spec) if self.build is not None else collision_scene(spec)

    def measure(self, spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
        """The measured quantities of a run (``analyse`` or :func:`analyse_collision`)."""
        if self.analyse is not None:
            return self.analyse(spec, scene, ts)
        return analyse_collision(spec, scene, ts).to_dict()

    def impact_curve(self, spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> pd.DataFrame:
        """The recorded force curve of a run (``curve`` or :func:`impact_curve`)."""
        return (self.curve or impact_curve)(spec, scene, ts)

    def checks(self, engine: str, spec: CollisionSpec, values: dict[str, float]) -> list[Check]:
        """One Check per expectation whose quantity was measured."""
        model = model_label(spec, self.frictional)
        return [e.check(engine, self.name, q, float(values[q]), model)
                for q, e in self.expectations.items() if q in values]
