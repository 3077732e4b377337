"""The ``drake-fold`` command line.

Each sub-command lives in its own module in ``drake_fold/commands/`` and exposes
``register(subparsers)``; the modules are discovered here, so adding a command touches no
other file. Only the module of the command being run is imported: the others are listed by
the name and help of their ``add_parser`` call, read from their source (so ``drake-fold
--help`` imports none of them). A command's handler returns an exit code (0 = success).

One error path: an expected failure — a bad option value (argparse), a bad or unreadable
file, a configuration error, an output that cannot be written, a resource limit — prints one
line ``drake-fold: error: COMMAND: ...`` on stderr and exits 2, without a traceback
(``--debug`` anywhere on the command line prints it too). Ctrl-C prints
``drake-fold: interrupted`` and exits 130 (``simulate`` first writes what it has).
"""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import pkgutil
import sys
import traceback
import zipfile
from pathlib import Path

from drake_fold.cli_args import CliError
from drake_fold.config.errors import ConfigError

#: Exit codes: an expected failure, an interrupted run.
EXIT_ERROR, EXIT_INTERRUPTED = 2, 130
#: What counts as an expected failure of a command (reported in one line, exit 2); numpy's
#: LinAlgError too (:func:`_expected`), without importing numpy for it.
EXPECTED_ERRORS = (CliError, ConfigError, OSError, UnicodeError, MemoryError, EOFError,
                   zipfile.BadZipFile, json.JSONDecodeError, ValueError)


def _expected(e: BaseException) -> bool:
    np = sys.modules.get("numpy")
    return isinstance(e, EXPECTED_ERRORS) or (np is not None and isinstance(
        e, np.linalg.LinAlgError))


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (raised as :class:`CliError`)."""

    def error(self, message: str):  # noqa: D102 (argparse API)
        sub = self.prog.removeprefix("drake-fold").strip()
        raise CliError(f"{sub}: {message}" if sub else message)


def command_table() -> dict[str, tuple[str, str]]:
    """Command name → (module name, one-line help), from each command module's source: the
    first ``add_parser(NAME, help=TEXT)`` call in its ``register`` (nothing is imported)."""
    from drake_fold import commands

    table = {}
    for info in pkgutil.iter_modules(commands.__path__):
        if info.name.startswith("_"):
            continue
        path = Path(commands.__path__[0]) / f"{info.name}.py"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name == "register":
                calls = [n for n in ast.walk(node) if isinstance(n, ast.Call)
                         and getattr(n.func, "attr", "") == "add_parser"]
                call = min(calls, key=lambda n: (n.lineno, n.col_offset))
                text = next((ast.literal_eval(k.value) for k in call.keywords
                             if k.arg == "help"), "")
                table[ast.literal_eval(call.args[0])] = (info.name, text)
                break
    return table


def build_parser(command: str | None = "") -> argparse.ArgumentParser:
    """The argument parser: every command registered by its module when ``command`` is ""
    (the default), only ``command``'s module imported otherwise (None: none; the others are
    listed with their help and take no arguments here)."""
    parser = _Parser(
        prog="drake-fold",
        description="Human-robot collaborative fabric folding on Drake (sim and hardware).",
        epilog="Errors print one line and exit 2; --debug (anywhere) adds the traceback.",
    )
    parser.add_argument("--debug", action="store_true", help="print tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, text) in sorted(command_table().items()):
        if command == "" or name == command:
            importlib.import_module(f"drake_fold.commands.{module}").register(sub)
        else:
            sub.add_parser(name, help=text)
    return parser


def error_line(e: BaseException, command: str | None) -> str:
    """The one-line message of an expected failure."""
    if isinstance(e, CliError | ConfigError):
        text = str(e)
    elif isinstance(e, OSError) and e.strerror:
        where = f"{e.filename}: " if e.filename else ""
        text = f"{where}{e.strerror}"
    elif isinstance(e, MemoryError):
        text = "out of memory (input too large)"
    else:
        text = f"{type(e).__name__}: {e}"
    text = " ".join(str(text).split())  # one line
    if command and not text.startswith(f"{command}:"):
        text = f"{command}: {text}"
    return f"drake-fold: error: {text}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``drake-fold`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    command = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(command)
        args = parser.parse_args(argv)
        if not getattr(args, "handler", None):
            parser.print_help()
            return EXIT_ERROR
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print("drake-fold: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:
        if not _expected(e):
            raise
        if debug:
            traceback.print_exc()
        print(error_line(e, None if isinstance(e, CliError) and str(e).startswith(
            f"{command}:") else command), file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
