"""The ``dragbench`` command line: a thin layer over validation functions.

Each sub-command lives in its own module exposing ``register(subparsers)``; the parser it adds sets
``func`` to a callable taking the parsed args and returning an exit status.  The conventions the
sub-commands share (engines, output directory, JSON Lines) are in :mod:`validation.cli_common`.

Exit status: 0 success; 1 a check or job failed; 2 bad input (one line naming the field); 3 an engine is
unavailable; 4 an engine run failed (the line names EngineTimeout or EngineDiverged); 130 interrupted.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

#: the sub-command modules, in the order ``dragbench --help`` lists them
COMMANDS = (
    "validation.run_cli",
    "validation.collide_cli",
    "validation.drag_cli",
    "validation.compare_cli",
    "validation.hard_cases_cli",
    "validation.cost_cli",
    "validation.stability_cli",
    "validation.store_cli",
)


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


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        return package_version("dragbench")
    except PackageNotFoundError:          # run from a source tree that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="dragbench", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dragbench {version()}",
                        help="print the version and exit")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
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


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
