"""Error-bounded table sizing: choose the smallest table that meets a tolerance.

Two table schemes are served by the C core:

``uniform``
    the bilinear table of :mod:`fuzzygen.sampling` (``fz_table_*_t``); convergence O(h):
    the Mamdani surface has creases (min/max switching between rules) that bilinear cells cut.

``mesh`` / ``mesh2``
    a *crease-aligned triangle mesh* (``fz_mesh_*_t``, firmware/include/fz_mesh.h): a
    non-uniform tensor grid, each cell (order 1) or 2 x 2-cell element (order 2) split into
    two triangles along one of its diagonals (one bit each), with linear (order 1) or
    quadratic 6-node (order 2) interpolation in the triangle. The axes are built from the
    input membership-function breakpoint grid: every MF interval ``[b_k, b_k+1]`` of both
    inputs gets the same symmetric pattern of relative positions ``P`` (always containing
    0, 1/2 and 1), so the strong creases of the surface -- the MF grid lines, the midlines
    and the diagonals / anti-diagonals of each MF cell, where min/max switch between the four
    active rules -- lie on triangle edges; the diagonal of each cell follows the "union-jack"
    rule (main diagonal in the MF-cell quadrants s < 1/2, t < 1/2 and s > 1/2, t > 1/2, the
    anti-diagonal in the others), the crease direction there. The pattern is refined
    greedily where the error is largest (bisecting the worst relative interval and its
    mirror). When the two inputs have MF grids of different shape the diagonals no longer
    line up with the creases, but the scheme stays valid (it just converges slower).
    An MF interval where the surface does not depend on that input gets no node inside
    (:func:`flat_intervals`, :func:`fast_axis`), and power-of-two widths when the ATmega2560
    lookup's counted cycles (:func:`avr_lookup_cycles`) would exceed the cycle budget otherwise.

Cell index: per axis an O(1) coarse uniform map (``2^mbits`` buckets, each holding the cell
that contains its left edge; a short forward scan finishes) or, without the map, an
O(log n) binary search; ``benchmarks/bench_sizing.py`` compares the two.

The search samples the exact reference with :mod:`fuzzygen.evaluator` (the vectorised
equivalent of scikit-fuzzy) on a dense *training* set, and the recorded figures are measured
on a separate *check* set (:func:`mesh_check_set`): the controller's check set (random points,
points on and beside every MF breakpoint, the domain edges) plus points on and beside every
crease line the scheme knows (MF-cell midlines, diagonals, anti-diagonals), and the centre,
edge midpoints and diagonal points of every table cell.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import reference, sampling
from .model import Controller, System, Universe, Variable
from .sampling import ErrorStats, Q15_ONE

#: Struct sizes counted in the byte figures (32-bit target: pointers 4 bytes).
MESH_STRUCT_BYTES_F32 = 4 + 2 + 6 * 4 + 9 * 4
MESH_STRUCT_BYTES_Q15 = 3 + 4 + 3 + 7 * 4 + 6 * 4
#: Flash bytes of one Q15 interval record (``fz_mesh_seg_q15_t``: start, pmul, off, recip).
Q15_SEG_BYTES = 8
#: Largest Q15 map (bits) chosen so that no bucket holds a breakpoint inside it (no scan step).
Q15_EXACT_MAP_BITS = 10
UNIFORM_STRUCT_BYTES = 36

Evaluate = Callable[[Controller, np.ndarray, np.ndarray], dict[str, np.ndarray]]


# ----------------------------------------------------------------------------------------
# Fast exact evaluation
# ----------------------------------------------------------------------------------------

#: The reference surface at (e, de), exact and fast (:func:`fuzzygen.reference.evaluate_fast`).
fast_evaluate = reference.evaluate_fast


# ----------------------------------------------------------------------------------------
# Q15 positions
# ----------------------------------------------------------------------------------------

def snap(x: np.ndarray, var: Variable, step: int = 1) -> np.ndarray:
    """Snap normalised positions to multiples of ``step`` counts of ``var``'s Q15 input grid."""
    lo, hi = var.universe.min, var.universe.max
    u = np.round((np.asarray(x, dtype=float) - lo) / (hi - lo) * 65536.0 / step) * step
    return lo + np.clip(u, 0, 65536) * ((hi - lo) / 65536.0)


def to_counts(x: np.ndarray, var: Variable) -> np.ndarray:
    lo, hi = var.universe.min, var.universe.max
    return np.round((np.asarray(x, dtype=float) - lo) / (hi - lo) * 65536.0).astype(np.int64)


def mf_breakpoints(var: Variable) -> np.ndarray:
    """Sorted MF corners of ``var`` inside its universe, with the universe edges."""
    u = var.universe
    bps = {u.min, u.max}
    bps.update(b for t in var.terms for b in t.mf.breakpoints() if u.min <= b <= u.max)
    return np.array(sorted(bps))


# ----------------------------------------------------------------------------------------
# The mesh and its lookups (Python mirrors of firmware/src/fz_mesh.c)
# ----------------------------------------------------------------------------------------

@dataclass
class Mesh:
    """A crease-aligned triangle mesh over one output surface."""

    xb: np.ndarray            # float64 node positions along error, Q15-snapped, strictly increasing
    yb: np.ndarray            # along rate
    values: np.ndarray        # (ny, nx) exact reference values at the nodes
    diag: np.ndarray          # (cells or elements along y, along x) uint8: 0 = main (s = t), 1 = anti (s + t = 1)
    span: float = 1.0         # Q15 full scale of the output
    order: int = 1            # 1: linear triangles; 2: quadratic 6-node triangles on 2x2-cell elements

    @property
    def ex(self) -> np.ndarray:
        """Element (order 2) or cell (order 1) boundaries along x: the axis the C searches."""
        return self.xb[::self.order]

    @property
    def ey(self) -> np.ndarray:
        return self.yb[::self.order]

    @property
    def shape(self) -> tuple[int, int]:
        return (self.xb.size, self.yb.size)

    def diag_bits(self) -> np.ndarray:
        """The diagonal bitmap as bytes: bit k of the row-major cell index k (LSB first)."""
        return np.packbits(self.diag.ravel().astype(np.uint8), bitorder="little")


def _cells(b: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(b, x, side="right") - 1, 0, b.size - 2)


def _tri(a, b, c, d, s, t, anti):
    """Linear interpolation in the triangle of (s, t) in a cell with corners a(0,0) b(1,0) c(0,1) d(1,1)."""
    main_lo = a + s * (b - a) + t * (d - b)           # s >= t
    main_hi = a + t * (c - a) + s * (d - c)           # s < t
    anti_lo = a + s * (b - a) + t * (c - a)           # s + t <= 1
    anti_hi = d + (1 - s) * (c - d) + (1 - t) * (b - d)
    main = np.where(s >= t, main_lo, main_hi)
    an = np.where(s + t <= 1, anti_lo, anti_hi)
    return np.where(anti, an, main)


#: Order-2 triangles (0/1 main diagonal s >= t / s < t, 2/3 anti-diagonal s + t <= 1 / > 1):
#: node offsets (di, dj) of v1, v2, v3, m12, m23, m13 -- as fz_mesh_p2_off in fz_mesh.c.
P2_OFFSETS = np.array([
    [(0, 0), (2, 0), (2, 2), (1, 0), (2, 1), (1, 1)],
    [(0, 0), (0, 2), (2, 2), (0, 1), (1, 2), (1, 1)],
    [(0, 0), (2, 0), (0, 2), (1, 0), (1, 1), (0, 1)],
    [(2, 2), (2, 0), (0, 2), (2, 1), (1, 1), (1, 2)],
])


def _p2_tri(anti, s, t, one):
    return np.where(anti, np.where(s + t <= one, 2, 3), np.where(s >= t, 0, 1))


def _p2_lambdas(tri, s, t, one):
    l1 = np.choose(tri, [one - s, one - t, one - s - t, s + t - one])
    l2 = np.choose(tri, [s - t, t - s, s, one - t])
    l3 = np.choose(tri, [t, s, t, one - s])
    return l1, l2, l3


def _p2_nodes(values, i, j, tri):
    off = P2_OFFSETS[tri]                      # (..., 6, 2)
    return [values[2 * j + off[..., n, 1], 2 * i + off[..., n, 0]] for n in range(6)]


def interp2(ex, ey, values, diag, x, y) -> np.ndarray:
    """Float64 order-2 (quadratic triangle) interpolation with the C edge semantics."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    bad = np.isnan(x) | np.isnan(y)
    xc = np.clip(np.nan_to_num(x), ex[0], ex[-1])
    yc = np.clip(np.nan_to_num(y), ey[0], ey[-1])
    i, j = _cells(ex, xc), _cells(ey, yc)
    s = np.clip((xc - ex[i]) / (ex[i + 1] - ex[i]), 0.0, 1.0)
    t = np.clip((yc - ey[j]) / (ey[j + 1] - ey[j]), 0.0, 1.0)
    tri = _p2_tri(diag[j, i].astype(bool), s, t, 1.0)
    l1, l2, l3 = _p2_lambdas(tri, s, t, 1.0)
    v = _p2_nodes(values, i, j, tri)
    out = (v[0] * l1 * (2 * l1 - 1) + v[1] * l2 * (2 * l2 - 1) + v[2] * l3 * (2 * l3 - 1)
           + 4 * (v[3] * l1 * l2 + v[4] * l2 * l3 + v[5] * l1 * l3))
    return np.where(bad, 0.0, out)


def interp_any(order, xb, yb, values, diag, x, y) -> np.ndarray:
    """:func:`interp` (order 1) or :func:`interp2` on the element boundaries (order 2)."""
    if order == 2:
        return interp2(xb[::2], yb[::2], values, diag, x, y)
    return interp(xb, yb, values, diag, x, y)


def interp(xb, yb, values, diag, x, y) -> np.ndarray:
    """Float64 mesh interpolation with the C edge semantics (clamp; NaN -> 0)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    bad = np.isnan(x) | np.isnan(y)
    xc = np.clip(np.nan_to_num(x), xb[0], xb[-1])
    yc = np.clip(np.nan_to_num(y), yb[0], yb[-1])
    i, j = _cells(xb, xc), _cells(yb, yc)
    s = np.clip((xc - xb[i]) / (xb[i + 1] - xb[i]), 0.0, 1.0)
    t = np.clip((yc - yb[j]) / (yb[j + 1] - yb[j]), 0.0, 1.0)
    v = values
    out = _tri(v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1], s, t, diag[j, i].astype(bool))
    return np.where(bad, 0.0, out)


def mesh_lookup(mesh: Mesh, x, y) -> np.ndarray:
    """The mesh of exact node values, float64 (the scheme's own interpolation error)."""
    return interp_any(mesh.order, mesh.xb, mesh.yb, mesh.values, mesh.diag, x, y)


def mesh_lookup_f32(mesh: Mesh, x, y) -> np.ndarray:
    """The float32 table (node values rounded to float32), interpolated in float64."""
    return interp_any(mesh.order, mesh.xb.astype(np.float32).astype(float),
                      mesh.yb.astype(np.float32).astype(float),
                      mesh.values.astype(np.float32).astype(float), mesh.diag, x, y)


@dataclass(frozen=True)
class Q15Axis:
    """One Q15 mesh axis as the C stores it (biased counts u = q + 32768)."""

    start: np.ndarray   # uint16 (n-1,): u of each interval's left node (start[0] = 0)
    recip: np.ndarray   # uint16 (n-1,): round(2^(sh + 15) / width)
    shift: np.ndarray   # uint8 (n-1,): floor(log2(width))
    map: np.ndarray     # (2^mbits,): interval holding each bucket's left edge
    mbits: int

    @property
    def exact_map(self) -> bool:
        """No bucket holds a breakpoint inside it: the map gives the interval without a scan."""
        return bool(np.all((self.start.astype(np.int64)[1:] & ((1 << (16 - self.mbits)) - 1)) == 0))

    @property
    def recip_c(self) -> np.ndarray:
        """``fz_mesh_seg_q15_t.recip``: recip, but 16384 (with shift 15) for the one interval of
        width 65536 (shift 16): (d * 16384) >> 15 = (d * 32768) >> 16."""
        r = self.recip.astype(np.int64)
        return np.where(self.shift.astype(np.int64) >= 16, r >> 1, r).astype(np.uint16)

    @property
    def pmul(self) -> np.ndarray:
        """``fz_mesh_seg_q15_t.pmul``: 2^(15 - shift) mod 2^15, bit 15 set when recip_c != 32768."""
        p = (1 << np.maximum(15 - self.shift.astype(np.int64), 0)) & 0x7FFF
        return (p | np.where(self.recip_c.astype(np.int64) != 32768, 0x8000, 0)).astype(np.uint16)

    @property
    def map_stored(self) -> bool:
        """The C stores the map (uint8 entries); without it (over 256 intervals) it searches."""
        return self.start.size <= 256


def diag_halves(diag: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(hx, hy) with diag[j, i] = hx[i] ^ hy[j] (the union-jack pattern), or None if the
    diagonal bits are not separable (the C then keeps the bitmap)."""
    d = np.asarray(diag).astype(bool)
    hx = d[0, :] ^ d[0, 0]
    hy = d[:, 0]
    if np.array_equal(d, hx[None, :] ^ hy[:, None]):
        return hx, hy
    return None


def q15_axis(b: np.ndarray, var: Variable) -> Q15Axis:
    u = to_counts(b, var)
    if u[0] != 0 or u[-1] != 65536 or np.any(np.diff(u) <= 0):
        raise ValueError("mesh axis must start/end at the universe edges and increase strictly on the Q15 grid")
    start = u[:-1]
    width = np.diff(u)
    shift = np.floor(np.log2(width)).astype(np.int64)
    recip = np.floor(2.0 ** (shift + 15) / width + 0.5).astype(np.int64)
    mbits = q15_map_bits(start)
    edges = np.arange(1 << mbits, dtype=np.int64) << (16 - mbits)
    m = np.searchsorted(start, edges, side="right") - 1
    return Q15Axis(start.astype(np.uint16), recip.astype(np.uint16), shift.astype(np.uint8),
                   m.astype(np.uint16), mbits)


def f32_axis_map(b: np.ndarray, var: Variable) -> tuple[np.ndarray, int]:
    """(map, mbits) of a float32 mesh axis: uint16 intervals of each bucket's left edge, sized by
    :func:`map_bits` (a forward scan of <= 2 steps)."""
    start = to_counts(b, var)[:-1]
    mbits = map_bits(start)
    edges = np.arange(1 << mbits, dtype=np.int64) << (16 - mbits)
    return (np.searchsorted(start, edges, side="right") - 1).astype(np.uint16), mbits


def q15_map_bits(start_counts: np.ndarray) -> int:
    """Bucket bits of a Q15 map: the fewest (4 .. Q15_EXACT_MAP_BITS) for which every breakpoint
    is a bucket edge (the lookup needs no scan step), else :func:`map_bits`."""
    start = np.asarray(start_counts, dtype=np.int64)
    inner = start[1:]
    for mbits in range(4, Q15_EXACT_MAP_BITS + 1):
        if np.all((inner & ((1 << (16 - mbits)) - 1)) == 0):
            return mbits
    return map_bits(start)


def map_bits(start_counts: np.ndarray, max_scan: int = 2) -> int:
    """Fewest bucket bits (4..10) for which a forward scan from any bucket takes <= max_scan steps."""
    start = np.asarray(start_counts, dtype=np.int64)
    for mbits in range(4, 11):
        per = np.bincount(start >> (16 - mbits), minlength=1 << mbits)
        if per.max() <= max_scan:
            return mbits
    return 10


def _q15_frac(ax: Q15Axis, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = ax.map[u >> (16 - ax.mbits)].astype(np.int64)
    n1 = ax.start.size
    st = ax.start.astype(np.int64)
    for _ in range(64):  # the forward scan of the C (bounded: at most a few steps)
        step = (i + 1 < n1) & (st[np.minimum(i + 1, n1 - 1)] <= u)
        if not step.any():
            break
        i = i + step
    d = u - st[i]
    s = (d * ax.recip.astype(np.int64)[i]) >> ax.shift.astype(np.int64)[i]
    return i, np.minimum(s, 32768)


def q15_tri(A, B, C, D, s, t, anti) -> np.ndarray:
    """Barycentric Q15 triangle interpolation of biased values (the C's integer arithmetic)."""
    one = 32768
    ml = A * (one - s) + B * (s - t) + D * t
    mh = A * (one - t) + C * (t - s) + D * s
    al = A * (one - s - t) + B * s + C * t
    ah = D * (s + t - one) + B * (one - t) + C * (one - s)
    acc = np.where(anti, np.where(s + t <= one, al, ah), np.where(s >= t, ml, mh))
    return (acc + (one >> 1)) >> 15


def mesh_lookup_q15(table: np.ndarray, ax_x: Q15Axis, ax_y: Q15Axis, diag: np.ndarray,
                    qx: np.ndarray, qy: np.ndarray, order: int = 1) -> np.ndarray:
    """Bit-exact mirror of ``fz_mesh_lookup_q15`` (Q15 inputs, Q15 result)."""
    ux = np.asarray(qx, dtype=np.int64) + Q15_ONE
    uy = np.asarray(qy, dtype=np.int64) + Q15_ONE
    i, s = _q15_frac(ax_x, ux)
    j, tt = _q15_frac(ax_y, uy)
    anti = diag[j, i].astype(bool)
    if order == 2:
        one = 32768
        tri = _p2_tri(anti, s, tt, one)
        l1, l2, l3 = _p2_lambdas(tri, s, tt, one)
        w = [((l1 * l1) >> 14) - l1, ((l2 * l2) >> 14) - l2, ((l3 * l3) >> 14) - l3,
             (l1 * l2) >> 13, (l2 * l3) >> 13]
        w.append(one - sum(w))
        v = _p2_nodes(np.asarray(table, dtype=np.int64), i, j, tri)
        acc = sum(wk * vk for wk, vk in zip(w, v))
        return np.clip((acc + (one >> 1)) >> 15, -Q15_ONE, Q15_ONE - 1)
    t = np.asarray(table, dtype=np.int64) + Q15_ONE
    v = q15_tri(t[j, i], t[j, i + 1], t[j + 1, i], t[j + 1, i + 1], s, tt, anti)
    return v - Q15_ONE


@dataclass(frozen=True)
class MeshTableQ15:
    """A Q15 mesh as a build holds it (``fz_mesh_q15_t``, read back from C or from a design):
    what ``fz_lookup_q15`` reads for a table of the scheme "mesh"."""

    x: Q15Axis
    y: Q15Axis
    diag: np.ndarray       # bool (cells or elements along y, along x): anti-diagonal split
    data: np.ndarray       # int16 (ny, nx)
    order: int = 1

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    def lookup(self, qx, qy) -> np.ndarray:
        """Bit-exact ``fz_mesh_lookup_q15`` (arrays of Q15 inputs)."""
        return mesh_lookup_q15(self.data, self.x, self.y, self.diag, qx, qy, self.order)

    def slopes_per_count(self) -> tuple[float, float]:
        """Largest |change per Q15 input count| of the interpolant along x and y, in LSB
        (order 1: the gradient in a triangle is a difference of axis neighbours over their distance)."""
        v = self.data.astype(np.float64)
        ux = np.append(self.x.start.astype(np.float64), 65536.0)
        uy = np.append(self.y.start.astype(np.float64), 65536.0)
        if self.order != 1:
            raise ValueError("slopes_per_count: order-1 meshes only")
        gx = float(np.max(np.abs(np.diff(v, axis=1)) / np.diff(ux)[None, :]))
        gy = float(np.max(np.abs(np.diff(v, axis=0)) / np.diff(uy)[:, None]))
        return gx, gy


@dataclass(frozen=True)
class MeshTableF32:
    """A float32 mesh as a build holds it (``fz_mesh_f32_t``; order 1)."""

    x_node: np.ndarray     # float32 (nx,)
    y_node: np.ndarray     # float32 (ny,)
    diag: np.ndarray       # bool (ny - 1, nx - 1)
    data: np.ndarray       # float32 (ny, nx)
    order: int = 1

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    def slopes_per_count(self) -> tuple[float, float]:
        """Largest |change per 1/65536 of the axis| of the interpolant along x and y."""
        if self.order != 1:
            raise ValueError("slopes_per_count: order-1 meshes only")
        v = self.data.astype(np.float64)
        xn, yn = self.x_node.astype(np.float64), self.y_node.astype(np.float64)
        cx = np.diff(xn) * 65536.0 / (xn[-1] - xn[0])
        cy = np.diff(yn) * 65536.0 / (yn[-1] - yn[0])
        gx = float(np.max(np.abs(np.diff(v, axis=1)) / cx[None, :]))
        gy = float(np.max(np.abs(np.diff(v, axis=0)) / cy[:, None]))
        return gx, gy


def mesh_table_q15(mesh: Mesh, controller: Controller) -> MeshTableQ15:
    """The Q15 table of a design's mesh (what the generated C holds)."""
    return MeshTableQ15(q15_axis(mesh.ex, controller.error), q15_axis(mesh.ey, controller.rate),
                        np.asarray(mesh.diag, dtype=bool), sampling.to_q15(mesh.values, mesh.span).astype(np.int16),
                        mesh.order)


def mesh_eval_q15(mesh: Mesh, controller: Controller, e, de) -> np.ndarray:
    """Mirror of the Q15 build's ``fz_mesh_surface_eval``: quantise inputs, look up, scale."""
    e = np.asarray(e, dtype=float)
    de = np.asarray(de, dtype=float)
    q = mesh_lookup_q15(sampling.to_q15(mesh.values, mesh.span), q15_axis(mesh.ex, controller.error),
                        q15_axis(mesh.ey, controller.rate), mesh.diag,
                        sampling.input_to_q15(e, controller.error), sampling.input_to_q15(de, controller.rate),
                        mesh.order)
    lsb = np.float32(mesh.span / Q15_ONE)
    out = (q.astype(np.float32) * lsb).astype(np.float64)
    return np.where(np.isnan(e) | np.isnan(de), 0.0, out)


def q15_bound(mesh_or_span) -> float:
    """Extra error of the Q15 path over the exact mesh, normalised output units.

    One output LSB is ``span / 32768``. Table entries are rounded (<= 0.5 LSB); the barycentric
    weights of the three corners sum to 1, so that stays <= 0.5 LSB; the final rounding of the
    weighted sum adds <= 0.5 LSB; the Q15 fraction s = (d * r) >> sh is off by < 2 counts of
    32768 from the exact one (r rounded to 15 bits, truncation), which moves the result by
    < 2 / 32768 of the largest corner difference -- bounded by 2 * 65535 / 32768 = 4 LSB in
    the worst case but at most 2 * |delta| / 32768 in practice; and the input quantisation of
    ``fz_input_q15`` (<= 0.5 count of 65536 per input) moves it by the slope times that.
    This returns the LSB part only (1 LSB + 2 LSB fraction slack = 3 LSB); input and
    fraction terms that depend on the slope are added by :func:`q15_slack`.
    """
    span = mesh_or_span.span if isinstance(mesh_or_span, Mesh) else float(mesh_or_span)
    return 3.0 * span / Q15_ONE


def q15_slack(mesh: Mesh) -> float:
    """Q15 bound of a mesh: :func:`q15_bound` + input quantisation x steepest slope of the mesh."""
    v = mesh.values
    sx = np.max(np.abs(np.diff(v, axis=1)) / np.diff(mesh.xb)[None, :])
    sy = np.max(np.abs(np.diff(v, axis=0)) / np.diff(mesh.yb)[:, None])
    dx = (mesh.xb[-1] - mesh.xb[0]) / 65536.0
    dy = (mesh.yb[-1] - mesh.yb[0]) / 65536.0
    if mesh.order == 2:
        return q15_p2_slack(mesh)
    return q15_interp_slack(mesh, sx * dx + sy * dy)


#: Vertices (s, t) of the order-2 triangles 0..3 (:data:`P2_OFFSETS`) in element fractions.
P2_VERTICES = np.array([[(0, 0), (1, 0), (1, 1)], [(0, 0), (0, 1), (1, 1)],
                        [(0, 0), (1, 0), (0, 1)], [(1, 1), (1, 0), (0, 1)]], dtype=float)


def _p2_poly(tri, v, s, t):
    """The quadratic of triangle ``tri`` with node values ``v`` (6 arrays) at (s, t), extended
    beyond the triangle as the polynomial."""
    l1, l2, l3 = _p2_lambdas(tri, s, t, 1.0)
    return (v[0] * l1 * (2 * l1 - 1) + v[1] * l2 * (2 * l2 - 1) + v[2] * l3 * (2 * l3 - 1)
            + 4 * (v[3] * l1 * l2 + v[4] * l2 * l3 + v[5] * l1 * l3))


def p2_element_terms(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per element of an order-2 mesh, over the two triangles its diagonal bit selects: the
    largest |dp/ds| and |dp/dt| (per unit element fraction) and max |v_k - v_m13| over each
    triangle's six nodes. The gradient of a quadratic is linear, so its largest magnitude on a
    triangle is at a vertex; a central difference of half an element is exact for a quadratic."""
    v = np.asarray(mesh.values, dtype=np.float64)
    nex, ney = mesh.ex.size - 1, mesh.ey.size - 1
    jj, ii = np.meshgrid(np.arange(ney), np.arange(nex), indexing="ij")
    anti = np.asarray(mesh.diag, dtype=bool)[:ney, :nex]
    gs = np.zeros((ney, nex))
    gt = np.zeros((ney, nex))
    dv = np.zeros((ney, nex))
    for tri in range(4):
        use = anti if tri >= 2 else ~anti
        tarr = np.full((ney, nex), tri)
        nodes = _p2_nodes(v, ii, jj, tarr)
        for s0, t0 in P2_VERTICES[tri]:
            a = np.abs(_p2_poly(tarr, nodes, s0 + 0.5, t0) - _p2_poly(tarr, nodes, s0 - 0.5, t0))
            b = np.abs(_p2_poly(tarr, nodes, s0, t0 + 0.5) - _p2_poly(tarr, nodes, s0, t0 - 0.5))
            gs = np.where(use, np.maximum(gs, a), gs)
            gt = np.where(use, np.maximum(gt, b), gt)
        d = np.max(np.abs(np.array(nodes[:5]) - nodes[5]), axis=0)
        dv = np.where(use, np.maximum(dv, d), dv)
    return gs, gt, dv


def q15_p2_slack(mesh: Mesh) -> float:
    """The order-2 Q15 lookup against the exact quadratic interpolation of the unrounded mesh.

    ``fz_mesh_lookup_q15`` (order 2) finds the element exactly and its fractions s, t within 2
    counts of 32768 (as order 1, :func:`q15_interp_slack`); the barycentric l1 l2 l3 follow
    exactly. Five weights are floored products (l1^2 >> 14) - l1, (l1 l2) >> 13, ..., each within
    1 count below the exact one; the sixth is 32768 minus their sum, so the weights still sum to
    one and the weight error moves the sum by sum_k dw_k (v_k - v_m13) / 32768: < 5 max |v_k -
    v_m13| / 32768 over the triangle. The sum rounds once (1/2 LSB), the entries' own rounding
    moves the interpolant by <= 5/3 x 1/2 LSB (the Lebesgue constant of the 6-node triangle),
    plus 1 LSB for the clip to int16. The fraction error moves the point by < 2 / 32768 of the
    element along each axis, and the input quantisation of ``fz_input_q15`` (<= 0.51 count of
    65536) by <= 0.51 count: each times the interpolant's largest slope (:func:`p2_element_terms`,
    per element fraction; per count divided by the element's width in counts), the largest over
    all elements (a move may cross an element edge; the interpolant is continuous), widened
    by what the entries' rounding can change in those slopes and differences.
    """
    lsb = mesh.span / Q15_ONE
    gs, gt, dv = p2_element_terms(mesh)
    # the C interpolates the rounded entries (each <= 1 LSB off, the clip included): their slope
    # differs by <= 10 LSB per element fraction (sum over the basis of |d phi / ds| <= 10 on every
    # triangle), their differences to m13 by <= 2 LSB
    gs, gt, dv = gs + 10.0 * lsb, gt + 10.0 * lsb, dv + 2.0 * lsb
    cx = np.diff(mesh.ex) * 65536.0 / (mesh.ex[-1] - mesh.ex[0])       # element widths, counts
    cy = np.diff(mesh.ey) * 65536.0 / (mesh.ey[-1] - mesh.ey[0])
    per_count = float(np.max(gs / cx[None, :])) + float(np.max(gt / cy[:, None]))
    frac = 2.0 * (float(gs.max()) + float(gt.max())) / Q15_ONE
    return (5 / 6 + 0.5 + 1.0) * lsb + 5.0 * float(dv.max()) / Q15_ONE + frac + 0.51 * per_count


def q15_interp_slack(mesh: Mesh, slope_per_count: float) -> float:
    """The order-1 Q15 lookup against the exact linear interpolation of its (rounded) entries.

    ``fz_mesh_lookup_q15`` finds the cell exactly; its fraction s = (d * r) >> sh is within 2
    counts of 32768 of the exact d / width (r = round(2^(sh + 15) / width) is off by <= 1/2, and
    d < width < 2^(sh + 1), so d * r / 2^sh is within 1 count, the shift's floor adds < 1). In
    a triangle the value is linear in (s, t) with coefficients that are differences of two
    axis-neighbouring nodes (any of the two triangles of a cell; the interpolant is continuous
    across the diagonal), so the fraction error moves it by < 2 / 32768 of the largest such
    difference per axis. The barycentric sum is exact in uint32 and its rounding adds 1/2 LSB;
    the input quantisation of ``fz_input_q15`` (round to nearest, plus float32 roundoff: <= 0.51
    count of 65536 per input) moves it by the slope per count. The entries' own rounding (<= 1/2
    LSB, weights summing to 1) is added too, so the slack also holds against the unrounded mesh
    (:func:`fuzzygen.meshgen.mesh_bound` bounds the rounded entries' interpolation, where that
    half LSB is spare).
    """
    v = np.asarray(mesh.values, dtype=np.float64)
    ddx = float(np.max(np.abs(np.diff(v, axis=1)))) if v.shape[1] > 1 else 0.0
    ddy = float(np.max(np.abs(np.diff(v, axis=0)))) if v.shape[0] > 1 else 0.0
    return 1.0 * mesh.span / Q15_ONE + 2.0 * (ddx + ddy) / Q15_ONE + 0.51 * slope_per_count


def f32_slack(mesh: Mesh) -> float:
    """Bound of |float32 C mesh lookup - float64 mesh of float32 values|.

    With u = 2^-24: the cell fraction ``(x - x_i) * inv_i`` is 3 roundings of a value <= 1
    (<= 3u of the cell), moving the result by 3u x the largest corner difference per axis;
    the barycentric sum is ~6 operations on values <= M: <= 8 M u. Node positions stored as
    float32 are exact (they are on the Q15 grid).
    """
    v = mesh.values
    d = max(float(np.max(np.abs(np.diff(v, axis=a)))) for a in (0, 1))
    if mesh.order == 2:   # ~25 operations with weights up to 5/3 in sum, fraction error on 2x cells
        return 2.0 ** -24 * (12 * 2 * d + 40 * float(np.max(np.abs(v))))
    return 2.0 ** -24 * (6 * d + 8 * float(np.max(np.abs(v))) + 4 * 2 * d)


# ----------------------------------------------------------------------------------------
# Byte counts
# ----------------------------------------------------------------------------------------

def mesh_bytes(mesh: Mesh, controller: Controller, dtype: str) -> int:
    """Flash bytes of one mesh surface (data, axes, maps, diagonal bits, the struct)."""
    nx, ny = mesh.shape
    bits = (mesh.ex.size - 1) * (mesh.ey.size - 1)
    diag = (bits + 7) // 8
    if dtype == "q15":
        ax = [q15_axis(mesh.ex, controller.error), q15_axis(mesh.ey, controller.rate)]
        axes = sum(a.start.size * Q15_SEG_BYTES + (a.map.size if a.map_stored else 0) for a in ax)
        if diag_halves(mesh.diag) is not None:
            diag = 0
        return 2 * nx * ny + diag + axes + MESH_STRUCT_BYTES_Q15
    axes = sum((b.size * 4 + (b.size - 1) * 4 + 2 * (1 << map_bits(to_counts(b, v)[:-1])))
               for b, v in ((mesh.ex, controller.error), (mesh.ey, controller.rate)))
    return 4 * nx * ny + diag + axes + MESH_STRUCT_BYTES_F32


def uniform_bytes(nx: int, ny: int, dtype: str) -> int:
    return (2 if dtype == "q15" else 4) * nx * ny + UNIFORM_STRUCT_BYTES


# ----------------------------------------------------------------------------------------
# Point sets
# ----------------------------------------------------------------------------------------

def crease_points(controller: Controller, rng: np.random.Generator, per_line: int) -> tuple[np.ndarray, np.ndarray]:
    """Points on and beside the strong creases: MF grid lines, MF-cell midlines and diagonals."""
    bx, by = mf_breakpoints(controller.error), mf_breakpoints(controller.rate)
    mx = np.concatenate([bx, (bx[:-1] + bx[1:]) / 2])
    my = np.concatenate([by, (by[:-1] + by[1:]) / 2])
    eps = 1e-6
    es, ds = [], []
    for off in (-eps, 0.0, eps):
        for x in mx:       # vertical lines
            es.append(np.full(per_line, x + off))
            ds.append(rng.uniform(by[0], by[-1], per_line))
        for y in my:
            es.append(rng.uniform(bx[0], bx[-1], per_line))
            ds.append(np.full(per_line, y + off))
        for k in range(bx.size - 1):     # diagonals of every MF cell
            for m in range(by.size - 1):
                r = rng.uniform(0, 1, max(per_line // 4, 8))
                w, h = bx[k + 1] - bx[k], by[m + 1] - by[m]
                es.append(bx[k] + r * w + off)
                ds.append(by[m] + r * h)
                es.append(bx[k] + r * w + off)
                ds.append(by[m + 1] - r * h)
    e = np.clip(np.concatenate(es), bx[0], bx[-1])
    d = np.clip(np.concatenate(ds), by[0], by[-1])
    return e, d


def cell_points(xb: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre, edge midpoints and points on both diagonals of every mesh cell."""
    cx, cy = (xb[:-1] + xb[1:]) / 2, (yb[:-1] + yb[1:]) / 2
    es, ds = [], []
    for xs, ys in ((cx, cy), (cx, yb), (xb, cy)):
        mx, my = np.meshgrid(xs, ys)
        es.append(mx.ravel())
        ds.append(my.ravel())
    x0, y0 = np.meshgrid(xb[:-1], yb[:-1])
    w, h = np.meshgrid(np.diff(xb), np.diff(yb))
    for r in (0.25, 0.75):
        es += [(x0 + r * w).ravel(), (x0 + r * w).ravel()]
        ds += [(y0 + r * h).ravel(), (y0 + (1 - r) * h).ravel()]
    return np.concatenate(es), np.concatenate(ds)


def mesh_check_set(controller: Controller, mesh: Mesh | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The recorded error's point set: the controller check set + creases (+ mesh cell points)."""
    e0, d0 = sampling.check_set(controller)
    rng = np.random.default_rng(sampling.check_seed(controller) ^ 0x5EED)
    e1, d1 = crease_points(controller, rng, 256)
    parts_e, parts_d = [e0, e1], [d0, d1]
    if mesh is not None:
        e2, d2 = cell_points(mesh.xb, mesh.yb)
        parts_e.append(e2)
        parts_d.append(d2)
    return np.concatenate(parts_e), np.concatenate(parts_d)


def training_set(controller: Controller, n_random: int = 120_000) -> tuple[np.ndarray, np.ndarray]:
    """The search's point set (independent of the check set's random points)."""
    rng = np.random.default_rng(sampling.check_seed(controller) ^ 0x7EA1)
    ex, rx = controller.error.universe, controller.rate.universe
    e = [rng.uniform(ex.min, ex.max, n_random)]
    d = [rng.uniform(rx.min, rx.max, n_random)]
    ce, cd = crease_points(controller, rng, 512)
    return np.concatenate(e + [ce]), np.concatenate(d + [cd])


# ----------------------------------------------------------------------------------------
# Building a mesh
# ----------------------------------------------------------------------------------------

def axis_from_pattern(var: Variable, pattern: np.ndarray, order: int = 1) -> np.ndarray:
    """Nodes of ``var``'s axis: ``pattern`` (relative positions in [0, 1]) in every MF interval.

    Order 2: the pattern gives the element boundaries (snapped to even counts) and every
    element's midpoint is added.
    """
    b = mf_breakpoints(var)
    pts = [b[k] + (b[k + 1] - b[k]) * pattern for k in range(b.size - 1)]
    nodes = np.unique(snap(np.concatenate(pts), var, step=order))
    if order == 2:
        nodes = np.unique(np.concatenate([nodes, (nodes[:-1] + nodes[1:]) / 2]))
    return nodes


class _Sampler:
    """Samples the exact reference on a node grid."""

    def __init__(self, controller: Controller, evaluate: Evaluate):
        self.c = controller
        self.evaluate = evaluate

    def grid(self, xb: np.ndarray, yb: np.ndarray) -> dict[str, np.ndarray]:
        gx, gy = np.meshgrid(xb, yb)
        return self.evaluate(self.c, gx, gy)


def union_jack(xb: np.ndarray, yb: np.ndarray, cx: Variable, cy: Variable) -> np.ndarray:
    """The fixed diagonal choice: main diagonal in MF-cell quadrants s<1/2,t<1/2 and s>1/2,t>1/2."""
    def half(b, var):
        m = mf_breakpoints(var)
        c = (b[:-1] + b[1:]) / 2
        k = np.clip(np.searchsorted(m, c, side="right") - 1, 0, m.size - 2)
        return (c - m[k]) / (m[k + 1] - m[k]) >= 0.5
    hx, hy = half(xb, cx), half(yb, cy)
    return (hx[None, :] != hy[:, None]).astype(np.uint8)


@dataclass
class Design:
    """A sized surface: the chosen table, its recorded figures and the search trace."""

    controller: Controller
    output: Variable
    scheme: str                       # "mesh" or "uniform"
    dtype: str                        # "q15" or "float32"
    mesh: Mesh | None
    points: tuple[int, int]
    bytes: int
    tolerance: float                  # normalised
    met: bool
    stats: ErrorStats                 # the dtype's lookup vs the exact reference, check set
    stats_exact: ErrorStats           # exact node values (the scheme's own error)
    us_per_unit: float
    us_per_unit_span: float
    seconds: float
    check_points: int
    trace: list[tuple[int, int, float]] = field(default_factory=list)   # (nx, bytes, max error)

    @property
    def name(self) -> str:
        return f"{self.controller.name}_{self.output.name}".lower()


# ----------------------------------------------------------------------------------------
# Flat intervals and the ATmega2560's cycles
# ----------------------------------------------------------------------------------------

#: The ATmega2560 lookup's counted cycles (the comment blocks of fz_mesh_avr.S, FZ_MESH_FAST_ONLY as
#: every shipped image): the longest path with both axes on a map of <= 8 bits and power-of-two
#: widths, then what an axis adds (first axis, second axis) by its map and the widest of its
#: interval kinds: on a map of <= 8 bits (every width a multiple of 256 counts) a width that is
#: not a power of two; on a wider map a power of two, shift 7 (129 .. 255 counts), shift 8
#: (257 .. 511) and any other width that is not a power of two.
AVR_LOOKUP_CYCLES = 225
AVR_AXIS_CYCLES = {(False, "pow2"): (0, 0), (False, "odd"): (41, 37),
                   (True, "pow2"): (10, 10), (True, "shift7"): (23, 23), (True, "shift8"): (25, 25),
                   (True, "odd"): (51, 47)}
#: The cycle budget of one lookup when the YAML gives none (issue: <= 250 on the ATmega2560).
DEFAULT_LOOKUP_CYCLES = 250


def avr_lookup_cycles(ax: Q15Axis, ay: Q15Axis) -> int:
    """The longest ATmega2560 path through ``fz_mesh_avr.S`` for these two axes (counted in its
    comment blocks; a corner difference beyond int16, 14 .. 26 more, not included)."""
    n = AVR_LOOKUP_CYCLES
    for k, a in enumerate((ax, ay)):
        wide = a.mbits > 8
        odd = a.recip_c.astype(np.int64) != 32768
        kinds = {"pow2"}
        for sh in set(a.shift.astype(np.int64)[odd].tolist()):
            kinds.add({7: "shift7", 8: "shift8"}.get(sh, "odd") if wide else "odd")
        n += max(AVR_AXIS_CYCLES[(wide, kind)][k] for kind in kinds)
    return n


def flat_intervals(controller: Controller, out: Variable, evaluate: Evaluate, axis: int,
                   n: int = 33) -> np.ndarray:
    """Per MF interval of the error (axis 0) or rate (axis 1) input: True where the surface does
    not depend on that input there: every term of the input, as the reference reads it (its
    values on the sampled universe, interpolated), is constant on the interval (checked on every
    universe point inside it and 8n + 1 more: exact, the interpolant being linear in between),
    and the exact reference is constant along it on an n x 4n grid, the interval's edges
    included. A mesh needs no node inside such an interval: linear triangles reproduce a surface
    constant along one axis exactly from the interval's edge lines."""
    va, vo = (controller.error, controller.rate) if axis == 0 else (controller.rate, controller.error)
    m = mf_breakpoints(va)
    o = np.linspace(vo.universe.min, vo.universe.max, 4 * n + 1)
    o = np.unique(np.concatenate([o, mf_breakpoints(vo)]))
    flat = np.zeros(m.size - 1, bool)
    span = sampling.output_span(out)
    uni = reference.universe_array(va)
    for k in range(m.size - 1):
        # as the reference reads a term: its values on the sampled universe, interpolated
        z = np.linspace(m[k], m[k + 1], 8 * n + 1)
        z = np.unique(np.concatenate([z, uni[(uni > m[k]) & (uni < m[k + 1])]]))
        if any(np.ptp(np.interp(z, uni, reference.membership(t.mf, uni))) != 0.0 for t in va.terms):
            continue
        a = np.linspace(m[k], m[k + 1], n)
        ga, go = np.meshgrid(a, o)
        x, y = (ga, go) if axis == 0 else (go, ga)
        v = evaluate(controller, x, y)[out.name]
        flat[k] = bool(np.max(np.abs(v - v[:, :1])) <= 1e-12 * span)
    return flat


def fast_axis(nodes: np.ndarray, var: Variable, flat: np.ndarray, split: bool) -> np.ndarray:
    """``nodes`` without the nodes inside a ``flat`` MF interval (one interval spans it: the
    lookup there is bit-identical, with fewer bytes), and, with ``split``, such an interval of a
    width that is not a power of two cut into power-of-two pieces (the largest first), so that
    the AVR lookup takes no reciprocal multiply there (:func:`avr_lookup_cycles`). The pieces'
    starts are multiples of the interval's own alignment: the map needs no more bits. Other
    intervals keep their nodes: there the crease-aligned pattern decides (moving a node off it
    costs far more error than the multiply costs cycles; README "Measured")."""
    mf = to_counts(mf_breakpoints(var), var)
    u = to_counts(nodes, var)
    k = np.clip(np.searchsorted(mf, u, side="right") - 1, 0, mf.size - 2)
    inside = (u > mf[k]) & (u < mf[k + 1])
    u = u[~(inside & flat[k])]
    extra = []
    for j in np.nonzero(flat)[0] if split else []:
        a, w = int(mf[j]), int(mf[j + 1] - mf[j])
        while w & (w - 1):
            p = 1 << (w.bit_length() - 1)
            a += p
            w -= p
            extra.append(a)
    u = np.unique(np.concatenate([u, np.array(extra, dtype=np.int64)]))
    lo, hi = var.universe.min, var.universe.max
    return lo + u.astype(np.float64) * ((hi - lo) / 65536.0)


def _mesh_for(controller, out, pattern, sampler, span, order=1, layout=None):
    xb = axis_from_pattern(controller.error, pattern, order)
    yb = axis_from_pattern(controller.rate, pattern, order)
    if layout is not None:       # (flat error intervals, flat rate intervals, split)
        xb = fast_axis(xb, controller.error, layout[0], layout[2])
        yb = fast_axis(yb, controller.rate, layout[1], layout[2])
    vals = sampler.grid(xb, yb)[out.name]
    diag = union_jack(xb[::order], yb[::order], controller.error, controller.rate)
    return Mesh(xb, yb, vals, diag, span, order), None


def cell_errors(mesh: Mesh, e, d, truth) -> np.ndarray:
    """Max |mesh - truth| per cell (order 1) or element (order 2) over the points (e, d)."""
    xb, yb = mesh.ex, mesh.ey
    nx, ny = xb.size, yb.size
    err = np.abs(mesh_lookup(mesh, e, d) - truth)
    cell = _cells(yb, d) * (nx - 1) + _cells(xb, e)
    out = np.zeros((ny - 1) * (nx - 1))
    np.maximum.at(out, cell, err)
    return out.reshape(ny - 1, nx - 1)


def axis_errors(mesh: Mesh, cell_err: np.ndarray, edge_x: np.ndarray, edge_y: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Error attributed to each x interval and each y interval.

    ``edge_x`` (ny, nx-1) is the error at the midpoints of the horizontal cell edges (the 1-D
    interpolation error along x on the node lines), ``edge_y`` (ny-1, nx) the same along y.
    A cell's interior error is shared between the axes in proportion to its edge errors, so a
    crease or curvature along one direction refines only that axis.
    """
    ex = np.maximum(edge_x[:-1], edge_x[1:])          # (ny-1, nx-1)
    ey = np.maximum(edge_y[:, :-1], edge_y[:, 1:])
    tot = ex + ey + 1e-300
    sx = np.maximum(ex, cell_err * ex / tot)
    sy = np.maximum(ey, cell_err * ey / tot)
    return sx.max(axis=0), sy.max(axis=1)


def _pattern_errors(pattern: np.ndarray, mesh: Mesh, err_x: np.ndarray, err_y: np.ndarray,
                    controller: Controller) -> np.ndarray:
    """Max axis-interval error per relative interval of the pattern (all MF intervals, both axes)."""
    out = np.zeros(pattern.size - 1)
    for b, var, axis_err in ((mesh.ex, controller.error, err_x),
                             (mesh.ey, controller.rate, err_y)):
        m = mf_breakpoints(var)
        c = (b[:-1] + b[1:]) / 2
        k = np.clip(np.searchsorted(m, c, side="right") - 1, 0, m.size - 2)
        rel = (c - m[k]) / (m[k + 1] - m[k])
        p = np.clip(np.searchsorted(pattern, rel, side="right") - 1, 0, pattern.size - 2)
        np.maximum.at(out, p, axis_err)
    return out


def design_mesh(system: System, controller: Controller, out: Variable, tolerance: float,
                budget: int, dtype: str = "q15", evaluate: Evaluate = fast_evaluate,
                progress: Callable[[str], None] | None = None, max_steps: int = 200,
                margin: float = 0.95, batch: float = 0.97, order: int = 1,
                accept: Callable[[Design], bool] | None = None, cycle_budget: int | None = None) -> Design:
    """Greedy symmetric refinement of the mesh pattern until the tolerance or the budget.

    Each step bisects every relative interval of the pattern whose error is within ``batch``
    of the worst (and its mirror, keeping the pattern symmetric). When the training-set error
    (plus the Q15 rounding bound for Q15) is below ``margin * tolerance``, the mesh is
    measured on the check set; if that misses the tolerance the search goes on with a tighter
    target. Returns the first mesh whose *checked* error meets the tolerance, or, when the next
    refinement would exceed ``budget`` bytes, the last one measured (``met = False``).
    ``accept``: a further test a measured mesh must pass (e.g. its bound over the domain within
    the tolerance); a mesh that fails it counts as not met and the search goes on.
    Order 1: no node lies inside an MF interval where the surface does not depend on that input
    (:func:`flat_intervals`, :func:`fast_axis`); with a ``cycle_budget`` (ATmega2560 cycles per
    lookup) such an interval is also cut into power-of-two widths when the counted cycles of the
    lookup (:func:`avr_lookup_cycles`) would exceed the budget otherwise.
    """
    t0 = time.perf_counter()
    span = sampling.output_span(out)
    e, d = training_set(controller)
    truth = evaluate(controller, e, d)[out.name]
    sampler = _Sampler(controller, evaluate)
    pattern = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    trace: list[tuple[int, int, float]] = []
    slack = q15_bound(span) * (1.0 if order == 1 else 1.5) if dtype == "q15" else 0.0
    layout = None
    if order == 1:
        fx, fy = flat_intervals(controller, out, evaluate, 0), flat_intervals(controller, out, evaluate, 1)
        layout = (fx, fy, False)
        if cycle_budget is not None and (fx.any() or fy.any()):
            m0 = _mesh_for(controller, out, pattern, sampler, span, order, layout)[0]
            if avr_lookup_cycles(q15_axis(m0.ex, controller.error), q15_axis(m0.ey, controller.rate)) > cycle_budget:
                layout = (fx, fy, True)
    target = margin * tolerance
    last: tuple[Mesh, np.ndarray] | None = None
    result: Design | None = None
    for _ in range(max_steps):
        mesh, _ = _mesh_for(controller, out, pattern, sampler, span, order, layout)
        if mesh_bytes(mesh, controller, dtype) > budget:
            break
        # the cells' own centre / diagonal points join the training points of this step
        pe, pd = cell_points(mesh.xb, mesh.yb)
        pt = evaluate(controller, pe, pd)[out.name]
        ae, ad, at = np.concatenate([e, pe]), np.concatenate([d, pd]), np.concatenate([truth, pt])
        cell_err = cell_errors(mesh, ae, ad, at)
        nx, ny = mesh.shape
        perr_all = np.abs(mesh_lookup(mesh, pe, pd) - pt)
        k0 = (nx - 1) * (ny - 1)                       # cell_points order: centres, x-edges, y-edges
        edge_x = perr_all[k0:k0 + (nx - 1) * ny].reshape(ny, nx - 1)
        edge_y = perr_all[k0 + (nx - 1) * ny:k0 + (nx - 1) * ny + nx * (ny - 1)].reshape(ny - 1, nx)
        if order == 2:   # element edges: rows / columns on element boundaries, two sub-cells each
            ex2 = edge_x[::2]
            edge_x = ex2.reshape(ex2.shape[0], -1, 2).max(axis=2)
            ey2 = edge_y[:, ::2]
            edge_y = ey2.reshape(-1, 2, ey2.shape[1]).max(axis=1)
        err_x, err_y = axis_errors(mesh, cell_err, edge_x, edge_y)
        nbytes = mesh_bytes(mesh, controller, dtype)
        train_max = float(cell_err.max())
        trace.append((mesh.shape[0], nbytes, train_max))
        if progress:
            progress(f"{controller.name}.{out.name}: {mesh.shape[0]}x{mesh.shape[1]} mesh, "
                     f"{nbytes} B, max error {train_max:.3g}")
        last = (mesh, cell_err)
        if train_max + slack <= target:
            result = measure(system, controller, out, mesh, dtype, tolerance, t0, evaluate)
            if result.met and (accept is None or accept(result)):
                break
            target *= 0.8
            result = None
        perr = _pattern_errors(pattern, mesh, err_x, err_y, controller)
        new = []
        for k in np.nonzero(perr >= batch * perr.max())[0]:
            mid = 0.5 * (pattern[k] + pattern[k + 1])
            new += [mid, 1.0 - mid]
        pattern = np.unique(np.round(np.concatenate([pattern, new]) * 2 ** 20) / 2 ** 20)
    if result is None:
        if last is None:
            from .errors import FuzzygenError

            coarse = _mesh_for(controller, out, np.array([0.0, 0.25, 0.5, 0.75, 1.0]), sampler, span, order,
                               layout)[0]
            raise FuzzygenError(f"{controller.name}.{out.name}: a budget of {budget} bytes does not hold even "
                                f"the coarsest mesh ({mesh_bytes(coarse, controller, dtype)} bytes as {dtype})")
        result = measure(system, controller, out, last[0], dtype, tolerance, t0, evaluate)
    result.seconds = time.perf_counter() - t0
    result.trace = trace
    return result


def measure(system: System, controller: Controller, out: Variable, mesh: Mesh, dtype: str,
            tolerance: float, t0: float | None = None, evaluate: Evaluate = fast_evaluate) -> Design:
    """Record a mesh's figures on its check set (exact reference values)."""
    t0 = time.perf_counter() if t0 is None else t0
    ce, cd = mesh_check_set(controller, mesh)
    truth = evaluate(controller, ce, cd)[out.name]
    exact = ErrorStats.of(mesh_lookup(mesh, ce, cd) - truth)
    if dtype == "q15":
        stats = ErrorStats.of(mesh_eval_q15(mesh, controller, ce, cd) - truth)
    else:
        stats = ErrorStats.of(mesh_lookup_f32(mesh, ce, cd) - truth)
    return Design(controller, out, "mesh" if mesh.order == 1 else "mesh2", dtype, mesh, mesh.shape, mesh_bytes(mesh, controller, dtype),
                  tolerance, stats.max <= tolerance, stats, exact,
                  sampling.us_per_unit(system, controller, out), us_per_unit_span(system, out),
                  time.perf_counter() - t0, int(ce.size))


def us_per_unit_span(system: System, out: Variable) -> float:
    """µs of ESC pulse per normalised output unit with the issue's convention: k_tau x half the pulse span."""
    if system.vehicle and out.thrusters:
        p = system.vehicle.pwm[out.thrusters[0]]
        return out.scale * (p.max_us - p.neutral_us)
    return out.scale * 500.0


# ----------------------------------------------------------------------------------------
# Uniform bilinear and fixed schemes (for comparison and the report)
# ----------------------------------------------------------------------------------------

def uniform_error(controller: Controller, out: Variable, n: int, e, d, truth,
                  evaluate: Evaluate = fast_evaluate) -> float:
    """Max |bilinear n x n table - reference| on (e, d)."""
    ax = np.linspace(controller.error.universe.min, controller.error.universe.max, n)
    ay = np.linspace(controller.rate.universe.min, controller.rate.universe.max, n)
    gx, gy = np.meshgrid(ax, ay)
    tab = evaluate(controller, gx, gy)[out.name]
    r = (controller.error.universe.min, controller.error.universe.max)
    q = (controller.rate.universe.min, controller.rate.universe.max)
    return float(np.max(np.abs(sampling.lookup_f32(tab, r, q, e, d) - truth)))


def union_jack_error(controller: Controller, out: Variable, n: int, e, d, truth,
                     evaluate: Evaluate = fast_evaluate) -> float:
    """Max error of the uniform n x n grid with the fixed union-jack triangle split."""
    xb = np.linspace(controller.error.universe.min, controller.error.universe.max, n)
    yb = np.linspace(controller.rate.universe.min, controller.rate.universe.max, n)
    gx, gy = np.meshgrid(xb, yb)
    vals = evaluate(controller, gx, gy)[out.name]
    diag = union_jack(xb, yb, controller.error, controller.rate)
    return float(np.max(np.abs(interp(xb, yb, vals, diag, e, d) - truth)))


def finer(controller: Controller, factor: int = 10) -> Controller:
    """The controller with every universe sampled ``factor`` times finer."""
    def fine(v: Variable) -> Variable:
        u = v.universe
        return dataclasses.replace(v, universe=Universe(u.min, u.max, (u.points - 1) * factor + 1))
    return dataclasses.replace(controller, error=fine(controller.error), rate=fine(controller.rate),
                               outputs=tuple(fine(o) for o in controller.outputs))


def discretisation_error(controller: Controller, n: int = 20000) -> dict[str, ErrorStats]:
    """The reference's own discretisation error: 10x finer universes vs the configured ones."""
    ce, cd = sampling.check_set(controller)
    rng = np.random.default_rng(1)
    sel = rng.choice(ce.size, size=min(n, ce.size), replace=False)
    ce, cd = ce[sel], cd[sel]
    a = fast_evaluate(controller, ce, cd)
    b = fast_evaluate(finer(controller), ce, cd)
    return {o.name: ErrorStats.of(a[o.name] - b[o.name]) for o in controller.outputs}


def tolerance_of(system: System, controller: Controller, out: Variable) -> float | None:
    """The table spec's tolerance in normalised units (µs converted with :func:`us_per_unit`)."""
    tol = getattr(controller.table, "tolerance", None)
    if tol is None:
        return None
    kind, value = tol
    if kind == "percent":
        return value / 100.0 * (out.universe.max - out.universe.min)
    if kind == "us" and not sampling.drives_thrusters(system, out):
        from .errors import FuzzygenError

        raise FuzzygenError(f"table.tolerance in us needs outputs that drive thrusters through the vehicle's "
                            f"ESC map; '{out.name}' does not: give {{percent: X}} or {{value: X}}",
                            file=controller.source or None, line=controller.table.line or None,
                            field=f"controllers.{controller.name}.table.tolerance")
    return value / sampling.us_per_unit(system, controller, out) if kind == "us" else value


__all__ = ["Mesh", "Design", "design_mesh", "measure", "mesh_lookup", "mesh_lookup_f32", "mesh_eval_q15",
           "mesh_lookup_q15", "q15_axis", "diag_halves", "mesh_bytes", "uniform_bytes", "mesh_check_set", "fast_evaluate",
           "discretisation_error", "tolerance_of", "us_per_unit_span"]
