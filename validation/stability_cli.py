"""``dragbench stability``: the critical time step per engine and case (validation.studies.stability).

Register with ``validation.cli`` by adding ``"validation.stability_cli"`` to ``COMMAND_MODULES``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from adapters import ENGINE_NAMES

from .studies.stability import CASES

DEFAULT_OUT = Path("dragbench-out") / "stability"


def _list(allowed):
    def parse(text: str) -> list[str]:
        names = [x.strip() for x in text.split(",") if x.strip()]
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise argparse.ArgumentTypeError(f"{text!r}: allowed: {', '.join(allowed)} (comma-separated)")
        return names
    return parse


def register(sub) -> None:
    p = sub.add_parser("stability", help="critical time step per engine and case, by bisection")
    p.add_argument("--engines", type=_list(ENGINE_NAMES), default=list(ENGINE_NAMES),
                   help="comma-separated: reference,yade,liggghts (default: all)")
    p.add_argument("--cases", type=_list(tuple(CASES)), default=list(CASES),
                   help=f"comma-separated: {','.join(CASES)} (default: all)")
    p.add_argument("--rel-tol", type=float, default=0.05, help="stop when the bracket is narrower than this (0.05)")
    p.add_argument("--timeout", type=float, default=60.0, help="longest engine run [s] (diverging runs crawl)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output and cache directory (default {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per engine and case: case, engine, critical_dt, rayleigh_dt, pwave_dt, ...")
    p.set_defaults(func=stability)


def stability(args) -> int:
    from adapters import get_engine
    from adapters.scene import atomic_write_bytes

    from .studies.cache import MeasurementCache
    from .studies.report import stability_markdown, stability_table
    from .studies.stability import critical_time_step

    if not 0 < args.rel_tol < 1:
        raise ValueError(f"--rel-tol = {args.rel_tol}: allowed range is (0, 1)")
    cache = MeasurementCache(args.out / "cache")
    results, status = [], 0
    for engine in args.engines:
        info = get_engine(engine).info()
        if not info.available:
            print(f"dragbench stability: skipping {engine}: {info.reason}", file=sys.stderr)
            if args.json:
                for case in args.cases:
                    print(json.dumps({"case": case, "engine": engine, "critical_dt": None, "rayleigh_dt": None,
                                      "pwave_dt": None, "error": info.reason}))
            status = 3
            continue
        for case in args.cases:
            res = critical_time_step(CASES[case], engine, args.out / "work" / engine / case, rel_tol=args.rel_tol,
                                     timeout=args.timeout, cache=cache)
            results.append(res)
            row = res.to_dict(probes=False)
            if args.json:
                print(json.dumps({k: row[k] for k in ("case", "engine", "critical_dt", "rayleigh_dt", "pwave_dt",
                                                      "unstable_dt", "unstable_evidence", "critical_over_rayleigh",
                                                      "critical_over_pwave")}), flush=True)
            else:
                crit = f"{res.critical_dt:.4g}" if res.critical_dt else "none found"
                print(f"{case:9s} {engine:9s} critical dt {crit} s (unstable at {res.unstable_dt:.4g} s, "
                      f"{res.unstable_evidence}); Rayleigh {res.rayleigh_dt:.4g} s, p-wave {res.pwave_dt:.4g} s",
                      flush=True)
    if results:
        frame = stability_table(results)
        atomic_write_bytes(args.out / "stability.csv", frame.to_csv(index=False).encode())
        command = f"dragbench stability --engines {','.join(args.engines)} --cases {','.join(args.cases)} " \
                  f"--rel-tol {args.rel_tol}"
        atomic_write_bytes(args.out / "stability.md", stability_markdown(frame, command).encode())
        probes = [{"case": r.case, "engine": r.engine, **p.__dict__} for r in results for p in r.probes]
        atomic_write_bytes(args.out / "probes.json", json.dumps(probes, indent=1).encode())
    return status
