"""Benchmark: fuzzygen.evaluator against scikit-fuzzy's ControlSystemSimulation.

Evaluates the 5x5 orientation controller (two outputs, RM and LM; the controller of
tests/test_evaluator.py) on a 257 x 257 grid over its input universes and prints the time of
both, points per second, the speed-up and the largest difference between them.

    python benchmarks/bench_evaluator.py            # skfuzzy on the whole grid (~30-60 s)
    python benchmarks/bench_evaluator.py --quick    # skfuzzy on a subset, scaled per point
    python benchmarks/bench_evaluator.py --openrov  # the orientation controller of openrov.yaml
    python benchmarks/bench_evaluator.py --cases    # one row per case off the fast path (see CASES)

``--cases`` times the evaluator on the whole 257 x 257 grid (best of 3) and scikit-fuzzy on a
random subset of the same grid (--subset points, scaled per point) for each variant of the 5x5
controller in :data:`CASES` (gaussian output terms, each defuzzification method, the new
membership functions, prod / probor), all in one run, with the largest difference / range;
then the held-out controllers of 1, 3 and 4 inputs (tests/data/heldout) on as many random points.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

from fuzzygen.evaluator import Evaluator  # noqa: E402

GOAL = 300.0


def orientation_controller() -> ctrl.ControlSystem:
    """Evenly spaced triangles (trapezoid shoulders) on [-1, 1], 201 points; rows de, columns e,
    cells RM/LM."""
    u = np.linspace(-1, 1, 201)

    def partition(var, names):
        step = 2.0 / (len(names) - 1)
        for k, name in enumerate(names):
            c = -1 + k * step
            if k == 0:
                var[name] = fuzz.trapmf(u, [-1 - 2 * step, -1 - step, -1, -1 + step])
            elif k == len(names) - 1:
                var[name] = fuzz.trapmf(u, [1 - step, 1, 1 + step, 1 + 2 * step])
            else:
                var[name] = fuzz.trimf(u, [c - step, c, c + step])

    e, de = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "de")
    rm, lm = ctrl.Consequent(u, "RM"), ctrl.Consequent(u, "LM")
    names = ["VN", "N", "Z", "P", "VP"]
    for var in (e, de):
        partition(var, names)
    for var in (rm, lm):
        partition(var, ["R", "SR", "NM", "SF", "F"])
    table = """
        R/F    R/F    SR/SF  SR/SF  NM/NM
        R/F    SR/SF  SF/SF  NM/NM  SR/SR
        SR/SF  SR/SF  NM/NM  SF/SR  SF/SR
        SR/SF  NM/NM  SF/SR  SF/SR  F/R
        NM/NM  SF/SR  SF/SR  F/R    F/R
    """
    rules = []
    for i, row in enumerate(table.strip().splitlines()):
        for j, cell in enumerate(row.split()):
            r, l_ = cell.split("/")
            rules.append(ctrl.Rule(de[names[i]] & e[names[j]], (rm[r], lm[l_])))
    return ctrl.ControlSystem(rules)


def variant(out_terms: str = "tri", defuzz: str = "centroid", in_terms: str = "tri",
            and_func=np.fmin, or_func=np.fmax, accumulation=None) -> ctrl.ControlSystem:
    """The 5x5 orientation controller with other output / input terms, method and operators.

    ``out_terms`` / ``in_terms``: ``tri`` (the evenly spaced partition), ``gauss`` (gaussmf of
    sigma = step / 2 at the same centres), ``bell`` (gbellmf, a = step / 2, b = 2), ``sig``
    (sigmf / psigmf: shoulders sigmf, inner terms psigmf).
    """
    u = np.linspace(-1, 1, 201)

    def partition(var, names, kind):
        step = 2.0 / (len(names) - 1)
        for k, name in enumerate(names):
            c = -1 + k * step
            if kind == "gauss":
                var[name] = fuzz.gaussmf(u, c, step / 2)
            elif kind == "bell":
                var[name] = fuzz.gbellmf(u, step / 2, 2.0, c)
            elif kind == "sig":
                if k == 0:
                    var[name] = fuzz.sigmf(u, c + step / 2, -8.0 / step)
                elif k == len(names) - 1:
                    var[name] = fuzz.sigmf(u, c - step / 2, 8.0 / step)
                else:
                    var[name] = fuzz.psigmf(u, c - step / 2, 8.0 / step, c + step / 2, -8.0 / step)
            elif k == 0:
                var[name] = fuzz.trapmf(u, [-1 - 2 * step, -1 - step, -1, -1 + step])
            elif k == len(names) - 1:
                var[name] = fuzz.trapmf(u, [1 - step, 1, 1 + step, 1 + 2 * step])
            else:
                var[name] = fuzz.trimf(u, [c - step, c, c + step])

    e, de = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "de")
    rm = ctrl.Consequent(u, "RM", defuzzify_method=defuzz)
    lm = ctrl.Consequent(u, "LM", defuzzify_method=defuzz)
    if accumulation is not None:
        rm.accumulation_method = lm.accumulation_method = accumulation
    names = ["VN", "N", "Z", "P", "VP"]
    for var in (e, de):
        partition(var, names, in_terms)
    for var in (rm, lm):
        partition(var, ["R", "SR", "NM", "SF", "F"], out_terms)
    base = orientation_controller()
    rules = []
    for r in base.rules:
        (a1, a2), cons = _rule_parts(r)
        rules.append(ctrl.Rule(de[a1] & e[a2], (rm[cons[0]], lm[cons[1]]), and_func=and_func, or_func=or_func))
    return ctrl.ControlSystem(rules)


def _rule_parts(rule):
    ant = rule.antecedent
    return (ant.term1.label, ant.term2.label), [c.term.label for c in rule.consequent]


def _probor(a, b):
    return a + b - a * b


#: The cases of --cases: label -> keyword arguments of :func:`variant`.
CASES = {
    "centroid, triangles (fast path)": {},
    "centroid, gaussian output terms": {"out_terms": "gauss"},
    "centroid, gbellmf output terms": {"out_terms": "bell"},
    "bisector, triangles": {"defuzz": "bisector"},
    "mom, triangles": {"defuzz": "mom"},
    "som, triangles": {"defuzz": "som"},
    "lom, triangles": {"defuzz": "lom"},
    "centroid, sigmf/psigmf inputs": {"in_terms": "sig"},
    "centroid, and prod / or probor": {"and_func": np.multiply, "or_func": _probor},
    "centroid, accumulation sum": {"accumulation": np.add},
}


def run_cases(args) -> int:
    rng = np.random.default_rng(0)
    print(f"python {platform.python_version()}, numpy {np.__version__}, scikit-fuzzy {fuzz.__version__}, "
          f"{platform.machine()}; grid {args.grid} x {args.grid}; scikit-fuzzy on {args.subset} random grid "
          f"points, scaled per point")
    head = f"{'case':<34} {'evaluator pts/s':>16} {'skfuzzy pts/s':>14} {'speed-up':>9} {'max diff/range':>15}"
    print(head)
    print("-" * len(head))
    worst = float("inf")
    for label, kw in CASES.items():
        system = variant(**kw)
        axes = [np.linspace(-1, 1, args.grid)] * 2
        mesh = np.meshgrid(*axes, indexing="ij")
        points = {a.label: m.ravel() for a, m in zip(system.antecedents, mesh)}
        n = mesh[0].size
        ev = Evaluator.from_control_system(system)
        ours = ev.evaluate(points, chunk=args.chunk)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            ours = ev.evaluate(points, chunk=args.chunk)
            times.append(time.perf_counter() - t0)
        t_ours = min(times)
        idx = np.sort(rng.choice(n, size=min(args.subset, n), replace=False))
        ref, t_sk = run_skfuzzy(system, {k: v[idx] for k, v in points.items()})
        ratio = (t_sk / idx.size) / (t_ours / n)
        worst = min(worst, ratio)
        diff = max(float(np.max(np.abs(ours[k][idx] - ref[k]))) for k in ref) / 2.0
        print(f"{label:<34} {n / t_ours:16,.0f} {idx.size / t_sk:14,.0f} {ratio:8.0f}x {diff:15.2e}")
    # Controllers of 1, 3 and 4 inputs (tests/data/heldout): random points over their universes
    # (a 257^d grid is out of reach for d > 2), scikit-fuzzy on a subset of them.
    from fuzzygen import interop, model
    from fuzzygen.reference import build
    heldout = ROOT / "tests" / "data" / "heldout"
    for fname in ("blender1.yaml", "tipper3.fis", "washer4.fis"):
        if fname.endswith(".fis"):
            text, _ = interop.import_file(heldout / fname)
            sysm = model.loads_system(text, fname)
        else:
            sysm = model.load_system(heldout / fname)
        (c,) = sysm.controllers.values()
        plain = ctrl.ControlSystem(list(build(c).rules))      # scikit-fuzzy's own class
        n = args.grid * args.grid
        points = {v.name: rng.uniform(v.universe.min, v.universe.max, n) for v in c.inputs}
        ev = Evaluator.from_control_system(plain)
        ours = ev.evaluate(points, chunk=args.chunk, on_empty="nan")
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            ours = ev.evaluate(points, chunk=args.chunk, on_empty="nan")
            times.append(time.perf_counter() - t0)
        t_ours = min(times)
        idx = np.flatnonzero(np.all([np.isfinite(ours[o.name]) for o in c.outputs], axis=0))
        idx = np.sort(rng.choice(idx, size=min(args.subset, idx.size), replace=False))
        ref, t_sk = run_skfuzzy(plain, {k: v[idx] for k, v in points.items()})
        ratio = (t_sk / idx.size) / (t_ours / n)
        worst = min(worst, ratio)
        diff = max(float(np.max(np.abs(ours[o.name][idx] - ref[o.name])))
                   / (o.universe.max - o.universe.min) for o in c.outputs)
        label = f"{len(c.inputs)} input(s), {fname} ({n} pts)"
        print(f"{label:<34} {n / t_ours:16,.0f} {idx.size / t_sk:14,.0f} {ratio:8.0f}x {diff:15.2e}")
    print(f"smallest speed-up {worst:.0f}x (goal >= 100x: {'met' if worst >= 100 else 'NOT met'})")
    return 0


def openrov_orientation() -> ctrl.ControlSystem:
    from fuzzygen.model import load_system
    from fuzzygen.reference import build
    system = load_system(ROOT / "firmware" / "controllers" / "openrov.yaml")
    return build(system.controllers["orientation"])


def run_skfuzzy(system: ctrl.ControlSystem, points: dict) -> tuple[dict, float]:
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True)
    t0 = time.perf_counter()
    for name, v in points.items():
        sim.input[name] = v
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.compute()
    dt = time.perf_counter() - t0
    return {k: np.asarray(v, dtype=float) for k, v in sim.output.items()}, dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=257, help="grid points per input (default 257)")
    ap.add_argument("--quick", action="store_true",
                    help="time skfuzzy on a random subset only and scale per point")
    ap.add_argument("--subset", type=int, default=4096, help="subset size for --quick")
    ap.add_argument("--repeat", type=int, default=7, help="evaluator repetitions (best is kept)")
    ap.add_argument("--chunk", type=int, default=4096, help="Evaluator.evaluate chunk")
    ap.add_argument("--openrov", action="store_true",
                    help="use the orientation controller of firmware/controllers/openrov.yaml")
    ap.add_argument("--cases", action="store_true", help="one row per case of CASES, in one run")
    args = ap.parse_args(argv)
    if args.cases:
        if args.subset == 4096:
            args.subset = 1024
        return run_cases(args)

    system = openrov_orientation() if args.openrov else orientation_controller()
    label = "openrov.yaml orientation" if args.openrov else "orientation (paper Table 2)"
    names = [a.label for a in system.antecedents]
    axes = []
    for a in system.antecedents:
        x = np.asarray(a.universe, dtype=float)
        axes.append(np.linspace(x.min(), x.max(), args.grid))
    mesh = np.meshgrid(*axes, indexing="ij")
    points = {n: m.ravel() for n, m in zip(names, mesh)}
    n = mesh[0].size

    print(f"controller: {label}, inputs {', '.join(names)}, outputs "
          f"{', '.join(c.label for c in system.consequents)}")
    print(f"points: {args.grid} x {args.grid} grid = {n}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"scikit-fuzzy {fuzz.__version__}, {platform.machine()}")

    # Evaluator: build once, warm up, keep the best of --repeat runs.
    t0 = time.perf_counter()
    ev = Evaluator.from_control_system(system)
    t_build = time.perf_counter() - t0
    ours = ev.evaluate(points, chunk=args.chunk)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        ours = ev.evaluate(points, chunk=args.chunk)
        times.append(time.perf_counter() - t0)
    t_ours = min(times)
    general = Evaluator.from_control_system(system, fast=False)
    t0 = time.perf_counter()
    ours_general = general.evaluate(points, chunk=args.chunk)
    t_general = time.perf_counter() - t0

    # scikit-fuzzy
    if args.quick:
        rng = np.random.default_rng(0)
        idx = np.sort(rng.choice(n, size=min(args.subset, n), replace=False))
    else:
        idx = np.arange(n)
    ref, t_sk = run_skfuzzy(system, {k: v[idx] for k, v in points.items()})
    sk_per_point = t_sk / idx.size
    t_sk_full = sk_per_point * n

    ratio = t_sk_full / t_ours
    print()
    print(f"evaluator build                : {t_build * 1e3:9.1f} ms")
    print(f"evaluator (fast path)          : {t_ours:9.3f} s   {n / t_ours:12,.0f} points/s"
          f"   (best of {args.repeat}; median {statistics.median(times):.3f} s)")
    print(f"evaluator (general path only)  : {t_general:9.3f} s   {n / t_general:12,.0f} points/s")
    if args.quick:
        print(f"skfuzzy array mode             : {t_sk_full:9.3f} s   {1 / sk_per_point:12,.0f} "
              f"points/s   (ESTIMATE: measured {t_sk:.2f} s on {idx.size} random grid points, "
              f"scaled per point to {n})")
    else:
        print(f"skfuzzy array mode             : {t_sk:9.3f} s   {1 / sk_per_point:12,.0f} "
              f"points/s   (all {n} points)")
    print(f"speed-up (skfuzzy / evaluator) : {ratio:9.0f}x   (goal >= {GOAL:.0f}x: "
          f"{'met' if ratio >= GOAL else 'NOT met'}; general path {t_sk_full / t_general:.0f}x)")
    where = f"{idx.size} points" + (" (the --quick subset)" if args.quick else "")
    diffs = {k: float(np.max(np.abs(ours[k][idx] - ref[k]))) for k in ref}
    gdiffs = {k: float(np.max(np.abs(ours_general[k][idx] - ref[k]))) for k in ref}
    print("max |evaluator - skfuzzy|      : "
          + ", ".join(f"{k} {v:.2e}" for k, v in diffs.items()) + f"   on {where}")
    print("  general path                 : "
          + ", ".join(f"{k} {v:.2e}" for k, v in gdiffs.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
