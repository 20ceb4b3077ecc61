"""``dragbench drag`` (run a sweep) and ``dragbench report`` (rebuild the report from cached results).

Engines and output follow :mod:`validation.cli_common`; ``--json`` prints one object per job: first those found
finished in the cache (``status`` cached), then each job as it finishes (``status`` done or failed).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
from pathlib import Path

from .cli_common import (LENGTH, JsonLines, add_engines_arg, add_out_arg, add_timeout_arg, available_engines,
                         check_out_dir, check_scheduler, default_out, number, number_list)
from .drag.presets import PRESETS, RESTITUTION_MAPS, preset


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
    p.add_argument("--target-ci", type=float, metavar="FRACTION",
                   help="adaptive run length: stop each reference-engine run once the 95 %% half-width of its mean "
                        "drag is below FRACTION of the mean (checked every 0.05 s; at most the preset's duration). "
                        "YADE, LIGGGHTS and LAMMPS run the full duration (none: the preset's, 0: off)")
    p.add_argument("--restitution-map", choices=RESTITUTION_MAPS,
                   help="exact: the engines realize e; yade2013: they realize what YADE's 2013 Hertz-Mindlin "
                        "did for e (e = 0.55 for 0.5, the paper's engine; drag runs only, same bed) "
                        "(none: the preset's, exact)")
    p.add_argument("--snapshots", dest="snapshot_interval", type=float, metavar="DT",
                   help="export every job's particles every DT seconds of its drag run (VTK .vtu/.pvd for ParaView, "
                        "LAMMPS dump for OVITO) into jobs/<key>/particles (none: the preset's, 0: off)")
    p.add_argument("--branches", type=number(0, integer=True), metavar="K",
                   help="steady-state paired branches: restart every engine from K states of one reference run "
                        "(0: none; none given: the preset's, 8 for ci-tiny, 0 otherwise)")
    p.add_argument("--workers", type=number(0, integer=True), default=1,
                   help="local worker processes (0: run in this process)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port): submit the jobs there (none: run "
                                       "them here); one that does not answer within seconds is refused")
    p.add_argument("--cluster", choices=("slurm", "pbs", "local"),
                   help="run the jobs on a Dask cluster of batch jobs (dask-jobqueue; local: on this machine), "
                        "resources per job from the preset (none: --scheduler or --workers)")
    p.add_argument("--cluster-queue", help="batch queue / partition for --cluster (none: the site's default)")
    p.add_argument("--cluster-account", help="batch account / project for --cluster (none: the site's default)")
    p.add_argument("--cluster-jobs", type=number(1, integer=True), default=1,
                   help="batch jobs (Dask workers) for --cluster")
    p.add_argument("--mpi-ranks", "--mpi", dest="mpi_ranks", type=number(1, integer=True),
                   help="MPI ranks per run for the engines that take them (LIGGGHTS, LAMMPS; the others ignore it) (none: 1)")
    add_timeout_arg(p)
    p.add_argument("--checkpoint-every", type=number(0, 1e7, unit="s"), metavar="SECONDS",
                   help="wall seconds between two checkpoints of a reference-engine run, in OUT/checkpoints/<job> "
                        "(a bed's settle: OUT/checkpoints/bed-<bed key>); rerunning the same command after a kill "
                        "resumes each unfinished job and settle from its last one (none: 300 s; 0: no checkpoints)")
    add_out_arg(p, "drag", "output directory (jobs, report, cache)")
    p.add_argument("--cache", type=Path, help="bed cache directory (none: OUT/cache)")
    p.add_argument("--bed", type=Path,
                   help="a settled bed's directory to use for every job, e.g. one settled by an older kernel "
                        "(none: settle or reuse the cached bed of the current kernel)")
    p.add_argument("--bed-from-store", type=Path, metavar="STORE",
                   help="run on the results store's settled beds (beds/<key>/scene) instead of settling: each "
                        "set-up on the stored bed of its bed-defining fields (none: settle or reuse the cache)")
    p.add_argument("--skip-stored", type=Path, metavar="STORE",
                   help="a results store (or another sweep's OUT): its finished jobs that measured what a job of "
                        "this sweep would (same engine, drag scene bit for bit, set-up and options; any kernel "
                        "version) are copied into OUT instead of run again")
    p.add_argument("--no-report", action="store_true", help="do not rebuild the report after the sweep")
    p.add_argument("--json", action="store_true", help="print one JSON object per job as it finishes")
    p.set_defaults(func=drag)

    r = sub.add_parser("report", help="rebuild a drag sweep's figures, table and report from cached results",
                       description="Rebuild a drag sweep's figures, table and report from cached results.")
    r.add_argument("dir", type=Path, nargs="?", default=default_out("drag"),
                   help="the sweep's output directory (--out of dragbench drag)")
    r.add_argument("--cache", type=Path, help="bed cache directory (none: DIR/cache)")
    r.add_argument("--store", type=Path,
                   help="build the report of a results store (e.g. results/campaign) instead of DIR, from its jobs "
                        "and bed descriptions, without rerunning anything")
    r.set_defaults(func=report)


def setups_from_args(args):
    """The set-ups named by the CLI flags and the --config sweep file (flags win): the base preset, then the
    file's [setup], then each --set; speeds from --speeds, or from --froude per radius."""
    from .drag.presets import froude as froude_number
    from .drag.presets import speed_for_froude
    from .drag.sweep import grid
    from .scene_file import apply_settings, load_sweep_file, parse_setting

    config = load_sweep_file(args.config, args.preset) if getattr(args, "config", None) else None
    base = config.base if config else preset(args.preset or "ci-tiny")
    settings = dict(parse_setting(text) for text in getattr(args, "settings", []))
    if settings:
        base = apply_settings(base, settings)
    flags = {name: getattr(args, name, None) for name in ("target_ci", "restitution_map", "snapshot_interval")}
    if any(v is not None for v in flags.values()):     # the flags win over the file and --set
        base = base.with_(**{k: v for k, v in flags.items() if v is not None}).validate()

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
            speeds = [speed_for_froude(fr, radius, base.gravity) for fr in froude]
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
            "coordination", "kappa", "target_ci", "target_applied", "target_reached", "achieved_ci",
            "simulated_time")
    if row.get("status") == "failed":
        return {**{k: row.get(k) for k in keys}, "status": "failed", "error": row["error"].splitlines()[0]}
    return {**{k: row.get(k) for k in keys}, "status": "cached" if row.get("cached") else "done"}


def target_note(row: dict) -> str:
    """The adaptive run length of one row, for the text output ("" when no target was set)."""
    if not row.get("target_ci"):
        return ""
    what = ("reached" if row.get("target_reached") else "not reached") if row.get("target_applied") else \
        "reference-only, ran the full duration"
    return (f"  target ±{row['target_ci']:.1%}: {what}, ±{row['achieved_ci']:.1%} after "
            f"{row['simulated_time']:.3g} of {row['planned_time']:.3g} s")


def branch_plan(args, setups):
    """The paired-branch plan of ``--branches`` (None: no branches); the set-ups' preset's when the flag is
    not given."""
    from .drag.branches import PRESET_BRANCHES, BranchPlan

    base = PRESET_BRANCHES.get(setups[0].name) if setups else None
    count = getattr(args, "branches", None)
    if count is None:
        return base
    if count == 0:
        return None
    return dataclasses.replace(base or BranchPlan(), count=count).validate()


def realized_models(rows: list[dict], setup) -> dict[str, dict]:
    """{engine: realized ContactModel fields} of the engines that ran a closest model at ``setup``'s point."""
    return {r["code"]: json.loads(r["realized_model"]) for r in rows
            if r.get("deviations") and r.get("realized_model") and r.get("code") == r["engine"]
            and (r["radius"], r["speed"], r["friction_angle"]) == (setup.intruder_radius, setup.speed,
                                                                   setup.friction_angle)}


def run_branch_studies(setups, engines, args, rows, out) -> int:
    """Paired branches (validation/drag/branches.py) for every set-up; returns the number that failed."""
    from .drag.branches import branch_study
    from .drag.report import branch_verdict

    plan = branch_plan(args, setups)
    if plan is None:
        return 0
    failed = 0
    cache = args.cache or args.out / "cache"
    for s in setups:
        try:
            study = branch_study(s, engines, args.out, cache, plan, realized_models(rows, s), mpi=args.mpi_ranks,
                                 timeout=args.timeout)
        except Exception as exc:  # noqa: BLE001 - one failed study is reported, the others still run
            failed += 1
            print(f"FAILED branches R={s.intruder_radius:g} v={s.speed:g} θ={s.friction_angle:g}: "
                  f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}", file=sys.stderr)
            continue
        if study is not None and not args.json:
            for c in study["comparisons"]:
                print(f"branches  {c['engine']} / {c['reference']} ({c['comparison']}): ratio {c['ratio']:.5g} ± "
                      f"{c['ratio_ci']:.2g} over {c['branches']} branches: {branch_verdict(c)}")
    return failed


def drag(args) -> int:
    from .drag.report import branch_summaries, build_report, pair_summaries
    from .drag.store import stored_bed_dir
    from .drag.sweep import refuse_store_as_out, run_sweep

    refuse_store_as_out(args.out, "--out")         # a sweep's cache, locks and jobs would pollute a results store
    setups = setups_from_args(args)
    if getattr(args, "bed_from_store", None) is not None:
        # a branch study settles its own bed (validation/drag/branches.py), not the stored one
        if getattr(args, "branches", None):
            raise ValueError(f"branches = {args.branches}: paired branches run on a bed they settle, not on "
                             "--bed-from-store's; allowed with it: --branches 0 (the default there)")
        args.branches = 0
    branch_plan(args, setups)                      # refuse a bad --branches before anything runs
    if args.cache is not None:
        check_out_dir(args.cache, "--cache")
    if args.scheduler and not getattr(args, "cluster", None):     # with --cluster: refused below, as a pair
        check_scheduler(args.scheduler)
    engines = available_engines(_with_config_engines(args), "drag")
    out = JsonLines(enabled=args.json)
    stored = getattr(args, "skip_stored", None)
    if stored is not None and not (Path(stored) / "jobs").is_dir():
        raise ValueError(f"skip_stored = {str(stored)!r}: no jobs/ directory there (expected a results store, "
                         "e.g. results/campaign, or a sweep's OUT)")
    sweep = dict(workers=args.workers, mpi=args.mpi_ranks, cache_dir=args.cache, bed=args.bed, timeout=args.timeout,
                 stored=stored, stored_bed=(functools.partial(stored_bed_dir, args.bed_from_store)
                                            if getattr(args, "bed_from_store", None) is not None else None),
                 checkpoint_every=getattr(args, "checkpoint_every", None), on_result=lambda row: out(job_summary(row)))
    if not getattr(args, "cluster", None):
        for flag in ("cluster_queue", "cluster_account"):
            if getattr(args, flag, None):
                raise ValueError(f"{flag} = {getattr(args, flag)!r}: needs --cluster slurm|pbs")
        if getattr(args, "cluster_jobs", 1) != 1:
            raise ValueError(f"cluster_jobs = {args.cluster_jobs!r}: needs --cluster")
    else:                                          # one word each, so the job script keeps its lines
        from .drag.cluster import check_cluster_options

        check_cluster_options(args.cluster_queue, args.cluster_account)
    if getattr(args, "cluster", None):
        outcome = _run_on_cluster(args, setups, engines, sweep)
    else:
        outcome = run_sweep(setups, engines, args.out, scheduler=args.scheduler, **sweep)
    failed_studies = run_branch_studies(setups, engines, args, outcome.rows, out)
    if not args.no_report:
        build_report(args.out, args.cache)
        for pair in pair_summaries(args.out):    # per engine pair, unpaired beside paired (drag/report/pairs.py)
            out({"record": "engine_pair", **pair})
    for pair in branch_summaries(args.out):      # steady state: paired branches (drag/branches.py)
        out({"record": "branch_pair", **pair})
    if not args.json:
        for r in outcome.rows:
            print(f"{r['engine']:9s} R={r['radius']:<6g} v={r['speed']:<7.4g} θ={r['friction_angle']:<5g} "
                  f"Fr={r['froude']:.3g}  drag={r['mean_force']:.4g} ± {r['mean_force_ci']:.2g} N  "
                  f"F̄={r['normalised_force']:.4g}  n={r['contacts']:.3g}  κ={r['kappa']:.3g}{target_note(r)}")
        for r in outcome.failed:
            print(f"FAILED {r['engine']} R={r['radius']:g} v={r['speed']:g} θ={r['friction_angle']:g}: "
                  f"{r['error'].splitlines()[0]}", file=sys.stderr)
        print(f"{len(outcome.ran)} run, {len(outcome.cached)} cached, {len(outcome.failed)} failed; output in {args.out}",
              file=sys.stderr)
    return 1 if outcome.failed or failed_studies else 0


def _run_on_cluster(args, setups, engines, sweep: dict):
    """``--cluster``: the sweep on a batch-job cluster sized by :func:`validation.drag.cluster.job_resources`."""
    from .drag.cluster import job_resources, make_cluster
    from .drag.sweep import run_sweep

    if args.scheduler:
        raise ValueError(f"cluster = {args.cluster!r}: give --cluster or --scheduler, not both")
    if args.cluster_jobs < 1:
        raise ValueError(f"cluster_jobs = {args.cluster_jobs!r}: must be an integer >= 1")
    resources = job_resources(setups, engines, mpi=args.mpi_ranks, timeout=args.timeout)
    print(f"{args.cluster} cluster: {args.cluster_jobs} job(s), {resources.describe()} each", file=sys.stderr)
    with make_cluster(args.cluster, resources, jobs=args.cluster_jobs, queue=args.cluster_queue,
                      account=args.cluster_account, log_directory=Path(args.out) / "cluster-logs") as cluster:
        return run_sweep(setups, engines, args.out, scheduler=cluster, **sweep)


def report(args) -> int:
    from .drag.report import build_report

    if getattr(args, "store", None) is not None:
        from .drag.store import check_store_format

        check_store_format(args.store)
        path = build_report(args.store, args.cache or args.store)     # the store keeps beds/<key>/bed.json
        print(path)
        return 0
    if not (args.dir / "jobs").exists():
        raise ValueError(f"dir = {str(args.dir)!r}: no jobs/ directory (not a drag sweep output)")
    path = build_report(args.dir, args.cache)
    print(path)
    return 0
