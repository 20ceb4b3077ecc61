"""Paired branches at the paper's scale: every engine restarted from K states of one reference run on a
campaign bed, so that engines are compared on one trajectory (validation/drag/branches.py).

    python scripts/paper_branches.py --froude 2,0.5 [--friction 15] [--radius 0.1] [--preset paper]
        [--cache OUT/cache] [--out OUT] [--engines reference,liggghts,yade]
        [--count 8] [--span 1.0] [--window 0.03] [--skip 0.025] [--reset-check] [--yade-branches 4]
        [--timeout 7200] [--mpi-ranks N]

The bed comes from ``--cache`` (a sweep's ``OUT/cache``: the campaign's settled bed, or settled there).
The ``--count`` branch points span ``--span`` metres of travel after the preset's transient
(``BranchPlan``); the reference engine's branches carry the chain's contact springs, the others start
from zero springs and skip ``--skip`` seconds (the measured re-loading time, ``branches.RELOAD_SKIP``),
``--reset-check`` compares reference-engine reset branches with its history branches even without such an
engine (how the re-loading time is measured: read ``ratio_by_time`` of that comparison).
LIGGGHTS gets a like-for-like partner: the reference engine running the model LIGGGHTS realizes
(``adapters.liggghts.mapping.realized_contact_model``); YADE one running YADE's realized model with
``twist_rotation = true`` (``adapters.yade.partner_contact_model``).  YADE runs only the first
``--yade-branches`` points (it is ≈ 25× slower per particle-step).  ``--timeout`` bounds each engine run
[s], generously, so a paused run is not killed.  Per point the engines run in ``<out>/work/<name>``, and the study lands in
``<out>/branches/<name>-steady/branches.json`` (``name`` = preset-R<R>-th<θ>-fr<Fr>; ``<name>-steady`` is its
``key``, apart from the store's older studies of the same point, which measured inside the transient), the layout
of a sweep's ``--branches`` studies, so ``dragbench store add <out>`` copies it into the results store;
beside its per-branch traces ``traces.npz``; one JSON line per comparison on stdout.

A killed study resumes: rerun it with the same arguments.  The chain checkpoints every
``checkpoint_every`` (300 s) into ``<out>/work/<name>/chain-<i>/checkpoints`` and keeps each branch point's
state there as it passes it; every finished branch run is kept in ``<out>/work/<name>/records``
(``validation.drag.branches.branch_points`` / ``run_branches``).  The rerun goes on from the chain's newest
checkpoint, reads the points and branches already done back from disk (the same bits) and runs only the
rest.  Remove ``<out>/work/<name>`` to start a point over.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adapters.files import atomic_write_bytes, atomic_write_json  # noqa: E402
from validation.drag.bed import drag_scene, prepare_bed  # noqa: E402
from validation.drag.branches import RELOAD_SKIP, TRACES, BranchPlan, paired_branches  # noqa: E402
from validation.drag.presets import preset, speed_for_froude  # noqa: E402


#: suffix of every study key this script writes (``<preset>-R<R>-th<θ>-fr<Fr>[-mpi<N>]-steady``)
STEADY_SUFFIX = "-steady"


def liggghts_model(setup, cache) -> dict:
    """The ContactModel fields LIGGGHTS realizes for this set-up's drag scene."""
    from adapters.liggghts.mapping import realized_contact_model

    return realized_contact_model(drag_scene(prepare_bed(setup, cache), setup), closest=True)[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--froude", required=True, help="comma-separated Froude numbers, Fr = 2v/√(gR)")
    ap.add_argument("--friction", type=float, default=15.0, help="friction angle θ [°]")
    ap.add_argument("--radius", type=float, default=0.1, help="intruder radius R [m]")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--cache", type=Path, default=Path("dragbench-out/campaign/paper/cache"))
    ap.add_argument("--out", type=Path, default=Path("dragbench-out/branches-paper"))
    ap.add_argument("--engines", default="reference,liggghts,yade")
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--span", type=float, default=1.0, help="travel from the first to the last branch point [m]")
    ap.add_argument("--window", type=float, default=0.03, help="each branch's measured window [s]")
    ap.add_argument("--skip", type=float, default=RELOAD_SKIP,
                    help="the start of a zero-spring branch left out of its mean [s]")
    ap.add_argument("--reset-check", action="store_true",
                    help="also run reference-engine branches with zero springs and compare them with its history ones")
    ap.add_argument("--yade-branches", type=int, default=4)
    ap.add_argument("--timeout", type=float, default=7200.0)
    ap.add_argument("--mpi-ranks", type=int, default=None, help="ranks for the engines that take them (LIGGGHTS)")
    args = ap.parse_args(argv)
    try:
        froude = [float(x) for x in args.froude.split(",")]
    except ValueError:
        ap.error(f"--froude = {args.froude!r}: must be comma-separated numbers > 0")
    if any(not (math.isfinite(f) and f > 0) for f in froude):
        ap.error(f"--froude = {args.froude!r}: every Froude number must be finite and > 0")
    engines = [e for e in args.engines.split(",") if e]
    plan = BranchPlan(count=args.count, span=args.span, window=args.window, skip=args.skip)
    try:
        plan.validate()
    except ValueError as exc:
        ap.error(str(exc))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    base = preset(args.preset)
    for fr in froude:
        setup = base.with_(intruder_radius=args.radius, friction_angle=args.friction,
                           speed=speed_for_froude(fr, args.radius, base.gravity)).validate()
        models = {"liggghts": liggghts_model(setup, args.cache)} if "liggghts" in engines else None
        name = f"{args.preset}-R{args.radius:g}-th{args.friction:g}-fr{fr:g}" + (
            f"-mpi{args.mpi_ranks}" if args.mpi_ranks else "")
        # the study's key: its branch points start after the preset's transient (BranchPlan), a steady-state
        # study, kept apart from the store's superseded studies of the same point that measured inside it
        key = f"{name}{STEADY_SUFFIX}"
        start = time.time()
        work = args.out / "work" / name
        out = paired_branches(setup, args.cache, work, engines, plan=plan, models=models,
                              counts={"yade": args.yade_branches}, mpi=args.mpi_ranks, timeout=args.timeout,
                              reset_check=args.reset_check)
        out.update(key=key, wall_time=time.time() - start)
        if (work / TRACES).is_file():               # the traces first: a branches.json always finds its own
            atomic_write_bytes(args.out / "branches" / key / TRACES, (work / TRACES).read_bytes())
        atomic_write_json(args.out / "branches" / key / "branches.json", out)
        logging.info("Fr = %g: %.0f s", fr, out["wall_time"])
        for c in out["comparisons"]:
            print(json.dumps({"froude": fr, "engine": c["engine"], "reference": c["reference"],
                              "branches": c["branches"], "ratio": c["ratio"], "ratio_ci": c["ratio_ci"],
                              "unpaired_ratio_ci": c["unpaired_ratio_ci"], "verdict": c["verdict"]}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
