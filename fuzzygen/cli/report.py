"""``fuzzygen report CONTROLLER.yaml``: table accuracy, and the smallest tables meeting a tolerance."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from ..cliutil import EXIT_NOT_MET, OldSpelling
from ..errors import FuzzygenError

#: meshgen.DEFAULT_TOLERANCE_US / DEFAULT_TOLERANCE_PCT / DEFAULT_BUDGET (checked by tests/test_cli.py; not imported here
#: so that --help stays fast)
DEFAULT_TOLERANCE_US = 1.0
DEFAULT_TOLERANCE_PCT = 0.1
DEFAULT_BUDGET = 16384


def add_parser(sub) -> None:
    p = sub.add_parser(
        "report", help="error and size of the configured tables, and of tables sized to a tolerance",
        description="For every surface: the configured uniform table (grid, bytes, max / RMS / 99.9th-percentile "
                    "error against the exact reference, normalised and in us of ESC pulse), the reference's "
                    "own discretisation error, and the smallest crease-aligned triangle mesh (fz_mesh.h) that "
                    "meets the tolerance within the memory budget, for float32 and Q15. Exit status 3 when a "
                    "tolerance cannot be met within the budget.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--tolerance-us", type=float, default=None,
                   help="max error in us of ESC pulse (k_tau x steepest PWM slope); default: the YAML's "
                        f"table.tolerance, else {DEFAULT_TOLERANCE_US}")
    g.add_argument("--tolerance", type=float, default=None, help="max error in normalised output units")
    g.add_argument("--tolerance-pct", type=float, default=None,
                   help="max error in %% of each output's range; default for outputs that drive no thruster: "
                        f"{DEFAULT_TOLERANCE_PCT}")
    p.add_argument("--budget", type=int, default=None,
                   help=f"bytes per surface; default: the YAML's table.budget_bytes, else {DEFAULT_BUDGET}")
    p.add_argument("--dtype", choices=("q15", "float32", "both"), default="both", help="table formats to size")
    p.add_argument("-o", "--output", dest="emit", metavar="DIR", default=None,
                   help="also write the sized meshes as <name>_mesh.h / <name>_mesh.c into DIR")
    p.add_argument("--emit", dest="emit", action=OldSpelling, new="-o DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


class Progress:
    """The tqdm bar of the report's steps (off with -q or when stderr is not a terminal)."""

    def __init__(self, total: int, quiet: bool) -> None:
        from ..cliutil import progress

        self.bar = progress(total=total, desc="report", quiet=quiet, unit="step")

    def step(self, label: str) -> None:
        self.bar.update(1)
        self.show(label)

    def show(self, label: str) -> None:
        self.bar.set_postfix_str(label[:60], refresh=True)

    def close(self) -> None:
        self.bar.close()


def run(args) -> int:
    from .. import limits, meshgen, model, sizing, tables
    from ..output import write_files

    system = model.load_system(args.controller)
    if any(t is not None and t <= 0 for t in (args.tolerance, args.tolerance_us, args.tolerance_pct)):
        raise FuzzygenError("the tolerance must be positive")
    dtypes = ("float32", "q15") if args.dtype == "both" else (args.dtype,)
    nd = [c for c in system.controllers.values() if c.dims != 2]
    if nd:
        nd_missed = report_nd(system, nd, args, dtypes)
        if len(nd) == len(system.controllers):
            return EXIT_NOT_MET if nd_missed else 0
        print()
        system = dataclasses.replace(system, controllers={k: c for k, c in system.controllers.items() if c.dims == 2})
    else:
        nd_missed = []
    n_surf = sum(len(c.outputs) for c in system.controllers.values())
    bar = Progress(len(system.controllers) + n_surf * len(dtypes), quiet=args.quiet)
    t0 = time.perf_counter()
    bar.show("uniform tables")
    with limits.evaluation_errors(system):
        reports = tables.tabulate(system, evaluate=sizing.fast_evaluate,
                                  progress=lambda msg: bar.step(msg) if msg.startswith("measuring") else None)
        sized = meshgen.size_system(system, tolerance_us=args.tolerance_us, tolerance=args.tolerance,
                                    tolerance_pct=args.tolerance_pct,
                                    budget=args.budget, dtypes=dtypes,
                                    progress=lambda msg: bar.show(msg))
    bar.close()
    print(f"{system.name}: configured tables (the YAML's table scheme: uniform bilinear grid or mesh; max / rms / "
          f"p99.9 on the check set, Q15 bound over the whole domain: fuzzygen.bound)")
    head = (f"{'surface':<20} {'table':>12} {'bytes f32':>9} {'bytes Q15':>9}  {'f32 max':>9} {'rms':>9} "
            f"{'p99.9':>9}  {'Q15 bound':>9}  {'% range':>7}  {'max us':>7} {'us@span':>7} {'time':>5}")
    print(head)
    print("-" * len(head))
    for r in reports:
        for s in r.surfaces:
            nx, ny = s.shape
            span_us = sizing.us_per_unit_span(system, s.surface.output)
            us = (f"{s.us(s.claim_q15):7.3f} {s.claim_q15 * span_us:7.3f}" if s.thrusters else f"{'-':>7} {'-':>7}")
            table = f"{'mesh ' if s.mesh is not None else ''}{nx}x{ny}"
            print(f"{r.controller.name + '.' + s.surface.output.name:<20} {table:>12} "
                  f"{s.bytes('float32'):>9} {s.bytes('q15'):>9}  {s.f32.max:9.3g} {s.f32.rms:9.3g} {s.f32.p999:9.3g}  "
                  f"{s.claim_q15:9.3g}  {s.pct(max(s.claim_f32, s.claim_q15)):7.3g}  {us} {r.seconds:4.1f}s")
    print()
    print(f"{system.name}: smallest tables meeting the tolerance (mesh = crease-aligned triangle mesh, "
          f"fz_mesh.h; 'uniform' = smallest 2^k+1 bilinear table that meets it)")
    print("% range = max error / output range (the larger of float32 and Q15 above); us (outputs that drive a "
          "thruster) = k_tau x steepest PWM slope per normalised unit; us@span = k_tau x half the pulse span; "
          "ref disc. = reference with 10x finer universes vs the configured ones (max, normalised)")
    for line in meshgen.report_lines(system, sized):
        print(line)
    missed = [f"{s.title} ({dt}{'' if d.met else ', check set'})" for s in sized for dt, d in s.designs.items()
              if not (d.met and s.bound_met(dt))]
    print(f"total {time.perf_counter() - t0:.1f}s")
    if args.emit:
        for name in write_files(meshgen.render(system, sized), args.emit):
            print(f"wrote {name}")
    missed = nd_missed + missed
    if missed:
        print(f"fuzzygen: tolerance not met within the budget for: {', '.join(missed)} "
              f"(the best figure reached is shown; raise budget_bytes or the tolerance)", file=sys.stderr)
        return EXIT_NOT_MET
    return 0


def _nd_tolerance(args, c):
    """The (kind, value) tolerance of an N-input controller: the command line's, else its YAML's,
    else DEFAULT_TOLERANCE_PCT % of each output's range."""
    if args.tolerance is not None:
        return ("value", args.tolerance)
    if args.tolerance_pct is not None:
        return ("percent", args.tolerance_pct)
    if args.tolerance_us is not None:
        return ("us", args.tolerance_us)
    return c.table.tolerance or ("percent", DEFAULT_TOLERANCE_PCT)


def report_nd(system, controllers, args, dtypes) -> list[str]:
    """The rows of the controllers of 1, 3 or 4 inputs (multilinear N-D tables, fuzzygen.ndtable):
    the configured table (nodes per axis, bytes, check-set max, the bound over the whole input box)
    and the smallest table meeting the tolerance within the budget. Returns what missed it."""
    from .. import limits, ndtable, sizing

    specs = []   # the tolerances first: a bad one is an error before the long part
    for c in controllers:
        tol = _nd_tolerance(args, c)
        spec = dataclasses.replace(c.table, tolerance=tol, dtypes=tuple(d for d in c.table.dtypes if d in dtypes)
                                   or dtypes)
        cs = dataclasses.replace(c, table=spec)
        budget = args.budget or c.table.budget_bytes or DEFAULT_BUDGET
        smallest = ndtable.NdGrid.of(c, (3,) * c.dims).bytes(4 if "float32" in spec.dtypes else 2)
        if budget < smallest:
            raise FuzzygenError(f"budget {budget} bytes is below the smallest table of controller '{c.name}' "
                                f"({smallest} bytes: 3 points per axis and the breakpoints)",
                                file=c.source or None, line=c.table.line or c.line or None,
                                field=f"controllers.{c.name}.table.budget_bytes")
        specs.append((cs, {o.name: sizing.tolerance_of(system, cs, o) for o in c.outputs}, budget))
    print(f"{system.name}: N-input tables, configured (multilinear, fz_ndtable.h; max on the check set, "
          f"bound over the whole input box: ndtable.bounds; errors in output units)")
    head = (f"{'surface':<20} {'nodes':>15} {'bytes f32':>9} {'bytes Q15':>9}  {'f32 max':>9} {'Q15 max':>9}  "
            f"{'f32 bound':>9} {'Q15 bound':>9}  {'% range':>7}")
    print(head)
    print("-" * len(head))
    sized = []
    with limits.evaluation_errors(system):
        for c, (cs, tols, budget) in zip(controllers, specs):
            grid = ndtable.NdGrid.of(c, c.table.points)
            reps = ndtable.measure(c, grid)
            bnd = ndtable.table_bounds(c, grid, dtypes)
            for r in reps:
                o = r.output
                rng = o.universe.max - o.universe.min
                b32, bq = bnd[o.name]
                vals = [b.value for b in (b32, bq) if b is not None]
                print(f"{c.name + '.' + o.name:<20} {'x'.join(map(str, grid.sizes)):>15} "
                      f"{r.bytes_f32 if 'float32' in dtypes else '-':>9} {r.bytes_q15 if 'q15' in dtypes else '-':>9}  "
                      f"{r.f32.max if 'float32' in dtypes else float('nan'):9.3g} "
                      f"{r.q15.max if 'q15' in dtypes else float('nan'):9.3g}  "
                      f"{b32.value if b32 is not None else float('nan'):9.3g} "
                      f"{bq.value if bq is not None else float('nan'):9.3g}  {100 * max(vals) / rng:7.3g}")
            sized.append((cs, tols, budget, ndtable.size_to_tolerance(system, cs, budget=budget)))
    print()
    print(f"{system.name}: smallest N-input tables meeting the tolerance within the budget "
          f"(ndtable.size_to_tolerance; accepted by the bound, the larger of the formats sized)")
    head = (f"{'surface':<20} {'tolerance':>10} {'% range':>7} {'budget':>7}  {'points':>15} {'nodes':>15} "
            f"{'bytes':>7}  {'bound':>9} {'% range':>7}  result")
    print(head)
    print("-" * len(head))
    missed = []
    for cs, tols, budget, z in sized:
        for o in cs.outputs:
            rng = o.universe.max - o.universe.min
            t = tols[o.name]
            b = z.worst[o.name] * t
            ok = z.worst[o.name] <= 1.0
            print(f"{cs.name + '.' + o.name:<20} {t:10.4g} {100 * t / rng:7.3g} {budget:>7}  "
                  f"{'x'.join(map(str, z.points)):>15} {'x'.join(map(str, z.nodes)):>15} {z.bytes:>7}  "
                  f"{b:9.3g} {100 * b / rng:7.3g}  {'met' if ok else 'NOT MET'}")
            if not ok:
                missed.append(f"{cs.name}.{o.name} (N-D, bound {100 * b / rng:.3g} % of range)")
    print("points = the uniform-equivalent 2^k+1 per axis; nodes = with every membership-function breakpoint; "
          "bytes = one output's values and axes")
    if missed and len(controllers) == len(system.controllers):
        print(f"fuzzygen: tolerance not met within the budget for: {', '.join(missed)} "
              f"(the best figure reached is shown; raise budget_bytes or the tolerance)", file=sys.stderr)
    return missed
