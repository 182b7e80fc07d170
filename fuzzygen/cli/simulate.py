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
                                   "optionally plot the waveforms and the trajectory.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help="scenario YAML file or packaged scenario name")
    p.add_argument("--controller", help="controller YAML (default: the scenario's, else "
                                        "firmware/controllers/openrov.yaml)")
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
    p.add_argument("--check", action="store_true", help="exit 1 if an acceptance check fails")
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
    res = sc.simulate(scn, kind=args.kind, system=system, vehicle=vehicle)
    print(f"scenario {scn.name} ({res.kind} in the loop): {scn.description}")
    print(f"  {scn.duration_s:g} s simulated in {res.elapsed_s:.3f} s")
    m = res.summary()
    keys = ("t_detect", "settle_s", "settle_after_detect_s", "final_error_m", "final_band_m", "min_distance_m",
            "min_clearance_m", "collided", "t_collision_s", "depth_error_m", "t_turn_s", "t_lost_s", "t_resume_s",
            "final_distance_m", "final_psi_true_deg")
    for k in keys:
        print(f"  {k:24s} {_fmt(m[k])}")
    ok_all = True
    checks = sc.check_acceptance(res)
    cmp_out = {}
    if args.compare:
        ref = sc.simulate(scn, kind="reference-scalar", system=system, vehicle=vehicle)
        diff = float(abs(res.signals["d_true"][0] - ref.signals["d_true"][0]).max())
        cmp_out = {"reference_elapsed_s": ref.elapsed_s, "max_distance_difference_m": diff}
        lim = float((scn.acceptance or {}).get("max_compare_diff_m", 0.01))
        checks.append((f"C vs reference: max |d_C - d_ref| <= {lim * 100:g} cm", diff <= lim,
                       f"{diff * 1e3:.3f} mm (reference run {ref.elapsed_s:.1f} s)"))
    for name, ok, detail in checks:
        ok_all &= ok
        print(f"  [{'PASS' if ok else 'FAIL'}] {name}: {detail}")
    if args.plot:
        from ..sim import plots
        w = plots.waveforms(res, f"{args.plot}/{scn.name}_waveforms.png")
        tr = plots.trajectory(res, f"{args.plot}/{scn.name}_trajectory.png", vehicle=vehicle)
        print(f"wrote {w}\nwrote {tr}")
        if args.compare:
            print(f"wrote {plots.compare(res, ref, f'{args.plot}/{scn.name}_compare.png')}")
    if args.json:
        out = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in m.items()}
        out.update(cmp_out)
        out["checks"] = [{"name": n, "passed": bool(o), "detail": d} for n, o, d in checks]
        from ..output import write_file
        write_file(args.json, json.dumps(out, indent=2, default=float))
    return 0 if (ok_all or not args.check) else 1
