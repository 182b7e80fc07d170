"""Error bounds of a table against the reference over the whole input domain.

What a header, the manifest or ``fuzzygen report`` calls a table's maximum error is the number
:func:`surface_bounds` returns: an upper bound of ``|C lookup(x) - reference(x)|`` for every
``x`` in the domain (inputs outside it are clamped, so the domain is the universe box), not the
largest error some sample found. It is obtained in three parts:

1. **The interpolant against the reference**, ``D = B - f``, with ``B`` the exact (float64)
   bilinear interpolation of the stored table values and ``f`` the reference (the exact
   evaluator of scikit-fuzzy's inference). ``D`` is evaluated on a dense tensor grid:
   ``per_cell`` sub-intervals per table cell along each axis, with every membership-function
   breakpoint added as a grid line (the creases where the rule activations switch lie on or
   between them).
2. **Branch and bound over the grid's boxes.** Inside a box of widths ``wx, wy`` every point is
   within ``wx / 2, wy / 2`` of a corner, so ``|D| <= max |D(corners)| + (Lx wx + Ly wy) / 2``
   with ``Lx, Ly`` the box's slopes of ``D``. The slopes are estimated as ``kappa`` (2) times
   the largest difference quotient of ``D`` along the grid edges of the box and of its eight
   neighbours (at a crease the quotients of the neighbouring edges see the steeper side).
   Boxes whose bound exceeds the largest error found so far (plus ``rel_tol`` of it) are split
   into four and evaluated again, up to ``max_depth`` halvings; the search therefore samples
   densely exactly where the error could be largest, which is also where its peaks are. The
   bound is the largest box bound left, or the largest error found if that is larger. The
   assumption behind it, stated where the figure is quoted: within a box the slope of ``D`` is
   at most ``kappa`` times the steepest difference quotient measured around it.
3. **The C arithmetic**, ``rho``: what the C lookup adds to ``B`` (Q15: <= 1 LSB of the two
   rounding stages, plus the input's quantisation to a Q15 count, <= 1 count per axis times the
   table's steepest slope along it; float32: :func:`fuzzygen.tables.f32_lookup_bound`). The
   claim is ``bound(D) + rho``.

``fuzzygen verify`` re-runs the same search on the tables it reads back from the generated C and
checks the lookups themselves (the bit-exact mirror of the C) on the dense grid against each
claim.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import Controller, Variable

#: slope safety factor of the box bound (see the module docstring)
KAPPA = 2.0
#: sub-intervals of the dense grid per table cell, along each axis
PER_CELL = 8
#: halvings of a box the search may make
MAX_DEPTH = 7
#: a box is resolved when its bound is within this fraction of the largest error found
REL_TOL = 0.01

Evaluate = Callable[[Controller, np.ndarray, np.ndarray], dict[str, np.ndarray]]


@dataclass(frozen=True)
class Bound:
    """Sup |lookup - reference| over the domain is at most ``value`` (normalised output units)."""

    value: float            # the claim: search bound + rho
    found: float            # largest |B - f| evaluated anywhere in the search
    where: tuple[float, float]  # (e, de) of that point
    rho: float              # what the C arithmetic adds to the exact interpolant
    points: int             # reference evaluations of the search
    open_boxes: int         # boxes still above the found maximum at MAX_DEPTH (0: resolved)

    def as_dict(self) -> dict:
        return {"value": self.value, "found": self.found, "where": list(self.where), "rho": self.rho,
                "points": self.points, "open_boxes": self.open_boxes, "kappa": KAPPA, "per_cell": PER_CELL}


def _breakpoints(var: Variable) -> np.ndarray:
    lo, hi = var.universe.min, var.universe.max
    return np.array([b for t in var.terms for b in t.mf.breakpoints() if lo < b < hi], dtype=float)


def dense_axis(var: Variable, nodes: int | np.ndarray, per_cell: int = PER_CELL) -> np.ndarray:
    """The dense grid along one input: ``per_cell`` sub-intervals per table cell (``nodes``: the
    table's node positions, or their number for a uniform table) plus every MF breakpoint."""
    lo, hi = var.universe.min, var.universe.max
    n = np.linspace(lo, hi, nodes) if np.isscalar(nodes) else np.asarray(nodes, dtype=float)
    f = np.arange(per_cell) / per_cell
    base = np.concatenate([(n[:-1, None] + np.diff(n)[:, None] * f[None, :]).ravel(), n[-1:]])
    return np.unique(np.concatenate([base, _breakpoints(var)]))


def dense_grid(controller: Controller, nodes, per_cell: int = PER_CELL) -> tuple[np.ndarray, np.ndarray]:
    """The flattened (e, de) points of the dense grid :func:`search` starts from."""
    ge, gd = np.meshgrid(dense_axis(controller.error, nodes[0], per_cell), dense_axis(controller.rate, nodes[1], per_cell))
    return ge.ravel(), gd.ravel()


def bilinear(values: np.ndarray, xr: tuple[float, float], yr: tuple[float, float], x: np.ndarray,
             y: np.ndarray) -> np.ndarray:
    """Exact bilinear interpolation (float64) of a uniform table, inputs clamped to the axes."""
    ny, nx = values.shape
    gx = (np.clip(x, *xr) - xr[0]) / (xr[1] - xr[0]) * (nx - 1)
    gy = (np.clip(y, *yr) - yr[0]) / (yr[1] - yr[0]) * (ny - 1)
    ix = np.minimum(np.floor(gx).astype(np.int64), nx - 2)
    iy = np.minimum(np.floor(gy).astype(np.int64), ny - 2)
    tx, ty = gx - ix, gy - iy
    v = np.asarray(values, dtype=np.float64)
    top = v[iy, ix] * (1 - tx) + v[iy, ix + 1] * tx
    bot = v[iy + 1, ix] * (1 - tx) + v[iy + 1, ix + 1] * tx
    return top * (1 - ty) + bot * ty


def steepest_slopes(values: np.ndarray, xr: tuple[float, float], yr: tuple[float, float]) -> tuple[float, float]:
    """Largest |dB/dx|, |dB/dy| of the bilinear interpolant (attained on cell edges)."""
    ny, nx = values.shape
    v = np.asarray(values, dtype=np.float64)
    sx = np.abs(np.diff(v, axis=1)).max() * (nx - 1) / (xr[1] - xr[0])
    sy = np.abs(np.diff(v, axis=0)).max() * (ny - 1) / (yr[1] - yr[0])
    return float(sx), float(sy)


def q15_rho(values: np.ndarray, span: float, xr: tuple[float, float], yr: tuple[float, float]) -> float:
    """What the Q15 C path adds to the exact interpolant of its own table values (output units)."""
    sx, sy = steepest_slopes(values, xr, yr)
    count_x, count_y = (xr[1] - xr[0]) / 65536, (yr[1] - yr[0]) / 65536
    lsb = span / 32768
    return lsb * (1 + 2.0 ** -20) + sx * count_x + sy * count_y


def _stencil_max(a: np.ndarray) -> np.ndarray:
    """Max over each element's 3 x ... x 3 neighbourhood (edges replicated), any dimension."""
    from scipy.ndimage import maximum_filter

    return maximum_filter(a, size=3, mode="nearest")


def _widths(axes: list[np.ndarray], d: int) -> list[np.ndarray]:
    """Per input k (first input first): the grid's box widths along k, shaped to broadcast over
    the array of boxes (axes in numpy order: last input first)."""
    out = []
    for k, a in enumerate(axes):
        shape = [1] * d
        shape[d - 1 - k] = a.size - 1
        out.append(np.diff(a).reshape(shape))
    return out


def _box_bounds_nd(axes: list[np.ndarray], d: np.ndarray, kappa: float) -> np.ndarray:
    """Upper bound of |D| in each box of the tensor grid ``axes`` (first input first) with D = d
    on its nodes (``d`` shaped (n_{d-1}, ..., n_0))."""
    nd = d.ndim
    a = np.abs(d)
    corner = a
    for ax in range(nd):   # max over the 2^d corners: pairwise along each array axis
        corner = np.maximum(corner.take(np.arange(corner.shape[ax] - 1), axis=ax),
                            corner.take(np.arange(1, corner.shape[ax]), axis=ax))
    w = _widths(axes, nd)
    acc = 0.0
    for k in range(len(axes)):   # first input first, as the 2-D sum (x, then y)
        ax = nd - 1 - k
        q = np.abs(np.diff(d, axis=ax)) / w[k]
        for other in range(nd):  # the box's edges along k: max over the pairs of the other axes
            if other != ax:
                q = np.maximum(q.take(np.arange(q.shape[other] - 1), axis=other),
                               q.take(np.arange(1, q.shape[other]), axis=other))
        acc = acc + _stencil_max(q) * w[k]
    return corner + kappa * acc / 2


def _box_bounds(ax: np.ndarray, ay: np.ndarray, d: np.ndarray, kappa: float) -> np.ndarray:
    """Upper bound of |D| in each box of the tensor grid (ax, ay) with D = d on its nodes."""
    return _box_bounds_nd([ax, ay], d, kappa)


def _mesh(axes: list[np.ndarray]) -> list[np.ndarray]:
    """The flattened points of the tensor grid (first input first), the last input slowest."""
    m = np.meshgrid(*axes[::-1], indexing="ij")
    return [g.ravel() for g in m[::-1]]


PointEval = Callable[[list[np.ndarray]], np.ndarray]


def search_nd(axes: list[np.ndarray], interp: PointEval, truth_of: PointEval, *, kappa: float = KAPPA,
              max_depth: int = MAX_DEPTH, rel_tol: float = REL_TOL, rho: float = 0.0,
              target: float | None = None, truth: np.ndarray | None = None,
              max_points: int | None = None, cap: float | None = None) -> Bound:
    """Bound sup |interp - reference| over the box spanned by the dense tensor grid ``axes``
    (one sorted array per input, first input first; see the module docstring): ``interp`` and
    ``truth_of`` take one array of coordinates per input. ``truth``: the reference on the grid's
    points (:func:`_mesh` order), from an earlier call. With ``target`` (the claim, rho included) a
    box is resolved once its bound is at most the claim, and ``open_boxes`` is 0 exactly when the
    claim is confirmed everywhere. ``max_points``: when splitting every open box would take the
    evaluations past it, only the boxes of the largest bounds that fit are split (the others are
    held, and count in the bound with their own)."""
    nd = len(axes)
    pts = _mesh(axes)
    shape = tuple(a.size for a in axes[::-1])
    if truth is None:
        truth = truth_of(pts)
    d = (interp(pts) - truth).reshape(shape)
    points = d.size
    k = int(np.argmax(np.abs(d)))
    found, where = float(np.abs(d).ravel()[k]), tuple(float(p[k]) for p in pts)
    r = rho

    def threshold() -> float:
        return target - r if target is not None else found * (1 + rel_tol)

    ub = _box_bounds_nd(axes, d, kappa)
    if cap is not None:
        ub = np.minimum(ub, cap)
    idx = np.nonzero(ub > threshold())         # numpy order: last input first
    closed_max = float(ub[ub <= threshold()].max(initial=0.0))
    # open boxes: (lo_0, hi_0, lo_1, hi_1, ...) per input, first input first
    boxes = np.stack([c for k in range(nd) for c in (axes[k][idx[nd - 1 - k]], axes[k][idx[nd - 1 - k] + 1])], axis=1)
    bub = ub[idx]                               # each open box's bound
    held = np.zeros((0, 2 * nd))                # boxes left unsplit by max_points, and their bounds
    held_ub = np.zeros(0)
    depth = 0
    leftover = float(ub[ub > threshold()].max(initial=0.0))   # the open boxes, if none is split
    fx = np.linspace(0, 1, 3)
    while boxes.size and depth < max_depth and not (target is not None and found > threshold()):
        if max_points is not None and points + len(boxes) * 3 ** nd > max_points:
            # within the evaluation budget: split the boxes of the largest bounds, hold the others
            room = max(0, (max_points - points) // 3 ** nd)
            if room == 0:
                break
            order = np.argsort(-bub, kind="stable")
            held = np.concatenate([held, boxes[order[room:]]])
            held_ub = np.concatenate([held_ub, bub[order[room:]]])
            boxes, bub = boxes[order[:room]], bub[order[:room]]
        depth += 1
        n = len(boxes)
        # a 3 x ... x 3 sub-grid per box: its 2^d children and their own edges
        sub = [boxes[:, 2 * k:2 * k + 1] + (boxes[:, 2 * k + 1:2 * k + 2] - boxes[:, 2 * k:2 * k + 1]) * fx[None, :]
               for k in range(nd)]                                               # (n, 3) per input
        full = (n,) + (3,) * nd
        p = []
        for k in range(nd):
            shp = [n] + [1] * nd
            shp[nd - k] = 3
            p.append(np.broadcast_to(sub[k].reshape(shp), full).ravel())
        t = truth_of(p)
        dd = (interp(p) - t).reshape(full)
        points += dd.size
        a = np.abs(dd)
        kk = int(np.argmax(a))
        if a.ravel()[kk] > found:
            found, where = float(a.ravel()[kk]), tuple(float(q[kk]) for q in p)
        h = [(boxes[:, 2 * k + 1] - boxes[:, 2 * k]) / 2 for k in range(nd)]
        # slopes: the steepest quotient of the parent's sub-edges (its neighbourhood at this scale)
        acc = 0.0
        for k in range(nd):
            qk = np.abs(np.diff(dd, axis=nd - k)).reshape(n, -1).max(axis=1) / h[k]
            acc = acc + qk * h[k]
        slope_term = kappa * acc / 2
        child_ub, child_boxes = [], []
        for bits in np.ndindex(*(2,) * nd):        # numpy order: last input's half first
            c = [bits[nd - 1 - k] for k in range(nd)]  # per input, first input first
            corner = None
            for cb in np.ndindex(*(2,) * nd):
                sl = (slice(None),) + tuple(bits[j] + cb[j] for j in range(nd))
                corner = a[sl] if corner is None else np.maximum(corner, a[sl])
            child_ub.append(corner + slope_term)
            child_boxes.append(np.stack([col for k in range(nd) for col in (sub[k][:, c[k]], sub[k][:, c[k] + 1])],
                                        axis=1))
        cu = np.concatenate(child_ub)
        if cap is not None:
            cu = np.minimum(cu, cap)
        cb = np.concatenate(child_boxes)
        keep = cu > threshold()
        closed_max = max(closed_max, float(cu[~keep].max(initial=0.0)))
        boxes = cb[keep]
        bub = cu[keep]
        leftover = float(cu[keep].max(initial=0.0))
    held_max = float(held_ub[held_ub > threshold()].max(initial=0.0))
    value = max(found, closed_max, leftover if boxes.size else 0.0, held_max) + r
    return Bound(value, found, where, r, points, int(len(boxes)) + int(np.count_nonzero(held_ub > threshold())))


def search(controller: Controller, interpolants: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]],
           evaluate: Evaluate, nodes: tuple[int | np.ndarray, int | np.ndarray], *, per_cell: int = PER_CELL,
           kappa: float = KAPPA, max_depth: int = MAX_DEPTH, rel_tol: float = REL_TOL,
           rho: dict[str, float] | None = None, target: dict[str, float] | None = None,
           truth: dict[str, np.ndarray] | None = None) -> dict[str, Bound]:
    """Bound sup |interpolant - reference| for each output of a two-input controller
    (:func:`search_nd` on the dense grid of :func:`dense_axis`); ``nodes``: the table's node
    positions (or counts, for uniform tables) along e and de.

    With ``target`` (a claimed bound per output, rho included) the search proves the claim
    instead: a box is resolved once its bound is at most the claim, and the result's
    ``open_boxes`` is 0 exactly when the claim is confirmed everywhere."""
    axes = [dense_axis(controller.error, nodes[0], per_cell), dense_axis(controller.rate, nodes[1], per_cell)]
    if truth is None:  # else: the reference on this grid, from an earlier call (:func:`dense_grid`)
        truth = evaluate(controller, *_mesh(axes))
    out = {}
    for name, interp in interpolants.items():
        out[name] = search_nd(axes, lambda p, f=interp: f(p[0], p[1]),
                              lambda p, n=name: evaluate(controller, p[0], p[1])[n],
                              kappa=kappa, max_depth=max_depth, rel_tol=rel_tol, rho=(rho or {}).get(name, 0.0),
                              target=None if target is None else target[name], truth=truth[name])
    return out
