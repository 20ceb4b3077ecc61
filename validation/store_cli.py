"""``dragbench store``: keep finished drag jobs in the repository's results store (validation.drag.store).

``dragbench store add OUT`` copies the finished, intact jobs of a sweep output into the store (default
results/campaign), each with its bed description, and mends what an earlier add left incomplete;
``dragbench store repair`` does the mending alone (a job's missing bed description copied from the store's
``beds/``); ``dragbench store check`` verifies every stored job's seals, digests, provenance and bed
description and flags stray entries and temporary files.  The store's report is
``dragbench report --store results/campaign``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .drag.store import DEFAULT_STORE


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


def add(args) -> int:
    from .drag.store import add_jobs, size_of

    outcome = add_jobs(args.out, args.store)
    studies = f", {len(outcome.branches_added)} branch studies added" if outcome.branches_added else ""
    mended = f", {len(outcome.repaired)} given back their bed description" if outcome.repaired else ""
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

    from .drag.store import check_store, check_store_format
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
    print(f"{len(jobs) - len(broken)} of {len(jobs)} stored jobs intact"
          + (f"; {others} other entries not sound (listed above)" if others else ""))
    return 1 if bad else 0
