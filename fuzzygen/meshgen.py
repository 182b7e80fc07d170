"""Size every surface of a system to its tolerance and emit the meshes as C (<name>_mesh.{h,c}).

:func:`size_system` runs :func:`fuzzygen.sizing.design_mesh` (and, for ``scheme: auto``, the
uniform bilinear sizing) per output and table dtype; :func:`render` turns the designs into
C sources for firmware/src/fz_mesh.c; :func:`load` builds cffi bindings over fz_mesh.c and a
generated mesh source (the tests hold the C to the figures recorded here).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__, limits, sampling, sizing
from .codegen import _env, _rows, _up6, c_float
from .model import Controller, System, Variable
from .sampling import ErrorStats

#: Defaults when neither the YAML nor the command line gives them.
DEFAULT_TOLERANCE_US = 1.0
#: ... for outputs that drive no thruster: % of the output range (about what 1 µs is on the
#: shipped controller, k_tau 0.5 to 1 over a range of 2: 0.06 % to 0.11 %).
DEFAULT_TOLERANCE_PCT = 0.1
DEFAULT_BUDGET = 16384


@dataclass
class UniformSizing:
    points: int                 # n x n, n = 2^k + 1
    bytes: int
    max: float                  # max error of the float64 bilinear table on the check set
    met: bool


@dataclass
class SurfaceSizing:
    controller: Controller
    output: Variable
    tolerance: float            # normalised
    budget: int
    designs: dict[str, sizing.Design]    # dtype -> design
    uniform: dict[str, UniformSizing]    # dtype -> smallest uniform table meeting it (or the best tried)
    discretisation: ErrorStats
    scheme: str                 # chosen per the YAML: "mesh" (or "uniform" when auto finds it smaller)
    bounds: dict = None         # dtype -> bound.Bound of the design: what its files claim

    def bound(self, dt: str) -> float:
        """The design's claimed maximum error: its bound over the domain."""
        return self.bounds[dt].value

    def bound_met(self, dt: str) -> bool:
        return self.bounds[dt].value <= self.tolerance
    thrusters: bool = True      # the output drives a thruster (errors in µs); else in % of range

    @property
    def title(self) -> str:
        return f"{self.controller.name}.{self.output.name}"


def resolve_tolerance(system: System, c: Controller, out: Variable, tolerance_us: float | None,
                      tolerance: float | None) -> float:
    if tolerance is not None:
        return float(tolerance)
    thrusters = sampling.drives_thrusters(system, out)
    if tolerance_us is not None:
        if not thrusters:
            from .errors import FuzzygenError

            raise FuzzygenError(f"a tolerance in us needs outputs that drive thrusters; {c.name}.{out.name} "
                                f"drives none: give --tolerance-pct or --tolerance")
        return tolerance_us / sampling.us_per_unit(system, c, out)
    t = sizing.tolerance_of(system, c, out)
    if t is not None:
        return t
    if not thrusters:
        return DEFAULT_TOLERANCE_PCT / 100.0 * (out.universe.max - out.universe.min)
    return DEFAULT_TOLERANCE_US / sampling.us_per_unit(system, c, out)


def size_uniform(c: Controller, out: Variable, tolerance: float, budget: int, dtype: str,
                 e: np.ndarray, d: np.ndarray, truth: np.ndarray) -> UniformSizing:
    """Smallest 2^k + 1 square bilinear table meeting the tolerance within the budget."""
    best = None
    slack = sizing.q15_bound(sampling.output_span(out)) if dtype == "q15" else 0.0
    for k in range(3, 11):
        n = (1 << k) + 1
        nbytes = sizing.uniform_bytes(n, n, dtype)
        if nbytes > budget:
            break
        err = sizing.uniform_error(c, out, n, e, d, truth)
        best = UniformSizing(n, nbytes, err, err + slack <= tolerance)
        if best.met:
            break
    return best or UniformSizing(0, 0, float("inf"), False)


def size_system(system: System, *, tolerance_us: float | None = None, tolerance: float | None = None,
                tolerance_pct: float | None = None,
                budget: int | None = None, dtypes: tuple[str, ...] | None = None,
                progress: Callable[[str], None] | None = None,
                orders: tuple[int, ...] = (1, 2)) -> list[SurfaceSizing]:
    """Size every output surface of ``system`` (file order).

    Each dtype tries the mesh orders in ``orders`` (1: linear, 2: quadratic triangles) and keeps
    the smallest that meets the tolerance, else the one with the smallest error.
    """
    out_list = []
    for c in system.controllers.values():
        if c.dims != 2:
            continue          # N-D tables are uniform (fuzzygen.ndtable)
        spec = c.table
        b = budget if budget is not None else (getattr(spec, "budget_bytes", None) or DEFAULT_BUDGET)
        kinds = dtypes or tuple("q15" if t == "q15" else "float32" for t in spec.dtypes)
        disc = sizing.discretisation_error(c)
        ce, cd = sizing.mesh_check_set(c)
        truth = sizing.fast_evaluate(c, ce, cd)
        for out in c.outputs:
            tol = resolve_tolerance(system, c, out, tolerance_us, tolerance)
            if tolerance_pct is not None:
                tol = tolerance_pct / 100.0 * (out.universe.max - out.universe.min)
            designs, uniform = {}, {}
            for dt in kinds:
                tries = [sizing.design_mesh(system, c, out, tol, b, dt, progress=progress, order=o,
                                            cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES if dt == "q15" else None)
                         for o in orders]
                met = [d for d in tries if d.met]
                designs[dt] = min(met, key=lambda d: d.bytes) if met else min(tries, key=lambda d: d.stats.max)
                uniform[dt] = size_uniform(c, out, tol, b, dt, ce, cd, truth[out.name])
            scheme = "mesh"
            if getattr(spec, "scheme", "mesh") == "auto" and all(
                    u.met and (not designs[dt].met or u.bytes < designs[dt].bytes) for dt, u in uniform.items()):
                scheme = "uniform"
            bounds = {dt: mesh_bound(d) for dt, d in designs.items()}
            out_list.append(SurfaceSizing(c, out, tol, b, designs, uniform, disc[out.name], scheme, bounds,
                                          sampling.drives_thrusters(system, out)))
    return out_list


def size_tables(system: System, c: Controller, progress: Callable[[str], None] | None = None
                ) -> dict[str, SurfaceSizing]:
    """The meshes of ``c``'s generated tables (table.scheme ``mesh`` / ``auto``), per output name.

    The table scheme of ``<name>_tables.c``: an order-1 (linear-triangle) mesh sized in Q15 to
    the tolerance within the budget, accepted only when its bound over the domain
    (:func:`mesh_bound`) meets the tolerance; the float32 table is the same mesh with float32
    values (one node set, so both steps interpolate the same surface). ``designs`` holds
    both ("q15", "float32"), ``bounds`` their bounds.
    """
    spec = c.table
    b = getattr(spec, "budget_bytes", None) or DEFAULT_BUDGET
    disc = sizing.discretisation_error(c)
    out_map = {}
    first: sizing.Mesh | None = None
    for out in c.outputs:
        tol = resolve_tolerance(system, c, out, None, None)

        found: list = []   # (design, its bound): each accepted mesh is bounded once

        def bounded(d: sizing.Design, tol=tol, found=found) -> bool:
            found.append((d, mesh_bound(d)))
            return found[-1][1].value <= tol

        def bound_of(d: sizing.Design, found=found):
            return next((b for x, b in found if x is d), None) or mesh_bound(d)

        d15 = None
        if first is not None:
            # the first output's nodes, if they hold this one too (a mirrored pair then shares
            # its mesh exactly, and fz_step_q15 reads one table for both)
            vals = sizing.fast_evaluate(c, *np.meshgrid(first.xb, first.yb))[out.name]
            shared = sizing.Mesh(first.xb, first.yb, vals, first.diag, sampling.output_span(out), first.order)
            d = sizing.measure(system, c, out, shared, "q15", tol)
            if d.met and bounded(d):
                d15 = d
        if d15 is None:
            d15 = sizing.design_mesh(system, c, out, tol, b, "q15", progress=progress, order=1, accept=bounded,
                                     cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
        if first is None:
            first = d15.mesh
        d32 = sizing.measure(system, c, out, d15.mesh, "float32", tol)
        designs = {"q15": d15, "float32": d32}
        bounds = {dt: bound_of(d) for dt, d in designs.items()}
        for d in designs.values():
            d.met = d.met and bounds[d.dtype].value <= tol
        out_map[out.name] = SurfaceSizing(c, out, tol, b, designs, {}, disc[out.name], "mesh", bounds,
                                          sampling.drives_thrusters(system, out))
    return out_map


# ----------------------------------------------------------------------------------------
# Report lines (CLI and banner)
# ----------------------------------------------------------------------------------------

def report_lines(system: System, sized: list[SurfaceSizing]) -> list[str]:
    head = (f"{'surface':<20} {'dtype':<7} {'scheme':<6} {'grid':>7} {'bytes':>7}  {'max':>9} {'rms':>9} "
            f"{'p99.9':>9}  {'% range':>7}  {'max us':>7} {'us@span':>7}  {'bound':>9}  {'tol us':>6}  {'ref disc.':>9}  "
            f"{'uniform':>13} {'time':>5}")
    lines = [head, "-" * len(head)]
    for s in sized:
        us = s.thrusters
        for dt, d in s.designs.items():
            u = s.uniform[dt]
            uni = f"{u.points}^2 {u.bytes}B" if u.met else f">{u.points}^2"
            flag = "" if d.met and s.bound_met(dt) else "  NOT MET" if not d.met else "  NOT MET (bound)"
            lines.append(
                f"{s.title:<20} {dt:<7} {d.scheme:<6} {f'{d.points[0]}x{d.points[1]}':>7} {d.bytes:>7}  "
                f"{d.stats.max:9.3g} {d.stats.rms:9.3g} {d.stats.p999:9.3g}  "
                f"{sampling.percent_of_range(s.output, d.stats.max):7.3g}  "
                + (f"{d.stats.max * d.us_per_unit:7.3f} {d.stats.max * d.us_per_unit_span:7.3f}  "
                   f"{s.bound(dt) * d.us_per_unit:6.3f} us  "
                   f"{s.tolerance * d.us_per_unit:6.3g}  " if us else
                   f"{'-':>7} {'-':>7}  {sampling.percent_of_range(s.output, s.bound(dt)):7.3g} %  {'-':>6}  ")
                + f"{s.discretisation.max:9.3g}  {uni:>13} {d.seconds:4.1f}s{flag}")
    return lines


# ----------------------------------------------------------------------------------------
# C sources
# ----------------------------------------------------------------------------------------

def _with_unit(s: SurfaceSizing, value: float, us_per_unit: float) -> str:
    if s.thrusters:
        return f"{value:.3g} ({value * us_per_unit:.3g} us)"
    return f"{value:.3g} ({sampling.percent_of_range(s.output, value):.3g} % of range)"


def _ints(values, per_line: int) -> list[str]:
    return _rows([str(int(v)) for v in values], per_line)


def _q15_mesh_view(m, ax, ay, bits) -> dict:
    """The table ABI 4 fields of a Q15 mesh (fz_mesh.h): interval records, uint8 maps, the
    separable diagonal halves (else the bitmap) and the flags of the AVR fast path."""
    halves = sizing.diag_halves(m.diag)
    nx, ny = m.shape
    fast = (m.order == 1 and halves is not None and ax.map_stored and ay.map_stored and ax.exact_map
            and ay.exact_map and nx <= 255 and nx * ny <= 32768)
    hx, hy = halves if halves is not None else (np.zeros(ax.start.size, bool), np.zeros(ay.start.size, bool))

    def segs(a, h, step):
        off = (np.arange(a.start.size, dtype=np.int64) * step if fast else np.zeros(a.start.size, np.int64))
        off = off | (h.astype(np.int64) << 15)
        items = [f"{{{int(st)}u, {int(pm)}u, {int(o)}u, {int(r)}u}}"
                 for st, pm, o, r in zip(a.start, a.pmul, off, a.recip_c)]
        return _rows(items, 6)

    def mmul(a):
        return (1 << (a.mbits - 1)) if a.mbits <= 8 else (1 << (a.mbits - 8))

    flags = (0x80 | (0x01 if ax.mbits > 8 else 0) | (0x02 if ay.mbits > 8 else 0)) if fast else 0
    return {"mbits_x": ax.mbits, "mbits_y": ay.mbits, "fast": flags,
            "x_mmul": mmul(ax) if fast else 0, "y_mmul": mmul(ay) if fast else 0,
            "x_seg_n": ax.start.size, "y_seg_n": ay.start.size, "x_seg": segs(ax, hx, 1), "y_seg": segs(ay, hy, nx),
            "x_map_n": ax.map.size if ax.map_stored else 0, "y_map_n": ay.map.size if ay.map_stored else 0,
            "x_map": ", ".join(str(int(v)) for v in ax.map), "y_map": ", ".join(str(int(v)) for v in ay.map),
            "diag_stored": halves is None}


def _surface_view(prefix: str, s: SurfaceSizing, dt: str) -> dict:
    d = s.designs[dt]
    m = d.mesh
    c = s.controller
    nx, ny = m.shape
    sym = f"fz_{prefix}_{d.name}_mesh_{'q15' if dt == 'q15' else 'f32'}"
    bits = m.diag_bits()
    view = {
        "title": s.title, "dtype": dt, "symbol": sym, "macro": sym.upper(),
        "surface_symbol": f"fz_{prefix}_{d.name}",
        "ctype": "fz_mesh_q15_t" if dt == "q15" else "fz_mesh_f32_t",
        "nx": nx, "ny": ny, "count": nx * ny, "bytes": d.bytes, "met": d.met and s.bound_met(dt),
        "err": f"{_with_unit(s, s.bound(dt), d.us_per_unit)}; check-set max {_with_unit(s, d.stats.max, d.us_per_unit)}",
        "tol": _with_unit(s, s.tolerance, d.us_per_unit),
        "max_err": c_float(_up6(s.bound(dt))), "tol_c": c_float(s.tolerance),
        "x_name": c.error.name, "y_name": c.rate.name, "span": f"{m.span:g}",
        "x_min": c_float(m.xb[0]), "x_max": c_float(m.xb[-1]), "y_min": c_float(m.yb[0]), "y_max": c_float(m.yb[-1]),
        "diag_n": bits.size, "diag": _ints(bits, 16),
    }
    ax = sizing.q15_axis(m.ex, c.error)
    ay = sizing.q15_axis(m.ey, c.rate)
    view.update({"order": m.order, "n_ex": m.ex.size, "n_ey": m.ey.size})
    if dt == "q15":
        view.update(_q15_mesh_view(m, ax, ay, bits))
        view.update({
            "qscale_x": c_float(sampling.q15_input_scale(c.error)), "qscale_y": c_float(sampling.q15_input_scale(c.rate)),
            "lsb": c_float(m.span / sampling.Q15_ONE),
            "data": _ints(sampling.to_q15(m.values, m.span).ravel(), 12),
        })
    else:
        fx = sizing.f32_axis_map(m.ex, c.error)
        fy = sizing.f32_axis_map(m.ey, c.rate)
        view.update({"mbits_x": fx[1], "mbits_y": fy[1], "x_map_n": fx[0].size, "y_map_n": fy[0].size,
                     "x_map": ", ".join(str(int(v)) for v in fx[0]), "y_map": ", ".join(str(int(v)) for v in fy[0])})
        ax = sizing.Q15Axis(ax.start, ax.recip, ax.shift, fx[0], fx[1])
        ay = sizing.Q15Axis(ay.start, ay.recip, ay.shift, fy[0], fy[1])
        xn, yn = m.ex.astype(np.float32), m.ey.astype(np.float32)
        xi = (np.float32(1.0) / np.diff(xn)).astype(np.float32)
        yi = (np.float32(1.0) / np.diff(yn)).astype(np.float32)
        view.update({
            "x_node": _rows([c_float(v) for v in xn], 8), "y_node": _rows([c_float(v) for v in yn], 8),
            "x_inv": _rows([c_float(v) for v in xi], 8), "y_inv": _rows([c_float(v) for v in yi], 8),
            "mscale_x": c_float((1 << ax.mbits) / (m.xb[-1] - m.xb[0])),
            "mscale_y": c_float((1 << ay.mbits) / (m.yb[-1] - m.yb[0])),
            "data": _rows([c_float(v) for v in m.values.astype(np.float32).ravel()], 8),
        })
    return view


def render(system: System, sized: list[SurfaceSizing]) -> dict[str, str]:
    """``{<name>_mesh.h: ..., <name>_mesh.c: ...}`` for the sized surfaces (pure)."""
    prefix = system.name.lower()
    header = f"{prefix}_mesh.h"
    surfaces = [_surface_view(prefix, s, dt) for s in sized for dt in s.designs]
    base = {"version": __version__, "source": limits.safe_text(system.basename), "sha256": system.sha256,
            "error_table": [line.rstrip() for line in report_lines(system, sized)], "surfaces": surfaces,
            "header": header, "guard": f"FZ_GEN_{prefix.upper()}_MESH_H"}
    env = _env()
    return {name: env.get_template(t).render(file=name, **base)
            for name, t in ((header, "mesh.h.j2"), (f"{prefix}_mesh.c", "mesh.c.j2"))}


# ----------------------------------------------------------------------------------------
# cffi bindings
# ----------------------------------------------------------------------------------------

CDEF = r"""
typedef struct { uint16_t nx; uint16_t ny; uint8_t mbits_x; uint8_t mbits_y; uint8_t order;
    float x_min; float x_max; float y_min; float y_max; float x_mscale; float y_mscale; const float *x_node; const float *x_inv;
    const float *y_node; const float *y_inv; const uint16_t *x_map; const uint16_t *y_map;
    const uint8_t *diag; const float *data; } fz_mesh_f32_t;
typedef struct { uint16_t start; uint16_t pmul; uint16_t off; uint16_t recip; } fz_mesh_seg_q15_t;
typedef struct { uint8_t fast; uint8_t x_mmul; uint8_t y_mmul; const uint8_t *x_map; const fz_mesh_seg_q15_t *x_seg;
    const uint8_t *y_map; const fz_mesh_seg_q15_t *y_seg; const int16_t *data;
    uint16_t nx; uint16_t ny; uint8_t mbits_x; uint8_t mbits_y; uint8_t order;
    float x_min; float x_max; float y_min; float y_max; float x_qscale; float y_qscale; float out_lsb;
    const uint8_t *diag; } fz_mesh_q15_t;
float fz_mesh_lookup_f32(const fz_mesh_f32_t *m, float x, float y);
int16_t fz_mesh_lookup_q15(const fz_mesh_q15_t *m, int16_t x, int16_t y);
float fz_mesh_eval_f32(const fz_mesh_f32_t *m, float x, float y);
float fz_mesh_eval_q15(const fz_mesh_q15_t *m, float x, float y);
int16_t fz_input_q15(float x, float lo, float hi, float qscale);
void fzpy_mesh_eval_f32_n(const fz_mesh_f32_t *m, const float *x, const float *y, float *out, uint32_t n);
void fzpy_mesh_eval_q15_n(const fz_mesh_q15_t *m, const float *x, const float *y, float *out, uint32_t n);
"""

_HELPERS = r"""
void fzpy_mesh_eval_f32_n(const fz_mesh_f32_t *m, const float *x, const float *y, float *out, uint32_t n)
{ uint32_t k; for (k = 0; k < n; ++k) { out[k] = fz_mesh_eval_f32(m, x[k], y[k]); } }
void fzpy_mesh_eval_q15_n(const fz_mesh_q15_t *m, const float *x, const float *y, float *out, uint32_t n)
{ uint32_t k; for (k = 0; k < n; ++k) { out[k] = fz_mesh_eval_q15(m, x[k], y[k]); } }
"""


def load(generated_c: str | Path, *, extra_source: str = "", extra_cdef: str = "", tag: str = "",
         table_format: str | None = None):
    """Build (if needed) and import cffi bindings of fz_mesh.c + fz_table.c + a generated mesh source.

    ``lib.fzpy_<symbol>()`` returns the address of each generated mesh. ``extra_source`` /
    ``extra_cdef`` add C functions (the benchmark's timing loops). ``table_format`` "mesh_q15" /
    "mesh_f32" builds with FZ_TABLE_FORMAT = FZ_FORMAT_MESH_Q15 / _F32 and binds the build's
    surfaces and ``fz_surface_eval`` (the path fz_step.c takes).
    """
    import re

    from .cbind import build, firmware_dir

    fw = firmware_dir()
    gen = Path(generated_c).resolve()
    header = gen.with_suffix(".h")
    text = header.read_text(encoding="utf-8")
    symbols = re.findall(r"^extern const (fz_mesh_\w+_t) (\w+);$", text, flags=re.M)
    cflags = ["-std=c99", "-O2"]
    fmt_cdef = ""
    if table_format is not None:
        fmt = {"mesh_f32": (3, "fz_mesh_f32_t"), "mesh_q15": (4, "fz_mesh_q15_t")}[table_format]
        cflags.append(f"-DFZ_TABLE_FORMAT={fmt[0]}")
        fmt_cdef = (f"typedef {fmt[1]} fz_surface_t;\n"
                    "float fz_surface_eval(const fz_surface_t *s, float x, float y);\n")
        symbols += [("fz_surface_t", n) for n in re.findall(r"^extern const fz_surface_t (\w+);$", text, flags=re.M)]
        tag = f"{tag}_{table_format}"
    cdef = CDEF + fmt_cdef + extra_cdef + "".join(f"const {t} *fzpy_{n}(void);\n" for t, n in symbols)
    src = (f'#include "fz_mesh.h"\n#include "{header.name}"\n' + _HELPERS + extra_source
           + "".join(f"static const {t} *fzpy_{n}(void) {{ return &{n}; }}\n" for t, n in symbols))
    sources = [fw / "src" / "fz_mesh.c", fw / "src" / "fz_table.c", gen]
    return build(f"_fzmesh_{gen.stem}{('_' + tag) if tag else ''}", cdef, src, sources, cflags=cflags,
                 include_dirs=[fw / "include", header.parent], file=gen, what="the mesh bindings",
                 hash_files=[header, *sorted((fw / "include").glob("*.h"))])


def c_eval(ffi, lib, symbol: str, dtype: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Evaluate a generated mesh in C over arrays of normalised inputs (float32 in, float64 out)."""
    xs = np.ascontiguousarray(x, dtype=np.float32)
    ys = np.ascontiguousarray(y, dtype=np.float32)
    out = np.empty(xs.size, dtype=np.float32)
    fn = lib.fzpy_mesh_eval_q15_n if dtype == "q15" else lib.fzpy_mesh_eval_f32_n
    fn(getattr(lib, f"fzpy_{symbol}")(), ffi.cast("const float *", xs.ctypes.data),
       ffi.cast("const float *", ys.ctypes.data), ffi.cast("float *", out.ctypes.data), xs.size)
    return out.astype(np.float64)


def symbol_of(system: System, s: SurfaceSizing, dtype: str) -> str:
    return f"fz_{system.name.lower()}_{s.designs[dtype].name}_mesh_{'q15' if dtype == 'q15' else 'f32'}"


__all__ = ["size_system", "render", "load", "c_eval", "report_lines", "SurfaceSizing"]


def mesh_bound(d: sizing.Design) -> "bound.Bound":
    """Sup |C mesh lookup - reference| over the domain (:mod:`fuzzygen.bound`): the exact
    interpolation of the stored node values against the reference, by branch and bound on the
    mesh's own nodes, plus the C arithmetic (:func:`fuzzygen.sizing.q15_slack` / ``f32_slack``)."""
    from . import bound

    m, c = d.mesh, d.controller
    if d.dtype == "q15":
        vals = sampling.to_q15(m.values, m.span).astype(np.float64) * (m.span / sampling.Q15_ONE)
        rho = sizing.q15_slack(m)

        def interp(x, y):
            return sizing.interp_any(m.order, m.xb, m.yb, vals, m.diag, x, y)
    else:
        rho = sizing.f32_slack(m)

        def interp(x, y):
            return sizing.mesh_lookup_f32(m, x, y)
    name = d.output.name
    return bound.search(c, {name: interp}, sizing.fast_evaluate, (m.xb, m.yb), rho={name: rho})[name]
