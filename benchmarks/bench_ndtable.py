"""Benchmark: how big a uniform multilinear table (fz_ndtable.h) must be for a given error.

For the held-out 4-input washer (tests/data/heldout/washer4.fis, imported) and a smooth 4-input
PD-like controller (below: 3 triangles per input, output index = the sum of the input indices),
measures the max error of the float32 and Q15 tables with 2^k + 1 points per axis against the
exact reference on each controller's check set, and prints the smallest one within
--percent of the output range (default 0.5 %).

    python benchmarks/bench_ndtable.py [--percent 0.5] [--max-points 17]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--percent", type=float, default=0.5)
    ap.add_argument("--max-points", type=int, default=17)
    args = ap.parse_args(argv)
    for label, c in (("washer4.fis (held out)", washer()), ("smooth 4-input PD (3 triangles, 81 rules)", smooth4())):
        print(f"{label}: output {c.outputs[0].name}, range {c.outputs[0].universe.max - c.outputs[0].universe.min:g}")
        print(f"  {'points':>8} {'bytes f32':>10} {'bytes Q15':>10} {'f32 max %':>10} {'Q15 max %':>10} {'time':>6}")
        met = None
        n = 3
        while n <= args.max_points:
            t0 = time.perf_counter()
            (r,) = ndtable.measure(c, (n,) * 4)
            rng = r.output.universe.max - r.output.universe.min
            pf, pq = 100 * r.f32.max / rng, 100 * r.q15.max / rng
            print(f"  {f'{n}^4':>8} {r.bytes_f32:>10,} {r.bytes_q15:>10,} {pf:10.3g} {pq:10.3g} "
                  f"{time.perf_counter() - t0:5.1f}s", flush=True)
            if met is None and pq <= args.percent:
                met = (n, r.bytes_q15, r.bytes_f32)
            n = 2 * n - 1
        if met:
            print(f"  -> {args.percent} % of range: {met[0]}^4 points, {met[1]:,} bytes Q15 ({met[2]:,} float32)")
        else:
            print(f"  -> {args.percent} % of range: not reached up to {args.max_points}^4")
    return 0


if __name__ == "__main__":
    sys.exit(main())
