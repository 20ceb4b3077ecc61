"""Read a finished LAMMPS-family run (LIGGGHTS or LAMMPS) into the Result arrays: the log checks, the ``fix
print`` tables, the snapshot dump and the final-state dump written by :mod:`adapters.lammps_family.inputs`.

Every function takes the run's ``workdir``, the log ``text`` (its tail goes into each error) and the engine's
``name`` for the messages.  Malformed or missing output is an EngineError; NaN/inf in an output the engine
reported as finished is EngineDiverged (the run blew up without the engine noticing).
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.base import tail
from adapters.errors import EngineDiverged, EngineError, EngineInputMismatch
from adapters.scene import Scene

from . import inputs, parse

log = logging.getLogger(__name__)

__all__ = ["check_log", "check_box", "read_table", "timeseries", "snapshots", "final_state"]


def check_log(scene: Scene, workdir: Path, text: str, name: str) -> None:
    """EngineError for an ERROR / lost-atoms line, a wrong atom count or a missing completion marker;
    EngineInputMismatch for a box other than the scene's domain (:func:`check_box`)."""
    errors = parse.log_errors(text)
    if errors:
        raise EngineError(f"{name} reported: {errors[0]}", workdir, tail(text))
    n = parse.atom_count(text)
    if n != scene.particles.count:
        raise EngineError(f"{name} read {n} atoms, the scene has {scene.particles.count}", workdir, tail(text))
    done = parse.completed_steps(text, inputs.MARKER)
    if done != scene.n_steps:
        raise EngineError(f"{name} did not finish: completion marker shows {done} of {scene.n_steps} steps",
                          workdir, tail(text))
    # last: a finished run (exit 0, the marker printed) of another box than the scene's is still refused
    check_box(scene, workdir, text, name)


#: a reported box bound matches the scene's when within BOX_REL_TOL × the box length (+ BOX_ABS_TOL m): LIGGGHTS
#: prints bounds with %g (6 significant digits), LAMMPS with %.7f
BOX_REL_TOL = 1e-5
BOX_ABS_TOL = 1e-7


def check_box(scene: Scene, workdir: Path, text: str, name: str) -> None:
    """EngineInputMismatch unless every box the log reports (:func:`parse.boxes`) is orthogonal with the bounds of
    the scene's domain: a data file holds an orthogonal box (:func:`inputs.data_file_text`), so a triclinic box or
    other bounds mean the engine read something else than the scene.  A log without a box line (real
    ``read_data`` always prints one; a stand-in binary may not) is only logged: there is nothing to compare."""
    found = parse.boxes(text)
    if not found:
        log.warning("%s: the log reports no simulation box (no 'orthogonal box = ...' line): its bounds are not "
                    "checked against the scene's domain", name)
        return
    lo, hi = np.asarray(scene.domain.lower), np.asarray(scene.domain.upper)
    tol = BOX_REL_TOL * np.maximum(hi - lo, np.maximum(np.abs(lo), np.abs(hi))) + BOX_ABS_TOL
    for box in found:
        if box.triclinic:
            raise EngineInputMismatch(f"{name} ran a triclinic box with tilt {box.tilt} (xy xz yz); the scene's "
                                      "domain is orthogonal: the run is refused", workdir, tail(text))
        if np.any(np.abs(np.asarray(box.lower) - lo) > tol) or np.any(np.abs(np.asarray(box.upper) - hi) > tol):
            raise EngineInputMismatch(f"{name} ran the box {box.lower} to {box.upper}; the scene's domain is "
                                      f"{tuple(lo.tolist())} to {tuple(hi.tolist())}: the run is refused", workdir,
                                      tail(text))


def read_table(workdir: Path, file: str, columns: list[str], expected: np.ndarray, text: str,
               name: str) -> pd.DataFrame:
    """One ``fix print`` table indexed by step, its rows exactly at steps ``expected``.

    LAMMPS' ``fix print`` also prints at setup (step 0), LIGGGHTS' does not: rows at step 0 are dropped.
    Every value but the coordination (a contact ratio, not a state that can diverge) must be finite.
    """
    path = workdir / file
    if not path.exists():
        raise EngineError(f"{name} wrote no {file}", workdir, tail(text))
    try:
        frame = parse.parse_print_table(path.read_text(errors="replace"), columns)
    except parse.ParseError as exc:
        raise EngineError(f"{file}: {exc}", workdir, tail(text)) from None
    frame = frame[frame["step"] > 0]
    steps = frame["step"].to_numpy()
    if len(steps) != len(expected) or np.any(steps != expected):
        raise EngineError(f"{file}: {len(steps)} samples at steps {steps[:3].tolist()}..., expected "
                          f"{len(expected)} at {expected[:3].tolist()}...", workdir, tail(text))
    values = frame.drop(columns=[c for c in ("step", "coordination") if c in frame])
    bad = parse.first_non_finite(values.to_numpy(float))
    if bad:
        row, col = bad
        raise EngineDiverged(f"{file}: non-finite {values.columns[col]} = {values.iat[row, col]} at step "
                             f"{int(steps[row])}", workdir, tail(text))
    return frame.set_index("step")


def timeseries(scene: Scene, workdir: Path, text: str, name: str) -> pd.DataFrame:
    """The Result time series from the global and per-body tables (columns as the reference engine's)."""
    m = scene.sample_every
    expected = np.arange(m, scene.n_steps + 1, m, dtype=np.int64)
    parts = [read_table(workdir, inputs.GLOBAL_OUTPUT, inputs.global_columns(scene), expected, text, name)]
    for b in scene.recording.bodies:
        parts.append(read_table(workdir, inputs.body_output_name(b), inputs.body_file_columns(scene, b),
                                expected, text, name))
    frame = pd.concat(parts, axis=1)
    for b in scene.recording.bodies:
        frame[f"contacts_{b}"] = frame[f"contacts_{b}"].round().astype(np.int64)
    frame.insert(0, "time", expected * scene.dt)
    return frame.reset_index(drop=True)


def _frames(workdir: Path, file: str, columns: list[str], text: str, name: str) -> list[tuple[int, np.ndarray]]:
    path = workdir / file
    if not path.exists():
        raise EngineError(f"{name} wrote no {file}", workdir, tail(text))
    try:
        return parse.parse_dump(path.read_text(errors="replace"), columns)
    except parse.ParseError as exc:
        raise EngineError(f"{file}: {exc}", workdir, tail(text)) from None


def snapshots(scene: Scene, workdir: Path, text: str, name: str) -> dict[str, np.ndarray]:
    """{"times", "positions", "velocities"} at steps k·snapshot_every (k ≥ 1), as the reference engine."""
    every = inputs.snapshot_every(scene)
    if not every:
        return {}
    file = inputs.SNAPSHOT_OUTPUT
    frames = [(s, d) for s, d in _frames(workdir, file, inputs.SNAPSHOT_COLUMNS, text, name) if s > 0]
    expected = list(range(every, scene.n_steps + 1, every))
    n = scene.particles.count
    if [s for s, _ in frames] != expected or any(len(d) != n for _, d in frames):
        raise EngineError(f"{file}: snapshots at steps {[s for s, _ in frames][:3]}..., expected "
                          f"{len(expected)} of {n} atoms at {expected[:3]}...", workdir, tail(text))
    ordered = []
    for step, d in frames:
        if np.any(d[:, 0] != np.arange(1, n + 1)):
            raise EngineError(f"{file}: atom ids not 1..{n} in order", workdir, tail(text))
        bad = parse.first_non_finite(d)
        if bad:
            raise EngineDiverged(f"{file}: non-finite {inputs.SNAPSHOT_COLUMNS[bad[1]]} of atom {bad[0] + 1} at "
                                 f"step {step}", workdir, tail(text))
        ordered.append(d[:, 1:])
    stack = np.asarray(ordered)
    return {"times": np.asarray(expected, float) * scene.dt, "positions": stack[:, :, :3],
            "velocities": stack[:, :, 3:]}


def final_state(scene: Scene, workdir: Path, text: str, name: str) -> dict[str, np.ndarray]:
    """``final_positions`` (unwrapped), ``final_velocities`` and ``final_angular_velocities`` (N, 3) at the last
    step, from the ``dump final`` of :func:`inputs.dump_lines` — the arrays the reference engine and YADE
    return, so that a run can be exported or continued whichever engine made it."""
    file = inputs.FINAL_OUTPUT
    frames = _frames(workdir, file, inputs.FINAL_COLUMNS, text, name)
    last = [d for s, d in frames if s == scene.n_steps]
    n = scene.particles.count
    if len(last) != 1 or len(last[0]) != n or np.any(last[0][:, 0] != np.arange(1, n + 1)):
        raise EngineError(f"{file}: no frame of atoms 1..{n} at step {scene.n_steps} "
                          f"(steps {[s for s, _ in frames]})", workdir, tail(text))
    d = last[0][:, 1:]
    if not np.all(np.isfinite(d)):
        raise EngineDiverged(f"{file}: non-finite final state", workdir, tail(text))
    return {"final_positions": d[:, 0:3].copy(), "final_velocities": d[:, 3:6].copy(),
            "final_angular_velocities": d[:, 6:9].copy()}
