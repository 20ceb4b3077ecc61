"""``dragbench compare collisions|contact-law``: cross-engine checks written as CSV, Markdown and PNG.

Exit status: 0 when every agreement check passed, 1 when one failed (rows that are informative or not
realizable by an engine are not checks).  Engines and output follow :mod:`validation.cli_common`.
"""
from __future__ import annotations

import sys
import time

from .cli_common import JsonLines, add_engine_flags, add_engines_arg, add_out_arg, build_engines

COMMANDS = {
    "collisions": "two-particle collision suite and Chung & Ooi (2011) tests 1-8 on every engine",
    "contact-law": "one contact through prescribed normal ramps and a tangential cycle, per term",
}


def register(sub) -> None:
    p = sub.add_parser("compare", help="cross-engine checks: collision suite, contact-law curves",
                       description="Cross-engine checks: the collision suite and the contact-law curves.")
    inner = p.add_subparsers(dest="compare_command", required=True, metavar="SUITE")
    for name, helptext in COMMANDS.items():
        q = inner.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:] + ".")
        add_engines_arg(q)
        add_out_arg(q, f"compare {name}", "output directory for CSV, Markdown, PNG and the engine runs")
        add_engine_flags(q, ("closest", "timeout", "mpi-ranks", "threads"))
        q.add_argument("--quick", action="store_true", help="a small subset (CI)")
        q.add_argument("--json", action="store_true", help="print one JSON object per check as it finishes")
        q.set_defaults(func=collisions if name == "collisions" else contact_law)


def _finish(kind: str, outcome, files: list, started: float, json_out: bool) -> int:
    from .compare.report import summary

    s = summary(outcome.table)
    status = 0 if s["checks"] and not s["failed"] else 1
    line = (f"dragbench compare {kind}: {s['passed']}/{s['checks']} checks passed, {s['failed']} failed, "
            f"{s['not_realizable']} not realizable ({time.perf_counter() - started:.1f} s)")
    if json_out:              # stdout is JSON Lines only; the verdict goes to stderr
        print(line, file=sys.stderr)
        return status
    print(line)
    for f in files:
        print(f"  wrote {f}")
    if s["failed"]:
        failed = outcome.table[outcome.table["passed"].eq(False)]
        for r in failed.to_dict("records"):
            print(f"  FAILED {r['engine']} {r['case']} {r['quantity']}: {r['value']:.6g} vs {r['reference']:.6g} "
                  f"(error {r['rel_error']:.3g} > {r['tolerance']:.3g})")
    return status


def collisions(args) -> int:
    from .compare.report import write_collision_report
    from .compare.suite import run_suite

    started = time.perf_counter()
    engines = build_engines(args, "compare collisions")
    outcome = run_suite(engines, args.out / "runs", quick=args.quick, on_record=JsonLines(enabled=args.json))
    files = write_collision_report(outcome, args.out)
    return _finish("collisions", outcome, files, started, args.json)


def contact_law(args) -> int:
    from .compare.contact_law import run_contact_law
    from .compare.report import write_contact_law_report

    started = time.perf_counter()
    engines = build_engines(args, "compare contact-law")
    outcome = run_contact_law(engines, workdir=args.out / "runs", quick=args.quick,
                              on_record=JsonLines(enabled=args.json))
    files = write_contact_law_report(outcome, args.out)
    return _finish("contact-law", outcome, files, started, args.json)
