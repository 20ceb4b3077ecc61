"""``dragbench drag`` (run a sweep) and ``dragbench report`` (rebuild the report from cached results).

Engines and output follow :mod:`validation.cli_common`; ``--json`` prints one object per job: first those found
finished in the cache (``status`` cached), then each job as it finishes (``status`` done or failed).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .cli_common import (LENGTH, JsonLines, add_engines_arg, add_out_arg, add_timeout_arg, available_engines,
                         check_out_dir, check_scheduler, default_out, number, number_list)
from .drag.presets import PRESETS, preset


def register(sub) -> None:
    p = sub.add_parser("drag", help="intruder-drag sweep over engines × R × v × θ (cached, resumable)",
                       description="Intruder-drag sweep over engines × R × v × θ (cached, resumable).")
    p.add_argument("--preset", choices=sorted(PRESETS),
                   help="bed, material and run lengths (none: the config's preset, else ci-tiny)")
    p.add_argument("--config", type=Path, help="a TOML sweep file: preset, any DragSetup field, grid, engines "
                                               "(see validation/scene_file.py); flags given override it")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="FIELD=VALUE",
                   help="set any DragSetup field (repeatable), e.g. --set box_y=0.6 --set contact_model.damping_end=free")
    add_engines_arg(p, default=("reference",))
    p.set_defaults(engines=None)           # none given: the --config file's engines, else reference
    p.add_argument("--radii", type=number_list(**LENGTH), help="intruder radii R [m] (none: the preset's)")
    p.add_argument("--speeds", type=number_list(0, 1e4, unit="m/s"),
                   help="intruder speeds v [m/s] (none: the preset's)")
    p.add_argument("--froude", type=number_list(0, 1e3, lo_open=True),
                   help="Froude numbers instead of --speeds: v = Fr √(gR) / 2 (none: use the speeds)")
    p.add_argument("--friction", type=number_list(0, 90, hi_open=True, unit="deg"),
                   help="friction angles θ [deg] (none: the preset's)")
    p.add_argument("--workers", type=number(0, integer=True), default=1,
                   help="local worker processes (0: run in this process)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port): submit the jobs there (none: run "
                                       "them here); one that does not answer within seconds is refused")
    p.add_argument("--mpi-ranks", "--mpi", dest="mpi_ranks", type=number(1, integer=True),
                   help="LIGGGHTS MPI ranks per run (none: 1)")
    add_timeout_arg(p)
    add_out_arg(p, "drag", "output directory (jobs, report, cache)")
    p.add_argument("--cache", type=Path, help="bed cache directory (none: OUT/cache)")
    p.add_argument("--bed", type=Path,
                   help="a settled bed's directory to use for every job, e.g. one settled by an older kernel "
                        "(none: settle or reuse the cached bed of the current kernel)")
    p.add_argument("--no-report", action="store_true", help="do not rebuild the report after the sweep")
    p.add_argument("--json", action="store_true", help="print one JSON object per job as it finishes")
    p.set_defaults(func=drag)

    r = sub.add_parser("report", help="rebuild a drag sweep's figures, table and report from cached results",
                       description="Rebuild a drag sweep's figures, table and report from cached results.")
    r.add_argument("dir", type=Path, nargs="?", default=default_out("drag"),
                   help="the sweep's output directory (--out of dragbench drag)")
    r.add_argument("--cache", type=Path, help="bed cache directory (none: DIR/cache)")
    r.set_defaults(func=report)


def setups_from_args(args):
    """The set-ups named by the CLI flags and the --config sweep file (flags win): the base preset, then the
    file's [setup], then each --set; speeds from --speeds, or from --froude per radius."""
    from .drag.presets import froude as froude_number
    from .drag.sweep import grid
    from .scene_file import apply_settings, load_sweep_file, parse_setting

    config = load_sweep_file(args.config, args.preset) if getattr(args, "config", None) else None
    base = config.base if config else preset(args.preset or "ci-tiny")
    settings = dict(parse_setting(text) for text in getattr(args, "settings", []))
    if settings:
        base = apply_settings(base, settings)

    def pick(name):
        given = getattr(args, name)
        return given if given else (getattr(config, name) if config else None)

    radii = pick("radii") or [base.intruder_radius]
    frictions = pick("friction") or [base.friction_angle]
    froude, speeds_given = pick("froude"), pick("speeds")
    if args.froude and args.speeds:
        raise ValueError("--froude and --speeds: give one of them")
    if args.froude or args.speeds:             # a flag replaces the file's choice between the two
        froude, speeds_given = args.froude, args.speeds
    setups = []
    for radius in radii:
        if froude:
            speeds = [fr * math.sqrt(base.gravity * radius) / 2.0 for fr in froude]
        else:
            speeds = speeds_given or [base.speed]
        setups += grid(base, [radius], speeds, frictions)
    assert all(froude_number(s.speed, s.intruder_radius, s.gravity) > 0 or s.speed == 0 for s in setups)
    return setups


def _with_config_engines(args):
    """``args`` with the engines: --engines, else the --config file's, else reference."""
    from .cli_common import engine_names
    from .scene_file import load_sweep_file

    if args.engines is not None:
        return args
    config = load_sweep_file(args.config, args.preset) if getattr(args, "config", None) else None
    names = config.engines if config and config.engines else ["reference"]
    return argparse.Namespace(**{**vars(args), "engines": engine_names(",".join(names))})


def job_summary(row: dict) -> dict:
    """The --json object for one job."""
    keys = ("key", "engine", "radius", "speed", "friction_angle", "froude", "mean_force", "mean_force_ci", "contacts",
            "coordination", "kappa")
    if row.get("status") == "failed":
        return {**{k: row.get(k) for k in keys}, "status": "failed", "error": row["error"].splitlines()[0]}
    return {**{k: row[k] for k in keys}, "status": "cached" if row.get("cached") else "done"}


def drag(args) -> int:
    from .drag.report import build_report, pair_summaries
    from .drag.sweep import run_sweep

    setups = setups_from_args(args)
    if args.cache is not None:
        check_out_dir(args.cache, "--cache")
    if args.scheduler:
        check_scheduler(args.scheduler)
    engines = available_engines(_with_config_engines(args), "drag")
    out = JsonLines(enabled=args.json)
    outcome = run_sweep(setups, engines, args.out, workers=args.workers, scheduler=args.scheduler,
                        mpi=args.mpi_ranks, cache_dir=args.cache, bed=args.bed, timeout=args.timeout,
                        on_result=lambda row: out(job_summary(row)))
    if not args.no_report:
        build_report(args.out, args.cache)
        for pair in pair_summaries(args.out):    # per engine pair, unpaired beside paired (drag/report.py)
            out({"record": "engine_pair", **pair})
    if not args.json:
        for r in outcome.rows:
            print(f"{r['engine']:9s} R={r['radius']:<6g} v={r['speed']:<7.4g} θ={r['friction_angle']:<5g} "
                  f"Fr={r['froude']:.3g}  drag={r['mean_force']:.4g} ± {r['mean_force_ci']:.2g} N  "
                  f"F̄={r['normalised_force']:.4g}  n={r['contacts']:.3g}  κ={r['kappa']:.3g}")
        for r in outcome.failed:
            print(f"FAILED {r['engine']} R={r['radius']:g} v={r['speed']:g} θ={r['friction_angle']:g}: "
                  f"{r['error'].splitlines()[0]}", file=sys.stderr)
        print(f"{len(outcome.ran)} run, {len(outcome.cached)} cached, {len(outcome.failed)} failed; output in {args.out}",
              file=sys.stderr)
    return 1 if outcome.failed else 0


def report(args) -> int:
    from .drag.report import build_report

    if not (args.dir / "jobs").exists():
        raise ValueError(f"dir = {str(args.dir)!r}: no jobs/ directory (not a drag sweep output)")
    path = build_report(args.dir, args.cache)
    print(path)
    return 0
