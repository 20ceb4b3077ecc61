"""``dragbench hard-cases``: the hard cases (validation.studies.hard_cases) on every engine, each against its checks.

Every expectation of a case is a :class:`~validation.checks.Check` (``--json``: one JSON Lines object per
check, as it is made, the same schema as ``dragbench compare``).  A scene the engine refuses before running
(e.g. LIGGGHTS and e = 0.05) is one not-realizable record (quantity ``run``, passed null); a run that crashes
or times out is one failed ``run`` check, since a hard case exists to provoke exactly that.  Exit status 1
when a check failed.  Writes the tidy table ``hard_cases.csv``; the engine runs go to ``OUT/runs/<engine>/<case>``.
"""
from __future__ import annotations

from .cli_common import JsonLines, add_engine_flags, add_engines_arg, add_out_arg, build_engines, name_list


def register(sub) -> None:
    from .studies.hard_cases import HARD_CASES

    p = sub.add_parser("hard-cases", help="hard cases every engine must survive (stiff, fast, e = 0.05, μ = 1, ...)",
                       description="Hard cases every engine must survive, each checked against its closed form "
                                   "or invariant: " + ", ".join(HARD_CASES) + ".")
    add_engines_arg(p)
    p.add_argument("--cases", type=name_list(HARD_CASES, "cases", "a hard case"), default=",".join(HARD_CASES), help="comma-separated cases")
    add_out_arg(p, "hard-cases", "output directory (table and engine runs)")
    add_engine_flags(p, ("closest", "timeout", "mpi-ranks", "threads"))
    p.add_argument("--json", action="store_true", help="print one JSON object per check as it is made")
    p.set_defaults(func=hard_cases)


def hard_cases(args) -> int:
    from adapters.files import atomic_write_bytes

    from .checks import checks_frame, failure_lines
    from .studies.hard_cases import case_checks

    engines = build_engines(args, "hard-cases")
    out = JsonLines(enabled=args.json)
    records, failed_cases, not_run = [], 0, 0
    for name, engine in engines.items():
        for case_name in args.cases:
            checks = case_checks(name, engine, case_name, args.out, out)
            records += checks
            failures = failure_lines(checks)
            refused = [c.note for c in checks if c.quantity == "run" and c.passed is None]
            failed_cases += bool(failures)
            not_run += bool(refused)
            if not args.json:
                status = "FAILED" if failures else "not run" if refused else "passed"
                detail = "; ".join(failures or refused)
                count = f"{len(checks)} check" + ("s" if len(checks) != 1 else "")
                print(f"{name:9s} {case_name:17s} {status:8s} {count:>9s}  {detail}".rstrip(), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    table = args.out / "hard_cases.csv"
    atomic_write_bytes(table, checks_frame(records).to_csv(index=False).encode())
    if not args.json:
        total = len(engines) * len(args.cases)
        print(f"dragbench hard-cases: {total - failed_cases - not_run} of {total} passed, {failed_cases} failed, "
              f"{not_run} not realizable; table {table}")
    return 1 if failed_cases else 0
