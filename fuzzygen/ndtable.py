"""Tables of controllers with 1, 3 or 4 inputs: sampling, the Python mirrors of the C lookups
(``firmware/src/fz_ndtable.c``), error bounds, measurement and sizing.

A table on d axes is a uniform grid over the input universes, stored with the first input
fastest (``values[i_{d-1}, ..., i_0]`` in numpy's C order); the lookups are multilinear. Two-input
controllers keep their bilinear tables (:mod:`fuzzygen.sampling`, ``fz_table.h``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from . import reference
from .model import Controller, Variable
from .sampling import Q15_ONE, ErrorStats, input_to_q15

U32 = 2.0 ** -24   # float32 unit roundoff


def axes(controller: Controller, points: tuple[int, ...] | None = None) -> list[np.ndarray]:
    """Grid coordinates of each axis (the inputs' universes)."""
    pts = points or controller.table.points
    return [np.linspace(v.universe.min, v.universe.max, n) for v, n in zip(controller.inputs, pts)]


def sample(controller: Controller, points: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """The reference (exact evaluator) on the grid: output -> array shaped (n_{d-1}, ..., n_0)."""
    ax = axes(controller, points)
    mesh = np.meshgrid(*ax[::-1], indexing="ij")          # last input slowest
    names = [v.name for v in controller.inputs][::-1]
    vals = reference.evaluate_fast_at(controller, dict(zip(names, mesh)))
    return {k: np.asarray(v, dtype=np.float64) for k, v in vals.items()}


def _cells(table: np.ndarray, lo, hi, x: list[np.ndarray]):
    """Per axis (first input first): cell index and fraction, float64, clamped like the C."""
    d = table.ndim
    out = []
    for k in range(d):
        n = table.shape[d - 1 - k]
        xi = np.clip(np.asarray(x[k], dtype=np.float64), lo[k], hi[k])
        f = (xi - lo[k]) * ((n - 1) / (hi[k] - lo[k]))
        i = np.minimum(np.floor(f).astype(np.int64), n - 2)
        out.append((i, f - i))
    return out


def lookup(table: np.ndarray, lo, hi, x: list[np.ndarray]) -> np.ndarray:
    """Exact (float64) multilinear lookup; ``x`` one array per input, first input first."""
    t = np.asarray(table, dtype=np.float64)
    d = t.ndim
    cells = _cells(t, lo, hi, x)
    bad = np.zeros(np.broadcast(*x).shape, dtype=bool)
    for xi in x:
        bad |= np.isnan(xi)
    acc = 0.0
    for corner in range(1 << d):
        w = 1.0
        idx = []
        for k in range(d):
            i, f = cells[k]
            bit = (corner >> k) & 1
            w = w * (f if bit else 1.0 - f)
            idx.append(i + bit)
        acc = acc + w * t[tuple(idx[::-1])]
    return np.where(bad, 0.0, acc)


def f32_fields(controller: Controller, shape: tuple[int, ...]) -> dict:
    """``lo``, ``hi``, ``scale`` of ``fz_ndtable_f32_t`` as the float32 the C stores."""
    lo = [float(np.float32(v.universe.min)) for v in controller.inputs]
    hi = [float(np.float32(v.universe.max)) for v in controller.inputs]
    n = shape[::-1]
    scale = [float(np.float32((n[k] - 1) / (np.float32(hi[k]) - np.float32(lo[k])))) for k in range(len(lo))]
    return {"lo": lo, "hi": hi, "scale": scale}


def f32_bound(table: np.ndarray) -> float:
    """Worst-case |C float32 lookup - float64 :func:`lookup`| of the same float32 table.

    With u = 2^-24, N = cells along the longest axis, D the largest neighbour difference,
    M = max |table| and d axes: per axis the position ``(x - lo) * scale`` carries the rounding
    of x - lo, of the stored scale and of the product (3 relative errors of a value <= N) and the
    float32 lo / hi / scale themselves (the axis the C sees differs from the float64 one by the
    same order), <= (4 N + 1) u cells, moving the interpolant by <= D each: d (4 N + 1) u D; the
    fraction f - i is exact. Each of the d reduction stages computes (1 - t) a + t b with 4
    roundings of values <= M: 4 d u M. Returns ``u * (d (4 N + 1) D + 4 d M)``.
    """
    t = np.asarray(table, dtype=np.float64)
    d = t.ndim
    diff = max(float(np.max(np.abs(np.diff(t, axis=a)))) for a in range(d))
    n = max(t.shape) - 1
    return U32 * (d * (4 * n + 1) * diff + 4 * d * float(np.max(np.abs(t))))


def q15_shifts(shape: tuple[int, ...]) -> list[int]:
    """``shift`` per axis (first input first): 16 - k for n = 2^k + 1."""
    out = []
    for n in shape[::-1]:
        k = (n - 1).bit_length() - 1
        if n < 3 or (1 << k) + 1 != n:
            raise ValueError(f"a Q15 axis needs 2^k + 1 points, got {n}")
        out.append(16 - k)
    return out


def lookup_q15(table_q15: np.ndarray, q: list[np.ndarray]) -> np.ndarray:
    """Bit-exact mirror of ``fz_ndlookup_q15``: Q15 inputs (first input first) -> Q15 output."""
    t = np.asarray(table_q15, dtype=np.int64) + Q15_ONE
    d = t.ndim
    shifts = q15_shifts(t.shape)
    us = [np.asarray(qi, dtype=np.int64) + Q15_ONE for qi in q]
    idx = [u >> s for u, s in zip(us, shifts)]
    fr = [u & ((1 << s) - 1) for u, s in zip(us, shifts)]
    shape = np.broadcast(*us).shape
    vals = [np.broadcast_to(t[tuple((idx[k] + ((c >> k) & 1)) for k in range(d))[::-1]], shape)
            for c in range(1 << d)]
    for k in range(d):
        s, f = shifts[k], fr[k]
        g = (1 << s) - f
        half = 1 << (s - 1)
        vals = [(vals[2 * c] * g + vals[2 * c + 1] * f + half) >> s for c in range(len(vals) // 2)]
    return vals[0] - Q15_ONE


def q15_map(out: Variable) -> tuple[float, float]:
    """(offset, lsb) of an output's Q15 values: value = offset + q * lsb, with the zero point in the
    middle of the universe and full scale its half range, so any range keeps 16 bits of resolution
    (the two-input tables scale by max |edge| instead, :func:`fuzzygen.sampling.output_span`).
    Both are float32, as the generated C stores them."""
    lo, hi = out.universe.min, out.universe.max
    return float(np.float32((lo + hi) / 2)), float(np.float32((hi - lo) / 2 / Q15_ONE))


def table_q15(table: np.ndarray, out: Variable) -> np.ndarray:
    """The Q15 table of an output: round((value - offset) / lsb), saturated."""
    off, lsb = q15_map(out)
    q = np.floor((np.asarray(table, dtype=float) - off) / lsb + 0.5)
    return np.clip(q, -Q15_ONE, Q15_ONE - 1).astype(np.int16)


def inputs_q15(controller: Controller, x: list[np.ndarray]) -> list[np.ndarray]:
    """Normalised inputs -> Q15 axis positions, as ``fz_input_q15`` maps them."""
    return [input_to_q15(xi, v) for xi, v in zip(x, controller.inputs)]


def eval_q15(controller: Controller, table: np.ndarray, out: Variable, x: list[np.ndarray]) -> np.ndarray:
    """The Q15 path in output units: quantised table, Q15 inputs, mirror lookup, times 1 LSB."""
    off, lsb = q15_map(out)
    q = lookup_q15(table_q15(table, out), inputs_q15(controller, x))
    return (np.float32(off) + q.astype(np.float32) * np.float32(lsb)).astype(np.float64)


# ----------------------------------------------------------------------------------------
# Check set, measurement, sizing
# ----------------------------------------------------------------------------------------

def check_set(controller: Controller, n: int | None = None, points: tuple[int, ...] | None = None) -> list[np.ndarray]:
    """Deterministic check points: uniform random ones, the table's cell centres (up to 4,096
    of them) and points on every breakpoint of every input (the others random)."""
    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(
        f"fuzzygen-ndcheck:{controller.name}".encode()).digest()[:8], "little"))
    ins = controller.inputs
    n = n or controller.table.check_points
    cols = [[rng.uniform(v.universe.min, v.universe.max, n)] for v in ins]
    ax = axes(controller, points)
    centres = [(a[:-1] + a[1:]) / 2 for a in ax]
    mesh = np.meshgrid(*centres, indexing="ij")
    pick = rng.permutation(mesh[0].size)[:4096]
    for k in range(len(ins)):
        cols[k].append(mesh[k].ravel()[pick])
    for k, v in enumerate(ins):
        bps = [b for t in v.terms for b in t.mf.breakpoints() if v.universe.min <= b <= v.universe.max]
        for b in bps:
            for j, w in enumerate(ins):
                cols[j].append(np.full(16, b) if j == k else rng.uniform(w.universe.min, w.universe.max, 16))
    return [np.concatenate(c) for c in cols]


@dataclass(frozen=True)
class NdReport:
    output: Variable
    points: tuple[int, ...]
    f32: ErrorStats            # float64 lookup of the float32 table vs the reference
    q15: ErrorStats            # bit-exact Q15 path vs the reference

    @property
    def bytes_f32(self) -> int:
        return 4 * int(np.prod(self.points))

    @property
    def bytes_q15(self) -> int:
        return 2 * int(np.prod(self.points))


def measure(controller: Controller, points: tuple[int, ...] | None = None,
            check: list[np.ndarray] | None = None, truth: dict | None = None) -> list[NdReport]:
    """Errors of the float32 and Q15 tables of every output on the check set."""
    pts = tuple(points or controller.table.points)
    check = check if check is not None else check_set(controller, points=pts)
    if truth is None:
        truth = reference.evaluate_fast_at(controller, {v.name: c for v, c in zip(controller.inputs, check)})
    tabs = sample(controller, pts)
    lo = [v.universe.min for v in controller.inputs]
    hi = [v.universe.max for v in controller.inputs]
    out = []
    for o in controller.outputs:
        t32 = tabs[o.name].astype(np.float32)
        e32 = lookup(t32, lo, hi, check) - truth[o.name]
        eq = eval_q15(controller, tabs[o.name], o, check) - truth[o.name]
        out.append(NdReport(o, pts, ErrorStats.of(e32), ErrorStats.of(eq)))
    return out


def size_for(controller: Controller, percent: float, max_k: int = 8, dtype: str = "q15") -> tuple[int, int, float]:
    """The smallest table with 2^k + 1 points on every axis whose max error (``dtype``) is within
    ``percent`` of each output's range on the check set: (points per axis, bytes, worst % reached).
    ``(0, 0, best %)`` if none up to 2^max_k + 1."""
    ins = controller.inputs
    best = float("inf")
    for k in range(1, max_k + 1):
        n = (1 << k) + 1
        pts = (n,) * len(ins)
        if n ** len(ins) > 4_000_000:
            break
        check = check_set(controller, points=pts)
        reps = measure(controller, pts, check)
        worst = max(100.0 * max(r.f32.max if dtype == "float32" else r.q15.max, 0.0)
                    / (r.output.universe.max - r.output.universe.min) for r in reps)
        best = min(best, worst)
        if worst <= percent:
            per = 4 if dtype == "float32" else 2
            return n, per * n ** len(ins) * len(controller.outputs), worst
    return 0, 0, best


@dataclass
class NdSizing:
    """What :func:`size_to_tolerance` chose for one controller."""

    points: tuple[int, ...]           # per axis, first input first
    met: bool                         # every output within its tolerance on the check set
    worst: dict[str, float]           # per output: largest check-set error / tolerance
    bytes: int                        # per output table, of the widest dtype the spec asks for
    tried: int                        # tables sampled and measured


def size_to_tolerance(system, controller: Controller, budget: int | None = None) -> NdSizing:
    """Points per axis (each 2^k + 1) for a controller of 1, 3 or 4 inputs with ``table.tolerance``:
    greedy, from 3 points per axis, doubling the cells of the axis (or of every axis at once)
    whose refinement lowers the worst error / tolerance most (where none does, the 99.9th
    percentile), while one output's table stays within ``budget`` bytes
    (``table.budget_bytes``, else :data:`fuzzygen.meshgen.DEFAULT_BUDGET`). Errors are the largest
    on each table's check set (:func:`check_set`), in the spec's dtypes: a sampled maximum, not a
    bound. Returns the first table that meets every tolerance or, when no refinement fits the
    budget, the best one reached."""
    from .meshgen import DEFAULT_BUDGET
    from .sizing import tolerance_of

    spec = controller.table
    tol = {o.name: tolerance_of(system, controller, o) for o in controller.outputs}
    per = 4 if "float32" in spec.dtypes else 2
    budget = budget or spec.budget_bytes or DEFAULT_BUDGET
    tried = 0

    def score(pts):
        nonlocal tried
        tried += 1
        reps = measure(controller, pts)
        worst, p999 = {}, 0.0
        for r in reps:
            stats = [st for dt, st in (("float32", r.f32), ("q15", r.q15)) if dt in spec.dtypes]
            worst[r.output.name] = max(st.max for st in stats) / tol[r.output.name]
            p999 = max(p999, max(st.p999 for st in stats) / tol[r.output.name])
        return worst, p999

    def fits(pts):
        return per * int(np.prod(pts)) <= budget

    pts = (3,) * controller.dims
    if not fits(pts):
        from .errors import FuzzygenError

        raise FuzzygenError(f"budget_bytes {budget} is below the smallest table of {controller.dims} inputs "
                            f"({per * 3 ** controller.dims} bytes: 3 points per axis)",
                            file=controller.source or None, line=spec.line or None,
                            field=f"controllers.{controller.name}.table.budget_bytes")
    worst, _ = score(pts)
    best = (max(worst.values()), pts, worst)
    while max(worst.values()) > 1.0:
        cur = max(worst.values())
        cands = []
        steps = [tuple(2 * (n - 1) + 1 if i == k else n for i, n in enumerate(pts)) for k in range(controller.dims)]
        if controller.dims > 1:
            steps.append(tuple(2 * (n - 1) + 1 for n in pts))       # every axis at once
        for nxt in steps:
            if fits(nxt):
                w, p999 = score(nxt)
                m = max(w.values())
                # a step that lowers the largest error first; where none does (one steep spot
                # holds it), the one that lowers the 99.9th percentile most
                cands.append((min(m, cur) if m < 0.999 * cur else cur, p999, int(np.prod(nxt)), nxt, w))
        if not cands:
            break
        pts, worst = min(cands)[3:]
        if max(worst.values()) < best[0]:
            best = (max(worst.values()), pts, worst)
    met = best[0] <= 1.0
    return NdSizing(best[1], met, best[2], per * int(np.prod(best[1])), tried)


# ----------------------------------------------------------------------------------------
# cffi bindings over fz_ndtable.c (tests)
# ----------------------------------------------------------------------------------------

_CDEF = """
typedef struct { uint8_t dims; uint16_t n[4]; float lo[4]; float hi[4]; float scale[4];
                 const float *data; } fz_ndtable_f32_t;
typedef struct { uint8_t dims; uint16_t n[4]; uint8_t shift[4]; const int16_t *data; } fz_ndtable_q15_t;
float fz_ndlookup_f32(const fz_ndtable_f32_t *t, const float x[]);
int16_t fz_ndlookup_q15(const fz_ndtable_q15_t *t, const int16_t q[]);
int16_t fz_input_q15(float x, float lo, float hi, float qscale);
"""


def load_c():
    """(ffi, lib) over ``firmware/src/fz_ndtable.c`` and ``fz_table.c`` (cached like
    :func:`fuzzygen.cbind.build`; the Makefile's -Werror build is checked by the tests)."""
    from .cbind import build, firmware_dir

    fw = firmware_dir()
    srcs = [fw / "src" / "fz_ndtable.c", fw / "src" / "fz_table.c", fw / "src" / "fz_mesh.c"]
    return build("_fz_nd", _CDEF, '#include "fz_ndtable.h"', srcs, cflags=["-std=c99", "-O2", "-DFZ_TABLE_FORMAT=1"],
                 include_dirs=[fw / "include"], hash_files=[fw / "include" / "fz_ndtable.h",
                                                           fw / "include" / "fz_table.h"],
                 what="the N-D table bindings")


class CTable:
    """One output's N-D table in C (float32 and Q15), for tests: ``f32(x)`` and ``q15(q)``."""

    def __init__(self, controller: Controller, table: np.ndarray, out: Variable) -> None:
        self.ffi, self.lib = ffi, lib = load_c()
        d = table.ndim
        n = list(table.shape[::-1]) + [1] * (4 - d)
        self._f32 = np.ascontiguousarray(table.astype(np.float32).ravel())
        self._q15 = np.ascontiguousarray(table_q15(table, out).ravel())
        fields = f32_fields(controller, table.shape)
        self.tf = ffi.new("fz_ndtable_f32_t *")
        self.tf.dims = d
        for k in range(4):
            self.tf.n[k] = n[k]
            self.tf.lo[k] = fields["lo"][k] if k < d else 0.0
            self.tf.hi[k] = fields["hi"][k] if k < d else 1.0
            self.tf.scale[k] = fields["scale"][k] if k < d else 1.0
        self.tf.data = ffi.cast("const float *", ffi.from_buffer(self._f32))
        self.tq = ffi.new("fz_ndtable_q15_t *")
        self.tq.dims = d
        sh = q15_shifts(table.shape) + [1] * (4 - d)
        for k in range(4):
            self.tq.n[k] = n[k]
            self.tq.shift[k] = sh[k]
        self.tq.data = ffi.cast("const int16_t *", ffi.from_buffer(self._q15))
        self.dims = d

    def f32(self, x: list[np.ndarray]) -> np.ndarray:
        pts = np.ascontiguousarray(np.stack([np.asarray(xi, dtype=np.float32) for xi in x], axis=1))
        buf = self.ffi.new("float[4]")
        out = np.empty(pts.shape[0], dtype=np.float32)
        for i, row in enumerate(pts):
            for k in range(self.dims):
                buf[k] = float(row[k])
            out[i] = self.lib.fz_ndlookup_f32(self.tf, buf)
        return out

    def q15(self, q: list[np.ndarray]) -> np.ndarray:
        pts = np.stack([np.asarray(qi, dtype=np.int64) for qi in q], axis=1)
        buf = self.ffi.new("int16_t[4]")
        out = np.empty(pts.shape[0], dtype=np.int64)
        for i, row in enumerate(pts):
            for k in range(self.dims):
                buf[k] = int(row[k])
            out[i] = self.lib.fz_ndlookup_q15(self.tq, buf)
        return out


# ----------------------------------------------------------------------------------------
# C sources (fuzzygen generate, for controllers of 1, 3 or 4 inputs)
# ----------------------------------------------------------------------------------------

def _floats(values, per_line: int = 8) -> list[str]:
    from .codegen import _rows, c_float

    return _rows([c_float(v) for v in values], per_line)


def _ints(values, per_line: int = 12) -> list[str]:
    from .codegen import _rows

    return _rows([str(int(v)) for v in values], per_line)


def render(system, controllers: list[Controller],
           points: dict[str, tuple[int, ...]] | None = None) -> tuple[dict[str, str], list[str]]:
    """``<name>_nd.h`` / ``<name>_nd.c`` (pure) and one summary line per output: every output of
    ``controllers`` as an ``fz_ndtable_f32_t`` and an ``fz_ndtable_q15_t``, with the measured
    errors (check set: :func:`check_set`) in the banner and per-table macros. ``points``: per
    controller name, the points per axis (:func:`size_to_tolerance`) instead of ``table.points``."""
    from . import __version__
    from .codegen import c_float

    prefix = system.name.lower()
    P = f"FZ_{prefix.upper()}"
    h_name, c_name = f"{prefix}_nd.h", f"{prefix}_nd.c"
    banner = [f"/* {{file}}: generated by fuzzygen {__version__} from {system.basename}",
              f" * (sha256 of the canonical YAML {system.sha256}). Do not edit: regenerate.",
              " * Multilinear tables of controllers with 1, 3 or 4 inputs (fz_ndtable.h); errors are",
              " * max |table lookup - scikit-fuzzy reference| on each controller's check set, in output",
              " * units and % of the output range: sampled maxima, not bounds over the domain. */"]
    h = [b.format(file=h_name) for b in banner] + [
        f"#ifndef {P}_ND_H", f"#define {P}_ND_H", "", '#include "fz_ndtable.h"', ""]
    c = [b.format(file=c_name) for b in banner] + [f'#include "{h_name}"', ""]
    lines = []
    for ctrl in controllers:
        pts = tuple((points or {}).get(ctrl.name) or ctrl.table.points)
        tabs = sample(ctrl, pts)
        reports = {r.output.name: r for r in measure(ctrl, pts)}
        fields = f32_fields(ctrl, pts[::-1])
        d = ctrl.dims
        n4 = list(pts) + [1] * (4 - d)
        for o in ctrl.outputs:
            r = reports[o.name]
            rng = o.universe.max - o.universe.min
            base = f"fz_{prefix}_{ctrl.name}_{o.name}".lower()
            M = base.upper()
            t = tabs[o.name]
            f32 = t.astype(np.float32)
            bound = f32_bound(f32)
            err = (f"float32 {r.f32.max:.3g} ({100 * r.f32.max / rng:.3g} % of range), "
                   f"Q15 {r.q15.max:.3g} ({100 * r.q15.max / rng:.3g} % of range)")
            lines.append(f"{ctrl.name}.{o.name}: {'x'.join(map(str, pts))} table, max error {err}")
            axes_txt = ", ".join(f"{v.name} [{v.universe.min:g}, {v.universe.max:g}]" for v in ctrl.inputs)
            h += [f"/* {ctrl.name}.{o.name}: {' x '.join(map(str, pts))} points over {axes_txt} (first fastest);",
                  f" * {r.f32.points} check points; max error {err};",
                  f" * {4 * f32.size} bytes as float32, {2 * f32.size} as Q15. */",
                  f"extern const fz_ndtable_f32_t {base}_f32;",
                  f"extern const fz_ndtable_q15_t {base}_q15;",
                  f"#define {M}_MAX_ERR_F32 {c_float(r.f32.max)}",
                  f"#define {M}_MAX_ERR_Q15 {c_float(r.q15.max)}",
                  f"#define {M}_F32_LOOKUP_BOUND {c_float(bound)}",
                  f"#define {M}_Q15_OUT_OFFSET {c_float(q15_map(o)[0])} /* output = offset + q * lsb */",
                  f"#define {M}_Q15_OUT_LSB {c_float(q15_map(o)[1])}", ""]
            for k, v in enumerate(ctrl.inputs):
                h.append(f"#define {M}_IN{k}_QSCALE {c_float(65536.0 / (v.universe.max - v.universe.min))} "
                         f"/* fz_input_q15({v.name}, min, max, qscale) */")
            h.append("")
            c += [f"static const float {base}_f32_data[{f32.size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _floats(f32.ravel())]
            c += ["};", "",
                  f"const fz_ndtable_f32_t {base}_f32 = {{",
                  f"    {d}, {{{', '.join(map(str, n4))}}},",
                  f"    {{{', '.join(c_float(v) for v in fields['lo'] + [0.0] * (4 - d))}}},",
                  f"    {{{', '.join(c_float(v) for v in fields['hi'] + [1.0] * (4 - d))}}},",
                  f"    {{{', '.join(c_float(v) for v in fields['scale'] + [1.0] * (4 - d))}}},",
                  f"    {base}_f32_data", "};", ""]
            q = table_q15(t, o)
            sh = q15_shifts(t.shape) + [1] * (4 - d)
            c += [f"static const int16_t {base}_q15_data[{q.size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _ints(q.ravel())]
            c += ["};", "",
                  f"const fz_ndtable_q15_t {base}_q15 = {{",
                  f"    {d}, {{{', '.join(map(str, n4))}}}, {{{', '.join(map(str, sh))}}},",
                  f"    {base}_q15_data", "};", ""]
    h += [f"#endif /* {P}_ND_H */", ""]
    return {h_name: "\n".join(h), c_name: "\n".join(c)}, lines
