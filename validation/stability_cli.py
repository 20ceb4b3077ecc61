"""``dragbench stability``: the critical time step per engine and case (validation.studies.stability).

Engines and output follow :mod:`validation.cli_common`; ``--json`` prints one object per engine and case as
its bisection finishes.
"""
from __future__ import annotations

import json

from .cli_common import JsonLines, add_engines_arg, add_out_arg, add_timeout_arg, available_engines, name_list, number
from .studies.stability import CASES


def register(sub) -> None:
    p = sub.add_parser("stability", help="critical time step per engine and case, by bisection",
                       description="Critical time step per engine and case, by bisection.")
    add_engines_arg(p)
    p.add_argument("--cases", type=name_list(CASES, "cases", "a case"), default=",".join(CASES), help="comma-separated cases")
    p.add_argument("--rel-tol", type=number(0, 1, lo_open=True, hi_open=True), default=0.05,
                   help="stop when the bracket is narrower than this")
    add_timeout_arg(p, default=60.0, why="a probe killed by it without evidence of a blow-up is 'unknown', and "
                                         "diverging runs crawl, so the bisection bounds it below the engines' own")
    add_out_arg(p, "stability", "output and cache directory")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per engine and case: case, engine, critical_dt, rayleigh_dt, "
                        "pwave_dt, ...")
    p.set_defaults(func=stability)


def stability(args) -> int:
    from adapters.files import atomic_write_bytes

    from .studies.cache import MeasurementCache
    from .studies.report import stability_markdown, stability_table
    from .studies.stability import critical_time_step

    cache = MeasurementCache(args.out / "cache")
    engines = available_engines(args, "stability")
    out = JsonLines(enabled=args.json)
    results = []
    for engine in engines:
        for case in args.cases:
            res = critical_time_step(CASES[case], engine, args.out / "work" / engine / case, rel_tol=args.rel_tol,
                                     timeout=args.timeout, cache=cache)
            results.append(res)
            row = res.to_dict(probes=False)
            out({k: row[k] for k in ("case", "engine", "critical_dt", "rayleigh_dt", "pwave_dt", "unstable_dt",
                                     "unstable_evidence", "critical_over_rayleigh", "critical_over_pwave")})
            if not args.json:
                crit = f"{res.critical_dt:.4g}" if res.critical_dt else "none found"
                print(f"{case:9s} {engine:9s} critical dt {crit} s (unstable at {res.unstable_dt:.4g} s, "
                      f"{res.unstable_evidence}); Rayleigh {res.rayleigh_dt:.4g} s, p-wave {res.pwave_dt:.4g} s",
                      flush=True)
    if results:
        frame = stability_table(results)
        atomic_write_bytes(args.out / "stability.csv", frame.to_csv(index=False).encode())
        command = f"dragbench stability --engines {','.join(engines)} --cases {','.join(args.cases)} " \
                  f"--rel-tol {args.rel_tol}"
        atomic_write_bytes(args.out / "stability.md", stability_markdown(frame, command).encode())
        probes = [{"case": r.case, "engine": r.engine, **p.__dict__} for r in results for p in r.probes]
        atomic_write_bytes(args.out / "probes.json", json.dumps(probes, indent=1).encode())
    return 0
