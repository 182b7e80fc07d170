"""Tables of controllers with 1, 3 or 4 inputs: axes, sampling, the Python mirrors of the C
lookups (``firmware/src/fz_ndtable.c``), error bounds, measurement and sizing.

A table on d axes is a tensor grid over the input universes, stored with the first input
fastest (``values[i_{d-1}, ..., i_0]`` in numpy's C order); the lookups are multilinear. The axes
are not uniform: every membership-function breakpoint of an input is a node of its axis (the
surface's corners lie on them), and each interval between breakpoints is split into equal cells
no wider than the universe / (points - 1) (:func:`axis_counts`). Node positions are whole counts
of the Q15 input axis (u = q + 32768 in [0, 65536]), so the float32 and the Q15 tables share one
grid and one set of sampled values.

The maximum errors the generated files state are bounds over the whole input box
(:func:`bounds`, the branch and bound of :func:`fuzzygen.bound.search_nd` plus the C arithmetic
``rho`` of each format), not the largest error of a sample. Two-input controllers keep their
bilinear tables and meshes (:mod:`fuzzygen.sampling`, ``fz_table.h``, ``fz_mesh.h``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from . import bound, reference
from .model import Controller, Variable
from .sampling import Q15_ONE, ErrorStats, input_to_q15

U32 = 2.0 ** -24   # float32 unit roundoff
COUNTS = 65536     # the Q15 input axis: u = q + 32768 in [0, COUNTS)
#: dense-grid sub-intervals per table cell and axis for the N-D bound (the search refines from
#: there); at least 2: on the nodes themselves the table equals the reference, so the slopes the
#: box bounds use must come from points between them
PER_CELL_ND = {1: bound.PER_CELL, 3: 2, 4: 2}
#: halvings of a box the N-D search may make
MAX_DEPTH_ND = 8
#: the N-D search stops when a box bound is within this fraction of the largest error found
REL_TOL_ND = 0.1
#: reference evaluations one N-D search may spend refining (boxes still open then count in the bound)
MAX_POINTS_ND = 3_000_000


def _breakpoint_counts(var: Variable) -> np.ndarray:
    lo, hi = var.universe.min, var.universe.max
    bps = [b for t in var.terms for b in t.mf.breakpoints() if lo < b < hi]
    c = np.floor((np.asarray(bps, dtype=float) - lo) / (hi - lo) * COUNTS + 0.5).astype(np.int64)
    return np.unique(np.concatenate([[0, COUNTS], np.clip(c, 0, COUNTS)]))


def axis_counts(var: Variable, points: int) -> np.ndarray:
    """Node positions of one axis in counts of the Q15 axis (0 .. 65536): every MF breakpoint
    (rounded to a count) and the universe's ends, each interval between them split into the
    fewest equal cells no wider than ``65536 / (points - 1)`` counts."""
    b = _breakpoint_counts(var)
    h = COUNTS / (points - 1)
    out = [b[:1]]
    for a, z in zip(b[:-1], b[1:]):
        m = max(1, int(np.ceil((z - a) / h - 1e-9)))
        out.append(np.floor(a + (z - a) * np.arange(1, m + 1) / m + 0.5).astype(np.int64))
    return np.unique(np.concatenate(out))


def counts_to_x(var: Variable, counts: np.ndarray) -> np.ndarray:
    lo, hi = var.universe.min, var.universe.max
    return lo + np.asarray(counts, dtype=float) * ((hi - lo) / COUNTS)


@dataclass(frozen=True)
class NdGrid:
    """The nodes of a controller's N-D table: per input (first first), positions in counts."""

    controller: Controller
    counts: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, controller: Controller, points: tuple[int, ...] | None = None) -> "NdGrid":
        pts = tuple(points or controller.table.points)
        return cls(controller, tuple(axis_counts(v, n) for v, n in zip(controller.inputs, pts)))

    @property
    def shape(self) -> tuple[int, ...]:
        """numpy shape of a table: (n_{d-1}, ..., n_0)."""
        return tuple(c.size for c in self.counts[::-1])

    @property
    def sizes(self) -> tuple[int, ...]:
        return tuple(c.size for c in self.counts)

    def nodes(self) -> list[np.ndarray]:
        """Node positions in input units (float64), first input first."""
        return [counts_to_x(v, c) for v, c in zip(self.controller.inputs, self.counts)]

    def nodes_f32(self) -> list[np.ndarray]:
        """The float32 node positions the C stores (as float64)."""
        return [n.astype(np.float32).astype(np.float64) for n in self.nodes()]

    def q15_axes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(start uint16, recip uint32) per input: the cells of ``fz_ndtable_q15_t``."""
        out = []
        for c in self.counts:
            w = np.diff(c)
            out.append(((c[:-1]).astype(np.uint16), np.floor(2.0 ** 31 / w + 0.5).astype(np.uint32)))
        return out

    def bytes(self, per: int) -> int:
        """Bytes of one output's table (values) plus its axes, ``per`` bytes a value."""
        n = int(np.prod(self.sizes))
        axes = sum(4 * c.size + 4 * (c.size - 1) if per == 4 else 2 * (c.size - 1) + 4 * (c.size - 1)
                   for c in self.counts)
        return per * n + axes


def axes(controller: Controller, points: tuple[int, ...] | None = None) -> list[np.ndarray]:
    """Node positions of each axis (input units, first input first)."""
    return NdGrid.of(controller, points).nodes()


def _grid(controller: Controller, grid) -> NdGrid:
    return grid if isinstance(grid, NdGrid) else NdGrid.of(controller, grid)


def sample(controller: Controller, grid: "NdGrid | tuple[int, ...] | None" = None) -> dict[str, np.ndarray]:
    """The reference (exact evaluator) on the table's nodes: output -> array shaped (n_{d-1}, ..., n_0)."""
    ax = _grid(controller, grid).nodes()
    mesh = np.meshgrid(*ax[::-1], indexing="ij")          # last input slowest
    names = [v.name for v in controller.inputs][::-1]
    vals = reference.evaluate_fast_at(controller, dict(zip(names, mesh)))
    return {k: np.asarray(v, dtype=np.float64) for k, v in vals.items()}


def lookup(table: np.ndarray, nodes: list[np.ndarray], x: list[np.ndarray]) -> np.ndarray:
    """Exact (float64) multilinear interpolation of ``table`` on the node arrays ``nodes`` (first
    input first), inputs clamped to the axes' ends, NaN -> 0 as in the C."""
    t = np.asarray(table, dtype=np.float64)
    d = t.ndim
    shape = np.broadcast(*x).shape
    bad = np.zeros(shape, dtype=bool)
    cells = []
    for k in range(d):
        nk = np.asarray(nodes[k], dtype=np.float64)
        xi = np.asarray(x[k], dtype=np.float64)
        bad |= np.isnan(xi)
        xi = np.clip(np.nan_to_num(xi, nan=nk[0]), nk[0], nk[-1])
        i = np.clip(np.searchsorted(nk, xi, side="right") - 1, 0, nk.size - 2)
        cells.append((i, np.clip((xi - nk[i]) / (nk[i + 1] - nk[i]), 0.0, 1.0)))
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


def lookup_q15(table_q15: np.ndarray, q15_axes: list[tuple[np.ndarray, np.ndarray]], q: list[np.ndarray]) -> np.ndarray:
    """Bit-exact mirror of ``fz_ndlookup_q15``: Q15 inputs (first input first) -> Q15 output."""
    t = np.asarray(table_q15, dtype=np.int64) + Q15_ONE
    d = t.ndim
    us = [np.asarray(qi, dtype=np.int64) + Q15_ONE for qi in q]
    idx, fr = [], []
    for (start, recip), u in zip(q15_axes, us):
        st = start.astype(np.int64)
        i = np.clip(np.searchsorted(st, u, side="right") - 1, 0, st.size - 1)
        idx.append(i)
        fr.append(((u - st[i]) * recip.astype(np.int64)[i]) >> 16)
    shape = np.broadcast(*us).shape
    vals = [np.broadcast_to(t[tuple((idx[k] + ((c >> k) & 1)) for k in range(d))[::-1]], shape)
            for c in range(1 << d)]
    for k in range(d):
        f = fr[k]
        g = 32768 - f
        vals = [(vals[2 * c] * g + vals[2 * c + 1] * f + 16384) >> 15 for c in range(len(vals) // 2)]
    return vals[0] - Q15_ONE


def _diffs(t: np.ndarray) -> list[float]:
    """Largest |neighbour difference| along each input (first input first)."""
    d = t.ndim
    return [float(np.max(np.abs(np.diff(t, axis=d - 1 - k)))) for k in range(d)]


def _slopes(t: np.ndarray, nodes: list[np.ndarray]) -> list[float]:
    """Steepest |d interpolant / d x_k| per input (attained on cell edges)."""
    d = t.ndim
    out = []
    for k in range(d):
        shp = [1] * d
        shp[d - 1 - k] = nodes[k].size - 1
        out.append(float(np.max(np.abs(np.diff(t, axis=d - 1 - k)) / np.diff(nodes[k]).reshape(shp))))
    return out


def f32_rho(table32: np.ndarray, grid: NdGrid) -> float:
    """Worst-case |C float32 lookup - float64 :func:`lookup` of the same float32 table on the
    float32 nodes|. Per axis the fraction (x - node) * inv carries 3 roundings (of the difference,
    of the stored reciprocal, of the product), <= 3.01 u of a fraction <= 1, moving the value by
    <= u * 3.01 D_k (D_k the largest neighbour difference along k); the cell search compares the
    float32 input with the stored nodes exactly. Each of the d reduction stages computes
    (1 - t) a + t b with 4 roundings of values <= M = max |table|. Returns
    ``u * (sum_k 4 D_k + 4 d M)``."""
    t = np.asarray(table32, dtype=np.float64)
    return U32 * (4 * sum(_diffs(t)) + 4 * t.ndim * float(np.max(np.abs(t))))


def q15_rho(values_q15: np.ndarray, grid: NdGrid, out: Variable) -> float:
    """What the Q15 C path adds to the exact multilinear interpolant of its own table values
    (output units, ``values_q15`` = offset + q * lsb): d stages of 1/2 LSB rounding; per axis the
    fraction F within 1.5 counts of 32768 of the exact one (truncation < 1, the reciprocal's
    rounding < 1/2), times the largest neighbour difference along it (plus d LSB for the rounded
    intermediates); the input's quantisation to a Q15 count (<= 1 count per axis, times the
    steepest slope along it); and offset + q * lsb in float32 (2 roundings)."""
    off, lsb = q15_map(out)
    t = np.asarray(values_q15, dtype=np.float64)
    d = t.ndim
    nodes = grid.nodes()
    count = [(v.universe.max - v.universe.min) / COUNTS for v in grid.controller.inputs]
    frac = sum((dk + d * lsb) * 1.5 / 32768 for dk in _diffs(t))
    quant = sum(s * c for s, c in zip(_slopes(t, nodes), count))
    conv = 2.02 * U32 * (abs(off) + Q15_ONE * lsb)
    return d * lsb / 2 + frac + quant + conv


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


def q15_values(q: np.ndarray, out: Variable) -> np.ndarray:
    """Q15 entries in output units (float64 of offset + q * lsb)."""
    off, lsb = q15_map(out)
    return off + np.asarray(q, dtype=np.float64) * lsb


def inputs_q15(controller: Controller, x: list[np.ndarray]) -> list[np.ndarray]:
    """Normalised inputs -> Q15 axis positions, as ``fz_input_q15`` maps them."""
    return [input_to_q15(xi, v) for xi, v in zip(x, controller.inputs)]


def eval_q15(controller: Controller, grid: NdGrid, q: np.ndarray, out: Variable, x: list[np.ndarray]) -> np.ndarray:
    """The Q15 path in output units: Q15 table ``q``, Q15 inputs, mirror lookup, offset + q * lsb."""
    off, lsb = q15_map(out)
    r = lookup_q15(q, grid.q15_axes(), inputs_q15(controller, x))
    return (np.float32(off) + r.astype(np.float32) * np.float32(lsb)).astype(np.float64)


# ----------------------------------------------------------------------------------------
# Bounds over the input box (fuzzygen.bound)
# ----------------------------------------------------------------------------------------

def dense_axes(controller: Controller, nodes: list[np.ndarray], per_cell: int) -> list[np.ndarray]:
    """The dense grid the N-D search starts from: ``per_cell`` sub-intervals per table cell, every
    MF breakpoint and the universe's ends, per input."""
    return [np.unique(np.concatenate([bound.dense_axis(v, n, per_cell), [v.universe.min, v.universe.max]]))
            for v, n in zip(controller.inputs, nodes)]


def _truth_fn(controller: Controller, name: str):
    def f(p: list[np.ndarray]) -> np.ndarray:
        return reference.evaluate_fast_at(controller, {v.name: x for v, x in zip(controller.inputs, p)})[name]
    return f


def bounds(controller: Controller, grid: NdGrid, f32: dict[str, np.ndarray], q15: dict[str, np.ndarray], *,
           per_cell: int | None = None, target: dict[str, tuple[float, float]] | None = None,
           max_points: int | None = MAX_POINTS_ND) -> dict[str, tuple["bound.Bound | None", "bound.Bound | None"]]:
    """(float32, Q15) bounds of sup |C lookup - reference| over the input box per output:
    the search of :func:`fuzzygen.bound.search_nd` on the exact interpolant of each format's stored
    values (float32 values on the float32 nodes; Q15 values offset + q * lsb on the count nodes)
    plus its C arithmetic (:func:`f32_rho`, :func:`q15_rho`). ``f32`` / ``q15``: the stored tables
    per output (float32 array / int16 array; an output missing from one is not bounded in it).
    ``target``: per output (float32 claim, Q15 claim) to confirm instead (``open_boxes`` 0 = confirmed)."""
    pc = per_cell or PER_CELL_ND.get(controller.dims, 2)
    out = {}
    cache: dict[int, tuple[list[np.ndarray], dict]] = {}
    for o in controller.outputs:
        res = []
        for fmt in ("f32", "q15"):
            if fmt == "f32" and o.name in f32:
                nodes = grid.nodes_f32()
                vals = np.asarray(f32[o.name], dtype=np.float32).astype(np.float64)
                rho = f32_rho(vals, grid)
            elif fmt == "q15" and o.name in q15:
                nodes = grid.nodes()
                vals = q15_values(q15[o.name], o)
                rho = q15_rho(vals, grid, o)
            else:
                res.append(None)
                continue
            key = 0 if fmt == "f32" else 1
            if key not in cache:
                ax = dense_axes(controller, nodes, pc)
                pts = bound._mesh(ax)
                cache[key] = (ax, reference.evaluate_fast_at(controller, {v.name: x for v, x in zip(controller.inputs, pts)}))
            ax, truth = cache[key]
            tg = None if target is None else target[o.name][key]
            # both the interpolant and the reference lie in the output's universe: |B - f| <= its width
            res.append(bound.search_nd(ax, lambda p, v=vals, n=nodes: lookup(v, n, p), _truth_fn(controller, o.name),
                                       max_depth=MAX_DEPTH_ND, rel_tol=REL_TOL_ND, rho=rho, target=tg,
                                       truth=truth[o.name], max_points=max_points,
                                       cap=o.universe.max - o.universe.min))
        out[o.name] = tuple(res)
    return out


# ----------------------------------------------------------------------------------------
# Check set, measurement, sizing
# ----------------------------------------------------------------------------------------

def check_set(controller: Controller, n: int | None = None, points: tuple[int, ...] | None = None,
              grid: NdGrid | None = None) -> list[np.ndarray]:
    """Deterministic check points: uniform random ones, the table's cell centres (up to 4,096
    of them) and points on every breakpoint of every input (the others random)."""
    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(
        f"fuzzygen-ndcheck:{controller.name}".encode()).digest()[:8], "little"))
    ins = controller.inputs
    n = n or controller.table.check_points
    cols = [[rng.uniform(v.universe.min, v.universe.max, n)] for v in ins]
    ax = (grid or NdGrid.of(controller, points)).nodes()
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
    points: tuple[int, ...]    # nodes per axis, first input first
    f32: ErrorStats            # float64 lookup of the float32 table vs the reference (check set)
    q15: ErrorStats            # bit-exact Q15 path vs the reference (check set)
    bytes_f32: int = 0         # values + axes
    bytes_q15: int = 0


def measure(controller: Controller, points: "NdGrid | tuple[int, ...] | None" = None,
            check: list[np.ndarray] | None = None, truth: dict | None = None) -> list[NdReport]:
    """Errors of the float32 and Q15 tables of every output on the check set (sampled, for
    sizing; the files state :func:`bounds`)."""
    grid = _grid(controller, points)
    check = check if check is not None else check_set(controller, grid=grid)
    if truth is None:
        truth = reference.evaluate_fast_at(controller, {v.name: c for v, c in zip(controller.inputs, check)})
    tabs = sample(controller, grid)
    n32 = grid.nodes_f32()
    out = []
    for o in controller.outputs:
        t32 = tabs[o.name].astype(np.float32)
        e32 = lookup(t32, n32, check) - truth[o.name]
        eq = eval_q15(controller, grid, table_q15(tabs[o.name], o), o, check) - truth[o.name]
        out.append(NdReport(o, grid.sizes, ErrorStats.of(e32), ErrorStats.of(eq), grid.bytes(4), grid.bytes(2)))
    return out


def table_bounds(controller: Controller, grid: NdGrid, dtypes=("float32", "q15"), **kw):
    """:func:`bounds` of the tables sampled on ``grid`` (the dtypes asked for)."""
    tabs = sample(controller, grid)
    f32 = {k: v.astype(np.float32) for k, v in tabs.items()} if "float32" in dtypes else {}
    q15 = {o.name: table_q15(tabs[o.name], o) for o in controller.outputs} if "q15" in dtypes else {}
    return bounds(controller, grid, f32, q15, **kw)


@dataclass
class NdSizing:
    """What :func:`size_to_tolerance` chose for one controller."""

    points: tuple[int, ...]           # per axis, first input first: the uniform-equivalent points (2^k + 1)
    met: bool                         # every output's bound within its tolerance
    worst: dict[str, float]           # per output: bound / tolerance
    bytes: int                        # per output table (values and axes), of the widest dtype the spec asks for
    tried: int                        # tables sampled and measured
    nodes: tuple[int, ...] = ()       # nodes per axis


def size_to_tolerance(system, controller: Controller, budget: int | None = None) -> NdSizing:
    """Points per axis (each 2^k + 1; the axes add every breakpoint, :func:`axis_counts`) for a
    controller of 1, 3 or 4 inputs with ``table.tolerance``: greedy, from 3 points per axis,
    doubling the cells of the axis (or of every axis at once) whose refinement lowers the worst
    check-set error / tolerance most (where none does, the 99.9th percentile), while one output's
    table stays within ``budget`` bytes (``table.budget_bytes``, else
    :data:`fuzzygen.meshgen.DEFAULT_BUDGET`). Once the check set meets the tolerance, the table's
    bound (:func:`bounds`) decides: while it misses, the greedy goes on. Returns the first table
    whose bound meets every tolerance or, when no refinement fits the budget, the best one reached
    (by its bound)."""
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

    def bound_score(pts):
        b = table_bounds(controller, NdGrid.of(controller, pts), spec.dtypes)
        return {k: max(x.value for x in v if x is not None) / tol[k] for k, v in b.items()}

    def fits(pts):
        return NdGrid.of(controller, pts).bytes(per) <= budget

    pts = (3,) * controller.dims
    if not fits(pts):
        from .errors import FuzzygenError

        raise FuzzygenError(f"budget_bytes {budget} is below the smallest table of {controller.dims} inputs "
                            f"({NdGrid.of(controller, pts).bytes(per)} bytes: 3 points per axis and the breakpoints)",
                            file=controller.source or None, line=spec.line or None,
                            field=f"controllers.{controller.name}.table.budget_bytes")
    worst, _ = score(pts)
    best = None
    checked = False
    while True:
        cur = max(worst.values())
        if cur <= 1.0:   # the check set meets it: the bound decides
            bw = bound_score(pts)
            checked = True
            if best is None or max(bw.values()) < best[0]:
                best = (max(bw.values()), pts, bw)
            if max(bw.values()) <= 1.0:
                break
            cur = max(bw.values())
        cands = []
        steps = [tuple(2 * (n - 1) + 1 if i == k else n for i, n in enumerate(pts)) for k in range(controller.dims)]
        if controller.dims > 1:
            steps.append(tuple(2 * (n - 1) + 1 for n in pts))       # every axis at once
        for nxt in steps:
            if fits(nxt):
                w, p999 = score(nxt)
                m = max(w.values())
                cands.append((min(m, cur) if m < 0.999 * cur else cur, p999, int(np.prod(nxt)), nxt, w))
        if not cands:
            break
        pts, worst = min(cands)[3:]
    if not checked or best is None or best[1] != pts:
        bw = bound_score(pts)
        if best is None or max(bw.values()) < best[0]:
            best = (max(bw.values()), pts, bw)
    met = best[0] <= 1.0
    g = NdGrid.of(controller, best[1])
    return NdSizing(best[1], met, best[2], g.bytes(per), tried, g.sizes)


# ----------------------------------------------------------------------------------------
# cffi bindings over fz_ndtable.c (tests)
# ----------------------------------------------------------------------------------------

_CDEF = """
typedef struct { uint8_t dims; uint16_t n[4]; const float *node[4]; const float *inv[4];
                 const float *data; } fz_ndtable_f32_t;
typedef struct { uint8_t dims; uint16_t n[4]; const uint16_t *start[4]; const uint32_t *recip[4];
                 const int16_t *data; } fz_ndtable_q15_t;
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
    return build("_fz_nd2", _CDEF, '#include "fz_ndtable.h"', srcs, cflags=["-std=c99", "-O2", "-DFZ_TABLE_FORMAT=1"],
                 include_dirs=[fw / "include"], hash_files=[fw / "include" / "fz_ndtable.h",
                                                           fw / "include" / "fz_table.h"],
                 what="the N-D table bindings")


def inv_f32(nodes32: np.ndarray) -> np.ndarray:
    """1 / (node[i + 1] - node[i]) as the float32 the C stores."""
    n = np.asarray(nodes32, dtype=np.float32).astype(np.float64)
    return (1.0 / np.diff(n)).astype(np.float32)


class CTable:
    """One output's N-D table in C (float32 and Q15), for tests: ``f32(x)`` and ``q15(q)``."""

    def __init__(self, controller: Controller, table: np.ndarray, out: Variable, grid: NdGrid | None = None) -> None:
        self.ffi, self.lib = ffi, lib = load_c()
        grid = grid or NdGrid.of(controller)
        d = table.ndim
        self._keep = []
        self._f32 = np.ascontiguousarray(table.astype(np.float32).ravel())
        self._q15 = np.ascontiguousarray(table_q15(table, out).ravel())
        self.tf = ffi.new("fz_ndtable_f32_t *")
        self.tq = ffi.new("fz_ndtable_q15_t *")
        self.tf.dims = self.tq.dims = d
        n32 = grid.nodes_f32()
        qa = grid.q15_axes()
        for k in range(4):
            n = grid.sizes[k] if k < d else 1
            self.tf.n[k] = self.tq.n[k] = n
            if k < d:
                arrs = (np.ascontiguousarray(n32[k].astype(np.float32)), np.ascontiguousarray(inv_f32(n32[k])),
                        np.ascontiguousarray(qa[k][0]), np.ascontiguousarray(qa[k][1]))
                self._keep.append(arrs)
                self.tf.node[k] = ffi.cast("const float *", ffi.from_buffer(arrs[0]))
                self.tf.inv[k] = ffi.cast("const float *", ffi.from_buffer(arrs[1]))
                self.tq.start[k] = ffi.cast("const uint16_t *", ffi.from_buffer(arrs[2]))
                self.tq.recip[k] = ffi.cast("const uint32_t *", ffi.from_buffer(arrs[3]))
        self.tf.data = ffi.cast("const float *", ffi.from_buffer(self._f32))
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


def _ints(values, per_line: int = 12, suffix: str = "") -> list[str]:
    from .codegen import _rows

    return _rows([f"{int(v)}{suffix}" for v in values], per_line)


def claim_literal(value: float) -> str:
    """A C float literal of a claimed bound, rounded up to the next float32 (never below it)."""
    from .codegen import c_float

    f = np.float32(value)
    if float(f) < value:
        f = np.nextafter(f, np.float32(np.inf))
    return c_float(float(f))


def render(system, controllers: list[Controller],
           points: dict[str, tuple[int, ...]] | None = None) -> tuple[dict[str, str], list[str], dict]:
    """``<name>_nd.h`` / ``<name>_nd.c`` (pure), one summary line per output and the manifest's
    ``nd_tables`` entry (per controller and output: nodes, bytes, both bounds): every output of
    ``controllers`` as an ``fz_ndtable_f32_t`` and an ``fz_ndtable_q15_t`` on breakpoint-aligned
    axes, with the bound of each table's error over the whole input box (:func:`bounds`) in the
    banner and per-table macros. ``points``: per controller name, the points per axis
    (:func:`size_to_tolerance`) instead of ``table.points``."""
    from . import __version__
    from .codegen import c_float

    prefix = system.name.lower()
    P = f"FZ_{prefix.upper()}"
    h_name, c_name = f"{prefix}_nd.h", f"{prefix}_nd.c"
    banner = [f"/* {{file}}: generated by fuzzygen {__version__} from {system.basename}",
              f" * (sha256 of the canonical YAML {system.sha256}). Do not edit: regenerate.",
              " * Multilinear tables of controllers with 1, 3 or 4 inputs (fz_ndtable.h) on axes with every",
              " * membership-function breakpoint on a node; the max errors are bounds of |table lookup -",
              " * scikit-fuzzy reference| over the whole input box (fuzzygen.ndtable.bounds: dense grid and",
              " * branch and bound, plus the C arithmetic), in output units and % of the output range. */"]
    h = [b.format(file=h_name) for b in banner] + [
        f"#ifndef {P}_ND_H", f"#define {P}_ND_H", "", '#include "fz_ndtable.h"', "",
        f"#define {P}_ND_SHA256 \"{system.sha256}\"", ""]
    c = [b.format(file=c_name) for b in banner] + ["#include <stddef.h>", "", f'#include "{h_name}"', ""]
    lines = []
    manifest: dict = {}
    for ctrl in controllers:
        pts = tuple((points or {}).get(ctrl.name) or ctrl.table.points)
        grid = NdGrid.of(ctrl, pts)
        tabs = sample(ctrl, grid)
        f32s = {o.name: tabs[o.name].astype(np.float32) for o in ctrl.outputs}
        q15s = {o.name: table_q15(tabs[o.name], o) for o in ctrl.outputs}
        bnds = bounds(ctrl, grid, f32s, q15s)
        pc = PER_CELL_ND.get(ctrl.dims, 2)
        d = ctrl.dims
        n4 = list(grid.sizes) + [1] * (4 - d)
        cbase = f"fz_{prefix}_{ctrl.name}".lower()
        n32 = grid.nodes_f32()
        qa = grid.q15_axes()
        for k in range(d):
            c += [f"static const float {cbase}_node{k}[{n32[k].size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _floats(n32[k])]
            c += ["};", f"static const float {cbase}_inv{k}[{n32[k].size - 1}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _floats(inv_f32(n32[k]))]
            c += ["};", f"static const uint16_t {cbase}_start{k}[{qa[k][0].size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _ints(qa[k][0], suffix="u")]
            c += ["};", f"static const uint32_t {cbase}_recip{k}[{qa[k][1].size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _ints(qa[k][1], 8, suffix="ul")]
            c += ["};", ""]
        nodes_f = ", ".join([f"{cbase}_node{k}" for k in range(d)] + ["NULL"] * (4 - d))
        inv_f = ", ".join([f"{cbase}_inv{k}" for k in range(d)] + ["NULL"] * (4 - d))
        st_f = ", ".join([f"{cbase}_start{k}" for k in range(d)] + ["NULL"] * (4 - d))
        rc_f = ", ".join([f"{cbase}_recip{k}" for k in range(d)] + ["NULL"] * (4 - d))
        for o in ctrl.outputs:
            b32, b15 = bnds[o.name]
            rng = o.universe.max - o.universe.min
            base = f"fz_{prefix}_{ctrl.name}_{o.name}".lower()
            M = base.upper()
            f32 = f32s[o.name]
            err = (f"float32 {b32.value:.3g} ({100 * b32.value / rng:.3g} % of range), "
                   f"Q15 {b15.value:.3g} ({100 * b15.value / rng:.3g} % of range)")
            manifest.setdefault(ctrl.name, {})[o.name] = {
                "nodes": list(grid.sizes), "bytes_f32": grid.bytes(4), "bytes_q15": grid.bytes(2),
                "bound_f32": b32.as_dict() | {"value": float(np.float32(claim_literal(b32.value)[:-1])), "per_cell": pc},
                "bound_q15": b15.as_dict() | {"value": float(np.float32(claim_literal(b15.value)[:-1])), "per_cell": pc}}
            lines.append(f"{ctrl.name}.{o.name}: {'x'.join(map(str, grid.sizes))} table, "
                         f"max error (bound over the input box) {err}")
            axes_txt = ", ".join(f"{v.name} [{v.universe.min:g}, {v.universe.max:g}]" for v in ctrl.inputs)
            h += [f"/* {ctrl.name}.{o.name}: {' x '.join(map(str, grid.sizes))} nodes over {axes_txt} (first fastest);",
                  f" * max error (bound over the input box) {err};",
                  f" * largest error the bound's search evaluated: float32 {b32.found:.3g}, Q15 {b15.found:.3g};",
                  f" * {grid.bytes(4)} bytes as float32, {grid.bytes(2)} as Q15 (values and axes). */",
                  f"extern const fz_ndtable_f32_t {base}_f32;",
                  f"extern const fz_ndtable_q15_t {base}_q15;",
                  f"#define {M}_MAX_ERR_F32 {claim_literal(b32.value)}",
                  f"#define {M}_MAX_ERR_Q15 {claim_literal(b15.value)}",
                  f"#define {M}_F32_LOOKUP_BOUND {c_float(b32.rho)}",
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
                  f"    {{{nodes_f}}},", f"    {{{inv_f}}},",
                  f"    {base}_f32_data", "};", ""]
            q = q15s[o.name]
            c += [f"static const int16_t {base}_q15_data[{q.size}] FZ_PROGMEM = {{"]
            c += [f"    {row}" for row in _ints(q.ravel())]
            c += ["};", "",
                  f"const fz_ndtable_q15_t {base}_q15 = {{",
                  f"    {d}, {{{', '.join(map(str, n4))}}},",
                  f"    {{{st_f}}},", f"    {{{rc_f}}},",
                  f"    {base}_q15_data", "};", ""]
    h += [f"#endif /* {P}_ND_H */", ""]
    return {h_name: "\n".join(h), c_name: "\n".join(c)}, lines, manifest
