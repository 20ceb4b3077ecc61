"""The ``dragbench`` command line: a thin layer over validation functions.

Each sub-command lives in its own module exposing ``register(subparsers)``; the parser it adds sets
``func`` to a callable taking the parsed args and returning an exit status.  The conventions the
sub-commands share (engines, output directory, JSON Lines) are in :mod:`validation.cli_common`.

Exit status: 0 success; 1 a check or job failed; 2 bad input (one line naming the field); 3 an engine is
unavailable; 4 an engine run failed (the line names EngineTimeout or EngineDiverged); 5 the disk refused a
write (full, read-only, over quota: the line names the path); 130 interrupted.
"""
from __future__ import annotations

import argparse
import errno
import importlib
import logging
import os
import sys

from . import version

#: each sub-command and the module whose ``register`` adds it, in the order ``dragbench --help`` lists them.
#: A run imports only its own sub-command's module (:func:`command_modules`): the others pull in pandas,
#: scipy and the drag machinery, which would cost most of a short command's start-up.
COMMANDS = {
    "run": "validation.run_cli",
    "collide": "validation.collide_cli",
    "engines": "validation.collide_cli",
    "drag": "validation.drag_cli",
    "report": "validation.drag_cli",
    "compare": "validation.compare_cli",
    "hard-cases": "validation.hard_cases_cli",
    "cost": "validation.cost_cli",
    "stability": "validation.stability_cli",
    "store": "validation.store_cli",
    "certify": "validation.certify_cli",
}


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in its help; an unset default (None, or False of a switch) is left to the help
    text, which says what happens then ("none: the preset's")."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose help shows every default and whose errors are one line (exit status 2)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


class _VersionAction(argparse.Action):
    """``--version``: looks the installed version up only when asked (the package metadata scan is not free)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"dragbench {version()}\n", sys.stdout)     # where argparse's own "version" prints
        parser.exit()


def command_modules(argv: list[str] | None = None) -> list[str]:
    """The sub-command modules a parser for ``argv`` needs: the one module of the command ``argv`` names,
    or all of them (in :data:`COMMANDS` order) when it names none or an unknown one, so that ``--help`` lists
    every command and a mistyped one is refused with the full list.  The command is the first argument that
    is not an option: none of dragbench's own options (``-h``, ``--version``, ``-v``) takes a value."""
    command = next((a for a in (argv or []) if not a.startswith("-")), None)
    if command in COMMANDS:
        return [COMMANDS[command]]
    return list(dict.fromkeys(COMMANDS.values()))


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``dragbench`` parser; with ``argv`` that names a sub-command, only that one is registered (see
    :func:`command_modules`), else all of them."""
    parser = Parser(prog="dragbench", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_VersionAction, help="print the version and exit")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in command_modules(argv):
        importlib.import_module(name).register(sub)
    return parser


def configure_logging(verbose: int) -> None:
    """Warnings (and -v info, -vv debug) to stderr; the reference engine's INFO lines always, so a cold start
    says that it is compiling kernels instead of sitting silent, and so do the checkpoints' (a run resuming,
    a long run's progress)."""
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    logging.getLogger("reference_engine").setLevel(min(level, logging.INFO))
    logging.getLogger("adapters.checkpoints").setLevel(min(level, logging.INFO))   # resuming, run progress


def honour_sigint() -> None:
    """Make SIGINT raise KeyboardInterrupt even where this process was started with it ignored.

    A shell without job control (a script's ``cmd &``, ``setsid``, many batch and CI runners) starts a
    background command with SIGINT set to SIG_IGN (POSIX, Shell Command Language, 2.11 "Signals and Error
    Handling"), which Python keeps (Python docs, ``signal``: SIGINT becomes KeyboardInterrupt only "if the
    parent process has not changed it"); a long sweep would then go on
    through an explicit ``kill -INT`` or a Ctrl-C sent to its process group.  dragbench's clean stop (cancel
    the queued jobs, checkpoint and stop the running ones, exit 130) hangs on KeyboardInterrupt, so the
    command takes SIGINT back (only in the main thread, where handlers can be set)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    honour_sigint()
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
    from adapters.scene import SceneError

    from .cli_common import check_out_dir

    name = " ".join(["dragbench", args.command] + ([args.compare_command] if args.command == "compare" else []))
    try:
        if getattr(args, "out_checked", False):
            check_out_dir(args.out)          # a file or an unwritable place is refused before anything runs
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except (SceneError, UnrealizableOption, SceneNotSupported, ValueError) as exc:
        print(f"{name}: error: {_first_line(exc)}", file=sys.stderr)
        return 2
    except EngineUnavailable as exc:
        print(f"{name}: engine unavailable: {_first_line(exc)}", file=sys.stderr)
        return 3
    except EngineError as exc:
        kind = "" if type(exc) is EngineError else f" ({type(exc).__name__})"     # EngineTimeout, EngineDiverged
        print(f"{name}: engine failed{kind}: {_first_line(exc)}", file=sys.stderr)
        return 4
    except OSError as exc:
        from adapters.files import is_disk_fault

        if not is_disk_fault(exc):       # a disk that refuses writes (adapters.files.DISK_FAULTS): one line, status 5
            raise
        print(f"{name}: error: {disk_fault_line(exc, getattr(args, 'out', None))}", file=sys.stderr)
        return 5


def disk_fault_line(exc: OSError, out=None) -> str:
    """``<path>: <strerror> (<ERRNO>)``: the file the write was refused for, or — where the error does not
    name one — the output directory the command was writing under."""
    where = exc.filename or (f"writing under {out}" if out is not None else "writing a file")
    return f"{where}: {exc.strerror or os.strerror(exc.errno)} ({errno.errorcode.get(exc.errno, exc.errno)})"


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
