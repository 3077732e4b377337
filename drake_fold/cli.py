"""The ``drake-fold`` command line.

Each sub-command lives in its own module in ``drake_fold/commands/`` and exposes
``register(subparsers)``; the modules are discovered here, so adding a command touches no
other file. A command's handler returns an exit code (0 = success).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from drake_fold.config.validation import ConfigError


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every discovered sub-command."""
    from drake_fold import commands

    parser = argparse.ArgumentParser(
        prog="drake-fold",
        description="Human-robot collaborative fabric folding on Drake (sim and hardware).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"drake_fold.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``drake-fold`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except ConfigError as e:
        print(f"drake-fold: configuration error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
