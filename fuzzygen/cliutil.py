"""The command-line convention shared by ``fuzzygen`` and ``lvs`` (stdlib only: imported to build
the parsers, so ``--version`` and ``--help`` stay fast).

* ``--debug`` (tracebacks) and ``-q`` / ``--quiet`` on every command, accepted before or after
  the subcommand;
* exit status 0 ok, 1 user error, 2 usage error, 3 goal not met (:data:`EXIT_STATUS`);
* help texts show a default only where the help does not already say it, never ``None``;
* long commands show a progress bar on standard error when it is a terminal (:func:`progress`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

EXIT_OK = 0
EXIT_USER = 1
EXIT_USAGE = 2
EXIT_NOT_MET = 3

#: The exit statuses, as the README table and every ``--help`` give them.
EXIT_STATUS = {
    EXIT_OK: "ok",
    EXIT_USER: "user error: a bad input file, value or path (file:line: error: ... on stderr)",
    EXIT_USAGE: "usage error: unknown command or option, missing argument",
    EXIT_NOT_MET: "goal not met: the command ran and what it checks failed (a tolerance NOT MET, "
                  "an acceptance check, a collision, lint findings, stale generated files)",
}
EPILOG = "exit status:\n" + "\n".join(f"  {k}  {v}" for k, v in EXIT_STATUS.items())


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps description layout; appends ``(default: X)`` only when the help does not mention a
    default already and there is a meaningful one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text.lower() or not action.option_strings:
            return text
        if action.default in (None, False, True, argparse.SUPPRESS) or action.default == []:
            return text
        if text.endswith(")"):   # "... (m)" -> "... (m; default: 1.0)", not "(m) (default: 1.0)"
            return f"{text[:-1]}; default: %(default)s)"
        return f"{text} (default: %(default)s)"


class OldSpelling(argparse.Action):
    """An option renamed to the project's convention (e.g. ``lvs render --output-dir DIR``, now
    ``-o DIR``): still accepted, hidden from ``--help``, with a note on standard error naming the
    new spelling ``new`` (and ``why``, when given). ``append`` collects repeated values as the new
    option's ``action="append"`` does."""

    def __init__(self, option_strings, dest, new: str = "", why: str = "", append: bool = False, **kw):
        self.new, self.why, self.append = new, why, append
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        spelled = f"{option_string} {self.metavar}" if self.metavar else option_string
        why = f" ({self.why})" if self.why else ""
        print(f"{parser.prog}: note: {spelled} is the old spelling of {self.new}{why}", file=sys.stderr)
        if self.append:
            values = [*(getattr(namespace, self.dest, None) or []), values]
        setattr(namespace, self.dest, values)


class FpdOldSpelling(OldSpelling):
    """``--controller NAME``, the old spelling of ``--fpd NAME`` in ``lint`` and ``export``, since
    everywhere else ``--controller`` is a controller file."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, new="--fpd NAME",
                         why="--controller is a controller file in the other commands", **kw)


def add_common(p: argparse.ArgumentParser, *, top: bool = False) -> None:
    """``--debug`` and ``-q`` on ``p``. On subcommands their default is SUPPRESS, so a flag given
    before the subcommand is not reset by the subparser; a command's own ``-q`` is kept (it then
    decides what quiet means), else quiet silences standard output."""
    default = False if top else argparse.SUPPRESS
    have = {s for a in p._actions for s in a.option_strings}
    if "--debug" not in have:
        p.add_argument("--debug", action="store_true", default=default, help="show tracebacks of errors")
    if "-q" in have:
        for a in p._actions:
            if "-q" in a.option_strings:
                a.default = default
        p.set_defaults(own_quiet=True)
    else:
        p.add_argument("-q", "--quiet", action="store_true", default=default,
                       help="print nothing but errors" if not top else "print nothing but errors (any command)")
    p.formatter_class = HelpFormatter
    if not top:
        p.epilog = EPILOG


def build_parser(prog: str, description: str, version: str, package: str,
                 commands: dict[str, tuple[str, str]], argv: list[str] | None,
                 register=None) -> argparse.ArgumentParser:
    """A parser whose subcommands are imported lazily: only the subcommand named in ``argv`` is
    built from its module (``commands``: name -> (module, one-line help)); the others are
    placeholders with their help line, enough for ``--help`` and ``--version``. ``argv=None``
    builds them all. ``register(module, sub)`` adds one command (default ``module.add_parser``)."""
    parser = argparse.ArgumentParser(prog=prog, description=description, epilog=EPILOG,
                                     formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"{prog} {version}")
    add_common(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    # the subcommand is the first word that names one (the global options take no values)
    wanted = set(commands) if argv is None else {next((a for a in argv if a in commands), None)}
    for name, (module, help_line) in commands.items():
        if name in wanted:
            mod = importlib.import_module(f"{package}.{module}")
            (register or (lambda m, s: m.add_parser(s)))(mod, sub)
            add_common(sub.choices[name])
        else:
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


def run_main(prog: str, parser: argparse.ArgumentParser, argv, user_errors: tuple[type, ...],
             format_error=str) -> int:
    """Parse, run ``args.run(args)`` and map errors to the exit statuses (a user error prints
    ``format_error(exc)``, with the traceback first under ``--debug``)."""
    import contextlib
    import os
    import traceback

    args, extra = parser.parse_known_args(argv)
    if extra:   # name the subcommand's usage, not the top-level one (argparse's default)
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        sub.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        if args.quiet and not getattr(args, "own_quiet", False):
            with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
                return int(args.run(args) or 0)
        return int(args.run(args) or 0)
    except user_errors as exc:
        _clear_stages()
        if args.debug:
            traceback.print_exc()
        print(format_error(exc), file=sys.stderr)
        return EXIT_USER
    except BrokenPipeError:  # the reader went away (e.g. `| head`): stop quietly
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")
        return EXIT_USER
    except KeyboardInterrupt:
        _clear_stages()
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (RecursionError, MemoryError) as exc:
        _clear_stages()
        if args.debug:
            raise
        print(f"{prog}: error: the input is too large or too deeply nested ({type(exc).__name__})", file=sys.stderr)
        return EXIT_USER
    except Exception as exc:  # a bug, not bad input: one line unless --debug
        _clear_stages()
        if args.debug:
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_USER


def progress(iterable=None, *, total: int | None = None, desc: str = "", quiet: bool = False, unit: str = "it"):
    """A tqdm bar on standard error, off under ``-q`` or when standard error is not a terminal."""
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False, file=sys.stderr,
                disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True)


#: Stage lines on the terminal not closed yet: run_main clears them before printing an error.
_OPEN_STAGES: set = set()


def _clear_stages() -> None:
    """Close the stage lines and the progress bars still open (an error interrupted them)."""
    for stages in list(_OPEN_STAGES):
        stages.close()
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None:
        for bar in list(getattr(tqdm.tqdm, "_instances", ())):
            bar.close()


class Stages:
    """Progress of a command made of named stages (sampling, bounding, building ...): on a terminal
    one tqdm line on standard error with the stage and the elapsed time; when standard error is
    not a terminal, one ``prog: stage`` line per stage (a log); nothing under ``-q``. Call it with
    each stage's name; close it (or leave the ``with`` block) before printing results."""

    def __init__(self, desc: str, *, quiet: bool = False, prog: str = "fuzzygen") -> None:
        self.prog, self.quiet, self.bar = prog, quiet, None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            import threading

            self.desc = desc
            self.bar = tqdm(desc=desc, unit="stage", leave=False, file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc} [{elapsed}]")
            self._stop = threading.Event()
            threading.Thread(target=self._tick, daemon=True).start()
            _OPEN_STAGES.add(self)

    def _tick(self) -> None:
        """Redraw once a second, so the elapsed time runs during a long stage."""
        while not self._stop.wait(1.0):
            bar = self.bar
            if bar is not None:
                bar.refresh()

    def __call__(self, stage: str) -> None:
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_description_str(f"{self.desc}: {stage}", refresh=True)
        elif not self.quiet:
            print(f"{self.prog}: {stage}", file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self._stop.set()
            _OPEN_STAGES.discard(self)
            bar, self.bar = self.bar, None
            bar.close()

    def __enter__(self) -> "Stages":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
