"""Issue 14's acceptance figures on the held-out scene families, each beside its goal.

The held-out set is fixed in :mod:`lvs.families` (``EVAL_SEEDS``, every
``HELD_OUT`` family, colour and distance: 2,100 frames); ``--set used``
measures the previous one (``USED_EVAL_SEEDS``, seeds 230000-230019: for
comparison only), ``--set used-220000``, ``--set used-210000`` and
``--set used-200000`` the ones before it; the tuning set is ``TUNING`` families at ``TUNING_SEEDS``
(``--seeds A-B`` takes other tuning seeds).  Frames are rendered once into a
cache directory and measured with the default configuration (the family's
rig and laser colour written in).  The full held-out run takes longer than
one sitting on a shared machine, so it runs in parts, each writing a JSON
file, and ``--report`` merges them:

    python benchmarks/bench_lvs_heldout.py --set held-out --part 1/4 --json ho1.json
    ...                                                    (parts 2/4 .. 4/4)
    python benchmarks/bench_lvs_heldout.py --report ho*.json

Without ``--json`` a part prints its own report.  The measurement's CPU
time per frame (``time.thread_time`` around ``Measurer.measure``,
``cv2.setNumThreads(1)``; decoding not included) is reported as a
distribution; ``benchmarks/bench_lvs.py`` times the same code repeatedly.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from lvs import families as fam  # noqa: E402
from lvs.evaluate import breakdown_table, family_frames, family_study, row_record  # noqa: E402

GOAL_OK = 0.98
GOAL_FRAMES = 2000
BUDGET_MS = 1e3 / 60.0


def report(recs, label):
    """Print the tables and the goals of *recs* (row_record dicts)."""
    print(f"## {label}: {len(recs)} frames")
    for by in ("family", "colour", "band"):
        print()
        print(breakdown_table(recs, by))
    vis = [r for r in recs if r["expected"] == "ok"]
    okr = sum(1 for r in vis if r["status"] == "ok" and not r["wrong"])
    wrong = [r for r in recs if r["wrong"]]
    print()
    rate = okr / len(vis) if vis else float("nan")
    print(f"goal both visible ok and right >= {100 * GOAL_OK:.0f} % (each colour): "
          f"{100 * rate:.1f} % ({okr}/{len(vis)}) -> {'met' if rate >= GOAL_OK else 'NOT met'}")
    for col in fam.COLOURS:
        v = [r for r in vis if r["colour"] == col]
        k = sum(1 for r in v if r["status"] == "ok" and not r["wrong"])
        if v:
            print(f"  {col}: {100 * k / len(v):.1f} % ({k}/{len(v)})")
    print(f"goal wrong value reported ok = 0 over >= {GOAL_FRAMES} frames: {len(wrong)} over "
          f"{len(recs)} (strict d test: {sum(r['strict'] for r in recs)}) -> "
          f"{'met' if not wrong and len(recs) >= GOAL_FRAMES else 'NOT met'}")
    cpu = np.array([r["cpu_ms"] for r in recs if np.isfinite(r["cpu_ms"])])
    if cpu.size:
        q = np.percentile(cpu, [50, 90, 99])
        print(f"measure CPU per frame (one pass, machine load not controlled): median {q[0]:.1f}  "
              f"p90 {q[1]:.1f}  p99 {q[2]:.1f}  worst {cpu.max():.1f} ms; goal p99 <= "
              f"{BUDGET_MS:.1f} ms (60 fps): {'met' if q[2] <= BUDGET_MS else 'NOT met'} "
              f"({1e3 / q[2]:.0f} fps at p99)")
    st = {}
    for r in recs:
        st[r["status"]] = st.get(r["status"], 0) + 1
    print("statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(st.items())))
    for r in wrong:
        print(f"  WRONG {r['key']}: d {r['d']:.3f} (true {r['true_d']:.3f}) psi {r['psi']:.1f} "
              f"+- {r['sigma_psi']:.1f} (true {r['true_psi']:.1f})")


def main(argv=None):
    """Run one part (or merge parts) and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=("held-out", "used", "used-220000", "used-210000", "used-200000", "tuning"), default="held-out")
    ap.add_argument("--seeds", metavar="A-B", help="with --set tuning: seeds A..B (inclusive)")
    ap.add_argument("--part", default="1/1", help="K/N: the K-th of N slices of the seeds")
    ap.add_argument("--cache", help="frame cache directory (default: a temporary one)")
    ap.add_argument("--json", help="write the per-frame records here instead of reporting")
    ap.add_argument("--report", nargs="+", metavar="JSON", help="merge parts and report")
    ap.add_argument("--render-only", action="store_true",
                    help="only fill --cache with the frames (nothing measured or printed)")
    ap.add_argument("--list-failures", action="store_true",
                    help="also list the visible pairs not ok, with their messages")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.report:
        recs = []
        for p in args.report:
            recs += json.loads(open(p).read())
        label = "held-out families" if all(r["family"] in fam.HELD_OUT for r in recs) else "tuning"
        sd = sorted({int(r["key"].rsplit("_", 1)[1]) for r in recs})
        label += f", seeds {sd[0]}..{sd[-1]}"
        report(recs, label)
        return 0
    k, n = (int(x) for x in args.part.split("/"))
    if not 1 <= k <= n:
        ap.error("--part K/N needs 1 <= K <= N")
    fams, seeds = {"held-out": (fam.HELD_OUT, fam.EVAL_SEEDS),
                   "used": (fam.HELD_OUT, fam.USED_EVAL_SEEDS),
                   "used-220000": (fam.HELD_OUT, fam.OLDER_USED_EVAL_SEEDS),
                   "used-210000": (fam.HELD_OUT, fam.OLDEST_USED_EVAL_SEEDS),
                   "used-200000": (fam.HELD_OUT, fam.FIRST_USED_EVAL_SEEDS),
                   "tuning": (fam.TUNING, fam.TUNING_SEEDS)}[args.set]
    if args.seeds:
        if args.set != "tuning":
            ap.error("--seeds only with --set tuning (the held-out seeds are fixed)")
        a, b = (int(x) for x in args.seeds.split("-"))
        if not 0 <= a <= b < fam.HELD_OUT_FIRST_SEED:
            ap.error(f"--seeds A-B needs 0 <= A <= B < {fam.HELD_OUT_FIRST_SEED}")
        seeds = range(a, b + 1)
    seeds = list(seeds)[k - 1::n]
    cache = args.cache or tempfile.mkdtemp(prefix="lvs_frames_")
    if args.render_only:
        if not args.cache:
            ap.error("--render-only needs --cache")
        os.makedirs(cache, exist_ok=True)
        n_frames = sum(1 for _ in family_frames(fams, seeds, cache=cache))
        print(f"{n_frames} frames in {cache}")
        return 0
    rows = family_study(fams, seeds, cache=cache)
    recs = [row_record(r) for r in rows]
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(recs, fh)
    else:
        report(recs, f"{args.set} part {k}/{n}, seeds {seeds[0]}..{seeds[-1]}")
    if args.list_failures:
        for r in recs:
            if r["expected"] == "ok" and (r["status"] != "ok" or r["wrong"]):
                print(f"  {r['key']}: {r['status']}{' WRONG' if r['wrong'] else ''} {r['message']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
