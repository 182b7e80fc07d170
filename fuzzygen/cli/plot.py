"""``fuzzygen plot [CONTROLLER.yaml] -o DIR``: membership functions and control surfaces."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="plot the membership functions and control surfaces of a controller",
                       description="Write <name>_mfs.png (every controller's membership functions, the "
                                   "paper's Figs. 8-9) and <name>_surfaces.png (each output surface: the "
                                   "scikit-fuzzy reference, the generated table and their difference, "
                                   "Fig. 11) into DIR.")
    p.add_argument("controller", nargs="?", metavar="CONTROLLER", help="controller YAML file (default: the shipped openrov.yaml)")
    p.add_argument("-o", "--output", metavar="DIR", default=".", help="output directory (default: the current one)")
    p.add_argument("--points", type=int, default=41, help="grid points per axis of the surface plots")
    p.add_argument("--at", action="append", default=[], metavar="INPUT=VALUE",
                   help="controllers of 1, 3 or 4 inputs: hold INPUT at VALUE (physical units) where it is not "
                        "on a surface's axes (default: the middle of its universe); repeatable")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import model
    from ..sim import plots
    from ..sim.controllers import default_controller_path

    system = model.load_system(args.controller or default_controller_path())
    from ..cliutil import progress

    from .. import limits, ndplot
    from ..errors import FuzzygenError

    if args.points < 2:
        raise FuzzygenError(f"--points {args.points}: a surface needs at least 2 points per axis")
    at = {}
    for item in args.at:
        var, eq, value = item.partition("=")
        try:
            at[var.strip()] = float(value)
        except ValueError:
            raise FuzzygenError(f"--at {item}: expected INPUT=VALUE with a number") from None
        if not eq:
            raise FuzzygenError(f"--at {item}: expected INPUT=VALUE")
    nd = [c for c in system.controllers.values() if c.dims != 2]
    known = {v.name for c in nd for v in c.inputs}
    for var in at:
        if var not in known:
            raise FuzzygenError(f"--at {var}=...: no input '{var}' in a controller of 1, 3 or 4 inputs"
                                + (f" (they have: {', '.join(sorted(known))})" if known else " (the file has none)"),
                                file=system.source)
    fpd = {k: c for k, c in system.controllers.items() if c.dims == 2}
    name = system.name.lower()
    bar = progress(total=2 * len(nd) + (2 if fpd else 0), desc="plot", unit="figure", quiet=args.quiet)
    wrote = []
    with limits.evaluation_errors(system):
        for c in nd:   # hold values are checked (and a bad one refused) before any file is written
            ndplot.held_values(c, {k: v for k, v in at.items() if k in {x.name for x in c.inputs}})
        if fpd:
            import dataclasses

            two = dataclasses.replace(system, controllers=fpd)
            wrote.append(plots.membership(two, f"{args.output}/{name}_mfs.png"))
            bar.update(1)
            wrote.append(plots.surfaces(two, f"{args.output}/{name}_surfaces.png", points=args.points))
            bar.update(1)
        for c in nd:
            mine = {k: v for k, v in at.items() if k in {x.name for x in c.inputs}}
            wrote.append(ndplot.membership(c, f"{args.output}/{name}_{c.name}_mfs.png"))
            bar.update(1)
            wrote.append(ndplot.surfaces(c, f"{args.output}/{name}_{c.name}_surfaces.png", mine, points=args.points))
            bar.update(1)
    bar.close()
    print("\n".join(f"wrote {p}" for p in wrote))
    return 0
