"""``dragbench hard-cases``: the hard cases (validation.studies.hard_cases) on every engine, each against its checks.

One record per engine and case: ``passed``, ``failed`` (the failed expectations, or the engine error of a
run that crashed or timed out) or ``not supported`` (the engine refused the scene before running, e.g.
LIGGGHTS and e = 0.05).  Exit status 1 when a case failed.  Writes ``hard_cases.csv`` in the output
directory; the engine runs go to ``OUT/runs/<engine>/<case>``.
"""
from __future__ import annotations

import argparse
import time

from .cli_common import JsonLines, add_engine_flags, add_engines_arg, add_out_arg, build_engines


def _case_names(text: str) -> list[str]:
    from .studies.hard_cases import CASES

    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in CASES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"cases = {text!r}: allowed: {', '.join(CASES)} (comma-separated)")
    return names


def register(sub) -> None:
    from .studies.hard_cases import CASES

    p = sub.add_parser("hard-cases", help="hard cases every engine must survive (stiff, fast, e = 0.05, μ = 1, ...)",
                       description="Hard cases every engine must survive, each checked against its closed form "
                                   "or invariant: " + ", ".join(CASES) + ".")
    add_engines_arg(p)
    p.add_argument("--cases", type=_case_names, default=",".join(CASES), help="comma-separated cases")
    add_out_arg(p, "hard-cases", "output directory (table and engine runs)")
    add_engine_flags(p, ("closest", "timeout", "mpi-ranks", "threads"))
    p.add_argument("--json", action="store_true", help="print one JSON object per engine and case as it finishes")
    p.set_defaults(func=hard_cases)


def run_one(name: str, engine, case_name: str, out) -> dict:
    """The record of one case on one engine (an engine error is a failed case: the case exists to provoke it)."""
    from adapters.errors import EngineError, SceneNotSupported, UnrealizableOption

    from .studies.hard_cases import CASES, run_case

    case = CASES[case_name]()
    record = {"engine": name, "case": case_name, "hard_because": case.hard_because}
    started = time.perf_counter()
    try:
        _, failures = run_case(case, engine, out / "runs" / name / case_name)
    except (SceneNotSupported, UnrealizableOption) as exc:
        return {**record, "status": "not supported", "failures": [], "reason": str(exc).splitlines()[0],
                "wall_time": time.perf_counter() - started}
    except EngineError as exc:
        failures = [f"engine error: {str(exc).splitlines()[0]}"]
    return {**record, "status": "failed" if failures else "passed", "failures": list(failures),
            "wall_time": time.perf_counter() - started}


def hard_cases(args) -> int:
    import pandas as pd

    from adapters.scene import atomic_write_bytes

    engines = build_engines(args, "hard-cases")
    out = JsonLines(enabled=args.json)
    records = []
    for name, engine in engines.items():
        for case_name in args.cases:
            r = run_one(name, engine, case_name, args.out)
            records.append(r)
            out(r)
            if not args.json:
                detail = "; ".join(r["failures"]) if r["status"] == "failed" else r.get("reason", "")
                print(f"{name:9s} {case_name:17s} {r['status']:13s} {r['wall_time']:6.1f} s  {detail}".rstrip(),
                      flush=True)
    frame = pd.DataFrame(records).assign(failures=lambda f: f["failures"].map("; ".join))
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out / "hard_cases.csv", frame.to_csv(index=False).encode())
    failed = sum(r["status"] == "failed" for r in records)
    if not args.json:
        print(f"dragbench hard-cases: {sum(r['status'] == 'passed' for r in records)} passed, {failed} failed, "
              f"{sum(r['status'] == 'not supported' for r in records)} not supported; table {args.out / 'hard_cases.csv'}")
    return 1 if failed else 0
