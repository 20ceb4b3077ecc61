"""The one engine factory: ``get_engine(name, **options)``.

Registering an engine is one entry in :data:`REGISTRY` (``name → "module:Class"``); the class is imported
only when asked for, and an ImportError in an adapter propagates (a broken adapter is a failure, never a
silently missing engine).  What an engine takes is read from its constructor's signature, so adding an
option touches the adapter only; the factory rejects an option the engine does not take with a one-line
ValueError naming the option, the value, the engine and what it takes.

Common options (``None`` = the engine's own default; only the ones given are passed on):

- ``closest``: run the closest realizable contact-model option and record the deviation instead of
  raising :class:`~adapters.errors.UnrealizableOption`; every engine takes it (a no-op for the reference
  engine, which realizes every option);
- ``timeout`` [s] per run; ``mpi_ranks``; ``precision``; ``threads``; ``binary`` (the executable to run).

Engine-specific extras (reference: ``skin``, ``progress``, ``stop_if``; LIGGGHTS: ``processors``) pass
through unchanged.
"""
from __future__ import annotations

import importlib
import inspect

__all__ = ["REGISTRY", "ENGINE_NAMES", "COMMON_OPTIONS", "get_engine", "engine_class", "accepted_options"]

#: engine name → "module:Class"; adding an engine is one line here
REGISTRY: dict[str, str] = {
    "reference": "adapters.reference:ReferenceEngine",
    "yade": "adapters.yade:YadeEngine",
    "liggghts": "adapters.liggghts:LiggghtsEngine",
    "lammps": "adapters.lammps:LammpsEngine",
}

ENGINE_NAMES: tuple[str, ...] = tuple(REGISTRY)
COMMON_OPTIONS = ("closest", "timeout", "mpi_ranks", "precision", "threads", "binary")


def engine_class(name: str):
    """The Engine subclass registered as ``name`` (imported on first use)."""
    if name not in REGISTRY:
        raise ValueError(f"engine = {name!r}: allowed: {', '.join(REGISTRY)}")
    module, cls = REGISTRY[name].split(":")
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
