"""``fuzzygen simulate SCENARIO.yaml --plot out/``: a closed-loop scenario with the controller in the loop."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace



def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="closed-loop simulation of the ROV with the controller in the loop",
                       description="Run a scenario (a file, or the name of a packaged one: fig14, fig15, depth, "
                                   "campaign) with the generated C step (through cffi) or the scikit-fuzzy "
                                   "reference in the loop, print its metrics and acceptance checks, and "
                                   "optionally plot the waveforms and the trajectory. With --check, exit "
                                   "status 3 if an acceptance check fails.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario YAML file or packaged scenario name")
    p.add_argument("--controller", metavar="YAML", help="controller YAML file (default: the scenario's, else "
                                                        "the shipped openrov.yaml)")
    p.add_argument("--kind", choices=("c", "c-q15", "reference", "reference-scalar"), default=None,
                   help="controller in the loop: generated C (float32 or Q15 tables) or the "
                        "scikit-fuzzy reference (vectorised mirror, or sil.ReferenceController); "
                        "default: the scenario's (c)")
    p.add_argument("--compare", action="store_true",
                   help="also run the scikit-fuzzy reference (sil.ReferenceController) and report the "
                        "C-vs-reference distance difference")
    p.add_argument("--plot", metavar="DIR", help="write <name>_waveforms.png and <name>_trajectory.png here")
    p.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")
    p.add_argument("--sigma-px", type=float, help="LVS centroid noise in pixels (default: the scenario's)")
    p.add_argument("--duration", type=float, help="simulated time in seconds")
    p.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    p.add_argument("--describe-vehicle", action="store_true", help="print the scaled vehicle parameters")
    p.add_argument("--check", action="store_true", help="exit 3 if an acceptance check fails")
    p.set_defaults(run=run)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def run(args) -> int:
    from ..sim import scenario as sc

    from ..sim import scenario_io

    scn = sc.load_scenario(args.scenario, args.controller)
    run_ = scn.run
    if args.seed is not None:
        run_ = replace(run_, seed=args.seed)
    if args.sigma_px is not None:
        run_ = replace(run_, sigma_px=args.sigma_px)
    scn = scn.with_(run=run_)
    if args.duration is not None:
        scn = scn.with_(duration_s=args.duration)
        scenario_io.check_run_length(scn)
    system = sc.load_system(scn)
    vehicle = sc.load_vehicle(scn)
    if args.describe_vehicle:
        print(vehicle.describe())
    from ..cliutil import progress

    stages = ["closed loop"] + (["scikit-fuzzy reference in the loop"] if args.compare else []) + \
        (["plots"] if args.plot else [])
    bar = progress(total=len(stages), desc=f"simulate {scn.name}", unit="stage", quiet=args.quiet)
    bar.set_postfix_str(stages[0])
    res = sc.simulate(scn, kind=args.kind, system=system, vehicle=vehicle)
    bar.update(1)
    print(f"scenario {scn.name} ({res.kind} in the loop): {scn.description}")
    print(f"  {scn.duration_s:g} s simulated in {res.elapsed_s:.3f} s")
    m = res.summary()
    wall_keys = ("t_detect", "settle_s", "settle_after_detect_s", "final_error_m", "final_band_m", "min_distance_m",
                 "min_clearance_m", "collided", "t_collision_s", "t_turn_s", "t_lost_s", "t_resume_s",
                 "final_distance_m", "final_psi_true_deg")
    depth_keys = ("depth_error_m", "depth_rise_s", "depth_settle_s")
    saw_wall = not math.isnan(m["t_detect"]) or bool(m["collided"])
    # a scenario without the wall in view (the depth step) gets its depth figures, not NaN distances
    keys = (wall_keys if saw_wall else ()) + tuple(k for k in depth_keys if not math.isnan(m[k])) + \
        (() if saw_wall else ("min_distance_m", "collided"))
    for k in keys:
        print(f"  {k:24s} {_fmt(m[k])}")
    ok_all = True
    checks = sc.check_acceptance(res)
    cmp_out = {}
    if args.compare:
        bar.set_postfix_str(stages[1])
        ref = sc.simulate(scn, kind="reference-scalar", system=system, vehicle=vehicle)
        bar.update(1)
        diff = float(abs(res.signals["d_true"][0] - ref.signals["d_true"][0]).max())
        cmp_out = {"reference_elapsed_s": ref.elapsed_s, "max_distance_difference_m": diff}
        lim = float((scn.acceptance or {}).get("max_compare_diff_m", 0.01))
        checks.append((f"C vs reference: max |d_C - d_ref| <= {lim * 100:g} cm", diff <= lim,
                       f"{diff * 1e3:.3f} mm (reference run {ref.elapsed_s:.1f} s)"))
    if args.plot:
        from ..sim import plots
        bar.set_postfix_str("plots")
        written = [plots.waveforms(res, f"{args.plot}/{scn.name}_waveforms.png"),
                   plots.trajectory(res, f"{args.plot}/{scn.name}_trajectory.png", vehicle=vehicle)]
        if args.compare:
            written.append(plots.compare(res, ref, f"{args.plot}/{scn.name}_compare.png"))
        bar.update(1)
    bar.close()
    for name, ok, detail in checks:
        ok_all &= ok
        print(f"  [{'PASS' if ok else 'FAIL'}] {name}: {detail}")
    if args.plot:
        for w in written:
            print(f"wrote {w}")
    if args.json:
        out = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in m.items()}
        out.update(cmp_out)
        out["checks"] = [{"name": n, "passed": bool(o), "detail": d} for n, o, d in checks]
        from ..output import write_file
        write_file(args.json, json.dumps(out, indent=2, default=float))
    from ..cliutil import EXIT_NOT_MET

    return 0 if (ok_all or not args.check) else EXIT_NOT_MET
