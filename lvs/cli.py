"""Command-line entry point ``lvs``.

Subcommands live in :mod:`lvs.commands` (one module each), imported only when they run, so
``lvs --version`` and ``lvs --help`` stay fast. The convention is the one of ``fuzzygen``
(:mod:`fuzzygen.cliutil`): ``--debug`` and ``-q`` before or after the subcommand; exit status 0 ok,
1 user error (``lvs: error: <message>``; ``lvs measure``: a frame failed hard), 2 usage error,
3 goal not met; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import sys

from fuzzygen.cliutil import build_parser as _build, run_main

from . import __version__

#: Subcommand name -> (module, one-line help).
COMMANDS = {
    "measure": ("commands.measure", "measure distance and angle in frames"),
    "calibrate": ("commands.calibrate", "calibrate from frames at known distances"),
    "render": ("commands.render", "render synthetic frames (or a video) with ground truth"),
}

DESCRIPTION = "Laser vision system: distance and angle to a wall from two parallel laser dots."


def _register(mod, sub):
    mod.add_parser(sub).set_defaults(run=mod.run)


def build_parser(argv=None):
    """The parser; with ``argv``, only the subcommand it names is built (None: all of them)."""
    return _build("lvs", DESCRIPTION, __version__, __name__.rpartition(".")[0], COMMANDS, argv, _register)


def main(argv=None):
    """Run the CLI.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    from .errors import LvsError

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    # run_main reports an unexpected failure in one line too (the traceback with --debug)
    return run_main("lvs", parser, argv, (LvsError,), format_error=lambda e: f"lvs: error: {e}")


if __name__ == "__main__":   # pragma: no cover
    sys.exit(main())
