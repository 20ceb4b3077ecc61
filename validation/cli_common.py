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
- **Input checks.** Every value is checked against its flag before anything runs, and a refused one is one
  line naming the flag as typed, the value and what is allowed (exit status 2): numbers through
  :func:`number` and :func:`number_list` (finite, in a stated range: no NaN, no empty list item, no value
  whose derived quantities would overflow), the output directory through :func:`check_out_dir`, a Dask
  scheduler through :func:`check_scheduler`; a check that needs several flags raises :class:`UsageError`.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import socket
import sys
from pathlib import Path
from typing import IO, Iterable

from adapters import ENGINE_NAMES

__all__ = ["UsageError", "number", "number_list", "seconds", "LENGTH", "MODULUS", "DENSITY", "SPEED",
           "check_out_dir", "check_scheduler", "add_timeout_arg", "OUT_ROOT", "default_out", "add_out_arg",
           "name_list", "engine_names", "add_engines_arg", "add_engine_arg",
           "ENGINE_FLAGS", "add_engine_flags", "options_from_flags", "available_engines", "build_engines",
           "JsonLines", "json_line", "engine_binary"]


class UsageError(ValueError):
    """A command-line value refused before anything runs: the message names the flag as the user typed it,
    the value and what is allowed."""

    def __init__(self, flag: str, value, allowed: str):
        self.flag, self.value, self.allowed = flag, value, allowed
        super().__init__(f"{flag} = {value!r}: {allowed}")

    def __reduce__(self):
        return type(self), (self.flag, self.value, self.allowed)


def _interval(lo, hi, lo_open: bool, hi_open: bool, unit: str) -> str:
    """'allowed range is [0, 90) deg', '> 0 s', ... (what :func:`number` accepts, in words)."""
    unit = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"allowed range is {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{unit}"
    if lo is not None:
        return f"must be {'>' if lo_open else '>='} {lo:g}{unit}"
    if hi is not None:
        return f"must be {'<' if hi_open else '<='} {hi:g}{unit}"
    return "must be finite"


def _check_number(text: str, lo, hi, lo_open: bool, hi_open: bool, integer: bool, unit: str):
    kind = "an integer" if integer else "a finite number"
    allowed = _interval(lo, hi, lo_open, hi_open, unit)
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {kind}; {allowed}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: expected {kind}; {allowed}")
    if ((lo is not None and (value < lo or (lo_open and value == lo)))
            or (hi is not None and (value > hi or (hi_open and value == hi)))):
        raise argparse.ArgumentTypeError(f"{text!r}: {allowed}")
    return value


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
           integer: bool = False, unit: str = ""):
    """An argparse type for one finite number in [lo, hi] (an end open with ``lo_open``/``hi_open``, absent
    when None); ``integer`` asks for an integer literal.  NaN, infinities and values outside the range are an
    ArgumentTypeError that argparse prints on one line after the flag's name."""

    def parse(text: str):
        return _check_number(text, lo, hi, lo_open, hi_open, integer, unit)

    return parse


def number_list(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                hi_open: bool = False, unit: str = ""):
    """An argparse type for comma-separated numbers, each as :func:`number` checks it: '0.5, 1' → [0.5, 1.0];
    an empty item ('1,,2'), a repeated value or an empty list is refused (each value is one set of jobs)."""

    def parse(text: str) -> list[float]:
        items = [t.strip() for t in text.split(",")]
        if not any(items):
            raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, at least one")
        values = []
        for k, item in enumerate(items):
            if not item:
                raise argparse.ArgumentTypeError(f"{text!r}: item {k + 1} is empty; expected comma-separated "
                                                 "numbers")
            value = _check_number(item, lo, hi, lo_open, hi_open, False, unit)
            if value in values:
                raise argparse.ArgumentTypeError(f"{text!r}: {item} given twice; each value at most once")
            values.append(value)
        return values

    return parse


#: ranges of the physical inputs: wide enough for any granular material (nanometre grains to boulders,
#: gels to diamond, aerogel to osmium) and narrow enough that masses (4/3 π r³ ρ), stiffnesses and Hertz
#: contact times (∝ (m*²/(E*² R* v))^(1/5), Johnson, Contact Mechanics, 1985, ch. 11) stay far from float64 under- and overflow
LENGTH = dict(lo=1e-9, hi=1e3, unit="m")
MODULUS = dict(lo=1.0, hi=1e15, unit="Pa")
DENSITY = dict(lo=1e-3, hi=1e6, unit="kg/m^3")
SPEED = dict(lo=1e-9, hi=1e4, unit="m/s")

#: a timeout [s]: finite and > 0 (a NaN timeout would never fire, a negative one fires at once)
seconds = number(0.0, lo_open=True, unit="s")


def add_timeout_arg(p: argparse.ArgumentParser, default: float | None = None, why: str = "") -> None:
    """``--timeout`` [s] per engine run, > 0 and finite; ``default`` None is the engine's own default for the
    scene (:meth:`adapters.base.Engine.default_timeout`: a floor plus the scene's particle-steps at a
    conservative speed)."""
    # %(default)g: the formatter then shows the default here only, not again as "(default: 60.0)" at the end
    said = ("default: %(default)g s" if default is not None else
            "default: the engine's own for the scene, a floor plus its particle-steps at a conservative speed")
    p.add_argument("--timeout", dest="timeout", type=seconds, default=default,
                   help=f"longest engine run [s], > 0 ({said}{'; ' + why if why else ''}); a run past it is "
                        "stopped with its whole process group")


def check_out_dir(path, flag: str = "--out") -> Path:
    """``path`` as a directory this process can write into or create (nothing is created here);
    UsageError naming ``flag`` when it is a file, lies under a file, or its nearest existing directory takes
    no new file (tried with a temporary file, not guessed from the mode bits, which do not bind root)."""
    import tempfile

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(flag, str(path), "is a file; give a directory (it is created when missing)")
    existing = next((p for p in (path, *path.parents) if p.exists()), Path("."))
    if not existing.is_dir():
        raise UsageError(flag, str(path), f"{existing} is a file, so the directory cannot be created")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise UsageError(flag, str(path), f"{existing} is not writable ({exc.strerror or type(exc).__name__})"
                         ) from None
    return path


#: seconds to wait for a Dask scheduler to accept a connection before giving up
SCHEDULER_CONNECT_TIMEOUT = 3.0


def check_scheduler(address: str, flag: str = "--scheduler", timeout: float = SCHEDULER_CONNECT_TIMEOUT) -> str:
    """``address`` (``[tcp|tls|ws|wss]://host:port`` or ``host:port``, Dask's forms) when a Dask scheduler
    answers there within ``timeout`` seconds; UsageError naming ``flag`` otherwise, so that an unreachable
    scheduler is one line at once instead of the Dask client's retries.  A TCP connection first (a refused
    port is refused at once), then a Dask client's handshake: something else listening there (a proxy that
    accepts every connection, another service) is refused too, where the client would otherwise read its
    bytes as a message length and fail on a huge allocation."""
    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp", "tls", "ws", "wss"):
        raise UsageError(flag, address, "allowed schemes: tcp://, tls://, ws://, wss:// (host:port)")
    host, _, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(flag, address, "expected host:port, e.g. tcp://127.0.0.1:8786")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise UsageError(flag, address, f"cannot connect within {timeout:g} s ({why})") from None
    try:
        _dask_handshake(address, timeout)
    except Exception as exc:          # any failure of the handshake means: no usable scheduler there
        why = (str(exc).strip().splitlines() or [""])[0][:80]
        raise UsageError(flag, address, f"no Dask scheduler answered within {timeout:g} s "
                                        f"({type(exc).__name__}{': ' + why if why else ''})") from None
    return address


def _dask_handshake(address: str, timeout: float) -> None:
    """Connect to ``address`` with Dask's own comm layer, which exchanges its handshake on connecting (raises
    when no Dask peer completes it within ``timeout``); no Client, so nothing is left to close at exit."""
    import asyncio

    from distributed.comm import connect

    async def probe():
        comm = await connect(address, timeout=timeout)
        await comm.close()

    asyncio.run(asyncio.wait_for(probe(), timeout))


#: every command writes under this directory unless --out says otherwise
OUT_ROOT = Path("dragbench-out")


def default_out(command: str) -> Path:
    """``dragbench-out/<command>``; a nested command ('compare collisions') nests its directory."""
    return OUT_ROOT.joinpath(*command.split())


def add_out_arg(p: argparse.ArgumentParser, command: str, what: str = "output directory") -> None:
    """``--out`` (default ``dragbench-out/<command>``), checked by :func:`check_out_dir` before the command
    runs (``validation.cli.main`` reads ``out_checked``)."""
    p.add_argument("--out", type=Path, default=default_out(command), help=what)
    p.set_defaults(out_checked=True)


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


#: flag name → (factory option, argparse keywords; None: the shared --timeout of add_timeout_arg)
ENGINE_FLAGS: dict[str, tuple[str, dict | None]] = {
    "closest": ("closest", dict(action="store_true",
                                help="run the closest realizable contact model when an engine cannot realize the "
                                     "requested one (the differences are recorded in the result)")),
    "precision": ("precision", dict(help="precision build: reference float64|float32; yade "
                                         "double|longdouble|float128|mpfr150 (default: the engine's own)")),
    "timeout": ("timeout", None),     # add_timeout_arg: one --timeout for every command
    "mpi-ranks": ("mpi_ranks", dict(type=number(1, integer=True),
                                    help="MPI ranks per engine run (LIGGGHTS, LAMMPS; default: 1)")),
    "threads": ("threads", dict(type=number(1, integer=True), help="threads per engine run (default: 1)")),
    "binary": ("binary", dict(help="the engine executable to run, e.g. a source build (default: the installed one)")),
}


def add_engine_flags(p: argparse.ArgumentParser, flags: Iterable[str] = tuple(ENGINE_FLAGS)) -> None:
    for flag in flags:
        option, kwargs = ENGINE_FLAGS[flag]
        if kwargs is None:
            add_timeout_arg(p)
        else:
            p.add_argument(f"--{flag}", dest=option, **kwargs)


def options_from_flags(args) -> dict:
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
    """``options`` restricted to those engine ``name`` takes; UsageError naming the flag for one that no
    chosen engine takes (e.g. ``--mpi-ranks`` with only the reference engine)."""
    from adapters import ENGINE_NAMES as registered
    from adapters.factory import accepted_options

    flags = {option: flag for flag, (option, _) in ENGINE_FLAGS.items()}
    for option, value in options.items():
        if not any(option in accepted_options(n) for n in names):
            takers = [n for n in registered if option in accepted_options(n)]
            raise UsageError(f"--{flags.get(option, option)}", value,
                             f"none of the chosen engines ({', '.join(names)}) takes it; "
                             f"taken by: {', '.join(takers) or 'no engine'}")
    return {k: v for k, v in options.items() if k in accepted_options(name)}


def _skip_or_stop(command: str, unavailable: dict[str, str], names: list[str], require_all: bool) -> None:
    from adapters.errors import EngineUnavailable

    if not unavailable:
        return
    if require_all or len(names) == 1 or len(unavailable) == len(names):
        raise EngineUnavailable("; ".join(f"{n}: {why}" for n, why in unavailable.items()))
    for n, why in unavailable.items():
        print(f"dragbench {command}: skipping {n}: {why}", file=sys.stderr, flush=True)


def _engine_from_flags(name: str, options: dict):
    """``get_engine(name, **options)`` for an interactive command (progress bar, ``--closest`` only when
    given; the batch runs of sweeps and studies build theirs with ``adapters.factory.batch_engine``); an
    option value the engine refuses ("precision = 'float16': ...") is reported under the flag the user typed
    ("--precision = 'float16': ...")."""
    from adapters import get_engine

    try:
        return get_engine(name, **options)
    except ValueError as exc:
        text = str(exc)
        for flag, (option, _) in ENGINE_FLAGS.items():
            if type(exc) is ValueError and option in options and text.startswith(f"{option} = "):
                raise ValueError(f"--{flag}{text[len(option):]}") from None
        raise


def build_engines(args, command: str) -> dict:
    """name → Engine for the chosen engines that are available (see the module docstring for the rule)."""
    names = _names(args)
    options = options_from_flags(args)
    engines = {n: _engine_from_flags(n, _options_for(n, options, names)) for n in names}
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
    NumPy values and paths through :func:`adapters.files.jsonable`, NaN and infinities as null."""
    from adapters.files import jsonable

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
