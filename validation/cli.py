"""The ``dragbench`` command line: a thin layer over validation functions.

Each sub-command lives in its own module exposing ``register(subparsers)``; the parser it adds sets
``func`` to a callable taking the parsed args and returning an exit status.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

COMMAND_MODULES = (
    "validation.collide_cli",
    "validation.drag_cli",
    "validation.compare_cli",
    "validation.cost_cli",
    "validation.stability_cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dragbench", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


class OneLineError(Exception):
    """Bad user input: printed as one line, exit status 2."""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
    from adapters.scene import SceneError
    try:
        return int(args.func(args) or 0)
    except (SceneError, UnrealizableOption, SceneNotSupported, OneLineError, ValueError) as exc:
        print(f"dragbench {args.command}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except EngineUnavailable as exc:
        print(f"dragbench {args.command}: engine unavailable: {exc}", file=sys.stderr)
        return 3
    except EngineError as exc:
        print(f"dragbench {args.command}: engine failed: {exc}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
