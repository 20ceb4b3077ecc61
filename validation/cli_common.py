"""Conventions every ``dragbench`` sub-command shares: the engines argument, the engine flags, the output
directory and the JSON Lines output.

- **Engines.** ``--engines a,b`` (or ``--engine a`` for a one-engine command): an unknown or repeated name is
  a one-line error listing the allowed names.  An engine whose binary is missing is skipped with a printed
  reason (stderr) when the command runs several, unless ``--require-all``; a command left with no engine,
  or a one-engine command whose engine is missing, stops with exit status 3 before anything runs.
- **Engine flags** (``--closest``, ``--precision``, ``--timeout``, ``--mpi-ranks``, ``--threads``,
  ``--binary``) go to every chosen engine that takes them (the factory, :func:`adapters.get_engine`, decides
  what an engine takes); a flag none of the chosen engines takes is a one-line error.
- **Output.** ``--out`` defaults to ``dragbench-out/<command>`` (``dragbench-out/compare/collisions`` for a
  nested command).
- **--json** prints JSON Lines: one object per job, case or check, flushed as each finishes (non-finite
  numbers become ``null`` so that every line is strict JSON).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path
from typing import IO, Iterable

from adapters import ENGINE_NAMES

__all__ = ["OUT_ROOT", "default_out", "add_out_arg", "name_list", "engine_names", "add_engines_arg", "add_engine_arg",
           "ENGINE_FLAGS", "add_engine_flags", "engine_options", "available_engines", "build_engines",
           "JsonLines", "json_line", "engine_binary"]

#: every command writes under this directory unless --out says otherwise
OUT_ROOT = Path("dragbench-out")


def default_out(command: str) -> Path:
    """``dragbench-out/<command>``; a nested command ('compare collisions') nests its directory."""
    return OUT_ROOT.joinpath(*command.split())


def add_out_arg(p: argparse.ArgumentParser, command: str, what: str = "output directory") -> None:
    p.add_argument("--out", type=Path, default=default_out(command), help=what)


def name_list(allowed, field: str, kind: str):
    """An argparse type for a comma-separated list of names from ``allowed``: 'a, b' → ['a', 'b'];
    ArgumentTypeError (one line naming ``field``) for an unknown, repeated or missing name, listing the
    allowed ones."""
    allowed = tuple(allowed)

    def parse(text: str) -> list[str]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        listed = ", ".join(allowed)
        if not names:
            raise argparse.ArgumentTypeError(f"{field} = {text!r}: give at least one of {listed}")
        for n in names:
            if n not in allowed:
                raise argparse.ArgumentTypeError(f"{field} = {text!r}: {n!r} is not {kind}; allowed: {listed}")
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise argparse.ArgumentTypeError(f"{field} = {text!r}: {dup!r} given twice; each at most once")
        return names

    return parse


#: 'reference,yade' → ['reference', 'yade'] (see :func:`name_list`)
engine_names = name_list(ENGINE_NAMES, "engines", "an engine")


def add_engines_arg(p: argparse.ArgumentParser, default: Iterable[str] = ENGINE_NAMES) -> None:
    """``--engines`` (comma-separated) and ``--require-all``."""
    p.add_argument("--engines", type=engine_names, default=",".join(default),
                   help=f"comma-separated engines, each at most once, from {','.join(ENGINE_NAMES)}")
    p.add_argument("--require-all", action="store_true",
                   help="stop (exit 3) when a chosen engine is unavailable instead of skipping it with a printed reason")


def add_engine_arg(p: argparse.ArgumentParser, default: str = "reference") -> None:
    """``--engine`` for a one-engine command (an unavailable engine stops it, exit 3)."""
    p.add_argument("--engine", default=default, choices=ENGINE_NAMES, help="the engine to run")


#: flag name → (factory option, argparse keywords)
ENGINE_FLAGS: dict[str, tuple[str, dict]] = {
    "closest": ("closest", dict(action="store_true",
                                help="run the closest realizable contact model when an engine cannot realize the "
                                     "requested one (the differences are recorded in the result)")),
    "precision": ("precision", dict(help="precision build: reference float64|float32; yade "
                                         "double|longdouble|float128|mpfr150 (default: the engine's own)")),
    "timeout": ("timeout", dict(type=float, help="longest engine run [s] (default: no limit)")),
    "mpi-ranks": ("mpi_ranks", dict(type=int, help="MPI ranks per engine run (LIGGGHTS; default: 1)")),
    "threads": ("threads", dict(type=int, help="threads per engine run (default: 1)")),
    "binary": ("binary", dict(help="the engine executable to run, e.g. a source build (default: the installed one)")),
}


def add_engine_flags(p: argparse.ArgumentParser, flags: Iterable[str] = tuple(ENGINE_FLAGS)) -> None:
    for flag in flags:
        option, kwargs = ENGINE_FLAGS[flag]
        p.add_argument(f"--{flag}", dest=option, **kwargs)


def engine_options(args) -> dict:
    """The engine flags given on the command line, as factory options (flags left at their default omitted)."""
    opts = {}
    for option, _ in ENGINE_FLAGS.values():
        value = getattr(args, option, None)
        if value not in (None, False):
            opts[option] = value
    return opts


def _names(args) -> list[str]:
    names = getattr(args, "engines", None)
    if names is None:
        return [args.engine]
    return engine_names(names) if isinstance(names, str) else list(names)


def _options_for(name: str, options: dict, names: list[str]) -> dict:
    """``options`` restricted to those engine ``name`` takes; a flag no chosen engine takes is left in, so that
    the factory refuses it with its one-line ValueError."""
    from adapters.factory import accepted_options

    taken_by_some = {o for n in names for o in accepted_options(n)}
    return {k: v for k, v in options.items() if k in accepted_options(name) or k not in taken_by_some}


def _skip_or_stop(command: str, unavailable: dict[str, str], names: list[str], require_all: bool) -> None:
    from adapters.errors import EngineUnavailable

    if not unavailable:
        return
    if require_all or len(names) == 1 or len(unavailable) == len(names):
        raise EngineUnavailable("; ".join(f"{n}: {why}" for n, why in unavailable.items()))
    for n, why in unavailable.items():
        print(f"dragbench {command}: skipping {n}: {why}", file=sys.stderr, flush=True)


def build_engines(args, command: str) -> dict:
    """name → Engine for the chosen engines that are available (see the module docstring for the rule)."""
    from adapters import get_engine

    names = _names(args)
    options = engine_options(args)
    engines = {n: get_engine(n, **_options_for(n, options, names)) for n in names}
    unavailable = {}
    for n, engine in engines.items():
        info = engine.info()
        if not info.available:
            unavailable[n] = info.reason
    _skip_or_stop(command, unavailable, names, getattr(args, "require_all", False))
    return {n: e for n, e in engines.items() if n not in unavailable}


def available_engines(args, command: str) -> list[str]:
    """The chosen engine names that are available, for commands whose study builds its own engines."""
    return list(build_engines(args, command))


def engine_binary(engine, info=None) -> str:
    """The executable an engine runs (its full path when found), or '' for an in-process engine."""
    binary = getattr(info, "binary", None) if info is not None else None
    if not binary:
        profile = getattr(engine, "profile", None)
        binary = getattr(profile, "binary", None)
    if not binary:
        return ""
    return shutil.which(binary) or binary


def _finite_or_none(value):
    """``value`` with every non-finite float replaced by None (strict JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_line(record) -> str:
    """One strict-JSON line of ``record``: a dict, or a record with ``to_json()`` (a validation Check);
    NumPy values and paths through :func:`adapters.io.jsonable`, NaN and infinities as null."""
    from adapters.io import jsonable

    data = jsonable(record.to_json() if hasattr(record, "to_json") else record)
    return json.dumps(_finite_or_none(data), allow_nan=False, default=str)


class JsonLines:
    """Writes one JSON object per line and flushes it, so that a reader sees each record as it finishes."""

    def __init__(self, stream: IO[str] | None = None, enabled: bool = True):
        self.stream = stream
        self.enabled = enabled

    def __call__(self, record: dict) -> None:
        self.write(record)

    def write(self, record: dict) -> None:
        if not self.enabled:
            return
        stream = self.stream or sys.stdout
        stream.write(json_line(record) + "\n")
        stream.flush()
