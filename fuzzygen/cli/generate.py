"""``fuzzygen generate CONTROLLER.yaml -o DIR``: tables, C sources and a manifest."""

from __future__ import annotations

import argparse
import sys

from ..cliutil import EXIT_NOT_MET


def add_parser(sub) -> None:
    p = sub.add_parser("generate", help="generate C tables and configuration from a controller file",
                       description="Sample every controller of CONTROLLER.yaml, measure the tables "
                                   "against the scikit-fuzzy reference and write <name>_tables.h, "
                                   "<name>_tables.c and <name>.json into DIR; with a table.scheme of "
                                   "mesh or auto the tables are error-bounded meshes sized to the "
                                   "tolerance (exit status 3 if a bound misses it within the budget). With --check, "
                                   "exit status 3 if the files in DIR are out of date.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file")
    p.add_argument("-o", "--output", metavar="DIR", default=".", help="output directory, created if missing")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 3 if the files in DIR differ from what would be generated")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import codegen, limits, model, tables
    from ..output import seal, write_files

    system = model.load_system(args.controller)
    from ..cliutil import Stages

    log = Stages("generate", quiet=args.quiet)
    with limits.evaluation_errors(system):
        reports = tables.tabulate(system, progress=log)
    files = codegen.render(system, reports) if reports else {}
    nd = [c for c in system.controllers.values() if c.dims != 2]
    nd_lines: list[str] = []
    nd_missed: list[str] = []
    if nd:   # controllers of 1, 3 or 4 inputs: multilinear tables (fz_ndtable.h)
        from .. import ndtable

        log(f"sampling {', '.join(f'{c.name} ({c.dims} inputs)' for c in nd)} into N-D tables")
        nd_points = {}
        with limits.evaluation_errors(system):
            for c in nd:
                if c.table.tolerance is None:
                    continue
                sized = ndtable.size_to_tolerance(system, c)
                nd_points[c.name] = sized.points
                log(f"{c.name}: {'x'.join(map(str, sized.points))} points per axis after {sized.tried} tables "
                    f"({sized.bytes} bytes per output)")
                if not sized.met:
                    nd_missed.append(f"{c.name} (worst error / tolerance {max(sized.worst.values()):.3g} at "
                                     f"{'x'.join(map(str, sized.points))}, {sized.bytes} bytes per output; "
                                     f"the largest on the check set)")
            nd_files, nd_lines, nd_manifest = ndtable.render(system, nd, nd_points)
        files.update(nd_files)
        import json

        mname = f"{system.name.lower()}.json"   # the N-D bounds in the manifest (N-input-only: its only entry)
        data = json.loads(files[mname]) if mname in files else {"sha256": system.sha256}
        data["nd_tables"] = nd_manifest
        files[mname] = json.dumps(data, indent=2, sort_keys=True) + "\n"
    log.close()
    for r in reports:   # printed even with -q: the table holds a value no rule gave
        for out, where in r.defaults:
            print(f"{system.source}:{out.line}: warning: controllers.{r.controller.name}.outputs.{out.name}.default: "
                  f"no rule fires {where} of the table grid; the table holds the default {out.default:g} there",
                  file=sys.stderr)
    if system.vehicle is not None:
        from .. import fixed

        try:
            fixed.derive(system)
        except fixed.NotRepresentable as exc:  # printed even with -q: part of the output is an #error
            line = system.vehicle.line
            if exc.field:
                from ..yamlio import load as load_yaml

                node = load_yaml(system.source)
                for key in exc.field.split("."):
                    node = node.get(key) if node is not None and node.is_map else None
                line = node.line if node is not None else line
            print(f"{system.source}:{line}: warning: vehicle: no fixed-point configuration: {exc}; "
                  f"{system.name.lower()}_q15.c holds an #error, so only a build that uses fz_step_q15 fails",
                  file=sys.stderr)
    # the table scheme "mesh": the tables are meshes sized to the tolerance; one whose bound
    # misses it within the budget is written (the best reached) and reported
    missed = [f"{r.controller.name}.{s.surface.output.name} ({dt}: bound {s.describe(s.mesh.bound(dt))}, "
              f"tolerance {s.describe(s.mesh.tolerance)})"
              for r in reports for s in r.surfaces if s.mesh is not None
              for dt in ("q15", "float32") if not s.mesh.bound_met(dt)]
    if f"{system.name.lower()}.json" in files:
        files = seal(files, f"{system.name.lower()}.json")
    if args.check:
        from ..output import stale_files

        stale = stale_files(files, args.output)
        for name in stale:
            print(f"{args.output}/{name}: out of date (regenerate with fuzzygen generate)", file=sys.stderr)
        return EXIT_NOT_MET if stale else 0
    written = write_files(files, args.output)
    if not args.quiet:
        for r in reports:
            for s in r.surfaces:
                print(f"{r.controller.name}.{s.surface.output.name}: max error (bound over the domain) float32 "
                      f"{s.describe(s.claim_f32)}, Q15 {s.describe(s.claim_q15)}")
        for line in nd_lines:
            print(line)
        for name in written:
            print(f"wrote {name}")
    if nd_missed:
        print(f"fuzzygen: tolerance not met within the budget for the N-D tables of: {', '.join(nd_missed)}; "
              f"the files hold the best tables reached", file=sys.stderr)
    if missed:
        print(f"fuzzygen: tolerance not met within the budget for: {', '.join(missed)}; the tables "
              f"hold the best meshes reached (see 'fuzzygen report')", file=sys.stderr)
    if missed or nd_missed:
        return EXIT_NOT_MET
    return 0
