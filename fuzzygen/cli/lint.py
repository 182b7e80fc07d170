"""``fuzzygen lint controller.yaml``: design checks of the rule bases (see fuzzygen.lint)."""

from __future__ import annotations

import argparse
import json
import sys

from ..cliutil import FpdOldSpelling


def add_parser(sub) -> None:
    p = sub.add_parser(
        "lint", help="check rule bases: completeness, coverage, monotonicity, symmetry, duplicates, unused terms",
        description="Check every controller of CONTROLLER.yaml (or those given with --fpd) and "
                    "print one line per finding: file:line: severity: code controller: message. "
                    "The symmetries listed in the file's lint: section (antisymmetric, point_symmetric) "
                    "are checked as if given on the command line. "
                    "Exit status 3 if there are errors (or warnings, with --strict).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file")
    p.add_argument("--fpd", dest="names", action="append", metavar="NAME",
                   help="lint only this FPD controller of the file (repeatable)")
    p.add_argument("--controller", dest="names", action=FpdOldSpelling, append=True, metavar="NAME")
    p.add_argument("--antisymmetric", action="append", default=[], metavar="[CTRL.]A=-B",
                   help="check A(e, de) = -B(e, de) on the rule table (by term mirror) and on the surface; "
                        "repeatable (e.g. T_N2_RM=-T_N2_LM for a pure rotation controller)")
    p.add_argument("--point-symmetric", action="append", default=[], metavar="[CTRL.]OUT",
                   help="check OUT(-e, -de) = -OUT(e, de) on the rule table and on the surface; repeatable")
    p.add_argument("--no-declared", action="store_true",
                   help="skip the symmetries the file's own lint: section asks for")
    p.add_argument("--grid", type=int, default=21, help="points per axis of the surface symmetry checks (default: 21)")
    p.add_argument("--tol", type=float, default=1e-9, help="tolerance of the surface symmetry checks (default: 1e-9)")
    p.add_argument("--strict", action="store_true", help="exit 3 on warnings too")
    p.add_argument("--format", choices=("text", "json"), default="text", help="output format (default: text)")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors and warnings only, no summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import lint, model
    from ..cliutil import EXIT_NOT_MET

    system = model.load_system(args.controller)
    anti = [lint.parse_antisymmetry(s) for s in args.antisymmetric]
    point = [lint.parse_point_symmetry(s) for s in args.point_symmetric]
    if system.lint is not None and not args.no_declared:
        da, dp = lint.declared(system, args.names)
        anti += [s for s in da if s not in anti]
        point += [s for s in dp if s not in point]
    from ..cliutil import progress

    names = args.names or list(system.controllers)
    findings = []
    # one controller at a time, for the progress bar (the surface symmetry checks take seconds)
    for name in progress(names, desc="lint", unit="controller", quiet=args.quiet or args.format == "json"):
        findings += lint.lint(system, controllers=[name], antisymmetric=anti, point_symmetric=point,
                              grid=args.grid, tol=args.tol)
    order = {s: i for i, s in enumerate(lint.SEVERITIES)}
    findings.sort(key=lambda f: (f.line, order[f.severity], f.code, f.message))
    if args.format == "json":
        json.dump({"file": args.controller, "findings": [f.as_dict() for f in findings],
                   "status": EXIT_NOT_MET if lint.exit_status(findings, args.strict) else 0}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for f in findings:
            if args.quiet and f.severity == "info":
                continue
            print(f.format(args.controller))
        if not args.quiet:
            print(f"{args.controller}: {lint.summary(findings)}", file=sys.stderr)
    return EXIT_NOT_MET if lint.exit_status(findings, args.strict) else 0
