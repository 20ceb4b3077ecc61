"""``dragbench collide`` and ``dragbench engines``."""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from adapters import ENGINE_NAMES, get_engine

from .collisions import CollisionSpec, run_collision


#: constructor options each engine takes (the reference engine realizes every contact option exactly)
ENGINE_OPTIONS = {"reference": {"precision"}, "yade": {"precision", "closest"},
                  "liggghts": {"closest", "mpi_ranks"}}


def engine_options(args) -> dict:
    """Engine constructor options from the shared CLI flags (only those the chosen engine takes).

    ``--closest`` is dropped for an engine that needs no fallback; ``--precision``/``--mpi`` for an engine
    without that option is refused (ValueError naming the flag).
    """
    engine = getattr(args, "engine", "reference")
    takes = ENGINE_OPTIONS.get(engine, set())
    opts = {}
    if getattr(args, "precision", None):
        if "precision" not in takes:
            raise ValueError(f"precision = {args.precision!r}: the {engine} engine has no precision option")
        opts["precision"] = args.precision
    if getattr(args, "closest", False) and "closest" in takes:
        opts["closest"] = True
    if getattr(args, "mpi", None):
        if "mpi_ranks" not in takes:
            raise ValueError(f"mpi = {args.mpi!r}: the {engine} engine does not run under MPI")
        opts["mpi_ranks"] = args.mpi
    return opts


def add_engine_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--precision", help="reference: float64|float32; yade: double|longdouble|float128|mpfr150")
    p.add_argument("--closest", action="store_true",
                   help="run the closest realizable contact model when the engine cannot realize the requested one "
                        "(the differences are recorded in the result)")


def register(sub) -> None:
    p = sub.add_parser("collide", help="one binary impact on one engine, measured against Hertz theory")
    p.add_argument("--engine", default="reference", choices=ENGINE_NAMES)
    p.add_argument("--young", type=float, default=1e9, help="Young's modulus E [Pa]")
    p.add_argument("--poisson", type=float, default=0.3, help="Poisson's ratio")
    p.add_argument("--density", type=float, default=2700.0, help="[kg/m^3]")
    p.add_argument("--radius", type=float, default=0.025, help="first sphere's radius [m]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--radius2", type=float, help="second sphere's radius [m] (default: equal spheres)")
    g.add_argument("--plane", action="store_true", help="impact on a rigid plane instead of a sphere")
    p.add_argument("--frozen-partner", action="store_true", help="the second sphere is a frozen grain")
    p.add_argument("--speed", type=float, default=0.5, help="relative approach speed V [m/s]")
    p.add_argument("--angle", type=float, default=0.0, help="impact angle from the line of centres [deg]")
    p.add_argument("--restitution", type=float, default=1.0)
    p.add_argument("--friction-angle", type=float, default=0.0, help="[deg]; mu = tan(angle)")
    p.add_argument("--damping-end", choices=("clamped", "free"), default="clamped")
    p.add_argument("--tangential", choices=("incremental", "total"), default="incremental")
    p.add_argument("--coulomb-cap", choices=("elastic", "total"), default="elastic")
    p.add_argument("--tangential-damping-ratio", type=float, default=1.0, help="C_t/C_n (paper: 1)")
    g2 = p.add_mutually_exclusive_group()
    g2.add_argument("--steps-per-contact", type=float, default=200.0)
    g2.add_argument("--dt", type=float, help="explicit time step [s]")
    p.add_argument("--workdir", type=Path, help="keep the engine's files here (default: a temporary directory)")
    add_engine_flags(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=collide)

    e = sub.add_parser("engines", help="list engines, versions, precision builds and availability")
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=engines)


def collide(args) -> int:
    spec = CollisionSpec(
        young=args.young, poisson=args.poisson, density=args.density, radius=args.radius, radius2=args.radius2,
        plane=args.plane, frozen_partner=args.frozen_partner, speed=args.speed, angle=args.angle,
        restitution=args.restitution, friction_angle=args.friction_angle, damping_end=args.damping_end,
        tangential_spring=args.tangential, coulomb_cap=args.coulomb_cap,
        tangential_damping_ratio=args.tangential_damping_ratio, steps_per_contact=args.steps_per_contact,
        dt=args.dt)
    engine = get_engine(args.engine, **engine_options(args))
    if args.workdir:
        outcome, result = run_collision(spec, engine, args.workdir)
    else:
        with tempfile.TemporaryDirectory(prefix="dragbench-collide-") as tmp:
            outcome, result = run_collision(spec, engine, tmp)
    data = outcome.to_dict()
    if args.json:
        print(json.dumps(data))
    else:
        h = spec.hertz()
        print(f"{args.engine} ({result.metadata.get('version', '')}), dt = {spec.time_step:.4g} s")
        for key, value in data.items():
            print(f"  {key:24s} {value:.6g}")
        print(f"  elastic Hertz: peak_force {h.peak_force:.6g} N, max_overlap {h.max_overlap:.6g} m, "
              f"contact_time {h.contact_time:.6g} s")
        for dev in result.metadata.get("deviations", []):
            print(f"  deviation: {dev}")
    return 0


def engines(args) -> int:
    rows = []
    for name in ENGINE_NAMES:
        try:
            info = get_engine(name).info()
            rows.append({"engine": name, "available": info.available, "version": info.version,
                         "precisions": list(info.precisions), "reason": info.reason})
        except ImportError as exc:
            rows.append({"engine": name, "available": False, "version": "", "precisions": [],
                         "reason": f"adapter not importable: {exc}"})
    if args.json:
        print(json.dumps(rows))
    else:
        for r in rows:
            state = "available" if r["available"] else f"unavailable ({r['reason']})"
            print(f"{r['engine']:10s} {r['version'] or '-':40s} {','.join(r['precisions']) or '-':35s} {state}")
    return 0 if all(r["available"] for r in rows) else 1
