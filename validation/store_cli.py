"""``dragbench store``: keep finished drag jobs in the repository's results store (validation.drag.store).

``dragbench store add OUT`` copies the finished, intact jobs of a sweep output into the store (default
results/campaign); ``dragbench store check`` verifies every stored job's seals and digests.  The store's
report is ``dragbench report --store results/campaign``.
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
    c = action.add_parser("check", help="verify every stored job's seals and file digests")
    c.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    c.set_defaults(func=check)


def add(args) -> int:
    from .drag.store import add_jobs, size_of

    outcome = add_jobs(args.out, args.store)
    studies = f", {len(outcome.branches_added)} branch studies added" if outcome.branches_added else ""
    print(f"{len(outcome.added)} added, {len(outcome.present)} already stored, {len(outcome.damaged)} damaged "
          f"(left out){studies}; store {args.store}: {size_of(args.store) / 1e6:.2f} MB")
    for key in outcome.damaged:
        print(f"damaged: {args.out / 'jobs' / key}", file=sys.stderr)
    for key in outcome.branches_damaged:
        print(f"damaged: {args.out / 'branches' / key}", file=sys.stderr)
    return 1 if outcome.damaged or outcome.branches_damaged else 0


def check(args) -> int:
    from .drag.store import check_store, check_store_format

    check_store_format(args.store)
    if not (args.store / "jobs").is_dir():
        raise ValueError(f"store = {str(args.store)!r}: no jobs/ directory (not a results store)")
    bad = check_store(args.store)
    for key, why in bad:
        print(f"damaged: {key}: {why}", file=sys.stderr)
    n = len([d for d in (args.store / "jobs").iterdir() if d.is_dir()])
    print(f"{n - len(bad)} of {n} stored jobs intact")
    return 1 if bad else 0
