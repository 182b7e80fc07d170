"""``fuzzygen campaign [SCENARIO] -n 1000``: randomised safety campaign with the C controller."""

from __future__ import annotations

import argparse
import json

from ..cliutil import EXIT_NOT_MET
from ..errors import FuzzygenError


def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="randomised closed-loop safety campaign (C controller in the loop)",
                       description="Run N randomised runs of a scenario (default: the packaged 'campaign' "
                                   "scenario: approach and hold) with initial distance, orientation, current, "
                                   "LVS noise and dropouts drawn per run from the run's seed; report "
                                   "collisions, the minimum-distance distribution and the settling times. "
                                   "Exit status 3 when a run collides, printing the seed that reproduces it "
                                   "(--replay SEED).")
    p.add_argument("scenario", nargs="?", default="campaign", metavar="SCENARIO", help="scenario YAML file or packaged name")
    p.add_argument("-n", "--runs", type=int, default=1000, help="number of runs")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the first run (runs use seed, seed + 1, ...); default 1, with --stress the "
                        "held-out 50001")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    p.add_argument("--batch", type=int, default=250, help="runs per vectorised batch")
    p.add_argument("--compare-reference", type=int, default=0, metavar="M",
                   help="repeat the first M runs with the scikit-fuzzy reference and compare (slow)")
    p.add_argument("--controller", metavar="YAML", help="controller YAML file (default: the scenario's)")
    p.add_argument("--replay", type=int, metavar="SEED", help="run only the run of SEED and show it")
    p.add_argument("--plot", metavar="DIR", help="write the campaign plot (or, with --replay, the run's plots)")
    p.add_argument("--json", metavar="FILE", help="write per-run metrics and seeds as JSON")
    p.add_argument("--stress", action="store_true",
                   help="stress campaign: every stress condition (or --condition) next to the baseline on the "
                        "same seeds (default seeds: the held-out 50001..; see docs/simulation.md)")
    p.add_argument("--condition", action="append", metavar="NAME",
                   help="with --stress: only this condition (repeatable); with --replay: replay under it")
    p.add_argument("--check", action="store_true", help="with --stress: exit status 3 on any collision")
    p.set_defaults(run=run)


def run(args) -> int:
    from ..sim import campaign as cp
    from ..sim import scenario as sc

    scn = sc.load_scenario(args.scenario, args.controller)
    if args.stress:
        return _stress(args, scn)
    if args.replay is not None:
        res = cp.replay(scn, args.replay)
        s = res.setups[0]
        print(f"run seed {args.replay}: d0 {s.distance_m:.3f} m, psi_hat0 {s.psi_hat_deg:.1f} deg, current "
              f"{s.current_mps:.3f} m/s towards {s.current_dir_deg:.0f} deg from the wall normal, noise "
              f"{s.sigma_px:.3f} px, dropout {100 * s.dropout:.1f} %")
        from .simulate import _fmt
        for k, v in res.summary().items():
            print(f"  {k:24s} {_fmt(v)}")
        if args.plot:
            from ..sim import plots
            print(f"wrote {plots.waveforms(res, f'{args.plot}/seed{args.replay}_waveforms.png')}")
            print(f"wrote {plots.trajectory(res, f'{args.plot}/seed{args.replay}_trajectory.png')}")
        return EXIT_NOT_MET if res.metric("collided") else 0
    if args.runs < 1:
        raise FuzzygenError("--runs must be at least 1")
    from ..cliutil import progress

    res = cp.run_campaign(scn, n=args.runs, base_seed=1 if args.seed is None else args.seed, workers=args.workers,
                          batch=args.batch, compare_reference=args.compare_reference,
                          progress=lambda it, total: progress(it, total=total, desc="campaign", unit="batch",
                                                              quiet=args.quiet))
    print(res.report())
    for line in res.failures():
        print(line)
    if args.plot:
        from ..sim import plots
        print(f"wrote {plots.campaign(res, f'{args.plot}/{scn.name}_campaign.png')}")
    if args.json:
        out = {"scenario": scn.name, "runs": int(res.seeds.size), "elapsed_s": res.elapsed_s,
               "seeds": res.seeds.tolist(), "collision_seeds": res.collisions.tolist(),
               "metrics": {k: [None if v != v else float(v) for v in arr.tolist()] for k, arr in res.metrics.items()}}
        if res.reference:
            out["reference"] = {k: v.tolist() for k, v in res.reference.items()}
        from ..output import write_file
        write_file(args.json, json.dumps(out))
    return EXIT_NOT_MET if res.collisions.size else 0


def _stress(args, scn) -> int:
    from ..sim import stress as st

    conds = args.condition
    for c in conds or []:
        if c not in st.BY_NAME:
            raise FuzzygenError(f"--condition: unknown stress condition '{c}' (one of {', '.join(st.BY_NAME)})")
    if args.replay is not None:
        name = conds[0] if conds else None
        res = st.replay(scn, args.replay, name)
        from .simulate import _fmt
        print(f"run seed {args.replay} under {name or 'baseline'}: {res.setups[0]}")
        for k, v in res.summary().items():
            print(f"  {k:24s} {_fmt(v)}")
        if args.plot:
            from ..sim import plots
            tag = f"seed{args.replay}_{name or 'baseline'}"
            print(f"wrote {plots.waveforms(res, f'{args.plot}/{tag}_waveforms.png')}")
            print(f"wrote {plots.trajectory(res, f'{args.plot}/{tag}_trajectory.png')}")
        return EXIT_NOT_MET if res.metric("collided") else 0
    if args.runs < 1:
        raise FuzzygenError("--runs must be at least 1")
    seed = st.HELD_OUT_SEEDS[0] if args.seed is None else args.seed
    res = st.run_stress(scn, conds, n=args.runs, base_seed=seed, workers=args.workers, batch=args.batch)
    print(res.report())
    for line in res.failures()[:10]:
        print(line)
    if args.json:
        out = {"seeds": res.seeds.tolist(), "rows": res.rows(),
               "metrics": {c: {k: [None if v != v else float(v) for v in arr.tolist()] for k, arr in m.items()}
                           for c, m in res.metrics.items()}}
        from ..output import write_file
        write_file(args.json, json.dumps(out))
    return EXIT_NOT_MET if (args.check and res.n_collisions) else 0
