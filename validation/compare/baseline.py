"""Baselines: the figures a ``compare collisions|contact-law`` run measured, stored to catch regressions.

In the spirit of LAMMPS' force-style YAML tests (unittest/force-styles in the LAMMPS repository: a YAML
file per style holding the reference numbers, the version that made them and an epsilon), a baseline is a
YAML file holding, per engine, what made it (name, version, options, source fingerprint) and, per measured
figure (engine, case, quantity, realized model), the value and the regression tolerance, plus where the run
came from (dragbench version, command, host, time).

``--save-baseline FILE`` writes one (:func:`save_baseline`); ``--against FILE`` compares a new run with it
(:func:`regression_checks`): a figure is a regression when |new − old| > max(tolerance · |old|, floor) —
relative, with an absolute floor for figures that vanish — or when a figure the baseline has is missing
from the run of that engine.  An engine whose version or sources changed is noted on each of its rows
(that is what a baseline is for: the new release must still give yesterday's numbers).  Figures of engines
the baseline does not hold, and the baseline's figures of engines not run, are informative.
"""
from __future__ import annotations

import datetime
import getpass
import math
import os
import platform
import socket
import sys
from pathlib import Path

import pandas as pd

from adapters.files import atomic_write_text

from ..checks import Check

__all__ = ["BASELINE_FORMAT", "DEFAULT_TOLERANCE", "ABSOLUTE_FLOOR", "BaselineError", "baseline_record",
           "save_baseline", "load_baseline", "regression_checks"]

BASELINE_FORMAT = "dragbench-baseline 1"
#: relative regression tolerance: the engines are deterministic, so on one machine a figure repeats to
#: round-off; 1e-6 leaves room for another CPU's floating-point order while catching any model change
DEFAULT_TOLERANCE = 1e-6
#: a difference up to this is never a regression, so that a vanishing figure (a spin of 1e-17) does not turn
#: round-off into one; far below every non-zero figure's tolerance (overlaps ~1e-4 m, contact times ~1e-3 s)
ABSOLUTE_FLOOR = 1e-12
KEY = ("engine", "case", "quantity", "model")


class BaselineError(ValueError):
    """An unreadable or malformed baseline file, or one made for another suite (one line naming the file)."""


def _provenance() -> dict:
    from .. import version

    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = ""
    return {"dragbench": version(), "python": platform.python_version(), "platform": platform.platform(),
            "host": socket.gethostname(), "user": user, "command": " ".join(["dragbench", *sys.argv[1:]]),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def baseline_record(suite: str, quick: bool, table: pd.DataFrame, engines: dict,
                    tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """The baseline of a finished run: ``table`` is its tidy table, ``engines`` name → Engine (for the
    identity).  Rows that carry no measured value (not realizable) are kept with ``value: null`` so that a
    combination becoming realizable, or ceasing to be, shows."""
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance = {tolerance!r}: must be a finite number >= 0")
    idents = {}
    for name, engine in engines.items():
        ident = engine.identity()
        idents[name] = {"version": ident.version, "options": ident.options,
                        "source_fingerprint": ident.source_fingerprint}
    figures = []
    for r in table.to_dict("records"):
        value = r["value"]
        figures.append({"engine": r["engine"], "case": r["case"], "quantity": r["quantity"], "model": r["model"],
                        "value": None if value is None or not math.isfinite(value) else float(value),
                        "tolerance": float(tolerance), "check_passed": r["passed"], "note": r["note"]})
    return {"format": BASELINE_FORMAT, "suite": suite, "quick": bool(quick), "provenance": _provenance(),
            "engines": idents, "figures": figures}


def save_baseline(path: str | os.PathLike, record: dict) -> Path:
    """Write ``record`` as YAML, atomically."""
    import yaml

    path = Path(path)
    atomic_write_text(path, yaml.safe_dump(record, sort_keys=False, width=120))
    return path


#: the baselines shipped with the package (validation/data/baselines/<name>.yaml), named ``builtin:<name>``
BUILTIN_PREFIX = "builtin:"
BUILTIN_DIR = Path(__file__).resolve().parents[1] / "data" / "baselines"


def builtin_baselines() -> list[str]:
    """The names of the shipped baselines, ``builtin:collisions-quick-yade`` and so on, sorted."""
    return sorted(f"{BUILTIN_PREFIX}{p.stem}" for p in BUILTIN_DIR.glob("*.yaml"))


def baseline_path(path: str | os.PathLike) -> Path:
    """The file ``path`` names: a path as given, or ``builtin:<name>`` for a shipped baseline (BaselineError
    naming the allowed names when there is no such one)."""
    text = str(path)
    if not text.startswith(BUILTIN_PREFIX):
        return Path(path)
    name = text[len(BUILTIN_PREFIX):]
    found = BUILTIN_DIR / f"{name}.yaml"
    if "/" in name or "\\" in name or not found.is_file():
        raise BaselineError(f"against = {text!r}: no such built-in baseline; allowed: {', '.join(builtin_baselines())}")
    return found


def load_baseline(path: str | os.PathLike, suite: str, quick: bool) -> dict:
    """The baseline in ``path`` (a file, or ``builtin:<name>``: :func:`baseline_path`), checked: its format,
    suite and quick flag must match this run."""
    import yaml

    shown = str(path)
    path = baseline_path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise BaselineError(f"against = {shown!r}: unreadable ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise BaselineError(f"against = {shown!r}: not YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict) or data.get("format") != BASELINE_FORMAT:
        raise BaselineError(f"against = {shown!r}: format = {data.get('format') if isinstance(data, dict) else None!r}:"
                            f" this dragbench reads {BASELINE_FORMAT!r}")
    if data.get("suite") != suite:
        raise BaselineError(f"against = {shown!r}: suite = {data.get('suite')!r}: this run is compare {suite}")
    if bool(data.get("quick")) != bool(quick):
        raise BaselineError(f"against = {shown!r}: quick = {data.get('quick')!r}: this run has quick = {quick}; "
                            "run with the same --quick")
    figures = data.get("figures")
    if not isinstance(figures, list) or not isinstance(data.get("engines"), dict):
        raise BaselineError(f"against = {shown!r}: needs 'engines' (a mapping) and 'figures' (a list)")
    for i, f in enumerate(figures):
        if not isinstance(f, dict) or any(k not in f for k in (*KEY, "value", "tolerance")):
            raise BaselineError(f"against = {shown!r}: figures[{i}] = {f!r}: needs {', '.join((*KEY, 'value', 'tolerance'))}")
        tol = f["tolerance"]
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (math.isfinite(tol) and tol >= 0):
            raise BaselineError(f"against = {shown!r}: figures[{i}].tolerance = {tol!r}: must be a number >= 0")
    return data


def _changed(old: dict, new: dict) -> str:
    parts = [f"{k} {old.get(k)!r} -> {new.get(k)!r}" for k in ("version", "source_fingerprint", "options")
             if old.get(k) != new.get(k)]
    return ("; engine changed: " + ", ".join(parts)) if parts else ""


def regression_checks(baseline: dict, table: pd.DataFrame, engines: dict) -> list[Check]:
    """One Check per baseline figure of an engine that ran (case ``baseline/<case>``): the new value against
    the stored one within its tolerance; a stored figure the run lacks fails; a figure that has no value on
    both sides (not realizable) passes."""
    new = {tuple(r[k] for k in KEY): r for r in table.to_dict("records")}
    checks = []
    for name in engines:
        if name not in baseline["engines"]:
            continue
        ident = engines[name].identity()
        note_engine = _changed(baseline["engines"][name], {"version": ident.version, "options": ident.options,
                                                           "source_fingerprint": ident.source_fingerprint})
        for f in (f for f in baseline["figures"] if f["engine"] == name):
            key = tuple(f[k] for k in KEY)
            case = f"baseline/{f['case']}"
            old = f["value"]
            row = new.get(key)
            if row is None:
                checks.append(Check.requirement(name, case, f["quantity"], False,
                                                "in the baseline, missing from this run" + note_engine, f["model"]))
                continue
            value = row["value"]
            has_new = value is not None and math.isfinite(value)
            if old is None or not has_new:
                same = old is None and not has_new
                checks.append(Check.requirement(name, case, f["quantity"], same,
                                                ("not realizable in both" if same else
                                                 f"baseline value {old!r}, now {value!r}") + note_engine, f["model"]))
                continue
            # error relative to max(|old|, floor/tol): passing error <= tol is |new - old| <= max(tol |old|, floor)
            tol = float(f["tolerance"])
            scale = max(abs(float(old)), ABSOLUTE_FLOOR / tol if tol > 0 else 0.0)
            diff = abs(float(value) - float(old))
            checks.append(Check.of(name, case, f["quantity"], value, old, tol, f["model"],
                                   note=f"against the baseline; passes when |new - old| <= max(tol |old|, "
                                        f"{ABSOLUTE_FLOOR:g})" + note_engine,
                                   rel_error=diff / scale if scale > 0 else (0.0 if diff == 0 else float("inf"))))
    return checks
