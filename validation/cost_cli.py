"""``dragbench cost``: one accuracy-versus-cost study (validation.studies.cost) → CSV, Pareto plots, summary.

Register with ``validation.cli`` by adding ``"validation.cost_cli"`` to ``COMMAND_MODULES``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from adapters import ENGINE_NAMES

from .studies.cost import STUDIES

DEFAULT_OUT = Path("dragbench-out") / "cost"


def engines_arg(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in ENGINE_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"engines = {text!r}: allowed: {', '.join(ENGINE_NAMES)} (comma-separated)")
    return names


def register(sub) -> None:
    p = sub.add_parser("cost", help="accuracy against wall time, one knob at a time, per engine")
    p.add_argument("--study", required=True, choices=STUDIES)
    p.add_argument("--engines", type=engines_arg, default=list(ENGINE_NAMES),
                   help="comma-separated: reference,yade,liggghts (default: all)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="fewer settings and shorter drag runs")
    p.add_argument("--json", action="store_true", help="print the cheapest-setting rows as JSON lines")
    p.set_defaults(func=cost)


def cost(args) -> int:
    from adapters import get_engine

    from .studies.cost import cheapest, run_study
    from .studies.report import write_cost_report

    engines = []
    for name in args.engines:
        info = get_engine(name).info()
        if info.available:
            engines.append(name)
        else:
            print(f"dragbench cost: skipping {name}: {info.reason}", file=sys.stderr)
    if not engines:
        raise ValueError(f"engines = {','.join(args.engines)}: none is available")
    frame = run_study(args.study, engines, args.out, quick=args.quick)
    command = "dragbench cost --study {} --engines {}{} --out {}".format(
        args.study, ",".join(engines), " --quick" if args.quick else "", args.out)
    paths = write_cost_report(frame, args.study, args.out, command)
    best = cheapest(frame)
    if args.json:
        for row in best.to_dict(orient="records"):
            print(json.dumps(row))
    else:
        for _, r in best.iterrows():
            print(f"{r['engine']:9s} {r['quantity']:20s} target {r['target']:<7g} cheapest: {r['cheapest_setting']} "
                  f"(error {r['error']:.3g})")
        print(f"table {paths['csv']}, summary {paths['summary']}, {len(paths['plots'])} plots in {args.out / 'plots'}")
    return 0
