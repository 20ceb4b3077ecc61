"""``dragbench certify --engine NAME``: every check family on one engine, one scorecard (validation.certify).

Writes ``OUT/scorecard.md`` (the realized contact model and deviations first, then one row per family),
``scorecard.json``, JUnit XML ``scorecard.xml`` and ``scorecard.png``; the engine runs go to ``OUT/runs``.
``--json`` prints one JSON object per check (the schema of ``dragbench compare``, plus ``family``).
``--against SCORECARD`` (a stored scorecard.json or its directory) lists the checks whose outcome changed.
Exit status 1 when a check failed, else 0 (the other statuses as every command: validation/cli.py).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .cli_common import JsonLines, add_out_arg

#: validation.certify.LEVELS and FAMILIES, written out so that start-up does not import the check machinery
#: (tests/validation/test_certify.py checks that they agree)
LEVELS = ("quick", "full")
FAMILIES = ("collisions", "contact-law", "hard-cases", "stability", "drag-branches")


def _families(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in FAMILIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"families = {text!r}: {'%r is not' % bad[0] if bad else 'none'} one of "
                                         f"{', '.join(FAMILIES)}")
    return list(dict.fromkeys(names))


def register(sub) -> None:
    p = sub.add_parser("certify", help="every check family on one engine: one scorecard (Markdown, JSON, JUnit, PNG)",
                       description="Every check family (collisions, contact law, hard cases, critical dt, paired "
                                   "drag branches against the reference engine) on one engine, summed up in one "
                                   "scorecard.")
    p.add_argument("--engine", required=True,
                   help="the engine to certify: a built-in or one registered through the dragbench.engines entry point")
    p.add_argument("--level", choices=LEVELS, default="quick", help="quick: the reduced case sets; full: every case")
    p.add_argument("--families", type=_families, default=None, metavar="LIST",
                   help=f"comma-separated check families, from {','.join(FAMILIES)} (none: all)")
    p.add_argument("--against", type=Path, metavar="SCORECARD",
                   help="a stored scorecard.json (or its directory): list the checks whose outcome changed")
    add_out_arg(p, "certify", "output directory for the scorecard and the engine runs")
    p.add_argument("--json", action="store_true", help="print one JSON object per check as its family finishes")
    p.set_defaults(func=certify)


def certify(args) -> int:
    from adapters.errors import EngineUnavailable
    from adapters.factory import registry

    from . import certify as lib

    engines = registry()
    if args.engine not in engines:
        raise ValueError(f"engine = {args.engine!r}: allowed: {', '.join(engines)}")
    stored = lib.load_scorecard(args.against) if args.against else None
    from adapters import get_engine

    engine = get_engine(args.engine)
    info = engine.info()
    if not info.available:
        raise EngineUnavailable(f"{args.engine}: {info.reason}")
    started = time.perf_counter()
    out = JsonLines(enabled=args.json)
    card = lib.certify(args.engine, args.level, args.out, families=args.families, engine=engine,
                       on_entry=lambda e: out({"family": e.family, **e.check.to_json()}))
    files = lib.write_scorecard(card, args.out)
    say = sys.stderr if args.json else sys.stdout
    for line in card.header_lines():
        print(line, file=say)
    for r in card.family_rows():
        print(f"  {r['family']:14s} {r['passed']:4d} passed {r['failed']:4d} failed {r['not_realizable']:4d} "
              f"not realizable  worst margin {r['worst_margin']:.3g}  ({r['wall_time']:.1f} s)", file=say)
        for f in r["failures"]:
            print(f"    FAILED {f}", file=say)
    print(f"dragbench certify {args.engine} ({args.level}): {'passed' if card.passed else 'FAILED'} "
          f"({time.perf_counter() - started:.1f} s)", file=say)
    for f in files:
        print(f"  wrote {f}", file=say)
    if stored is not None:
        changed = lib.changes(stored, card)
        print(f"against {args.against}: {len(changed)} check(s) changed outcome", file=say)
        for line in changed:
            print(f"  CHANGED {line}", file=say)
    return 0 if card.passed else 1
