"""Benchmark: error-bounded table sizing for the shipped controller (firmware/controllers/openrov.yaml).

Prints
  1. convergence of the max error with the grid size: uniform bilinear vs the crease-aligned
     union-jack triangle split on the same uniform grid (linear, and quadratic 6-node triangles
     on 2 x 2-cell elements, same node count), per surface, on the dense check set;
  2. bytes needed for <= 1 us of ESC pulse per surface, Q15 and float32, in both us
     conventions (k_tau x steepest PWM slope = fuzzygen's; k_tau x half the pulse span = the
     issue's), adaptive mesh vs the smallest uniform bilinear 2^k+1 table;
  3. the host cost of the C mesh lookup with the O(1) coarse map vs the O(log n) binary
     search, against the uniform bilinear lookup of fz_table.c.

    python benchmarks/bench_sizing.py            # everything (~1-2 min)
    python benchmarks/bench_sizing.py --quick    # skip the 1 us sizing at large budgets
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fuzzygen import meshgen, model, sampling, sizing  # noqa: E402

CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"

_TIMING_CDEF = """
double fzb_mesh_f32(const fz_mesh_f32_t *m, const float *x, const float *y, uint32_t n, uint32_t reps);
double fzb_mesh_q15(const fz_mesh_q15_t *m, const int16_t *x, const int16_t *y, uint32_t n, uint32_t reps);
double fzb_table_f32(uint16_t nx, const float *data, const float *x, const float *y, uint32_t n, uint32_t reps);
"""

_TIMING_SRC = r"""
#include <time.h>
static volatile float fzb_sink_f;
static volatile int16_t fzb_sink_q;
static double fzb_now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }
double fzb_mesh_f32(const fz_mesh_f32_t *m, const float *x, const float *y, uint32_t n, uint32_t reps)
{ uint32_t r, k; float acc = 0.0f; double t0 = fzb_now();
  for (r = 0; r < reps; ++r) for (k = 0; k < n; ++k) acc += fz_mesh_lookup_f32(m, x[k], y[k]);
  fzb_sink_f = acc; return (fzb_now() - t0) / ((double)n * (double)reps); }
double fzb_mesh_q15(const fz_mesh_q15_t *m, const int16_t *x, const int16_t *y, uint32_t n, uint32_t reps)
{ uint32_t r, k; int16_t acc = 0; double t0 = fzb_now();
  for (r = 0; r < reps; ++r) for (k = 0; k < n; ++k) acc = (int16_t)(acc ^ fz_mesh_lookup_q15(m, x[k], y[k]));
  fzb_sink_q = acc; return (fzb_now() - t0) / ((double)n * (double)reps); }
double fzb_table_f32(uint16_t nx, const float *data, const float *x, const float *y, uint32_t n, uint32_t reps)
{ fz_table_f32_t t; uint32_t r, k; float acc = 0.0f; double t0;
  t.nx = nx; t.ny = nx; t.x_cells = nx - 1u; t.y_cells = nx - 1u; t.x_min = -1.0f; t.x_max = 1.0f;
  t.y_min = -1.0f; t.y_max = 1.0f; t.x_scale = 2147483648.0f; t.y_scale = 2147483648.0f; /* 2^32 / 2 */
  t.data = data; t0 = fzb_now();
  for (r = 0; r < reps; ++r) for (k = 0; k < n; ++k) acc += fz_lookup_f32(&t, x[k], y[k]);
  fzb_sink_f = acc; return (fzb_now() - t0) / ((double)n * (double)reps); }
"""


def convergence(system) -> None:
    print("1. Max error vs grid (uniform n x n), us of ESC pulse: steepest-slope convention / span convention")
    print(f"   {'surface':<20} {'n':>4}  {'bilinear':>15}  {'union-jack P1':>15}  {'union-jack P2':>15}")
    for c in system.controllers.values():
        e, d = sizing.mesh_check_set(c)
        truth = sizing.fast_evaluate(c, e, d)
        for out in c.outputs:
            k1, k2 = sampling.us_per_unit(system, c, out), sizing.us_per_unit_span(system, out)
            for n in (33, 65, 129, 257):
                b = sizing.uniform_error(c, out, n, e, d, truth[out.name])
                u = sizing.union_jack_error(c, out, n, e, d, truth[out.name])
                q = quadratic_error(c, out, n, e, d, truth[out.name])
                print(f"   {c.name + '.' + out.name:<20} {n:>4}  {b * k1:6.2f} / {b * k2:6.2f}  "
                      f"{u * k1:6.2f} / {u * k2:6.2f}  {q * k1:6.2f} / {q * k2:6.2f}")


def quadratic_error(c, out, n, e, d, truth) -> float:
    """Max error of uniform quadratic union-jack elements with n nodes per axis (n odd)."""
    nb = np.linspace(c.error.universe.min, c.error.universe.max, n)
    mb = np.linspace(c.rate.universe.min, c.rate.universe.max, n)
    gx, gy = np.meshgrid(nb, mb)
    vals = sizing.fast_evaluate(c, gx, gy)[out.name]
    mesh = sizing.Mesh(nb, mb, vals, sizing.union_jack(nb[::2], mb[::2], c.error, c.rate), 1.0, 2)
    return float(np.max(np.abs(sizing.mesh_lookup(mesh, e, d) - truth)))


def sizing_table(system, budget: int) -> list:
    print(f"\n2. Bytes for <= 1 us max error per surface (budget {budget} B; mesh vs uniform bilinear)")
    print(f"   {'surface':<20} {'convention':<10} {'dtype':<7} {'order':>5} {'mesh grid':>9} {'mesh B':>7} "
          f"{'max us':>7} {'met':>4}  {'uniform':>14} {'time':>5}")
    designs = []
    for c in system.controllers.values():
        e, d = sizing.mesh_check_set(c)
        truth = sizing.fast_evaluate(c, e, d)
        for out in c.outputs:
            for conv, k in (("slope", sampling.us_per_unit(system, c, out)),
                            ("span", sizing.us_per_unit_span(system, out))):
                for dt in ("q15", "float32"):
                    uni = meshgen.size_uniform(c, out, 1.0 / k, 1 << 22, dt, e, d, truth[out.name])
                    for order in (1, 2):
                        t0 = time.perf_counter()
                        des = sizing.design_mesh(system, c, out, 1.0 / k, budget, dt, order=order)
                        designs.append((conv, des))
                        us = f"{uni.points}^2 {uni.bytes}" if uni.met else f">{uni.points}^2"
                        print(f"   {c.name + '.' + out.name:<20} {conv:<10} {dt:<7} {order:>5} "
                              f"{f'{des.points[0]}x{des.points[1]}':>9} {des.bytes:>7} {des.stats.max * k:7.3f} "
                              f"{'yes' if des.met else 'NO':>4}  {us:>14} {time.perf_counter() - t0:4.1f}s")
    return designs


def lookup_cost(system) -> None:
    print("\n3. Host C lookup cost (ns per lookup, 200k random points, -O2), meshes for 1 us")
    for order in (1, 2):
        print(f"   order {order}:")
        _lookup_cost(system, order)


def _lookup_cost(system, order: int) -> None:
    sized = meshgen.size_system(system, tolerance_us=1.0, budget=1 << 20,
                                dtypes=("q15", "float32"), orders=(order,))
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in meshgen.render(system, sized).items():
            Path(tmp, name).write_text(text)
        ffi, lib = meshgen.load(Path(tmp) / f"{system.name}_mesh.c", extra_source=_TIMING_SRC,
                                extra_cdef=_TIMING_CDEF, tag=f"bench{order}")
    rng = np.random.default_rng(0)
    n = 200_000
    x = rng.uniform(-1, 1, n).astype(np.float32)
    y = rng.uniform(-1, 1, n).astype(np.float32)
    qx = sampling.input_to_q15(x, system.controllers["distance"].error).astype(np.int16)
    qy = sampling.input_to_q15(y, system.controllers["distance"].rate).astype(np.int16)
    fx, fy = ffi.cast("const float *", x.ctypes.data), ffi.cast("const float *", y.ctypes.data)
    px, py = ffi.cast("const int16_t *", qx.ctypes.data), ffi.cast("const int16_t *", qy.ctypes.data)
    reps = 5
    print(f"   {'surface':<20} {'grid f32':>8} {'f32 map':>8} {'f32 bsearch':>11} {'grid q15':>8} "
          f"{'q15 map':>8} {'q15 bsearch':>11}")
    for s in sized:
        row = []
        for dt in ("float32", "q15"):
            p = getattr(lib, f"fzpy_{meshgen.symbol_of(system, s, dt)}")()
            ctype = "fz_mesh_q15_t" if dt == "q15" else "fz_mesh_f32_t"
            nomap = ffi.new(f"{ctype} *", p[0])
            nomap.x_map = ffi.NULL
            nomap.y_map = ffi.NULL
            if dt == "q15":
                t_map = min(lib.fzb_mesh_q15(p, px, py, n, reps) for _ in range(3))
                t_bs = min(lib.fzb_mesh_q15(nomap, px, py, n, reps) for _ in range(3))
            else:
                t_map = min(lib.fzb_mesh_f32(p, fx, fy, n, reps) for _ in range(3))
                t_bs = min(lib.fzb_mesh_f32(nomap, fx, fy, n, reps) for _ in range(3))
            g = s.designs[dt].points
            row += [f"{g[0]}x{g[1]}", f"{t_map * 1e9:8.1f}", f"{t_bs * 1e9:11.1f}"]
        print(f"   {s.title:<20} {row[0]:>8} {row[1]} {row[2]} {row[3]:>8} {row[4]} {row[5]}")
    data = np.zeros(65 * 65, dtype=np.float32)
    t_uni = min(lib.fzb_table_f32(65, ffi.cast("const float *", data.ctypes.data), fx, fy, n, reps)
                for _ in range(3))
    print(f"   uniform bilinear fz_lookup_f32 65x65: {t_uni * 1e9:.1f} ns")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="skip section 2")
    ap.add_argument("--budget", type=int, default=1 << 20, help="byte budget of section 2")
    args = ap.parse_args()
    print(f"fuzzygen sizing benchmark on {platform.machine()} / {platform.python_version()}")
    system = model.load_system(CONTROLLER)
    convergence(system)
    if not args.quick:
        sizing_table(system, args.budget)
    lookup_cost(system)


if __name__ == "__main__":
    main()
