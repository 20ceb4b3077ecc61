"""``dragbench compare collisions|contact-law``: cross-engine checks written as CSV, Markdown and PNG.

Exit status: 0 when every agreement check passed, 1 when one failed (rows that are informative or not
realizable by an engine are not checks).  A missing engine binary is EngineUnavailable (status 3 via
``dragbench``), before anything runs.
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from adapters import ENGINE_NAMES, get_engine

log = logging.getLogger(__name__)

DEFAULT_ENGINES = "reference,yade,liggghts"


def parse_engines(text: str) -> dict:
    """'reference,yade' → {name: Engine}; ValueError naming the bad name and the allowed ones."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError(f"--engines = {text!r}: give at least one of {', '.join(ENGINE_NAMES)}")
    for n in names:
        if n not in ENGINE_NAMES:
            raise ValueError(f"--engines: {n!r} is not an engine; allowed: {', '.join(ENGINE_NAMES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--engines = {text!r}: each engine at most once")
    engines = {n: get_engine(n) for n in names}
    from adapters.errors import EngineUnavailable
    for n, engine in engines.items():
        info = engine.info()
        if not info.available:
            raise EngineUnavailable(f"{n} is not available: {info.reason}")
    return engines


def register(sub) -> None:
    p = sub.add_parser("compare", help="cross-engine checks: collision suite, contact-law curves")
    inner = p.add_subparsers(dest="compare_command", required=True)
    for name, helptext, func in (
            ("collisions", "two-particle collision suite and Chung & Ooi (2011) tests 1-4, 7 on every engine",
             collisions),
            ("contact-law", "one contact through prescribed normal ramps and a tangential cycle, per term",
             contact_law)):
        q = inner.add_parser(name, help=helptext)
        q.add_argument("--engines", default=DEFAULT_ENGINES,
                       help=f"comma-separated engines (default {DEFAULT_ENGINES})")
        q.add_argument("--out", type=Path, default=None,
                       help=f"output directory for CSV, Markdown, PNG and the engine runs (default ./compare-{name})")
        q.add_argument("--quick", action="store_true", help="a small subset (CI)")
        q.set_defaults(func=func)


def _finish(kind: str, outcome, files: list[Path], started: float) -> int:
    from .compare.report import summary
    s = summary(outcome.table)
    print(f"dragbench compare {kind}: {s['passed']}/{s['checks']} checks passed, {s['failed']} failed, "
          f"{s['not_realizable']} not realizable ({time.perf_counter() - started:.1f} s)")
    for f in files:
        print(f"  wrote {f}")
    if s["failed"]:
        failed = outcome.table[outcome.table["passed"].eq(False)]
        for r in failed.to_dict("records"):
            print(f"  FAILED {r['engine']} {r['case']} {r['quantity']}: {r['value']:.6g} vs {r['reference']:.6g} "
                  f"(error {r['rel_error']:.3g} > {r['tolerance']:.3g})")
    return 0 if s["checks"] and not s["failed"] else 1


def collisions(args) -> int:
    from .compare.report import write_collision_report
    from .compare.suite import run_suite

    started = time.perf_counter()
    engines = parse_engines(args.engines)
    out = args.out or Path("compare-collisions")
    outcome = run_suite(engines, out / "runs", quick=args.quick)
    files = write_collision_report(outcome, out)
    return _finish("collisions", outcome, files, started)


def contact_law(args) -> int:
    from .compare.contact_law import run_contact_law
    from .compare.report import write_contact_law_report

    started = time.perf_counter()
    engines = parse_engines(args.engines)
    out = args.out or Path("compare-contact-law")
    outcome = run_contact_law(engines, workdir=out / "runs", quick=args.quick)
    files = write_contact_law_report(outcome, out)
    return _finish("contact-law", outcome, files, started)


def build_parser() -> argparse.ArgumentParser:
    """A parser with only ``compare`` (the main ``dragbench`` parser adds it through COMMAND_MODULES)."""
    parser = argparse.ArgumentParser(prog="dragbench")
    register(parser.add_subparsers(dest="command", required=True))
    return parser


if __name__ == "__main__":
    import sys
    logging.basicConfig(level=logging.WARNING)
    a = build_parser().parse_args()
    sys.exit(a.func(a))
