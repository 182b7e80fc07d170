"""Benchmark: where the depth surface's mesh error lives, and what reaching 1 µs in 16 KB would take.

The shipped depth surface (firmware/controllers/openrov.yaml, ``depth.T_z``) asks 3 µs, the
other surfaces 1 µs. This prints, for the order-1 union-jack mesh the sizer builds for it:

  1. its error on a dense grid (8 x 8 points per mesh cell), per MF cell and per mesh strip
     (column of cells) inside each MF interval, and the share of the domain above 0.5 / 1 / 2 µs;
  2. what a non-uniform choice of cell widths per interval could reach: (a) the continuous
     equidistribution estimate (every strip cut to the width at which its own h^2 error meets
     the target: cells per axis = sum over strips of sqrt(e_strip / target)), (b) the smallest
     strip error after any single dyadic merge of two sibling cells of a mesh that meets 1 µs
     (power-of-two widths, the ATmega2560 cycle budget's condition);
  3. the sizer's order-1 mesh at 1 µs and 0.5 µs without a byte budget, and the order-2
     (quadratic) mesh at 1 µs within 16 KB, its interpolation bound and its Q15 arithmetic slack;
  4. for every surface, the order-1 Q15 mesh at 0.5 µs within 32 KB (bound, bytes, counted cycles);
  5. a held-out check of the shipped tables (firmware/generated/openrov_tables.c, Q15 build,
     C lookups through cffi): random points (seed 20261222) and points around each surface's
     worst point, every error <= the header's claimed bound;
  6. the same for the order-2 Q15 meshes at 1 us within 16 KB (rendered and built as C), seed
     20261223, every error <= the design's bound (meshgen.mesh_bound, sizing.q15_p2_slack).

    python benchmarks/bench_depth_mesh.py             # ~1.5 min; exit 1 if a claim is exceeded
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fuzzygen import bound, cbind, meshgen, model, sampling, sizing  # noqa: E402

CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"
GENERATED = ROOT / "firmware" / "generated"
HELDOUT_SEED = 20261222


def dense(b: np.ndarray, k: int = 8) -> np.ndarray:
    return np.unique(np.concatenate([np.linspace(b[i], b[i + 1], k + 1) for i in range(b.size - 1)]))


def where_error_lives(system, c, out, upu):
    d = sizing.design_mesh(system, c, out, 3.0 / upu, 16384, "q15", order=1, cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
    m = d.mesh
    g = dense(m.xb)
    E, D = np.meshgrid(g, dense(m.yb))
    truth = sizing.fast_evaluate(c, E.ravel(), D.ravel())[out.name]
    err = (np.abs(sizing.mesh_lookup(m, E.ravel(), D.ravel()) - truth) * upu).reshape(E.shape)
    k = int(np.argmax(err))
    print(f"1. shipped depth mesh (3 us): {m.shape[0]}x{m.shape[1]} nodes, {d.bytes} B; dense-grid max "
          f"{err.max():.3f} us at (e, de) = ({E.ravel()[k]:.4f}, {D.ravel()[k]:.4f})")
    bp = sizing.mf_breakpoints(c.error)
    nk = bp.size - 1
    ke = np.clip(np.searchsorted(bp, E, side="right") - 1, 0, nk - 1)
    kd = np.clip(np.searchsorted(bp, D, side="right") - 1, 0, nk - 1)
    print("   max us per MF cell (rows: de interval from -1, columns: e interval from -1):")
    for j in range(nk):
        print("     " + " ".join(f"{err[(ke == i) & (kd == j)].max():5.2f}" for i in range(nk)))
    print("   share of the domain above 0.5 / 1 / 2 us: "
          + " / ".join(f"{100 * (err > t).mean():.1f} %" for t in (0.5, 1.0, 2.0)))
    n = m.xb.size - 1
    ci = np.clip(np.searchsorted(m.xb, E, side="right") - 1, 0, n - 1)
    strip = np.zeros(n)
    np.maximum.at(strip, ci.ravel(), err.ravel())
    per = n // nk
    print(f"   max us per e strip (column of cells), {per} per MF interval (the rate axis is the same):")
    for i in range(nk):
        print("     " + " ".join(f"{v:4.2f}" for v in strip[i * per:(i + 1) * per]))
    print(f"   strip max / surface max: {strip.min() / strip.max():.2f} .. 1 (a dyadic merge multiplies a "
          f"strip's h^2 error by ~4)")
    print("2a. continuous equidistribution of the strips (any widths; lower estimate, no Q15 slack):")
    for tgt in (1.0, 0.5):
        cells = float(np.sum(np.sqrt(strip / tgt)))
        nn = int(np.ceil(cells)) + 1
        print(f"     {tgt} us: {cells:.0f} cells per axis -> {nn}x{nn} nodes, ~{2 * nn * nn + 16 * (nn - 1) + 564} B")


def dyadic_merge(system, c, out, upu):
    d = sizing.design_mesh(system, c, out, 1.0 / upu, 1 << 20, "q15", order=1, cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
    m = d.mesh
    g = dense(m.xb, 4)
    gE, gD = np.meshgrid(g, g)
    T = sizing.fast_evaluate(c, gE.ravel(), gD.ravel())[out.name].reshape(gE.shape)
    idx = {float(v): i for i, v in enumerate(g)}
    u = np.round((m.xb + 1.0) / 2.0 * 65536).astype(np.int64)
    mf = set(sizing.to_counts(sizing.mf_breakpoints(c.error), c.error).tolist())
    best = (np.inf, None)
    yi = [idx[float(v)] for v in m.yb]
    for kk in range(1, m.xb.size - 1):
        w1, w2 = u[kk] - u[kk - 1], u[kk + 1] - u[kk]
        if w1 != w2 or u[kk - 1] % (2 * w1) or int(u[kk]) in mf:
            continue
        X = np.delete(m.xb, kk)
        vals = T[np.ix_(yi, [idx[float(v)] for v in X])]
        diag = sizing.union_jack(X, m.yb, c.error, c.rate)
        sel = (g >= m.xb[kk - 1]) & (g <= m.xb[kk + 1])
        ex, dy = np.meshgrid(g[sel], g)
        e = float(np.max(np.abs(sizing.interp(X, m.yb, vals, diag, ex.ravel(), dy.ravel()) - T[:, sel].ravel()))) * upu
        if e < best[0]:
            best = (e, float(m.xb[kk]))
    print(f"2b. sizer's mesh at 1 us: {m.shape[0]}x{m.shape[1]}, {d.bytes} B, check max {d.stats.max * upu:.3f} us; "
          f"the best single dyadic merge of two sibling cells (removing the node at e = {best[1]:.4f}) "
          f"gives {best[0]:.2f} us in its strip: no power-of-two coarsening keeps 1 us")


def sizer_figures(system, c, out, upu):
    for tol in (1.0, 0.5):
        d = sizing.design_mesh(system, c, out, tol / upu, 1 << 20, "q15", order=1,
                               cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
        ax, ay = sizing.q15_axis(d.mesh.ex, c.error), sizing.q15_axis(d.mesh.ey, c.rate)
        print(f"3. order 1, {tol} us, no byte budget: {d.points[0]}x{d.points[1]}, {d.bytes} B, check max "
              f"{d.stats.max * upu:.3f} us, counted cycles {sizing.avr_lookup_cycles(ax, ay)}")
    d = sizing.design_mesh(system, c, out, 1.0 / upu, 16384, "q15", order=2)
    m = d.mesh
    vals = sampling.to_q15(m.values, m.span).astype(np.float64) * (m.span / sampling.Q15_ONE)

    def f(x, y):
        return sizing.interp_any(m.order, m.xb, m.yb, vals, m.diag, x, y)
    b = bound.search(c, {out.name: f}, sizing.fast_evaluate, (m.xb, m.yb), rho={out.name: 0.0})[out.name]
    print(f"3. order 2, 1 us within 16 KB: {m.shape[0]}x{m.shape[1]}, {d.bytes} B, check max {d.stats.max * upu:.3f} us; "
          f"bound of the interpolation (Q15 entries) {b.value * upu:.3f} us + Q15 slack "
          f"(sizing.q15_slack, order 2) {sizing.q15_slack(m) * upu:.3f} us")
    rng = np.random.default_rng(HELDOUT_SEED)
    e = rng.uniform(-1.0, 1.0, 400_000)
    de = rng.uniform(-1.0, 1.0, 400_000)
    arith = np.abs(sizing.mesh_eval_q15(m, c, e, de) - f(e, de))
    print(f"   its Q15 lookup (bit-exact mirror) against that interpolation, 400,000 random points "
          f"(seed {HELDOUT_SEED}): max {arith.max() * upu:.3f} us (a sample, not a bound)")


def half_us(system):
    print("4. every surface, order-1 Q15 mesh at 0.5 us within 32 KB:")
    for c in system.controllers.values():
        if c.dims != 2:
            continue
        for out in c.outputs:
            upu = sampling.us_per_unit(system, c, out)
            found = []

            def ok(d, upu=upu, found=found):
                found.append(meshgen.mesh_bound(d))
                return found[-1].value <= 0.5 / upu
            d = sizing.design_mesh(system, c, out, 0.5 / upu, 32768, "q15", order=1, accept=ok,
                                   cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
            bv = found[-1].value if found and d.met else meshgen.mesh_bound(d).value
            ax, ay = sizing.q15_axis(d.mesh.ex, c.error), sizing.q15_axis(d.mesh.ey, c.rate)
            print(f"     {c.name}.{out.name:<10} {d.points[0]:>3}x{d.points[1]:<3} {d.bytes:>6} B  bound {bv * upu:.3f} us  "
                  f"cycles {sizing.avr_lookup_cycles(ax, ay)}  {'met' if bv <= 0.5 / upu else 'NOT MET'}")


def heldout(system):
    print(f"5. held-out check of the shipped Q15 tables (C lookups, seed {HELDOUT_SEED}):")
    ffi, lib = cbind.load(GENERATED / "openrov_tables.c", "q15")
    header = (GENERATED / "openrov_tables.h").read_text()
    rng = np.random.default_rng(HELDOUT_SEED)
    ok = True
    for c in system.controllers.values():
        if c.dims != 2:
            continue
        e = rng.uniform(c.error.universe.min, c.error.universe.max, 150_000)
        d = rng.uniform(c.rate.universe.min, c.rate.universe.max, 150_000)
        truth0 = sizing.fast_evaluate(c, e, d)
        for out in c.outputs:
            sym = f"fz_{system.name.lower()}_{c.name}_{out.name}".lower()
            claim = float(re.search(rf"#define {sym.upper()}_MAX_ERR_Q15 ([0-9.e+-]+)f", header).group(1))
            s = getattr(lib, f"fzpy_{sym}")()
            ev = lib.fz_surface_eval
            cval = np.array([ev(s, float(x), float(y)) for x, y in zip(e, d)])
            err = np.abs(cval - truth0[out.name])
            k = int(np.argmax(err))
            # around the random set's worst point: 50,000 more, +- 2 % of the universe
            w = 0.02 * (c.error.universe.max - c.error.universe.min)
            e2 = np.clip(e[k] + rng.uniform(-w, w, 50_000), c.error.universe.min, c.error.universe.max)
            d2 = np.clip(d[k] + rng.uniform(-w, w, 50_000), c.rate.universe.min, c.rate.universe.max)
            t2 = sizing.fast_evaluate(c, e2, d2)[out.name]
            err2 = np.abs(np.array([ev(s, float(x), float(y)) for x, y in zip(e2, d2)]) - t2)
            upu = sampling.us_per_unit(system, c, out)
            worst = max(err.max(), err2.max())
            ok &= worst <= claim
            print(f"     {c.name}.{out.name:<10} max {worst * upu:.3f} us over 200,000 points  claim {claim * upu:.3f} us  "
                  f"{'ok' if worst <= claim else 'EXCEEDED'}")
    return ok


def heldout_quadratic(system, tmp: Path):
    """The order-2 meshes at 1 us within 16 KB rendered to C, looked up through cffi on held-out
    points (seed HELDOUT_SEED + 1), each error <= the design's bound."""
    print(f"6. held-out check of the order-2 meshes at 1 us within 16 KB (C lookups, seed {HELDOUT_SEED + 1}):")
    sized = meshgen.size_system(system, tolerance_us=1.0, budget=16384, dtypes=("q15",), orders=(2,))
    for name, text in meshgen.render(system, sized).items():
        (tmp / name).write_text(text)
    ffi, lib = meshgen.load(tmp / f"{system.name.lower()}_mesh.c", tag="heldout_p2")
    rng = np.random.default_rng(HELDOUT_SEED + 1)
    ok = True
    for s in sized:
        c, out = s.controller, s.output
        e = rng.uniform(c.error.universe.min, c.error.universe.max, 300_000)
        d = rng.uniform(c.rate.universe.min, c.rate.universe.max, 300_000)
        e, d = e.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
        err = np.abs(meshgen.c_eval(ffi, lib, meshgen.symbol_of(system, s, "q15"), "q15", e, d)
                     - sizing.fast_evaluate(c, e, d)[out.name])
        upu = sampling.us_per_unit(system, c, out)
        b = s.bound("q15")
        ok &= bool(err.max() <= b)
        m = s.designs["q15"].mesh
        print(f"     {s.title:<20} {m.shape[0]}x{m.shape[1]} {s.designs['q15'].bytes} B  max {err.max() * upu:.3f} us "
              f"over 300,000 points  bound {b * upu:.3f} us  {'ok' if err.max() <= b else 'EXCEEDED'}")
    return ok


def main() -> int:
    t0 = time.perf_counter()
    system = model.load_system(CONTROLLER)
    c = system.controllers["depth"]
    out = c.outputs[0]
    upu = sampling.us_per_unit(system, c, out)
    where_error_lives(system, c, out, upu)
    dyadic_merge(system, c, out, upu)
    sizer_figures(system, c, out, upu)
    half_us(system)
    ok = heldout(system)
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        ok &= heldout_quadratic(system, Path(tmp))
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
