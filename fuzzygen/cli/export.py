"""``fuzzygen export controller.yaml --to fis|fcl``: one controller as a MATLAB .fis or FCL file."""

from __future__ import annotations

import argparse
import sys

from .. import interop, model
from ..output import write_file
from ..errors import FuzzygenError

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
    p.add_argument("controller", help="controller YAML file")
    p.add_argument("--to", choices=interop.FORMATS, help="output format (default: from the -o extension)")
    p.add_argument("--controller", dest="name", metavar="NAME",
                   help="the controller to export (required when the file has several)")
    p.add_argument("-o", "--output", help="file to write (default: standard output)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(run=run)


def run(args) -> int:
    fmt = args.to
    if fmt is None:
        if args.output is None:
            raise FuzzygenError("give the format with --to fis|fcl (or an -o file ending in .fis or .fcl)")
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
