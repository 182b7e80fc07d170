"""The ``fuzzygen`` command line: one module per subcommand.

Each subcommand module has ``add_parser(subparsers)`` and ``run(args) -> int``. User errors
(:class:`~fuzzygen.errors.FuzzygenError`) print ``file:line: error: ...`` and exit 1;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ..errors import FuzzygenError

#: Subcommand name -> module (imported lazily so ``--help`` stays fast).
COMMANDS = {
    "generate": "generate",
    "import": "import_cmd",
    "export": "export",
    "lint": "lint",
    "simulate": "simulate",
    "plot": "plot",
    "campaign": "campaign",
    "report": "report",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fuzzygen",
        description="Mamdani fuzzy controllers in YAML -> interpolation tables, C headers and a heap-free C core.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--version", action="version", version=f"fuzzygen {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module in COMMANDS.items():
        importlib.import_module(f"{__name__}.{module}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except FuzzygenError as exc:
        if args.debug:
            raise
        print(str(exc), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fuzzygen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except (RecursionError, MemoryError) as exc:
        if args.debug:
            raise
        print(f"fuzzygen: error: the input is too large or too deeply nested ({type(exc).__name__})",
              file=sys.stderr)
        return 1
    except Exception as exc:  # a bug, not bad input: one line unless --debug
        if args.debug:
            raise
        print(f"fuzzygen: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
