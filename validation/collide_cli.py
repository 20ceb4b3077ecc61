"""``dragbench collide`` (one binary impact against Hertz theory) and ``dragbench engines`` (what is installed)."""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys

from adapters import ENGINE_NAMES
from adapters.scene import VELOCITY_ARMS

from .cli_common import (DENSITY, LENGTH, MODULUS, SPEED, JsonLines, UsageError, add_engine_arg, add_engine_flags,
                         add_out_arg, build_engines, engine_binary, number)
from .collisions import CollisionSpec, run_collision

#: --plane-material choices and what the plane is made of
PLANE_MATERIALS = {
    "rigid": "E many times the grain's (rigid_plane_young_factor in validation/data/chung_ooi_2011.yaml), as "
             "Chung & Ooi's stiff plane: E* = E/(1 − ν²)",
    "grain": "the grain's own material (E* is half a rigid plane's)",
}


def plane_young_factor(plane_material: str) -> float:
    """The plane's Young's modulus over the grain's for a --plane-material choice.

    'rigid' is the Chung & Ooi (2011) suite's stiff plane (the factor in validation/data/chung_ooi_2011.yaml,
    1e6: E* within ~1e-6 of E/(1 − ν²)); 'grain' gives the plane the grain's own constants.
    """
    if plane_material == "grain":
        return 1.0
    if plane_material == "rigid":
        from .compare.chung_ooi_data import load_data

        return float(load_data()["rigid_plane_young_factor"])
    raise ValueError(f"plane_material = {plane_material!r}: allowed: {', '.join(PLANE_MATERIALS)}")


#: --steps-per-contact above this is a mistake, not a study: the impact alone would take ~2.5e6 steps
MAX_STEPS_PER_CONTACT = 1e6
#: the most steps a collide run may take (an explicit --dt far below the contact time asks for more)
MAX_STEPS = 10**8


class _Given(argparse.Action):
    """Store the value and remember that it was given (so that a flag that needs another one can say so)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        setattr(namespace, f"{self.dest}_given", True)


def register(sub) -> None:
    p = sub.add_parser("collide", help="one binary impact on one engine, measured against Hertz theory",
                       description="One binary impact on one engine, measured against Hertz theory.")
    add_engine_arg(p)
    p.add_argument("--young", type=number(**MODULUS), default=1e9, help="Young's modulus E [Pa]")
    p.add_argument("--poisson", type=number(-1, 0.5, lo_open=True, hi_open=True), default=0.3,
                   help="Poisson's ratio ν")
    p.add_argument("--density", type=number(**DENSITY), default=2700.0, help="density [kg/m^3]")
    p.add_argument("--radius", type=number(**LENGTH), default=0.025, help="first sphere's radius [m]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--radius2", type=number(**LENGTH), help="second sphere's radius [m] (none: equal spheres)")
    g.add_argument("--plane", action="store_true", help="impact on a plane instead of a sphere")
    p.add_argument("--plane-material", choices=tuple(PLANE_MATERIALS), default="rigid", action=_Given,
                   help="with --plane: " + "; ".join(f"{k}: {v}" for k, v in PLANE_MATERIALS.items()))
    p.add_argument("--frozen-partner", action="store_true", help="the second sphere is a frozen grain")
    p.add_argument("--speed", type=number(**SPEED), default=0.5, help="relative approach speed V [m/s]")
    p.add_argument("--angle", type=number(0, 90, hi_open=True, unit="deg"), default=0.0,
                   help="impact angle from the line of centres [deg]")
    p.add_argument("--restitution", type=number(0, 1, lo_open=True), default=1.0,
                   help="normal coefficient of restitution e")
    p.add_argument("--friction-angle", type=number(0, 90, hi_open=True, unit="deg"), default=0.0,
                   help="interparticle friction angle [deg]; μ = tan")
    p.add_argument("--damping-end", choices=("clamped", "free"), default="clamped",
                   help="damping end rule: clamped (no attraction) or free")
    p.add_argument("--tangential", choices=("incremental", "total"), default="incremental",
                   help="tangential spring: incremental (rotated history) or total displacement")
    p.add_argument("--coulomb-cap", choices=("elastic", "total"), default="elastic",
                   help="Coulomb cap on the elastic spring force or on the total tangential force")
    p.add_argument("--tangential-damping-ratio", type=number(0, 1e3), default=1.0, help="C_t/C_n (paper: 1)")
    p.add_argument("--velocity-arm", choices=VELOCITY_ARMS, default="deformed",
                   help="arm of the contact-point rotational velocity: deformed (r - delta/2; YADE, LIGGGHTS) or "
                        "radius (the full radius; LAMMPS)")
    p.add_argument("--twist-rotation", action="store_true",
                   help="the incremental spring's force also turns about the normal with the pair's spin (YADE)")
    g2 = p.add_mutually_exclusive_group()
    g2.add_argument("--steps-per-contact", type=number(5, MAX_STEPS_PER_CONTACT), default=200.0,
                    help="time step = elastic Hertz contact time / this")
    g2.add_argument("--dt", type=number(0, lo_open=True, unit="s"),
                    help="explicit time step [s] (none: from --steps-per-contact); one above the p-wave stability "
                         "bound r_min/c_P is refused unless --allow-unstable-dt")
    p.add_argument("--allow-unstable-dt", action="store_true",
                   help="run an explicit --dt above the p-wave stability bound (stability studies)")
    add_out_arg(p, "collide", "directory for the engine's files")
    add_engine_flags(p)
    p.add_argument("--snapshots", type=float, metavar="DT",
                   help="export the particles every DT seconds to OUT/particles (VTK .vtu/.pvd and LAMMPS dump)")
    p.add_argument("--json", action="store_true", help="print one JSON object (JSON Lines, one line)")
    p.set_defaults(func=collide)

    e = sub.add_parser("engines", help="list the engines: availability, binary, version, precision builds",
                       description="List the engines: availability, binary path, version and precision builds. "
                                   "Exit status 1 when one is unavailable.")
    e.add_argument("--json", action="store_true", help="print one JSON object per engine (JSON Lines)")
    e.set_defaults(func=engines)


def spec_from_args(args) -> CollisionSpec:
    """The CollisionSpec the flags describe (the plane material only with --plane), checked against the flags
    before any Scene is built: UsageError naming the flag for an explicit --dt above the p-wave stability bound
    (without --allow-unstable-dt) or one that would take more than MAX_STEPS steps."""
    if getattr(args, "plane_material_given", False) and not args.plane:
        raise UsageError("--plane-material", args.plane_material, "applies to a plane impact only (add --plane)")
    spec = _spec(args)
    hertz = spec.hertz()
    if not all(math.isfinite(v) and v > 0 for v in (hertz.peak_force, hertz.max_overlap, hertz.contact_time)):
        raise UsageError("--young/--density/--radius/--speed", (args.young, args.density, args.radius, args.speed),
                         f"the elastic Hertz impact is not finite ({hertz}); choose values nearer each other")
    if args.dt is not None:
        check_dt(spec, args.dt, getattr(args, "allow_unstable_dt", False))
    return spec


def check_dt(spec: CollisionSpec, dt: float, allow_unstable: bool) -> None:
    """UsageError on --dt when it exceeds the p-wave bound r_min/c_P of the spec's grains (the paper's
    stability bound, :func:`adapters.scene.pwave_time_step`) unless ``allow_unstable``, or when the impact
    (about 2.5 elastic Hertz contact times, see :func:`validation.collisions.collision_scene`) would take more
    than MAX_STEPS steps."""
    import numpy as np

    from adapters.scene import pwave_time_step

    bound = pwave_time_step([spec.material], np.array([min(spec.radius, spec.r2)]), np.array([0]))
    if dt > bound and not allow_unstable:
        raise UsageError("--dt", dt, f"exceeds the p-wave stability bound r_min/c_P = {bound:.4g} s "
                                     "(add --allow-unstable-dt to run it anyway)")
    steps = 2.5 * spec.hertz().contact_time / dt
    if steps > MAX_STEPS:
        raise UsageError("--dt", dt, f"the impact would take {steps:.3g} steps (at most {MAX_STEPS:.0e}); the "
                                     f"elastic Hertz contact time is {spec.hertz().contact_time:.4g} s")


def _spec(args) -> CollisionSpec:
    return CollisionSpec(
        young=args.young, poisson=args.poisson, density=args.density, radius=args.radius, radius2=args.radius2,
        plane=args.plane, plane_young_factor=plane_young_factor(args.plane_material) if args.plane else 1.0,
        frozen_partner=args.frozen_partner, speed=args.speed, angle=args.angle,
        restitution=args.restitution, friction_angle=args.friction_angle, damping_end=args.damping_end,
        tangential_spring=args.tangential, coulomb_cap=args.coulomb_cap,
        tangential_damping_ratio=args.tangential_damping_ratio, velocity_arm=args.velocity_arm,
        twist_rotation=args.twist_rotation, steps_per_contact=args.steps_per_contact, dt=args.dt)


def collide(args) -> int:
    spec = spec_from_args(args)
    snapshots = None
    if args.snapshots is not None:
        # only here: run_cli imports pandas, which a plain collide never needs (start-up, benchmarks/README.md, "Start-up and memory")
        from .collisions import collision_scene
        from .run_cli import with_snapshots

        snapshots = with_snapshots(collision_scene(spec), args.snapshots)
    (name, engine), = build_engines(args, "collide").items()
    outcome, result = run_collision(spec, engine, args.out,
                                    snapshots.recording.snapshot_interval if snapshots is not None else 0.0)
    files = []
    if snapshots is not None:
        from adapters.particles import export_result

        files = export_result(result, snapshots, args.out / "particles", name)
    h = spec.hertz()
    e_star, r_star, m_star = spec.reduced()
    record = {"engine": name, "version": result.metadata.get("version", ""), "dt": spec.time_step,
              "partner": ("plane" if spec.plane else "frozen sphere" if spec.frozen_partner else "sphere"),
              **({"plane_material": args.plane_material, "plane_young_factor": spec.plane_young_factor}
                 if spec.plane else {}),
              **outcome.to_dict(),
              "hertz": {"e_star": e_star, "r_star": r_star, "m_star": m_star, **dataclasses.asdict(h)},
              "deviations": [str(d) for d in result.metadata.get("deviations", [])],
              **({"files": [str(f) for f in files]} if files else {})}
    if args.json:
        JsonLines()(record)
        return 0
    print(f"{name} ({record['version']}), dt = {spec.time_step:.4g} s, partner: {record['partner']}"
          + (f", plane material: {args.plane_material} (E = {spec.plane_young_factor:g} × the grain's)"
             if spec.plane else ""))
    for key, value in outcome.to_dict().items():
        print(f"  {key:24s} {value:.6g}")
    print(f"  elastic Hertz (E* {e_star:.6g} Pa, R* {r_star:.6g} m, m* {m_star:.6g} kg): peak_force "
          f"{h.peak_force:.6g} N, max_overlap {h.max_overlap:.6g} m, contact_time {h.contact_time:.6g} s")
    for dev in record["deviations"]:
        print(f"  deviation: {dev}")
    print(f"  engine files in {args.out}" + (f"; {len(files)} particle files in {args.out / 'particles'}"
                                             if files else ""))
    return 0


def engine_rows() -> list[dict]:
    """One row per engine: name, available, binary path, version, precision builds, reason."""
    from adapters import get_engine

    rows = []
    for name in ENGINE_NAMES:
        engine = get_engine(name)
        info = engine.info()
        rows.append({"engine": name, "available": bool(info.available), "binary": engine_binary(engine, info),
                     "version": info.version, "precisions": list(info.precisions), "reason": info.reason})
    return rows


def engines(args) -> int:
    rows = engine_rows()
    if args.json:
        out = JsonLines()
        for r in rows:
            out(r)
    else:
        header = ("engine", "available", "binary", "version", "precisions")
        table = [[r["engine"], "yes" if r["available"] else "no", r["binary"] or "(in-process)",
                  r["version"] or "-", ",".join(r["precisions"]) or "-"] for r in rows]
        widths = [max(len(h), *(len(t[i]) for t in table)) for i, h in enumerate(header)]
        for line in [list(header)] + table:
            print("  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip())
        for r in rows:
            if not r["available"]:
                print(f"{r['engine']}: {r['reason']}", file=sys.stderr)
    return 0 if all(r["available"] for r in rows) else 1

