"""The intruder-drag scene's parameters (Hilton & Tordesillas, PRE 88, 062203 (2013), Table I) and presets.

The paper's values (Table I and the text beside it) come from validation/data/paper_table1.yaml through
:data:`validation.paper.PAPER`; the presets change only the box, depth, intruder and run times.

Axes: the intruder moves along +x; y is the horizontal transverse axis; gravity is along −z (the paper
uses y as vertical and z as transverse).  x and y are periodic, z is open above a base layer of FROZEN
grains on a square lattice.  Heights are measured from z = 0, the bottom of the frozen layer.

Presets
-------
``paper``
    The paper's set-up: 2 × 2 m box, bed about 1.3 m deep (≈ 50 000 grains), intruder centred 0.6 m above
    the base and 0.7 m below the free surface, Δt = 1e-5 s, 1 s of transient then averaging for 9 s;
    the transient lasts longer where the intruder needs more than 1 s to travel 25 grain diameters (1.25 m,
    measured: see *Transient by travel* below).
    At ≈ 5e6 particle-steps/s one run is ≈ 3 h on this machine (see validation/drag/README.md).
``paper-half``
    The paper's bed at a quarter of its area: 1 × 1 m box, the paper's full depth (intruder 0.6 m above the
    base and 0.7 m below the surface, ≈ 11 300 free grains) and run times (1 s transient, or the time to travel 5
    grain diameters (1.25 m, as ``paper``), then averaging for 9 s; the intruder cycles through the periodic box
    as in the paper).
    The middle bed of the finite-size study (``dragbench cost --study drag-size``): between ``paper-mini``
    and ``paper`` in area, at the paper's overburden.
``paper-small``
    The paper's depth and run times (transient as ``paper``) in a 0.6 × 0.6 m box
    (≈ 4 200 free grains): the smallest square box
    that still gives R = 0.1 m (the paper's main intruder) its periodic clearance of 2R + 4 grain diameters.
    With ``paper-half`` and ``paper`` it is the finite-size study's row of beds that differ only in lateral
    size (same overburden, same intruder), so a change of drag between them is the box, not the depth.
``paper-mini``
    Keeps the grains (r̄ = 25 mm ± 10 %, E, ν, e, ρ, θ), g, Δt = 1e-5 s and the intruder radius
    (R = 75 mm by default) and speed; changes the box to 1.0 × 0.5 m, the bed depth to 0.65 m with the
    intruder 0.3 m above the base and ≈ 0.35 m below the surface (≈ 2 700 free grains), the transient to
    0.2 s or the time to travel 4 grain diameters (0.2 m ≥ R), whichever is longer, and the averaging window so that the whole travel stays below 0.9 L_x (the intruder never
    re-enters its own furrow), between 0.3 s and 2.0 s (at the fastest speeds the 0.3 s floor wins).
    The transverse period 0.5 m is 3.3 intruder diameters at R = 75 mm: the surface-to-surface gap to its periodic image is L_y − 2R = 0.35 m (7 grain diameters).
    :meth:`DragSetup.periodic_clearance` reports that gap and :meth:`DragSetup.validate` refuses a gap
    below 2R + 4 grain diameters (room for each intruder's disturbed layer, about R thick, plus a buffer),
    so R = 0.1 m is refused in this box.  Shallower depth means less overburden, so absolute drag is
    smaller than the paper's; the trends are what it tests.
``ci-tiny``
    Seconds: 0.4 × 0.4 m box, bed 0.35 m deep (≈ 390 grains; the intruder 2 grain diameters above the frozen
    base, :meth:`DragSetup.base_clearance`), R = 50 mm, settling capped at 0.5 s,
    0.02 s transient and 0.05 s of averaging.  Small but real: finite drag and contacts, not physics; no
    travel rule (1 cm of travel), because this preset compares engines on one trajectory, and pairing is
    sharpest before the engines' trajectories decorrelate (≈ 0.15 s), not in a steady state; its drag job also
    runs 8 paired branches (validation/drag/branches.py, ``PRESET_BRANCHES``) for steady-state verdicts.

Transient by travel (measured)
------------------------------
The averaging window starts where the pooled running drag stops changing, read off the stored paper-scale
runs of ``results/campaign/`` (reference engine): each run's drag binned by travel v·t into 0.25 m bins
(2.5 R at R = 0.1 m; 8–60 autocorrelation times τ of the stored runs), divided by the mean of its later
half of bins, pooled bin by bin
(:func:`validation.drag.statistics.pool_bins`) and read by :func:`validation.drag.statistics.steady_start`
(no slope left and the first two bins agreeing with the rest, 95 %); in brackets the rule's 95 % bootstrap
interval (:func:`validation.drag.statistics.steady_start_interval`):

============  =====  ======  ==================================  ==============================
preset        θ [°]  runs    steady from [m]                     preset transient (travel)
============  =====  ======  ==================================  ==============================
paper         0      14      1.25 (0.0 – 1.5)                    25 grain diameters = 1.25 m
paper         15     8       0.75 (0.25 – 2.25)                  (the larger of the two θ)
paper-half    15     5       0.25 (0.0 – 1.75)                   as ``paper`` (one row of beds)
paper-small   15     3       0.25 (0.25 – 1.25)                  as ``paper`` (one row of beds)
paper-mini    15     3       not measurable: records ≤ 1 m       4 grain diameters = 0.2 m (kept)
============  =====  ======  ==================================  ==============================

``paper-half`` and ``paper-small`` are steady sooner, but the three beds of the finite-size row keep one
transient and one window (same run times: a change of drag between them is the box, not the window), so
they take the largest measured start.  All measured beds hold R = 0.1 m, so the data cannot say whether
the transient scales with R; it is kept as a travel in grain diameters (max(k · 2r̄, R)).  In the paper bed
the first 0.25 m sit 11 % low and the next 0.5 m 3 % low (θ = 15°); at θ = 0° the record dips 3 % at
0.25–0.5 m and overshoots 2 % at 1.0–1.25 m; the smaller boxes' first bin is off by 7–14 %, the rest flat
within their errors (±2–4 %).  The table is the output of ``dragbench report --store results/campaign``
(section *Steady state by travel*, validation/drag/report/steady.py ``steady_state_lines``); the bootstrap
intervals are percentiles of 400 draws.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from adapters.scene import ContactModel, Material, SceneError, pwave_time_step
from validation.paper import PAPER

__all__ = ["DragSetup", "PRESETS", "preset", "froude", "drag_restitution", "RESTITUTION_MAPS"]

#: how the drag run's engines get their restitution from the set-up's e (see :func:`drag_restitution`)
RESTITUTION_MAPS = ("exact", "yade2013")


def froude(speed: float, intruder_radius: float, gravity: float = 9.8) -> float:
    """Fr = 2 v / √(g R) (the paper's τ_p/τ_i with τ_p = 2√(R/g), τ_i = R/v)."""
    return 2.0 * speed / math.sqrt(gravity * intruder_radius)


def speed_for_froude(fr: float, intruder_radius: float, gravity: float = 9.8) -> float:
    """v = Fr √(g R) / 2, the inverse of :func:`froude` (the one expression every set-up's speed uses, so that
    a point named by Fr is the same scene, bit for bit, wherever it is built)."""
    return fr * math.sqrt(gravity * intruder_radius) / 2.0


def drag_restitution(e: float, restitution_map: str, end_rule: str) -> float:
    """The restitution the drag run's engines receive for the set-up's e.

    ``exact``: e itself (every engine maps e to its damping constant α exactly for its end rule).
    ``yade2013``: the restitution realized by the Hertz–Mindlin law of YADE around 2013 (the paper's engine),
    which set α = √5 β(e), β(e) = −ln e / √(ln² e + π²) — LIGGGHTS' closed form, exact only when a contact
    may end in attraction (``free`` end rule) — while clamping the normal force at zero: the contact then
    ends early and rebounds faster, e_real = e(α = √5 β(e), clamped) ≈ 0.550 for e = 0.5 (public snapshot
    Togekey/yade_trunk, pkg/dem/HertzMindlin.cpp; restitution from :func:`reference_engine.damping.
    restitution_from_alpha`).  Giving every engine e_real reproduces that engine's grains exactly.
    """
    if restitution_map == "exact" or e >= 1.0:
        return float(e)
    if restitution_map != "yade2013":
        raise ValueError(f"restitution_map = {restitution_map!r}: allowed: {', '.join(RESTITUTION_MAPS)}")
    from reference_engine.damping import alpha_free_closed_form, restitution_from_alpha

    return restitution_from_alpha(alpha_free_closed_form(e), end_rule)


@dataclass(frozen=True)
class DragSetup:
    """Everything that defines one drag run (SI units, angles in degrees)."""
    name: str = "paper"
    box_x: float = 2.0                     #: periodic length along the drag direction [m]
    box_y: float = 2.0                     #: periodic transverse length [m]
    intruder_height: float = 0.6           #: intruder centre above z = 0 (bottom of the frozen base) [m]
    intruder_depth: float = PAPER.intruder_depth   #: intended intruder centre below the free surface [m]
    grain_radius: float = PAPER.grain_radius       #: mean grain radius r̄ [m]
    radius_spread: float = PAPER.radius_spread     #: radii uniform in r̄ (1 ± spread)
    young: float = PAPER.young                     #: E [Pa]
    poisson: float = PAPER.poisson
    restitution: float = PAPER.restitution
    density: float = PAPER.density                 #: ρ [kg/m³]
    friction_angle: float = 15.0           #: θ [deg] (one of the paper's 0, 7.5, 15, 30)
    intruder_radius: float = 0.1           #: R [m] (one of the paper's 0.05 … 0.125)
    speed: float = 1.0                     #: intruder speed v along +x [m/s]
    gravity: float = PAPER.gravity         #: g [m/s²], along −z
    dt: float = 1e-5                       #: time step [s]
    settle_time: float = PAPER.transient   #: shortest transient after the intruder starts, excluded from averages [s]
    transient_diameters: float = 0.0       #: > 0: the transient also lasts until the intruder has travelled
    #:                                        max(this many grain diameters, R) (see :attr:`transient`)
    total_time: float = PAPER.total_time   #: settle_time + the longest averaging window [s]
    max_travel_fraction: float = 0.0       #: > 0: cap the whole travel v·(transient + T_avg) at this fraction of box_x
    min_average_time: float = 0.0          #: lower bound on the averaging window when travel-capped [s]
    sample_interval: float = 1e-3          #: force sampling interval [s]
    bed_settle_time: float = 1.5           #: longest bed-settling run [s]
    ke_threshold: float = 1e-4             #: settling stops when KE per grain < ke_threshold · m̄ g r̄
    packing_guess: float = 0.60            #: settled packing fraction used to choose the grain count
    seed: int = 20131210                   #: numpy RNG seed for radii and insertion
    contact_model: ContactModel = ContactModel()
    target_ci: float = 0.0                 #: > 0: stop once the mean drag's 95 % half-width is below this
    #:                                        fraction of the mean (engines that can check their own samples
    #:                                        while running: the reference engine), at most at ``duration``
    target_check: float = 0.05             #: cadence of the target check [s of simulated time]
    restitution_map: str = "exact"         #: "exact" or "yade2013" (see :func:`drag_restitution`)
    snapshot_interval: float = 0.0         #: > 0: record the particles every this many seconds of the drag run
    #:                                        and export them with the job (VTK + LAMMPS dump); 0: none [s]

    # ------------------------------------------------------------------------------------ derived
    @property
    def bed_height(self) -> float:
        """Intended free-surface height above z = 0: intruder_height + intruder_depth."""
        return self.intruder_height + self.intruder_depth

    @property
    def froude(self) -> float:
        return froude(self.speed, self.intruder_radius, self.gravity)

    @property
    def grain_mass(self) -> float:
        """Mean grain mass m̄ = (4/3)π r̄³ ρ."""
        return 4.0 / 3.0 * math.pi * self.grain_radius ** 3 * self.density

    @property
    def grain_weight(self) -> float:
        """Weight of a grain of the mean radius, m(r̄) g = (4/3)π r̄³ ρ g [N] (the drag is normalised by the bed's
        mean grain weight ⟨m⟩g instead: validation/drag/measure.py ``grain_weight``, 1–2 % larger)."""
        return self.grain_mass * self.gravity

    @property
    def transient_travel(self) -> float:
        """Distance the intruder must travel before averaging starts [m]: max(k · 2r̄, R) for
        k = transient_diameters > 0, else 0.  A fixed time is not enough: at Fr = 0.25 in paper-mini the
        intruder has moved 2 cm (under half a grain diameter) after 0.2 s, and its furrow has not formed."""
        if self.transient_diameters <= 0:
            return 0.0
        return max(self.transient_diameters * 2.0 * self.grain_radius, self.intruder_radius)

    @property
    def transient(self) -> float:
        """Start of the averaging window [s]: max(settle_time, transient_travel / v)."""
        if self.speed > 0 and self.transient_travel > 0:
            return max(self.settle_time, self.transient_travel / self.speed)
        return self.settle_time

    @property
    def average_time(self) -> float:
        """Length of the averaging window [s]: total_time − settle_time, or with a travel cap
        min(that, max(min_average_time, f L_x / v − transient))."""
        window = self.total_time - self.settle_time
        if self.max_travel_fraction > 0 and self.speed > 0:
            capped = self.max_travel_fraction * self.box_x / self.speed - self.transient
            window = min(window, max(self.min_average_time, capped))
        return window

    @property
    def duration(self) -> float:
        """Drag-run duration: transient plus averaging window."""
        return self.transient + self.average_time

    def periodic_clearance(self) -> float:
        """Surface-to-surface gap between the intruder and its nearest periodic image: min(L_x, L_y) − 2R [m]."""
        return min(self.box_x, self.box_y) - 2.0 * self.intruder_radius

    def base_clearance(self) -> float:
        """Gap between the intruder's bottom and the frozen base's top: intruder_height − R − 2r̄ [m] (the base
        is a layer of grains of radius r̄ centred at z = r̄, :func:`validation.drag.bed.base_lattice`).

        :meth:`validate` asks for 2 grain diameters, 4r̄.  The intruder is kinematic (any force holds its
        speed) and the base frozen, so a grain that cannot get out from under it is crushed: with 2r̄ (ci-tiny
        at intruder_height = 0.15 m) a grain of r = 1.07 r̄ on one seated in a base hollow was pressed to an
        overlap of 0.5 r (drag 29 kN; ≈ 250 N at 4r̄) and the 0.6 m box's run diverged at t = 0.27 s."""
        return self.intruder_height - self.intruder_radius - 2.0 * self.grain_radius

    def with_(self, **changes) -> "DragSetup":
        return dataclasses.replace(self, **changes)

    def bed_key(self) -> dict:
        """The fields that define the settled bed (speed, run times and what the drag run records excluded)."""
        skip = {"name", "speed", "settle_time", "transient_diameters", "total_time", "max_travel_fraction", "min_average_time",
                "sample_interval", "target_ci", "target_check", "restitution_map", "snapshot_interval"}
        out = {}
        for f in dataclasses.fields(self):
            if f.name in skip:
                continue
            v = getattr(self, f.name)
            # ContactModel.to_dict leaves out later options at their defaults: beds settled before they existed keep
            # their key
            out[f.name] = v.to_dict() if hasattr(v, "to_dict") else dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
        return out

    def __post_init__(self):
        # checked where it is built: the name labels results and derived scene names (adapters.scene.check_name)
        from adapters.scene import check_name

        check_name("name", self.name)

    def validate(self) -> "DragSetup":
        """Raise ValueError (one line: field, value, what is allowed) for an unusable set-up."""
        positive = ("box_x", "box_y", "intruder_height", "intruder_depth", "grain_radius", "density",
                    "intruder_radius", "gravity", "dt", "total_time", "sample_interval", "bed_settle_time")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r}: must be a finite number > 0")
        if not 0 <= self.radius_spread < 0.5:
            raise ValueError(f"radius_spread = {self.radius_spread!r}: allowed range is [0, 0.5)")
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"speed = {self.speed!r}: must be >= 0 m/s")
        if not 0 <= self.settle_time < self.total_time:
            raise ValueError(f"settle_time = {self.settle_time!r}: must be in [0, total_time = {self.total_time})")
        if not (math.isfinite(self.transient_diameters) and self.transient_diameters >= 0):
            raise ValueError(f"transient_diameters = {self.transient_diameters!r}: must be a finite number >= 0")
        if not (isinstance(self.target_ci, (int, float)) and math.isfinite(self.target_ci) and 0 <= self.target_ci < 1):
            raise ValueError(f"target_ci = {self.target_ci!r}: must be a relative half-width in (0, 1), or 0 (off)")
        if not (isinstance(self.target_check, (int, float)) and math.isfinite(self.target_check)
                and self.target_check >= self.sample_interval):
            raise ValueError(f"target_check = {self.target_check!r}: must be a time >= sample_interval = "
                             f"{self.sample_interval} s")
        if self.restitution_map not in RESTITUTION_MAPS:
            raise ValueError(f"restitution_map = {self.restitution_map!r}: allowed: {', '.join(RESTITUTION_MAPS)}")
        if self.average_time < self.sample_interval * 4:
            raise ValueError(f"average_time = {self.average_time!r}: needs at least 4 samples of "
                             f"{self.sample_interval} s")
        self._validate_snapshots()
        self._validate_time_step(self._validated_material())
        for name in ("bed_settle_time", "duration"):
            if getattr(self, name) < self.dt * (1 - 1e-9):
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be at least one time step (dt = {self.dt} s)")
        for name in ("ke_threshold", "max_travel_fraction", "min_average_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} = {v!r}: must be a finite number >= 0")
        if not (isinstance(self.packing_guess, (int, float)) and 0 < self.packing_guess < DENSEST_PACKING):
            raise ValueError(f"packing_guess = {self.packing_guess!r}: allowed range is (0, {DENSEST_PACKING:.4f}) "
                             "(the densest sphere packing, π/√18)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2 ** 63:
            raise ValueError(f"seed = {self.seed!r}: must be a whole number in [0, 2^63)")
        need = 2.0 * self.intruder_radius + 8.0 * self.grain_radius
        for name in ("box_y", "box_x"):
            gap = getattr(self, name) - 2.0 * self.intruder_radius
            if gap < need * (1 - 1e-9):
                raise ValueError(f"{name} = {getattr(self, name)!r}: the intruder (R = {self.intruder_radius}) must "
                                 f"clear its periodic image by 2R + 4 grain diameters = {need:.3g} m (gap {gap:.3g} m)")
        # from the base's top (z = 2r̄), not z = 0: why, in base_clearance
        lowest = self.intruder_radius + 6.0 * self.grain_radius
        if self.base_clearance() < 4.0 * self.grain_radius * (1 - 1e-9):
            raise ValueError(f"intruder_height = {self.intruder_height!r}: the intruder (R = {self.intruder_radius}) "
                             f"must sit >= 2 grain diameters above the frozen base's top at 2 r̄ = "
                             f"{2 * self.grain_radius:g} m; allowed: intruder_height >= R + 6 r̄ = {lowest:.4g} m")
        spacing = 2.0 * self.grain_radius
        for name in ("box_x", "box_y"):
            cells = getattr(self, name) / spacing
            if abs(cells - round(cells)) > 1e-6:
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be a whole number of base-lattice "
                                 f"spacings 2 r̄ = {spacing} m")
        return self

    def grain_material(self) -> Material:
        """The grains' material (the intruder is made of it too)."""
        return Material(young=self.young, poisson=self.poisson, density=self.density,
                        restitution=self.restitution, friction_angle=self.friction_angle, name="grain")

    def _validated_material(self) -> Material:
        """:meth:`grain_material`, its errors named by this set-up's fields (``young``, not ``material.young``)."""
        try:
            return self.grain_material()
        except SceneError as err:
            field = err.field_name.removeprefix("material.")
            raise ValueError(f"{field} = {err.value!r}: {err.allowed}") from None

    def _validate_time_step(self, grain: Material) -> None:
        """dt within the p-wave bound r_min/c_P that every scene of this set-up is held to
        (``adapters.scene.Scene``), checked here before a bed is built: r_min = r̄(1 − spread), the smallest
        radius the insertion can draw, so the bound is that of the smallest possible grain."""
        r_min = self.grain_radius * (1.0 - self.radius_spread)
        bound = pwave_time_step((grain,), np.array([r_min]), np.array([0]))
        if self.dt > bound:
            raise ValueError(f"dt = {self.dt!r}: exceeds the p-wave stability bound r_min/c_P = {bound:.4g} s of the "
                             f"smallest grain (r_min = r̄(1 − radius_spread) = {r_min:.4g} m); allowed: dt <= {bound:.4g} s")

    def _validate_snapshots(self) -> None:
        """snapshot_interval: 0 (off), or between one time step (the engines record every round(Δ/Δt) steps)
        and the drag run's duration (else no frame would be recorded)."""
        v = self.snapshot_interval
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"snapshot_interval = {v!r}: must be a time >= 0 s (0: no snapshots)")
        if v > 0 and not self.dt * (1 - 1e-9) <= v <= self.duration * (1 + 1e-9):
            raise ValueError(f"snapshot_interval = {v!r}: must be between dt = {self.dt} s and the drag run's "
                             f"duration {self.duration:.6g} s, or 0 (no snapshots)")


#: the densest packing of equal spheres, π/√18 (Kepler; Hales 2005): the bound on a packing-fraction guess
DENSEST_PACKING = math.pi / math.sqrt(18.0)

PRESETS: dict[str, DragSetup] = {
    # transients by travel measured on the stored runs (module docstring, *Transient by travel*)
    "paper": DragSetup(name="paper", transient_diameters=25.0),
    "paper-half": DragSetup(name="paper-half", box_x=1.0, box_y=1.0, transient_diameters=25.0),
    "paper-small": DragSetup(name="paper-small", box_x=0.6, box_y=0.6, transient_diameters=25.0),
    "paper-mini": DragSetup(
        name="paper-mini", box_x=1.0, box_y=0.5, intruder_height=0.3, intruder_depth=0.35,
        intruder_radius=0.075, settle_time=0.2, transient_diameters=4.0, total_time=2.2, max_travel_fraction=0.9, min_average_time=0.3,
        sample_interval=1e-3, bed_settle_time=2.5),
    "ci-tiny": DragSetup(
        name="ci-tiny", box_x=0.4, box_y=0.4, intruder_height=0.2, intruder_depth=0.15,
        intruder_radius=0.05, speed=0.5, settle_time=0.02, total_time=0.07, sample_interval=5e-4,
        bed_settle_time=0.5, ke_threshold=1e-2),
}


def preset(name: str, **changes) -> DragSetup:
    """A named preset with some fields replaced, validated."""
    if name not in PRESETS:
        raise ValueError(f"preset = {name!r}: allowed: {', '.join(PRESETS)}")
    return PRESETS[name].with_(**changes).validate()
