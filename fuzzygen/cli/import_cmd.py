"""``fuzzygen import FILE.fis|FILE.fcl -o controller.yaml``: a MATLAB or FCL system as controller YAML."""

from __future__ import annotations

import argparse
import sys

#: interop.FORMATS, interop.common.DEFAULT_POINTS / DEFAULT_PERIOD_S (checked by tests/test_cli.py;
#: not imported here so that --help stays fast)
FORMATS = ("fis", "fcl")
DEFAULT_POINTS = 201
DEFAULT_PERIOD_S = 0.1


def _scale(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected VARIABLE=SCALE, got '{text}'") from None


def add_parser(sub) -> None:
    p = sub.add_parser(
        "import", help="convert a MATLAB .fis or IEC 61131-7 .fcl system into controller YAML",
        description="Read one Mamdani system from a MATLAB .fis or IEC 61131-7 FCL file and write it as "
                    "a fuzzygen controller file with one controller named after the system. Whatever "
                    "the controller model cannot represent is an error naming the construct and line.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="FILE.fis|FILE.fcl", help="the .fis or .fcl file")
    p.add_argument("-o", "--output", metavar="FILE", help="controller YAML to write (default: standard output)")
    p.add_argument("--format", choices=FORMATS, help="input format (default: from the extension)")
    p.add_argument("--error", metavar="INPUT", help="the input that is the error (default: the first)")
    p.add_argument("--rate", metavar="INPUT", help="the input that is the rate (default: the second)")
    p.add_argument("--points", type=int, metavar="N",
                   help=f"universe points of every variable (default: from fuzzygen comments, else {DEFAULT_POINTS})")
    p.add_argument("--period", type=float, metavar="SECONDS",
                   help=f"control_period_s (default: from fuzzygen comments, else {DEFAULT_PERIOD_S})")
    p.add_argument("--scale", type=_scale, action="append", default=[], metavar="VAR=K",
                   help="scale (k_e, k_de, k_tau) of a variable; repeatable (default 1.0: the ranges "
                        "of the file are the universes)")
    p.add_argument("--rules", choices=("auto", "table", "list"), default="auto",
                   help="write the rules as a table (rows rate, columns error), a list, or a table "
                        "when they form one (default: auto)")
    p.add_argument("--name", dest="system_name", metavar="NAME",
                   help="system name of the YAML (default: the system's name)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import interop
    from ..interop.common import ImportOptions
    from ..output import write_file

    opts = ImportOptions(error=args.error, rate=args.rate, points=args.points, period=args.period,
                         scales=dict(args.scale), rules=args.rules, system_name=args.system_name)
    text, fs = interop.import_file(args.file, args.format, opts)
    for w in fs.warnings:
        print(str(w).replace(": error: ", ": warning: ", 1), file=sys.stderr)
    if args.output:
        write_file(args.output, text)
        if not args.quiet:
            print(f"wrote {args.output}: controller '{fs.name}' ({len(fs.rules)} rules)", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
