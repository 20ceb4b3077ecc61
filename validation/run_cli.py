"""``dragbench run SCENE.toml --engines a,b``: run one scene file on engines and compare their results.

Each engine's run goes to ``OUT/<engine>/``: ``work/`` (the engine's inputs and log), ``result/`` (the
Result: timeseries.csv, snapshots.npz, metadata.json) and ``particles/`` (the exported frames: ``.vtu`` files
with a ``.pvd`` series for ParaView, a LAMMPS dump for OVITO; :mod:`adapters.particles`).  The frames are the
initial state, every ``--snapshots DT`` (or the file's recording.snapshot_interval) and the final state.

The comparison pairs every engine with the first one, quantity by quantity, on the sample times both
hold after ``--t-start``: kinetic energy, coordination and, for each recorded body, the force components
and contact count, with the drag report's paired statistics (:func:`validation.compare.results.compare_results`).
It is written to ``OUT/comparison.csv`` and printed (``--json``: one object per engine run, then one per
compared quantity).  With ``--tolerance`` a relative RMS difference above it is a
failed check (exit status 1); without it the comparison is informative.  Engines and output follow
:mod:`validation.cli_common`.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

from .cli_common import JsonLines, add_engine_flags, add_engines_arg, add_out_arg, build_engines, number

__all__ = ["register", "run", "with_snapshots"]


def register(sub) -> None:
    p = sub.add_parser("run", help="run a TOML scene file on engines, export the particles, compare the results",
                       description="Run a TOML scene file on engines, export the particles for ParaView/OVITO "
                                   "and compare the engines' results.")
    p.add_argument("scene", type=Path, help="the TOML scene file: materials, particles (inline or a LAMMPS data, YADE text or "
                                        "CSV file), domain, planes, contact_model, recording (docs/guide/scene-files.md)")
    add_engines_arg(p, default=("reference",))
    add_out_arg(p, "run", "output directory (per engine: work/, result/, particles/; comparison.csv)")
    add_engine_flags(p)
    p.add_argument("--snapshots", type=float, metavar="DT",
                   help="export a frame every DT seconds, at least dt/2 (none: the file's recording.snapshot_interval)")
    p.add_argument("--allow-long-run", action="store_true",
                   help="run a scene of more than 1e9 steps (duration / dt; refused without it, as a likely typo)")
    p.add_argument("--export", default="vtk,dump", help="particle formats to write: vtk, dump (comma-separated), or none")
    p.add_argument("--tolerance", type=number(0, lo_open=True),
                   help="fail (exit 1) when a quantity's relative RMS difference from the first engine exceeds "
                        "this (none: the comparison is informative)")
    p.add_argument("--t-start", type=number(0, unit="s"), default=0.0, help="compare the samples after this time [s]")
    p.add_argument("--json", action="store_true", help="print one JSON object per engine run and per comparison")
    p.set_defaults(func=run)


def with_snapshots(scene, interval: float | None):
    """``scene`` with ``recording.snapshot_interval = interval`` (unchanged when None).  The interval is
    rounded to whole time steps, so one below dt/2 (no frame between the first and the last) is refused."""
    if interval is None:
        return scene
    if not (math.isfinite(interval) and interval > 0):
        raise ValueError(f"snapshots = {interval!r}: must be a time interval > 0 s")
    if interval < 0.5 * scene.dt:
        raise ValueError(f"snapshots = {interval!r}: must be at least dt/2 = {0.5 * scene.dt:.6g} s (frames are taken "
                         f"every round(DT / dt) steps; dt = {scene.dt:g} s)")
    return scene.with_changes(recording=dataclasses.replace(scene.recording, snapshot_interval=float(interval)))


def _formats(text: str) -> tuple[str, ...]:
    from adapters.particles import EXPORT_FORMATS

    if text.strip() == "none":
        return ()
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    for n in names:
        if n not in EXPORT_FORMATS:
            raise ValueError(f"export = {text!r}: {n!r} is not a format; allowed: {', '.join(EXPORT_FORMATS)}, none")
    return names


def run(args) -> int:
    from adapters.files import atomic_write_text
    from adapters.particles import export_result

    from .compare.results import compare_results
    from .scene_file import load_scene_file

    formats = _formats(args.export)
    if args.tolerance is not None and not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise ValueError(f"tolerance = {args.tolerance!r}: must be a finite number >= 0")
    if not (math.isfinite(args.t_start) and args.t_start >= 0):
        raise ValueError(f"t_start = {args.t_start!r}: must be a time >= 0 s")
    scene = with_snapshots(load_scene_file(args.scene, allow_long_run=getattr(args, "allow_long_run", False)),
                           args.snapshots)
    engines = build_engines(args, "run")
    for engine in engines.values():         # every refusal before any engine runs
        engine.check(scene)
    out = JsonLines(enabled=args.json)
    results = {}
    for name, engine in engines.items():
        base = args.out / name
        result = engine.run(scene, base / "work")
        result.save(base / "result")
        files = export_result(result, scene, base / "particles", name, formats) if formats else []
        results[name] = result
        record = {"engine": name, "version": result.metadata.get("version"), "steps": result.metadata.get("steps"),
                  "wall_time": result.metadata.get("wall_time"), "particles": scene.particles.count,
                  "final_kinetic_energy": (float(result.timeseries["kinetic_energy"].iloc[-1])
                                           if "kinetic_energy" in result.timeseries else None),
                  "deviations": result.metadata.get("deviations", []), "files": [str(f) for f in files]}
        out(record)
        if not args.json:
            print(f"{name:9s} {record['version']}: {record['steps']} steps of {scene.particles.count} particles in "
                  f"{record['wall_time']:.2f} s; {len(files)} files in {base / 'particles'}")
    table = compare_results(results, scene, args.tolerance, args.t_start)
    if len(table):
        atomic_write_text(args.out / "comparison.csv", table.to_csv(index=False))
    for row in table.to_dict("records"):
        out({"kind": "comparison", **row})
        if not args.json:
            verdict = "" if row["passed"] is None else (" ok" if row["passed"] else " FAILED")
            print(f"  {row['engine']:9s} vs {row['against']:9s} {row['quantity']:15s} mean {row['mean_a']:.6g} vs "
                  f"{row['mean_b']:.6g}, rel. RMS difference {row['relative_rms']:.3g}, r = {row['trace_correlation']:.4f}"
                  f"{verdict}")
    failed = int((table["passed"] == False).sum()) if len(table) else 0   # noqa: E712 (None is not a failure)
    line = f"dragbench run: {scene.name} on {', '.join(results)}; output in {args.out}"
    if failed:
        line += f"; {failed} quantities beyond tolerance {args.tolerance}"
    print(line, file=sys.stderr if args.json else sys.stdout)
    return 1 if failed else 0
