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
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import model
    from ..sim import plots
    from ..sim.controllers import default_controller_path

    system = model.load_system(args.controller or default_controller_path())
    from ..cliutil import progress

    for c in system.controllers.values():
        model.require_two_inputs(c, "plot")
    name = system.name.lower()
    bar = progress(total=2, desc="plot", unit="figure", quiet=args.quiet)
    mfs = plots.membership(system, f"{args.output}/{name}_mfs.png")
    bar.update(1)
    surf = plots.surfaces(system, f"{args.output}/{name}_surfaces.png", points=args.points)
    bar.update(1)
    bar.close()
    print(f"wrote {mfs}\nwrote {surf}")
    return 0
