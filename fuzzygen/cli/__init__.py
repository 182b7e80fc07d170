"""The ``fuzzygen`` command line: one module per subcommand.

Each subcommand module has ``add_parser(subparsers)`` and ``run(args) -> int``; only the module of
the command being run is imported (``fuzzygen --version`` and ``--help`` import none). The
convention shared with ``lvs`` (``--debug`` and ``-q`` anywhere, exit statuses 0 ok / 1 user error /
2 usage / 3 goal not met) is in :mod:`fuzzygen.cliutil`. User errors
(:class:`~fuzzygen.errors.FuzzygenError`) print ``file:line: error: ...`` and exit 1; ``--debug``
shows the traceback too.
"""

from __future__ import annotations

import sys

from .. import __version__
from ..cliutil import build_parser as _build, run_main

#: Subcommand name -> (module, one-line help); the module is imported only when it runs.
COMMANDS = {
    "generate": ("generate", "generate C tables and configuration from a controller file"),
    "report": ("report", "error and size of the configured tables, and of tables sized to a tolerance"),
    "lint": ("lint", "check rule bases: completeness, coverage, monotonicity, symmetry, duplicates, unused terms"),
    "simulate": ("simulate", "closed-loop simulation of the ROV with the controller in the loop"),
    "campaign": ("campaign", "randomised closed-loop safety campaign (C controller in the loop)"),
    "plot": ("plot", "plot the membership functions and control surfaces of a controller"),
    "arduino": ("arduino_cmd", "write the Arduino library of a controller and build its example"),
    "import": ("import_cmd", "convert a MATLAB .fis or IEC 61131-7 .fcl system into controller YAML"),
    "export": ("export", "write one controller as a MATLAB .fis or IEC 61131-7 .fcl file"),
    "verify": ("verify", "re-check the generated files' error claims against the reference (exit 1 if exceeded)"),
    "paths": ("paths", "print where the C core (headers, sources) and the caches are"),
}

DESCRIPTION = "Mamdani fuzzy controllers in YAML -> interpolation tables, C headers and a heap-free C core."


def build_parser(argv: list[str] | None = None):
    """The parser; with ``argv``, only the subcommand it names is built (None: all of them)."""
    return _build("fuzzygen", DESCRIPTION, __version__, __name__, COMMANDS, argv)


def main(argv: list[str] | None = None) -> int:
    from ..errors import FuzzygenError

    argv = sys.argv[1:] if argv is None else list(argv)
    return run_main("fuzzygen", build_parser(argv), argv, (FuzzygenError,), format_error=_format_error)


def _format_error(exc) -> str:
    """``file:line: error: ...``; an error of no file is ``fuzzygen: error: ...`` (like lvs)."""
    text = str(exc)
    return f"fuzzygen: {text}" if text.startswith("error: ") else text


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
