"""``fuzzygen plot [CONTROLLER.yaml] -o DIR``: membership functions and control surfaces."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="plot the membership functions and control surfaces of a controller",
                       description="Write <name>_mfs.png (every controller's membership functions, the "
                                   "paper's Figs. 8-9) and <name>_surfaces.png (each output surface: the "
                                   "scikit-fuzzy reference, the generated table and their difference, "
                                   "Fig. 11) into DIR.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("controller", nargs="?", help="controller YAML (default: firmware/controllers/openrov.yaml)")
    p.add_argument("-o", "--output", default=".", help="output directory")
    p.add_argument("--points", type=int, default=41, help="grid points per axis of the surface plots")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import model
    from ..sim import plots
    from ..sim.controllers import default_controller_path

    system = model.load_system(args.controller or default_controller_path())
    for c in system.controllers.values():
        model.require_two_inputs(c, "plot")
    name = system.name.lower()
    print(f"wrote {plots.membership(system, f'{args.output}/{name}_mfs.png')}")
    print(f"wrote {plots.surfaces(system, f'{args.output}/{name}_surfaces.png', points=args.points)}")
    return 0
