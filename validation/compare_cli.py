"""``dragbench compare collisions|contact-law``: cross-engine checks written as CSV, Markdown and PNG.

Exit status: 0 when every agreement check passed, 1 when one failed (rows that are informative or not
realizable by an engine are not checks); a run that fails (crash, ``--timeout``, divergence) is one failed
``run`` check naming the error, the other runs and engines go on, and the report is written all the same.
With ``--against FILE`` the status is the baseline's verdict
instead: 1 when a figure regressed from the stored one (:mod:`validation.compare.baseline`).
``--save-baseline FILE`` stores the run's figures.  Engines and output follow :mod:`validation.cli_common`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from .cli_common import JsonLines, add_engine_flags, add_engines_arg, add_out_arg, build_engines, number

#: validation.compare.baseline.DEFAULT_TOLERANCE, written out for the help text: importing that module here
#: would load pandas on every CLI start (tests/validation/test_cli_common.py checks the two agree)
BASELINE_TOLERANCE = 1e-6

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
        q.add_argument("--save-baseline", type=Path, metavar="FILE",
                       help="write the measured figures, engine identities and provenance to FILE (YAML)")
        q.add_argument("--against", type=Path, metavar="FILE",
                       help="compare the figures with the baseline FILE, or a shipped one named builtin:collisions-quick-<engine>; "
                            "exit 1 on a regression")
        q.add_argument("--baseline-tolerance", type=number(0), default=None,
                       help="relative tolerance stored with each figure by --save-baseline "
                            f"(none: {BASELINE_TOLERANCE:g})")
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
            if r["quantity"] == "run":          # the run itself failed: its note says how
                print(f"  FAILED {r['engine']} {r['case']}: {r['note']}")
                continue
            if kind == "contact-law":           # value is max |Δ| of the term's scale, not a figure to match
                from .compare.contact_law import failure_line

                print(f"  FAILED {r['engine']} {r['case']} {r['quantity']}: {failure_line(r)}")
                continue
            print(f"  FAILED {r['engine']} {r['case']} {r['quantity']}: {r['value']:.6g} vs {r['reference']:.6g} "
                  f"(error {r['rel_error']:.3g} > {r['tolerance']:.3g})")
    return status


def _baseline_before(args, suite: str):
    """The --against baseline, loaded and checked before anything runs (None without --against)."""
    from .compare.baseline import DEFAULT_TOLERANCE, load_baseline

    if args.baseline_tolerance is not None and not args.save_baseline:
        raise ValueError(f"baseline-tolerance = {args.baseline_tolerance!r}: applies with --save-baseline only")
    tol = DEFAULT_TOLERANCE if args.baseline_tolerance is None else args.baseline_tolerance
    if not (tol == tol and 0 <= tol < float("inf")):
        raise ValueError(f"baseline-tolerance = {tol!r}: must be a finite number >= 0")
    args.baseline_tolerance = tol
    return load_baseline(args.against, suite, args.quick) if args.against else None


def _baseline_after(args, suite: str, outcome, engines: dict, status: int, baseline) -> int:
    """Save and/or check the baseline; the status is the baseline's verdict when --against was given."""
    from .checks import checks_frame
    from .compare.baseline import baseline_record, regression_checks, save_baseline
    from .compare.report import write_tables

    if args.save_baseline:
        path = save_baseline(args.save_baseline, baseline_record(suite, args.quick, outcome.table, engines,
                                                                 args.baseline_tolerance))
        print(f"  wrote baseline {path}", file=sys.stderr if args.json else sys.stdout)
    if baseline is None:
        return status
    checks = regression_checks(baseline, outcome.table, engines)
    out = JsonLines(enabled=args.json)
    for c in checks:
        out(c)
    table = checks_frame(checks)
    write_tables(table, args.out, "baseline", f"compare {suite} against {args.against}")
    failed = [c for c in checks if c.failed]
    line = (f"dragbench compare {suite}: against {args.against}: {len(checks) - len(failed)}/{len(checks)} figures "
            f"as stored, {len(failed)} regressed")
    print(line, file=sys.stderr if args.json else sys.stdout)
    if not args.json:
        for c in failed:
            print(f"  REGRESSION {c.engine} {c.case} {c.quantity} [{c.model}]: {c.value:.12g} vs stored "
                  f"{c.reference:.12g} (error {c.rel_error:.3g} > {c.tolerance:.3g}) {c.note}")
    if not checks:
        print(f"  the baseline holds no figures of {', '.join(engines)}", file=sys.stderr)
        return 1
    return 1 if failed else 0


def collisions(args) -> int:
    from .compare.report import write_collision_report
    from .compare.suite import run_suite

    started = time.perf_counter()
    baseline = _baseline_before(args, "collisions")
    engines = build_engines(args, "compare collisions")
    outcome = run_suite(engines, args.out / "runs", quick=args.quick, on_record=JsonLines(enabled=args.json))
    files = write_collision_report(outcome, args.out)
    status = _finish("collisions", outcome, files, started, args.json)
    return _baseline_after(args, "collisions", outcome, engines, status, baseline)


def contact_law(args) -> int:
    from .compare.contact_law import run_contact_law
    from .compare.report import write_contact_law_report

    started = time.perf_counter()
    baseline = _baseline_before(args, "contact-law")
    engines = build_engines(args, "compare contact-law")
    outcome = run_contact_law(engines, workdir=args.out / "runs", quick=args.quick,
                              on_record=JsonLines(enabled=args.json))
    files = write_contact_law_report(outcome, args.out)
    status = _finish("contact-law", outcome, files, started, args.json)
    return _baseline_after(args, "contact-law", outcome, engines, status, baseline)
