"""The one engine factory: ``get_engine(name, **options)``.

Engines are found through the entry-point group ``dragbench.engines`` (:data:`ENTRY_POINT_GROUP`): a
package adds one without forking dragbench by declaring, in its pyproject.toml::

    [project.entry-points."dragbench.engines"]
    myengine = "mypackage.engine:MyEngine"      # an adapters.base.Engine subclass

The built-in engines register the same way (dragbench's own pyproject.toml); :data:`REGISTRY` holds the
same built-in entries as the fallback for a source tree whose package metadata is absent, and the
built-ins keep their names: an entry point that claims one for another class is ignored with a warning.
:func:`registry` is the union; the class is imported only when asked for, and an ImportError in an adapter
propagates (a broken adapter is a failure, never a silently missing engine).  What an engine takes is read from its constructor's signature, so adding an
option touches the adapter only; the factory rejects an option the engine does not take with a one-line
ValueError naming the option, the value, the engine and what it takes.

Common options (``None`` = the engine's own default; only the ones given are passed on):

- ``closest``: run the closest realizable contact-model option and record the deviation instead of
  raising :class:`~adapters.errors.UnrealizableOption`; every engine takes it (a no-op for the reference
  engine, which realizes every option);
- ``timeout`` [s] per run; ``mpi_ranks``; ``precision``; ``threads``; ``binary`` (the executable to run).

Engine-specific extras (reference: ``skin``, ``stop_if``; LIGGGHTS: ``processors``; every built-in engine:
``progress``, a bar or — False — a log line every 30 s while a run goes) pass through unchanged.

:func:`batch_engine` is the engine for a non-interactive run (the drag sweep, the branch runs, the cost
and stability studies): :func:`batch_options` added to ``get_engine``'s.
"""
from __future__ import annotations

import importlib
import inspect
import logging
import sys

log = logging.getLogger(__name__)

__all__ = ["REGISTRY", "ENTRY_POINT_GROUP", "ENGINE_NAMES", "COMMON_OPTIONS", "registry", "get_engine",
           "engine_class", "accepted_options", "batch_options", "batch_engine", "WHERE_TAKEN"]

ENTRY_POINT_GROUP = "dragbench.engines"

#: the built-in engines, name → "module:Class" (also declared as entry points in pyproject.toml)
REGISTRY: dict[str, str] = {
    "reference": "adapters.reference:ReferenceEngine",
    "yade": "adapters.yade:YadeEngine",
    "liggghts": "adapters.liggghts:LiggghtsEngine",
    "lammps": "adapters.lammps:LammpsEngine",
}

_PLUGIN_CACHE: dict[tuple[str, ...], list[tuple[str, str]]] = {}


def _entry_points() -> list[tuple[str, str]]:
    """(name, "module:Class") of every ``dragbench.engines`` entry point installed on sys.path, duplicates
    kept (dragbench's own metadata declares the built-ins too), cached per sys.path."""
    key = tuple(sys.path)
    if key not in _PLUGIN_CACHE:
        from importlib.metadata import entry_points

        _PLUGIN_CACHE[key] = [(ep.name, ep.value) for ep in entry_points(group=ENTRY_POINT_GROUP)]
    return _PLUGIN_CACHE[key]


def registry() -> dict[str, str]:
    """Every engine: the built-ins (:data:`REGISTRY`) first, then the entry points' other engines; an entry
    point that gives a taken name to another class is ignored with a warning."""
    out = dict(REGISTRY)
    for name, target in _entry_points():
        if name in out and out[name] != target:
            log.warning("entry point %s = %r ignored: %r is the %s engine %s", name, target, name,
                        "built-in" if name in REGISTRY else "registered", out[name])
            continue
        out[name] = target
    return out


#: the engine names known when dragbench was imported (built-ins and installed plug-ins)
ENGINE_NAMES: tuple[str, ...] = tuple(registry())
COMMON_OPTIONS = ("closest", "timeout", "mpi_ranks", "precision", "threads", "binary")


def engine_class(name: str):
    """The Engine subclass registered as ``name`` (imported on first use)."""
    engines = registry()
    if name not in engines:
        raise ValueError(f"engine = {name!r}: allowed: {', '.join(engines)}")
    module, cls = engines[name].split(":")
    return getattr(importlib.import_module(module), cls)


def accepted_options(name: str) -> tuple[str, ...]:
    """The keyword options engine ``name`` takes (its constructor's parameters)."""
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    params = inspect.signature(engine_class(name).__init__).parameters.values()
    return tuple(p.name for p in params if p.name != "self" and p.kind in kinds)


def get_engine(name: str, *, closest: bool = False, timeout: float | None = None, mpi_ranks: int | None = None,
               precision: str | None = None, threads: int | None = None, binary: str | None = None,
               **engine_specific):
    """The Engine ``name`` configured with the given options (see the module docstring).

    Raises ValueError for an unknown engine, an option the engine does not take, or a bad value (the
    engine's constructor checks values).
    """
    cls = engine_class(name)
    takes = accepted_options(name)
    given = {"closest": bool(closest), "timeout": timeout, "mpi_ranks": mpi_ranks, "precision": precision,
             "threads": threads, "binary": binary}
    options = {k: v for k, v in given.items() if v is not None}
    options.update(engine_specific)
    for option, value in options.items():
        if option not in takes:
            hint = "; it is now called closest" if option == "allow_closest" else ""
            raise ValueError(f"{option} = {value!r}: the {name} engine does not take it{hint} "
                             f"(takes: {', '.join(takes)})")
    return cls(**options)


#: batch options given to an engine only where it takes them, so one sweep or study can set them for all
WHERE_TAKEN = ("progress", "mpi_ranks", "checkpoint_every", "stop_if")


def batch_options(name: str, *, closest: bool = True, timeout: float | None = None, mpi_ranks: int | None = None,
                  checkpoint_every: float | None = None, stop_if=None, **options) -> dict:
    """The factory options of a non-interactive run of engine ``name`` (what :func:`batch_engine` builds and
    what a sweep records in its job files; applying it to its own result gives the same dict).

    ``closest`` (default True): every batch run takes the closest realizable contact model and records the
    deviations (YADE, LIGGGHTS and LAMMPS cannot realize every option of the reference engine); no progress
    bar (``progress = False``: a log line every 30 s); ``timeout`` [s] per run (None: the engine's default
    for the scene); ``mpi_ranks`` (above 1 only), ``checkpoint_every`` [s] between two checkpoints (0: none)
    and the blow-up stop ``stop_if`` only for the engines that take them (:data:`WHERE_TAKEN`: the reference
    engine takes no ranks, the external engines no checkpoints or stop condition).  Other ``options`` pass
    through unchanged (an explicit ``progress`` among them wins); the factory refuses one the engine does
    not take.
    """
    takes = accepted_options(name)
    # the key order of the drag sweep's job files (job.json) before this helper existed
    given = {"progress": False, "mpi_ranks": int(mpi_ranks) if mpi_ranks is not None and mpi_ranks > 1 else None,
             "timeout": timeout, "checkpoint_every": None if checkpoint_every is None else float(checkpoint_every),
             "stop_if": stop_if}
    opts: dict = {"closest": bool(closest)}
    opts.update({k: v for k, v in given.items() if v is not None and (k == "timeout" or k in takes)})
    opts.update(options)
    return opts


def batch_engine(name: str, **options):
    """The Engine for a non-interactive run: ``get_engine(name, **batch_options(name, **options))``.

    The one seam where tests substitute the engine of a sweep, a branch run or a study (monkeypatch
    ``adapters.factory.batch_engine``; callers look it up at call time)."""
    return get_engine(name, **batch_options(name, **options))
