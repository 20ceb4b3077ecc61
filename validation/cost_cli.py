"""``dragbench cost``: one accuracy-versus-cost study (validation.studies.cost) → CSV, Pareto plots, summary.

``--json`` prints one object per measured setting (``"record": "setting"``, the rows of the table, the drag
rows with their paired or unpaired difference and cost per simulated second) and then one per engine and
quantity with the cheapest setting that meets its target (``"record": "cheapest"``; for the priced mean drag,
one per target ±0.5 % and ±1 %, the whole 95 % interval inside the band), then one per engine that failed
(``"record": "failure"``).  The joint studies (``engines``: each engine against the reference engine running
the model it realizes; ``mpi``: 1 and 2 MPI ranks of the engines that take them) price every chosen engine in
one round robin of paired branches, and a chosen engine that is not installed is a row "not available:
<reason>" (``--require-all`` stops instead).  ``--mpi-ranks`` sets the ranks of the engines study's engines.
``--preset`` picks the bed of the drag rows (ci-tiny, paper-half, paper).  An
engine that fails (a crashed, hung or diverged run) is recorded and the study goes on with the others; the
report is written and the exit status is 1.
Engines, output and ``--timeout`` follow :mod:`validation.cli_common`.
"""
from __future__ import annotations

import sys

from .cli_common import (JsonLines, add_engine_flags, add_engines_arg, add_out_arg, add_timeout_arg, available_engines,
                         engine_names, options_from_flags)
from .studies.cost import DRAG_PRESETS, JOINT_STUDIES, STUDIES


def register(sub) -> None:
    p = sub.add_parser("cost", help="accuracy against wall time, one knob at a time, per engine",
                       description="Accuracy against wall time, one knob at a time, per engine.")
    p.add_argument("--study", required=True, choices=STUDIES,
                   help="the knob to turn (engines: each engine against the reference engine running its model; "
                        "mpi: 1 and 2 MPI ranks)")
    add_engines_arg(p)
    add_out_arg(p, "cost", "output directory (table, plots, summary, cache)")
    add_timeout_arg(p)
    add_engine_flags(p, ["mpi-ranks"])
    p.add_argument("--quick", action="store_true", help="fewer settings and shorter drag runs")
    p.add_argument("--preset", default="ci-tiny", choices=DRAG_PRESETS,
                   help="the bed of the drag rows (paired branches; every branch cached, so a run resumes)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per measured setting, then one per cheapest setting")
    p.set_defaults(func=cost)


def cost(args) -> int:
    from .studies.cost import cheapest, run_study
    from .studies.report import write_cost_report

    if args.study in JOINT_STUDIES and not getattr(args, "require_all", False):
        # an engine of a joint study that is not installed is a row of its own ("not available: <reason>")
        engines = engine_names(args.engines) if isinstance(args.engines, str) else list(args.engines)
    else:
        engines = available_engines(args, "cost")
    out = JsonLines(enabled=args.json)
    preset = getattr(args, "preset", "ci-tiny")
    frame = run_study(args.study, engines, args.out, quick=args.quick, engine_options=options_from_flags(args),
                      on_record=lambda row: out({"record": "setting", **row}), preset=preset)
    command = "dragbench cost --study {} --engines {} --preset {}{}{} --out {}".format(
        args.study, ",".join(engines), preset, " --quick" if args.quick else "",
        f" --timeout {args.timeout:g}" if args.timeout is not None else "", args.out)
    paths = write_cost_report(frame, args.study, args.out, command)
    best = cheapest(frame)
    failures = frame.attrs.get("failures", [])
    if args.json:
        for row in best.to_dict(orient="records"):
            out({"record": "cheapest", **row})
        for f in failures:
            out({"record": "failure", **f})
    else:
        for _, r in best.iterrows():
            print(f"{r['engine']:9s} {r['quantity']:20s} target {r['target']:<7g} cheapest: {r['cheapest_setting']} "
                  f"(error {r['error']:.3g})")
        print(f"table {paths['csv']}, summary {paths['summary']}, {len(paths['plots'])} plots in {args.out / 'plots'}")
    for f in failures:      # stderr in both modes: stdout stays JSON Lines with --json
        print(f"dragbench cost: FAILED {f['engine']} ({f['error_type']}): {f['error']}", file=sys.stderr)
    return 1 if failures else 0
