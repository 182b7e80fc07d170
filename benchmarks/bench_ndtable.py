"""Benchmark: how big a multilinear N-input table (fz_ndtable.h, breakpoint-aligned axes) must be
for a given error, and what its bound costs.

For the held-out 4-input washer (tests/data/heldout/washer4.fis, imported), a smooth 4-input
PD-like controller (below: 3 triangles per input, output index = the sum of the input indices),
the 1- and 3-input held-out controllers, and the held-out N-D set tests/data/heldout_nd (kiln4,
still3: chosen before the N-D bound and axes, reported separately), prints per table size the
nodes, the bytes of one Q15 table (values and axes), the largest float32 / Q15 error on the check
set (sampled) and the Q15 bound over the input box (fuzzygen.ndtable.bounds) with its runtime, and
the smallest size whose Q15 bound is within --percent of the output range (default 0.5 %).

    python benchmarks/bench_ndtable.py [--percent 0.5] [--max-points 33] [--only NAME]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fuzzygen import interop, model, ndtable  # noqa: E402


def smooth4() -> model.Controller:
    names = ["a", "b", "c", "d"]
    ins = "\n".join(f"""      {n}:
        scale: 1.0
        universe: {{min: -1.0, max: 1.0, points: 201}}
        terms:
          N: {{mf: trimf, params: [-1.0, -1.0, 0.0]}}
          Z: {{mf: trimf, params: [-1.0, 0.0, 1.0]}}
          P: {{mf: trimf, params: [0.0, 1.0, 1.0]}}""" for n in names)
    outs = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]
    rules = []
    terms = ["N", "Z", "P"]
    for i in range(81):
        idx = [(i // 3 ** k) % 3 for k in range(4)]
        o = min(6, max(0, sum(idx) - 4 + 3))
        cond = ", ".join(f"{n}: {terms[j]}" for n, j in zip(names, idx))
        rules.append(f"        - {{if: {{{cond}}}, then: {{u: {outs[o]}}}}}")
    oterms = "\n".join(f"          {t}: {{mf: trimf, params: [{-1 + (k - 1) / 3:.6f}, {-1 + k / 3:.6f}, "
                       f"{-1 + (k + 1) / 3:.6f}]}}" for k, t in enumerate(outs))
    text = f"""fuzzygen: 1
name: smooth
controllers:
  pd4:
    inputs:
{ins}
    outputs:
      u:
        scale: 1.0
        universe: {{min: -1.0, max: 1.0, points: 201}}
        terms:
{oterms}
    rules:
      list:
{chr(10).join(rules)}
"""
    return model.loads_system(text, "smooth4.yaml").controllers["pd4"]


def washer() -> model.Controller:
    text, _ = interop.import_file(ROOT / "tests" / "data" / "heldout" / "washer4.fis")
    return model.loads_system(text, "washer4.yaml").controllers["washer"]


def heldout(name: str) -> model.Controller:
    d = ROOT / "tests" / "data"
    if name.endswith(".fis"):
        text, _ = interop.import_file(d / "heldout" / name)
        system = model.loads_system(text, name)
    elif name == "dryer3.yaml":   # its term 'off' quoted (YAML 1.1 reads it as false)
        text = (d / "heldout" / name).read_text().replace("          off:", '          "off":').replace(
            "{power: off}", '{power: "off"}')
        system = model.loads_system(text, name)
    else:
        path = d / "heldout_nd" / name if (d / "heldout_nd" / name).exists() else d / "heldout" / name
        system = model.load_system(path)
    (c,) = system.controllers.values()
    return c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--percent", type=float, default=0.5)
    ap.add_argument("--max-points", type=int, default=33)
    ap.add_argument("--only", default=None, help="one case (a label's first word)")
    args = ap.parse_args(argv)
    cases = [("washer4.fis (development)", washer()), ("smooth4 (3 triangles, 81 rules, development)", smooth4()),
             ("tipper3.fis (development)", heldout("tipper3.fis")), ("dryer3.yaml (development)", heldout("dryer3.yaml")),
             ("blender1.yaml (development)", heldout("blender1.yaml")),
             ("kiln4.yaml (HELD OUT)", heldout("kiln4.yaml")), ("still3.yaml (HELD OUT)", heldout("still3.yaml"))]
    for label, c in cases:
        if args.only and not label.startswith(args.only):
            continue
        o = c.outputs[0]
        rng = o.universe.max - o.universe.min
        print(f"{label}: {c.dims} inputs, output {o.name}, range {rng:g}")
        print(f"  {'points':>8} {'nodes':>14} {'bytes Q15':>10} {'f32 chk %':>10} {'Q15 chk %':>10} {'Q15 bound %':>11} "
              f"{'evals':>9} {'open':>5} {'bound s':>8}")
        met = None
        n = 3
        while n <= args.max_points:
            pts = (n,) * c.dims
            g = ndtable.NdGrid.of(c, pts)
            if g.bytes(2) > 4_000_000:
                break
            (r,) = ndtable.measure(c, g)
            t0 = time.perf_counter()
            ((_, b15),) = ndtable.table_bounds(c, g, ("q15",)).values()
            dt = time.perf_counter() - t0
            pb = 100 * b15.value / rng
            print(f"  {f'{n}^{c.dims}':>8} {'x'.join(map(str, g.sizes)):>14} {g.bytes(2):>10,} {100 * r.f32.max / rng:10.3g} "
                  f"{100 * r.q15.max / rng:10.3g} {pb:11.3g} {b15.points:>9,} {b15.open_boxes:>5} {dt:8.1f}", flush=True)
            if met is None and pb <= args.percent:
                met = (n, g.bytes(2), g.sizes)
                break
            n = 2 * n - 1
        if met:
            print(f"  -> {args.percent} % of range (Q15 bound): {met[0]} points per axis, nodes "
                  f"{'x'.join(map(str, met[2]))}, {met[1]:,} bytes Q15")
        else:
            print(f"  -> {args.percent} % of range (Q15 bound): not reached up to {args.max_points} points per axis")
    return 0


if __name__ == "__main__":
    sys.exit(main())
