"""``fuzzygen verify CONTROLLER.yaml DIR``: re-check the error claims of generated files."""

from __future__ import annotations

import sys


def add_parser(sub) -> None:
    p = sub.add_parser("verify", help="re-check the generated files' error claims against the reference",
                       description="Read the tables back from DIR/<name>_tables.c and the claims from the header "
                                   "and the manifest; compare the C lookups with the reference on a dense grid and "
                                   "prove each claim by branch and bound (fuzzygen.bound). Exit status 1 when a claim is "
                                   "exceeded or cannot be confirmed (the generated files are then a bad input: "
                                   "regenerate them).")
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file")
    p.add_argument("directory", metavar="DIR", help="folder of the generated files (e.g. firmware/generated)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only failures")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..cliutil import Stages
    from ..verify import verify

    with Stages("verify", quiet=args.quiet) as stages:
        checks, findings = verify(args.controller, args.directory, progress=stages)
    if not args.quiet:
        print(f"{'surface':<22} {'format':<6} {'claim':>22} {'C lookup, dense grid':>24} {'search: largest found':>24}")
        for c in checks:
            if not c.us_per_unit:   # N-input tables: output units only
                print(f"{c.surface:<22} {c.fmt:<6} {c.claim:>10.5g} {'':>10} {c.grid_max:>12.5g} {'':>10} {c.bound:>10.5g}")
                continue
            print(f"{c.surface:<22} {c.fmt:<6} {c.claim:>10.5f} ({c.claim * c.us_per_unit:6.2f} us) "
                  f"{c.grid_max:>12.5f} ({c.grid_max * c.us_per_unit:6.2f} us) "
                  f"{c.bound:>10.5f} ({c.bound * c.us_per_unit:6.2f} us)")
    for f in findings:
        print(f, file=sys.stderr)
    if findings:
        return 1
    if not args.quiet:
        print(f"all {len(checks)} claims hold: no grid point above its claim, and the branch and bound resolved "
              f"every box below it")
    return 0
