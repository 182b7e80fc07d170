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
    """Max over each element's 3 x 3 neighbourhood (edges replicated)."""
    p = np.pad(a, 1, mode="edge")
    out = a.copy()
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out = np.maximum(out, p[dy:dy + a.shape[0], dx:dx + a.shape[1]])
    return out


def _box_bounds(ax: np.ndarray, ay: np.ndarray, d: np.ndarray, kappa: float) -> np.ndarray:
    """Upper bound of |D| in each box of the tensor grid (ax, ay) with D = d on its nodes."""
    wx, wy = np.diff(ax), np.diff(ay)
    a = np.abs(d)
    corner = np.maximum(np.maximum(a[:-1, :-1], a[:-1, 1:]), np.maximum(a[1:, :-1], a[1:, 1:]))
    qx = np.abs(np.diff(d, axis=1)) / wx[None, :]           # (ny, nx - 1)
    qy = np.abs(np.diff(d, axis=0)) / wy[:, None]           # (ny - 1, nx)
    sx = _stencil_max(np.maximum(qx[:-1, :], qx[1:, :]))   # per box
    sy = _stencil_max(np.maximum(qy[:, :-1], qy[:, 1:]))
    return corner + kappa * (sx * wx[None, :] + sy * wy[:, None]) / 2


def search(controller: Controller, interpolants: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]],
           evaluate: Evaluate, nodes: tuple[int | np.ndarray, int | np.ndarray], *, per_cell: int = PER_CELL,
           kappa: float = KAPPA, max_depth: int = MAX_DEPTH, rel_tol: float = REL_TOL,
           rho: dict[str, float] | None = None, target: dict[str, float] | None = None,
           truth: dict[str, np.ndarray] | None = None) -> dict[str, Bound]:
    """Bound sup |interpolant - reference| for each output (see the module docstring); ``nodes``:
    the table's node positions (or counts, for uniform tables) along e and de.

    With ``target`` (a claimed bound per output, rho included) the search proves the claim
    instead: a box is resolved once its bound is at most the claim, and the result's
    ``open_boxes`` is 0 exactly when the claim is confirmed everywhere."""
    ax = dense_axis(controller.error, nodes[0], per_cell)
    ay = dense_axis(controller.rate, nodes[1], per_cell)
    ge, gd = np.meshgrid(ax, ay)
    if truth is None:  # else: the reference on this grid, from an earlier call (:func:`dense_grid`)
        truth = evaluate(controller, ge.ravel(), gd.ravel())
    out = {}
    for name, interp in interpolants.items():
        d = (interp(ge.ravel(), gd.ravel()) - truth[name]).reshape(ge.shape)
        points = d.size
        k = int(np.argmax(np.abs(d)))
        found, where = float(np.abs(d).ravel()[k]), (float(ge.ravel()[k]), float(gd.ravel()[k]))
        r = (rho or {}).get(name, 0.0)

        def threshold() -> float:
            return target[name] - r if target else found * (1 + rel_tol)

        ub = _box_bounds(ax, ay, d, kappa)
        # open boxes: (x0, x1, y0, y1)
        jy, jx = np.nonzero(ub > threshold())
        closed_max = float(ub[ub <= threshold()].max(initial=0.0))
        boxes = np.stack([ax[jx], ax[jx + 1], ay[jy], ay[jy + 1]], axis=1)
        depth = 0
        leftover = 0.0
        while boxes.size and depth < max_depth and not (target and found > threshold()):
            depth += 1
            # a 3 x 3 sub-grid per box: the 4 children and their own edges
            fx = np.linspace(0, 1, 3)
            sx = boxes[:, 0:1] + (boxes[:, 1:2] - boxes[:, 0:1]) * fx[None, :]     # (n, 3)
            sy = boxes[:, 2:3] + (boxes[:, 3:4] - boxes[:, 2:3]) * fx[None, :]
            pe = np.broadcast_to(sx[:, None, :], (len(boxes), 3, 3)).ravel()
            pd = np.broadcast_to(sy[:, :, None], (len(boxes), 3, 3)).ravel()
            t = evaluate(controller, pe, pd)[name]
            dd = (interp(pe, pd) - t).reshape(len(boxes), 3, 3)
            points += dd.size
            a = np.abs(dd)
            kk = int(np.argmax(a))
            if a.ravel()[kk] > found:
                found, where = float(a.ravel()[kk]), (float(pe[kk]), float(pd[kk]))
            hx = (boxes[:, 1] - boxes[:, 0]) / 2
            hy = (boxes[:, 3] - boxes[:, 2]) / 2
            # slopes: the steepest quotient of the parent's 12 sub-edges (its neighbourhood at this scale)
            qx = np.abs(np.diff(dd, axis=2)).reshape(len(boxes), -1).max(axis=1) / hx
            qy = np.abs(np.diff(dd, axis=1)).reshape(len(boxes), -1).max(axis=1) / hy
            child_ub, child_boxes = [], []
            for cy in (0, 1):
                for cx in (0, 1):
                    corner = np.maximum(np.maximum(a[:, cy, cx], a[:, cy, cx + 1]),
                                        np.maximum(a[:, cy + 1, cx], a[:, cy + 1, cx + 1]))
                    child_ub.append(corner + kappa * (qx * hx + qy * hy) / 2)
                    child_boxes.append(np.stack([sx[:, cx], sx[:, cx + 1], sy[:, cy], sy[:, cy + 1]], axis=1))
            cu = np.concatenate(child_ub)
            cb = np.concatenate(child_boxes)
            keep = cu > threshold()
            closed_max = max(closed_max, float(cu[~keep].max(initial=0.0)))
            boxes = cb[keep]
            leftover = float(cu[keep].max(initial=0.0))
        value = max(found, closed_max, leftover if boxes.size else 0.0) + r
        out[name] = Bound(value, found, where, r, points, int(len(boxes)))
    return out
