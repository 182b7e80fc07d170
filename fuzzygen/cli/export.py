"""``fuzzygen export controller.yaml --to fis|fcl``: one controller as a MATLAB .fis or FCL file."""

from __future__ import annotations

import argparse
import sys

from ..cliutil import FpdOldSpelling
from ..errors import FuzzygenError

#: interop.FORMATS (checked by tests/test_cli.py; not imported here to keep --help fast)
FORMATS = ("fis", "fcl")

#: What each format has no place for (printed unless -q; docs/interop.md).
LOST = {
    "fis": "units, descriptions, thrusters, table spec and the vehicle section (universe points, scales, "
           "roles, defaults and the control period are kept in '% fuzzygen:' comment lines)",
    "fcl": "the vehicle section and the other controllers (the rest is kept in fuzzygen comments)",
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "export", help="write one controller as a MATLAB .fis or IEC 61131-7 .fcl file",
        description="Write one controller of CONTROLLER.yaml as a MATLAB .fis or IEC 61131-7 FCL "
                    "function block on the normalised universes.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file")
    p.add_argument("--to", choices=FORMATS, help="output format (default: from the -o extension)")
    p.add_argument("--fpd", dest="name", metavar="NAME",
                   help="the FPD controller of the file to export (required when the file has several)")
    p.add_argument("--controller", dest="name", action=FpdOldSpelling, metavar="NAME")
    p.add_argument("-o", "--output", metavar="FILE", help="file to write (default: standard output)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import interop, model
    from ..output import write_file

    fmt = args.to
    if fmt is None:
        suffix = args.output.rpartition(".")[2].lower() if args.output and "." in args.output else ""
        if suffix not in FORMATS:   # export's option is --to (interop's message names import's --format)
            raise FuzzygenError("give the format with --to fis|fcl (or an -o file ending in .fis or .fcl)",
                                file=args.output)
        fmt = interop.detect_format(args.output)
    system = model.load_system(args.controller)
    text = interop.export_controller(system, args.name, fmt)
    if args.output:
        write_file(args.output, text)
        if not args.quiet:
            print(f"wrote {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    if not args.quiet:
        print(f"note: not written to .{fmt}: {LOST[fmt]}", file=sys.stderr)
    return 0
