"""``dragbench store``: keep finished drag jobs in the repository's results store (validation.drag.store).

``dragbench store add OUT`` copies the finished, intact jobs of a sweep output into the store (default
results/campaign), each with its bed description, and mends what an earlier add left incomplete;
``dragbench store repair`` does the mending alone (a job's missing bed description copied from the store's
``beds/``); ``dragbench store check`` verifies every stored job's seals, digests, provenance and bed
description (and a bed's particles, where kept) and flags stray entries and temporary files;
``dragbench store verify --rerun KEY`` reruns a stored job's first steps from its stored bed and compares
them with its stored series.  The store's report is ``dragbench report --store results/campaign``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .cli_common import number
from .drag.store import DEFAULT_RERUN_STEPS, DEFAULT_STORE


def register(sub) -> None:
    p = sub.add_parser("store", help="keep finished drag jobs in the results store (results/campaign)",
                       description="Keep finished drag jobs in the repository's results store.")
    action = p.add_subparsers(dest="store_command", required=True, metavar="ACTION")
    a = action.add_parser("add", help="copy a sweep output's finished jobs into the store (checked by their seals)")
    a.add_argument("out", type=Path,
                   help="the sweep's output directory (--out of dragbench drag, or of scripts/paper_branches.py)")
    a.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    a.set_defaults(func=add)
    c = action.add_parser("check", help="verify every stored job's seals, digests, provenance and bed description; "
                                        "flag stray entries and temporary files")
    c.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    c.set_defaults(func=check)
    r = action.add_parser("repair", help="give every stored job a sound copy of its bed description (from the "
                                         "store's beds/ or another job of the same bed)")
    r.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    r.set_defaults(func=repair)
    v = action.add_parser("verify", help="rerun stored jobs' first steps from their stored beds and compare them "
                                         "with the stored series (7 significant digits)")
    v.add_argument("--rerun", nargs="+", required=True, metavar="KEY", help="the stored jobs' keys")
    v.add_argument("--steps", type=number(1, integer=True), default=DEFAULT_RERUN_STEPS, metavar="N",
                   help="steps to rerun (a shorter job: all of it)")
    v.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    v.add_argument("--json", action="store_true", help="print one JSON object per job")
    v.set_defaults(func=verify)


def add(args) -> int:
    from .drag.store import add_jobs, size_of

    outcome = add_jobs(args.out, args.store)
    studies = f", {len(outcome.branches_added)} branch studies added" if outcome.branches_added else ""
    mended = f", {len(outcome.repaired)} given back their bed description" if outcome.repaired else ""
    mended += f", {len(outcome.beds_added)} beds' particles copied" if outcome.beds_added else ""
    print(f"{len(outcome.added)} added, {len(outcome.present)} already stored, {len(outcome.damaged)} damaged "
          f"(left out){studies}{mended}; store {args.store}: {size_of(args.store) / 1e6:.2f} MB")
    for key in outcome.damaged:
        print(f"damaged: {args.out / 'jobs' / key}", file=sys.stderr)
    for key in outcome.branches_damaged:
        print(f"damaged: {args.out / 'branches' / key}", file=sys.stderr)
    for key in outcome.bedless:
        print(f"no bed description: {args.store / 'jobs' / key}", file=sys.stderr)
    return 1 if outcome.damaged or outcome.branches_damaged or outcome.bedless else 0


def repair(args) -> int:
    from .drag.store import check_store_format, repair_store

    check_store_format(args.store)
    if not (args.store / "jobs").is_dir():
        raise ValueError(f"store = {str(args.store)!r}: no jobs/ directory (not a results store)")
    repaired, bedless = repair_store(args.store)
    print(f"{len(repaired)} stored jobs given back their bed description, {len(bedless)} whose bed is found nowhere")
    for key in bedless:
        print(f"no bed description: {args.store / 'jobs' / key}", file=sys.stderr)
    return 1 if bedless else 0


def check(args) -> int:
    from adapters.identity import is_cache_key

    from .drag.store import bed_kinds, check_store, check_store_format
    from .drag.sweep import finished_job_dirs

    check_store_format(args.store)
    if not (args.store / "jobs").is_dir():
        raise ValueError(f"store = {str(args.store)!r}: no jobs/ directory (not a results store)")
    bad = check_store(args.store)
    jobs = {d.name for d in finished_job_dirs(args.store) if is_cache_key(d.name)}
    for entry, why in bad:
        print(f"{'damaged' if entry in jobs else 'not part of the store'}: {entry}: {why}", file=sys.stderr)
    broken = {entry for entry, _ in bad if entry in jobs}
    others = len(bad) - sum(entry in jobs for entry, _ in bad)
    kinds = list(bed_kinds(args.store).values())
    print(f"{len(jobs) - len(broken)} of {len(jobs)} stored jobs intact"
          + (f"; {others} other entries not sound (listed above)" if others else "")
          + f"; beds: {kinds.count('particles')} with particles, {kinds.count('description only')} description only")
    return 1 if bad else 0


def verify(args) -> int:
    """One line (or JSON object) per key: identical, the first divergent sample, or why it cannot be rerun."""
    from .cli_common import JsonLines
    from .drag.store import check_store_format, rerun_job

    check_store_format(args.store)
    out = JsonLines(enabled=args.json)
    failed = 0
    for key in args.rerun:
        try:
            rec = rerun_job(args.store, key, args.steps)
        except ValueError as exc:
            failed += 1
            out({"record": "rerun", "key": key, "refused": str(exc)})
            if not args.json:
                print(f"{key}: {exc}", file=sys.stderr)
            continue
        failed += not rec["identical"]
        out(rec)
        if args.json:
            continue
        arith = "same arithmetic" if rec["same_arithmetic"] else "another kernel or binary than the stored job's"
        head = (f"{key} {rec['engine']} R={rec['radius']:g} v={rec['speed']:g} θ={rec['friction_angle']:g}: "
                f"{rec['steps']} steps, {rec['samples']} samples")
        div = rec["first_divergence"]
        if rec["identical"]:
            print(f"{head} identical to 7 significant digits ({arith})")
        elif div is None:
            print(f"{head}: nothing to compare ({arith})")
        else:
            print(f"{head}: first divergence at sample {div['sample']} (step {div['step']}, t = {div['time']:g} s), "
                  f"{div['column']} stored {div['stored']}, rerun {div['rerun']} ({arith})")
    return 1 if failed else 0
