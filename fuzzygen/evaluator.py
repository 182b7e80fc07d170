"""Exact, vectorised evaluation of a scikit-fuzzy Mamdani control system.

:class:`Evaluator` computes what ``skfuzzy.control.ControlSystemSimulation(system,
clip_to_bounds=...)`` computes in array mode, for many points at once and without Python loops
over points, universe samples or segments. It reads a built :class:`skfuzzy.control.ControlSystem`
(the antecedents, consequents, terms and rules) and reproduces scikit-fuzzy 0.5's arithmetic:

* **Inputs.** With ``clip_to_bounds`` the value is clamped to the universe's ``[min, max]``
  (``np.fmin`` / ``np.fmax``); without it a value outside the universe is an error.
* **Fuzzification.** ``interp_membership``, i.e. ``np.interp(value, universe, mf, left=0,
  right=0)``; the evaluator uses the same formula (``slope[j] * (v - x[j]) + mf[j]``) and gets
  bit-identical memberships.
* **Rules.** The rule's own ``and_func`` / ``or_func`` (default ``np.fmin`` / ``np.fmax``) for
  every ``&`` / ``|`` in its antecedent, ``1 - x`` for ``~``; activation is the firing strength
  *times* the consequent's weight (``term % w``); several rules hitting one term are combined with
  the consequent's ``accumulation_method`` (default ``np.fmax``), called in scikit-fuzzy's rule
  order. These functions are called as given, so any vectorised replacement behaves as in
  scikit-fuzzy.
* **Implication and aggregation.** Each term is cut at its accumulated activation
  (``np.minimum(cut, mf)``) and the output membership is ``max(0, max over terms)``.
* **Upsampling.** Before defuzzifying, scikit-fuzzy adds to the output universe every point where a
  term crosses its cut level (``CrispValueCalculator.find_memberships`` with
  ``_interp_universe_fast``: the segments where ``mf >= cut`` changes, or ``mf > 0`` when the cut
  is exactly 0, linearly interpolated), merges them with ``np.union1d`` and evaluates the cut terms
  there by interpolation. The centroid of that piecewise-linear function differs from a plain
  trapezoid centroid over the original universe (7e-5 at most on a 3x3 partition controller,
  3e-4 on a 5x5 one, universes of 201 points); the evaluator reproduces the upsampled result.
* **Defuzzification.** ``skfuzzy.defuzz`` on the upsampled universe: ``centroid`` and
  ``bisector`` (exact-area formulas per segment, including scikit-fuzzy's bookkeeping quirks),
  ``mom``, ``som``, ``lom``. Method names are matched like scikit-fuzzy does (case-insensitive
  substring, in that order).

Three code paths compute the same thing:

* The *general* path builds, per chunk of points, the output membership on the whole universe
  and the sorted, de-duplicated upsampled universe, and runs scikit-fuzzy's formulas on it with
  the same operations in the same order (including ``defuzz``'s per-segment branches and its
  left-to-right sums), so its results are normally bit-identical to scikit-fuzzy's. It handles
  every supported membership shape and method; its cost is O(universe size) per point.
* The *fast* path serves ``centroid`` outputs whose used terms form a chain: each term is
  non-negative and unimodal and only neighbouring terms overlap, on the falling side of the left
  one and the rising side of the right one (the usual triangles, trapezoids and shoulders). The
  cut output membership is then owned piecewise by single terms, so its trapezoid sums are
  differences of precomputed prefix sums, and each cut crossing adds one small triangle (two
  crossings in one universe segment are merged exactly). That is O(terms) work per point and
  agrees with scikit-fuzzy to ~1e-15; points with three or more crossings in one segment go to
  the general path. ``Evaluator.from_control_system(..., fast=False)`` disables it.
* The *segment* path serves every other output (and method): the same output membership on
  the universe and the same extra points as the general path, but without merging them into
  one sorted universe per point. The points are first grouped by their set of terms with a
  positive cut, so the membership on the universe is built from those terms only (runs of
  points; bit-identical, since a term cut at 0 cannot raise the max). Centroid sums are one
  product of that membership, in cache-sized blocks of points, with fixed trapezoid weights,
  plus, in the few segments holding extra points, the polyline through them minus the
  segment's chord (the memberships there from the terms, in ``np.interp``'s formula);
  mom / som / lom take the maxima over both point sets; bisector finds the half-area segment
  from the corrected cumulative areas at the ends of blocks of 16 segments, then inside one
  block, and applies skfuzzy's formula there. A cumulative area within rounding of half at a
  universe point where the membership is positive and linear on both sides moves the answer
  by at most rounding / membership (kept); elsewhere such ties, and a few other delicate
  cases, go to the general path. It agrees with the general path to rounding (~1e-14 of the
  range: sums in another order). ``fast=False`` also disables it.

Deliberate differences from scikit-fuzzy, all for inputs it does not handle meaningfully:

* **No rule fires** (the output membership is zero everywhere) for some point: scikit-fuzzy raises
  ``skfuzzy.defuzzify.EmptyMembershipError`` in array mode (and, in scalar mode, silently leaves the
  output out of ``sim.output``) for ``centroid`` / ``bisector``, and returns a meaningless value
  for ``mom`` / ``som`` / ``lom`` (the mean, minimum and maximum of the whole universe).
  :meth:`Evaluator.evaluate` raises :class:`NoRuleFiredError`
  (a ``ValueError`` and a ``skfuzzy.control.exceptions.EmptyMembershipError``) naming the point,
  for every method, or returns NaN there with ``on_empty="nan"``.
* **NaN inputs** are rejected with :class:`InvalidInputError`. (In scikit-fuzzy a NaN in an input
  array disables clipping for the whole array, so its out-of-range values then fire nothing, and
  because ``np.fmin`` / ``np.fmax`` ignore NaN, the NaN input's clauses silently drop out of the
  rules at that point.) Infinite inputs are clipped like any other out-of-range value.
* **Out-of-range inputs without clipping** raise :class:`InputOutOfBoundsError` (an ``IndexError``
  like scikit-fuzzy's, and a ``ValueError``) naming the point. scikit-fuzzy compares the range with
  ``max(values, 0)`` / ``min(values, 0)`` and so also rejects in-range inputs of universes that
  do not contain 0; the evaluator does not copy that.
* **Consequent terms that no rule uses** are ignored, as in scikit-fuzzy's scalar mode (its array
  mode fails with a ``TypeError``).

Not supported (raise ``NotImplementedError`` when the evaluator is built): intermediary variables
(a consequent used in an antecedent), terms given as labels instead of crisp values, non-1-D or
non-increasing universes.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from skfuzzy import control as ctrl
    from skfuzzy.control.exceptions import EmptyMembershipError as _SkfuzzyEmptyMembershipError
    from skfuzzy.control.antecedent_consequent import accumulation_max as _accumulation_max
    from skfuzzy.control.term import Term, TermAggregate

__all__ = [
    "Evaluator",
    "EvaluatorError",
    "InvalidInputError",
    "InputOutOfBoundsError",
    "NoRuleFiredError",
    "DEFUZZ_METHODS",
]

#: Defuzzification methods the evaluator reproduces (scikit-fuzzy's names).
DEFUZZ_METHODS = ("centroid", "bisector", "mom", "som", "lom")

_EPS = float(np.finfo(float).eps)

#: Points per block on the fast centroid path. Its widest temporaries are (crossing slots x
#: points); numpy is markedly faster while they stay below ~128 kB (no fresh pages per call).
_FAST_BLOCK = 1536

#: Points x universe samples per block on the segment path (its (points x n) temporaries): the
#: best of 65,536 / 131,072 / 262,144 on each of the washer (4 inputs, n = 241), bisector,
#: gaussian and bell output terms (n = 121), timed side by side in one process; larger blocks
#: spread the cost of the ~40 small numpy calls for the extra points, smaller ones stay in cache.
_SEGMENT_ELEMENTS = 131072
#: points per block of the mom / som / lom chain path (per point a few (terms x slots) arrays)
_MAXIMA_BLOCK = 1536
#: Points x universe samples per block of the output membership on the universe when only its
#: trapezoid sums are needed (centroid on the segment path): two such float64 arrays stay in a
#: 512 kB L2 cache.
_MEMBERSHIP_ELEMENTS = 24576
#: Samples x points per block of the bisector's transposed output membership (its operations
#: run along rows of points, so blocks may be larger than :data:`_MEMBERSHIP_ELEMENTS`).
_AREA_ELEMENTS = 98304
#: Points per call of the centroid / bisector segment path (no points x universe arrays
#: beyond cache-sized blocks; its crossing bookkeeping is O(points x slots)).
_SEGMENT_CENTROID_BLOCK = 8192
#: Segments per block of the bisector's half-area search (cumulative areas at block ends by
#: one product with fixed weights, then the running sum inside one block).
_AREA_BLOCK = 16
#: A term whose positive cuts form more runs of consecutive points than this is applied to
#: every point of a block (points are sorted by their set of firing terms first, so a term
#: usually fires on a few runs).
_MAX_RUNS = 16
#: Bisector: a cumulative area within rounding of half at a universe point where the output
#: membership is f > 0 moves the answer by at most (rounding / f) whichever segment skfuzzy's
#: sums pick; the segment path keeps such points when that is below this fraction of the
#: output range (else the general path, summed as skfuzzy sums, decides them).
_BISECTOR_TIE_SHIFT = 1e-12


# ----------------------------------------------------------------------------------------
# Errors
# ----------------------------------------------------------------------------------------

class EvaluatorError(ValueError):
    """Base class of the errors :meth:`Evaluator.evaluate` raises (about the inputs given, or
    inputs the rule base does not cover)."""


class InvalidInputError(EvaluatorError):
    """An input is missing, unknown, NaN or of the wrong shape."""


class InputOutOfBoundsError(EvaluatorError, IndexError):
    """An input lies outside its universe and ``clip_to_bounds`` is off."""


class NoRuleFiredError(EvaluatorError, _SkfuzzyEmptyMembershipError):
    """No rule gives an output any membership at some input point.

    Attributes
    ----------
    output:
        Name of the output (consequent).
    index:
        Flat index of the first such point in the (broadcast) input arrays.
    point:
        The input values there, by input name (as given, before clipping).
    count:
        Number of such points found (in the chunk where the first one was found).
    """

    def __init__(self, output: str, index: int, point: Mapping[str, float], count: int) -> None:
        where = ", ".join(f"{k}={float(v)!r}" for k, v in point.items())
        more = f" (and {count - 1} more point(s) in the same chunk)" if count > 1 else ""
        msg = (f"no rule fires for output '{output}' at input point {where} "
               f"(flat index {index}){more}: its membership is zero over the whole universe, "
               f"so it cannot be defuzzified; the rule base does not cover this input")
        ValueError.__init__(self, msg)
        self.output = output
        self.index = index
        self.point = dict(point)
        self.count = count


# ----------------------------------------------------------------------------------------
# np.searchsorted on fixed sorted arrays, for many queries at once
# ----------------------------------------------------------------------------------------

def _finish_search(t, bucket: np.ndarray, q: np.ndarray, side: str) -> np.ndarray:
    """The common end of both searchers: from the candidate range of each query's bucket
    (``t.lo_tab``/``t.hi_tab``, over the packed distinct values ``t.u``) to the count of values
    below it (``t.cnt``)."""
    lo = t.lo_tab[bucket]
    below = np.less if side == "left" else np.less_equal
    u = t.u
    if t.span <= 4:
        # step over the (at most `span`) candidates; u is sorted, so this stops in place
        for _ in range(t.span):
            lo += below(u[lo], q)
    else:
        hi = t.hi_tab[bucket]
        for _ in range(t.rounds):
            mid = (lo + hi) >> 1
            go = below(u[mid], q)
            lo += go * (mid + 1 - lo)
            hi -= ~go * (hi - mid)
    return t.cnt[lo]


class _Searcher:
    """``np.searchsorted(arrays[k], q, side)`` for a few fixed, finite, non-decreasing arrays.

    ``np.searchsorted`` costs a full binary search per query. Here each array is reduced to its
    distinct values, a uniform bucket table over their range narrows a query to one or two
    candidates, a few vectorised steps finish, and the count of values below is looked up. Row
    ``r`` of a query matrix is searched in array ``tables[r]``, so one call serves many arrays.
    The result is exactly ``np.searchsorted``'s for every non-NaN query.
    """

    def __init__(self, arrays: list[np.ndarray]) -> None:
        u_all, cnt_all, lo_all, hi_all = [], [], [], []
        shift, scale, first_b, last_b = [], [], [], []
        span = 0
        pu = pb = 0
        for v in arrays:
            v = np.asarray(v, dtype=np.float64)
            if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(np.diff(v) < 0):
                raise ValueError("internal: _Searcher needs finite non-decreasing 1-D arrays")
            u, first = np.unique(v, return_index=True)
            lo_v, hi_v = (u[0], u[-1]) if u.size > 1 else (u[0] - 1.0, u[0] + 1.0)
            nb = max(4 * u.size, 16)
            sc = nb / (hi_v - lo_v)
            k = np.arange(nb)
            # a query whose computed bucket is k lies, allowing for rounding, in buckets k-1..k+1
            lo_tab = np.searchsorted(u, lo_v + (k - 1) / sc, side="left")
            hi_tab = np.searchsorted(u, lo_v + (k + 2) / sc, side="right")
            span = max(span, int(np.max(hi_tab - lo_tab)))
            # bucket of q: q * scale + shift, clipped to [first_b, last_b] (global numbering)
            scale.append(sc), shift.append(pb - lo_v * sc)
            first_b.append(pb), last_b.append(pb + nb - 1)
            lo_all.append(lo_tab + pu), hi_all.append(hi_tab + pu)
            # NaN is never "< q" or "<= q": a search stops at the end of its array
            u_all.append(np.append(u, np.nan))
            # count(v < u[k]) = first[k]; past the last distinct value: all of v
            cnt_all.append(np.append(first, v.size))
            pb += nb
            pu += u.size + 1
        self.u = np.concatenate(u_all)
        self.cnt = np.concatenate(cnt_all).astype(np.intp)
        self.lo_tab = np.concatenate(lo_all).astype(np.intp)
        self.hi_tab = np.concatenate(hi_all).astype(np.intp)
        self.scale = np.array(scale)
        self.shift = np.array(shift)
        self.first_b = np.array(first_b, dtype=np.float64)
        self.last_b = np.array(last_b, dtype=np.float64)
        self.span = span
        self.rounds = max(1, math.ceil(math.log2(span + 1))) if span > 0 else 0

    def search(self, tables: np.ndarray, q: np.ndarray, side: str = "left") -> np.ndarray:
        """``np.searchsorted(arrays[tables[r]], q[r], side)`` for each row r of 2-D ``q``."""
        tables = np.asarray(tables, dtype=np.intp)
        y = q * self.scale[tables][:, None]
        y += self.shift[tables][:, None]
        np.maximum(y, self.first_b[tables][:, None], out=y)
        np.minimum(y, self.last_b[tables][:, None], out=y)
        return _finish_search(self, y.astype(np.intp), q, side)

    def search1(self, table: int, q: np.ndarray, side: str = "left") -> np.ndarray:
        """``search`` for one table and a 1-D query array."""
        return self.search(np.array([table]), q[None, :], side)[0]


class _LevelSearcher:
    """``np.searchsorted(arrays[k], q, side)`` for cut levels ``q >= 0`` and a few fixed,
    non-negative, non-decreasing arrays, with one bucket grid over ``[0, top]`` for all of them:
    a row of levels is bucketed once (:meth:`buckets`) and then searched in several arrays.
    Exact for every level >= 0 (levels above ``top`` go to the last bucket).
    """

    MAX_BUCKETS = 8192

    def __init__(self, arrays: list[np.ndarray]) -> None:
        uniq = []
        for v in arrays:
            v = np.asarray(v, dtype=np.float64)
            if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(np.diff(v) < 0) \
                    or v[0] < 0:
                raise ValueError("internal: _LevelSearcher needs non-negative sorted arrays")
            uniq.append(np.unique(v, return_index=True) + (v.size,))
        vals = np.unique(np.concatenate([[0.0]] + [u for u, _, _ in uniq]))
        top = float(vals[-1]) if vals[-1] > 0 else 1.0
        gap = float(np.min(np.diff(vals))) if vals.size > 1 else top
        nb = int(min(self.MAX_BUCKETS, max(16, math.ceil(4 * top / gap))))
        self.nb = nb
        self.scale = nb / top
        edges_lo = (np.arange(nb) - 1) / self.scale
        edges_hi = (np.arange(nb) + 2) / self.scale
        u_all, cnt_all, lo_all, hi_all = [], [], [], []
        span = 0
        pu = 0
        for u, first, size in uniq:
            lo_tab = np.searchsorted(u, edges_lo, side="left")
            hi_tab = np.searchsorted(u, edges_hi, side="right")
            hi_tab[-1] = u.size                  # the last bucket takes every larger level
            span = max(span, int(np.max(hi_tab - lo_tab)))
            lo_all.append(lo_tab + pu)
            hi_all.append(hi_tab + pu)
            u_all.append(np.append(u, np.nan))   # NaN is never "< q": stops a search in place
            cnt_all.append(np.append(first, size))
            pu += u.size + 1
        self.u = np.concatenate(u_all)
        self.cnt = np.concatenate(cnt_all).astype(np.intp)
        self.lo_tab = np.concatenate(lo_all).astype(np.intp)
        self.hi_tab = np.concatenate(hi_all).astype(np.intp)
        self.span = span
        self.rounds = max(1, math.ceil(math.log2(span + 1))) if span > 0 else 0

    def buckets(self, q: np.ndarray) -> np.ndarray:
        """Bucket of every level of ``q`` (any shape, levels >= 0)."""
        y = q * self.scale
        np.minimum(y, self.nb - 1, out=y)
        return y.astype(np.intp)

    def search(self, tables: np.ndarray, buckets: np.ndarray, q: np.ndarray,
               side: str = "left") -> np.ndarray:
        """``np.searchsorted(arrays[tables[r]], q[r], side)`` per row r; ``buckets`` from
        :meth:`buckets` for ``q``."""
        idx = buckets + (np.asarray(tables, dtype=np.intp) * self.nb)[:, None]
        return _finish_search(self, idx, q, side)


# ----------------------------------------------------------------------------------------
# Compiled variables
# ----------------------------------------------------------------------------------------

def _check_universe(universe: np.ndarray, label: str) -> np.ndarray:
    u = np.asarray(universe)
    if u.ndim != 1 or u.size < 2:
        raise NotImplementedError(f"variable '{label}': the universe must be 1-D with at least "
                                  f"2 points")
    x = u.astype(np.float64)
    if not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
        raise NotImplementedError(f"variable '{label}': the universe must be finite and strictly "
                                  f"increasing")
    return x


def _check_mf(mf: np.ndarray, n: int, label: str) -> np.ndarray:
    m = np.asarray(mf)
    if m.shape != (n,):
        raise ValueError(f"term '{label}': membership function has shape {m.shape}, "
                         f"expected ({n},)")
    m64 = m.astype(np.float64)
    if not np.all(np.isfinite(m64)):
        raise ValueError(f"term '{label}': membership function is not finite")
    return m64


class _InputVar:
    """An antecedent: universe, term membership functions, clipping range."""

    def __init__(self, var: ctrl.Antecedent) -> None:
        self.name = var.label
        x = _check_universe(var.universe, var.label)
        self.x = x
        self.n = x.size
        # The bounds scikit-fuzzy clips to (``universe.max()`` / ``.min()``).
        self.umin = float(np.asarray(var.universe).min())
        self.umax = float(np.asarray(var.universe).max())
        self.terms = {}
        for label, term in var.terms.items():
            m = _check_mf(term.mf, self.n, f"{var.label}[{label}]")
            # np.interp's slopes: (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]) in float64.
            slopes = (m[1:] - m[:-1]) / (x[1:] - x[:-1])
            self.terms[label] = (m, slopes)
        self.search = _Searcher([x])

    def segment(self, v: np.ndarray) -> np.ndarray:
        """Index j with x[j] <= v < x[j+1] (clipped to the valid segments)."""
        j = self.search.search1(0, v, "right") - 1
        np.clip(j, 0, self.n - 2, out=j)
        return j

    def membership(self, label: str, v: np.ndarray, j: np.ndarray, outside: np.ndarray | None,
                   at_end: np.ndarray | None) -> np.ndarray:
        """``np.interp(v, x, mf, left=0, right=0)`` given ``segment(v)``; bit-identical."""
        m, slopes = self.terms[label]
        r = slopes[j] * (v - self.x[j]) + m[j]
        if at_end is not None:
            r[at_end] = m[-1]
        if outside is not None:
            r[outside] = 0.0
        return r


def _monotone_runs(m: np.ndarray) -> list[tuple[int, int, bool]]:
    """Split 0..n-1 into runs (start, stop, increasing) sharing end points; every segment
    belongs to exactly one run and the function is monotone on each run."""
    d = np.diff(m)
    runs = []
    start = 0
    direction = 0
    for i, di in enumerate(d):
        s = 0 if di == 0 else (1 if di > 0 else -1)
        if s == 0 or direction == 0 or s == direction:
            if direction == 0:
                direction = s
            continue
        runs.append((start, i, direction >= 0))
        start = i
        direction = s
    runs.append((start, m.size - 1, direction >= 0))
    return runs


class _Chain:
    """Precomputed tables of the fast centroid path (see :meth:`_OutputVar._centroid_fast`).

    The used terms, sorted by support, are "chain positions" 0..T-1. Requirements: every term
    is non-negative and unimodal, and only neighbouring positions overlap, each on the falling
    side of the left one and the rising side of the right one.
    """

    @classmethod
    def build(cls, out: _OutputVar) -> _Chain | None:
        m, x, n = out.m, out.x, out.n
        T = m.shape[0]
        if T == 0 or np.any(m < 0):
            return None
        lo, hi, p0, p1 = [], [], [], []
        for t in range(T):
            pos = np.nonzero(m[t] > 0)[0]
            if pos.size == 0:
                return None
            at_max = np.nonzero(m[t] == m[t].max())[0]
            c0, c1 = at_max[0], at_max[-1]
            # unimodal: non-decreasing up to the last maximum, non-increasing from the first
            if np.any(np.diff(m[t, :c1 + 1]) < 0) or np.any(np.diff(m[t, c0:]) > 0):
                return None
            lo.append(pos[0]), hi.append(pos[-1]), p0.append(c0), p1.append(c1)
        order = np.lexsort((np.array(hi), np.array(lo)))
        lo, hi, p0, p1 = (np.array(v, dtype=np.intp)[order] for v in (lo, hi, p0, p1))
        mo = m[order]
        for t in range(T - 1):
            if not (lo[t] <= lo[t + 1] and hi[t] <= hi[t + 1]):
                return None
            if t + 2 < T and not hi[t] < lo[t + 2]:
                return None              # three terms overlap somewhere
            if lo[t + 1] <= hi[t] and not (lo[t + 1] >= p0[t] and hi[t] <= p1[t + 1]):
                return None              # overlap not on t's falling and t+1's rising side
        self = cls()
        self.T, self.n, self.order = T, n, order
        self.reorder = bool(np.any(order != np.arange(T)))
        self.block = _FAST_BLOCK
        self.lo, self.hi, self.p0, self.p1 = lo, hi, p0, p1
        self.fall_len = hi - p0 + 1
        self.mmax = mo.max(axis=1)
        self.x_prefix = np.concatenate(([0.0], np.cumsum(x.astype(np.longdouble))))
        self.m_flat = mo.ravel()
        self.dm_flat = np.concatenate([out.dm[order], np.ones((T, 1))], axis=1).ravel()

        # Owner switches between t and t+1: static where they do not overlap.
        ov = [t for t in range(T - 1) if lo[t + 1] <= hi[t]]
        self.ov = np.array(ov, dtype=np.intp)
        self.s_static = (hi[:-1] + 1).astype(np.intp)
        gamma = []
        for t in ov:
            idx = np.arange(lo[t + 1], hi[t] + 1)
            ok = np.nonzero(mo[t + 1, idx] >= mo[t, idx])[0]
            gamma.append(idx[ok[0]] if ok.size else hi[t] + 1)
        self.gamma = np.array(gamma, dtype=np.intp)

        # One searcher for all: rising parts mf[lo..p1] (tables 0..T-1) and reversed falling
        # parts mf[p0..hi] (tables T..2T-1).
        self.search = _LevelSearcher([mo[t, lo[t]:p1[t] + 1] for t in range(T)]
                                     + [mo[t, p0[t]:hi[t] + 1][::-1] for t in range(T)])
        ar = np.arange(T, dtype=np.intp)
        self.rise_tables, self.fall_tables = ar, ar + T

        # Trapezoid sums of the piecewise-linear function through (x_i, F_i):
        # area = sum_i wa_i F_i, moment = sum_i wm_i F_i.
        d = x[1:] - x[:-1]
        wa = np.zeros(n)
        wa[:-1] += 0.5 * d
        wa[1:] += 0.5 * d
        wm = np.zeros(n)
        wm[:-1] += d / 6 * (2 * x[:-1] + x[1:])
        wm[1:] += d / 6 * (x[:-1] + 2 * x[1:])
        pre = lambda w: np.concatenate(([0.0], np.cumsum(w)))  # noqa: E731
        # area in the real part, moment in the imaginary part: one gather fetches both
        self.pw = pre(wa) + 1j * pre(wm)
        self.pwm = np.concatenate([pre(wa * mo[t]) + 1j * pre(wm * mo[t]) for t in range(T)])
        self.row_off = (ar * (n + 1))[:, None]

        # Crossing slots (one rising and one falling per term where possible) and the
        # segments they can fall into; pairs of slots that may share a segment.
        rise, fall, ranges = [], [], []
        for t in range(T):
            i = np.arange(max(lo[t], 1), p1[t] + 1)
            js = i[mo[t, i - 1] < mo[t, i]] - 1
            if js.size:
                rise.append(t)
                ranges.append((js.min(), js.max()))
        for t in range(T):
            i = np.arange(p0[t], min(hi[t], n - 2) + 1)
            js = i[mo[t, i] > mo[t, i + 1]]
            if js.size:
                fall.append(t)
                ranges.append((js.min(), js.max()))
        rise, fall = np.array(rise, dtype=np.intp), np.array(fall, dtype=np.intp)
        self.rise_rows, self.fall_rows = cls._rows(rise), cls._rows(fall)
        self.p1_rise, self.p0_fall = p1[rise][:, None], p0[fall][:, None]
        self.slot_term = np.concatenate([rise, fall])
        pairs = [(k1, k2) for k1 in range(len(ranges)) for k2 in range(k1 + 1, len(ranges))
                 if ranges[k1][0] <= ranges[k2][1] and ranges[k2][0] <= ranges[k1][1]]
        self.pair1 = np.array([p[0] for p in pairs], dtype=np.intp)
        self.pair2 = np.array([p[1] for p in pairs], dtype=np.intp)
        # rows of the pair members: slices where they are consecutive (no copies)
        self.pair1_rows, self.pair2_rows = (cls._rows(v) for v in (self.pair1, self.pair2))
        # a slot in two pairs: three crossings may share a segment
        self.shared_slots = len(set(self.pair1.tolist() + self.pair2.tolist())) < 2 * len(pairs)

        # Terms with mf > 0 at either end of each segment (padded with T, a "term" whose cut
        # is 0), as per-column 1-D tables with their mf at both ends and slope.
        pos = mo > 0
        seg = pos[:, :-1] | pos[:, 1:]
        self.sact, self.sact_m0 = cls._columns(seg, mo[:, :-1], T)
        _, self.sact_m1 = cls._columns(seg, mo[:, 1:], T)
        slopes = out.slopes[order]
        self.sact_s = [np.where(tk < T, slopes[np.minimum(tk, T - 1), np.arange(n - 1)], 0.0)
                       for tk in self.sact]
        return self

    @staticmethod
    def _rows(idx: np.ndarray):
        if idx.size and np.all(np.diff(idx) == 1):
            return slice(int(idx[0]), int(idx[-1]) + 1)
        return idx

    @staticmethod
    def _columns(mask: np.ndarray, values: np.ndarray, T: int) -> tuple[list, list]:
        width = max(1, int(mask.sum(axis=0).max()))
        terms = np.full((mask.shape[1], width), T, dtype=np.intp)
        vals = np.zeros((mask.shape[1], width))
        for i in range(mask.shape[1]):
            ts = np.nonzero(mask[:, i])[0]
            terms[i, :ts.size] = ts
            vals[i, :ts.size] = values[ts, i]
        return ([np.ascontiguousarray(terms[:, k]) for k in range(width)],
                [np.ascontiguousarray(vals[:, k]) for k in range(width)])


class _OutputVar:
    """A consequent: universe, used terms, defuzzification method and precomputed tables."""

    def __init__(self, var: ctrl.Consequent, used: list[str]) -> None:
        self.name = var.label
        universe = np.asarray(var.universe)
        x = _check_universe(universe, var.label)
        self.x = x
        self.n = n = x.size
        # scikit-fuzzy computes the crossing points in the arrays' own dtypes.
        self.dx = np.diff(universe).astype(np.float64)
        self.method = self._parse_method(var.defuzzify_method, var.label)
        self.accumulate = var.accumulation_method
        self.labels = tuple(used)
        T = len(used)
        self.m = np.array([_check_mf(var.terms[t].mf, n, f"{var.label}[{t}]") for t in used],
                          dtype=np.float64).reshape(T, n)
        self.dm = np.array([np.diff(np.asarray(var.terms[t].mf)).astype(np.float64)
                            for t in used], dtype=np.float64).reshape(T, n - 1)
        self.slopes = (self.m[:, 1:] - self.m[:, :-1]) / (x[1:] - x[:-1])
        self.mmax_pos = self.m.max(axis=1) > 0 if T else np.zeros(0, bool)
        # per term the index range [lo, hi) outside which its membership is <= 0
        self.support = []
        for t in range(T):
            pos = np.flatnonzero(self.m[t] > 0)
            self.support.append((int(pos[0]), int(pos[-1]) + 1) if pos.size else (0, 0))
        # Each support split into runs of samples (a, b, fresh): `fresh` where mf >= 0 and no
        # earlier term's support reaches, so that the output membership built term by term is
        # still 0 there and max(0, min(cut, mf)) is min(cut, mf) for a cut >= 0 (bisector:
        # written for every point, which also sets F = 0 where the cut is 0); `zero_parts`, the
        # samples fresh for no term, are the only ones to clear first.
        self.support_parts = []
        covered = np.zeros(n, dtype=bool)
        for t, (lo, hi) in enumerate(self.support):
            fresh = (self.m[t, lo:hi] >= 0) & ~covered[lo:hi]
            edges = np.flatnonzero(fresh[1:] != fresh[:-1]) + 1
            b = [0] + edges.tolist() + [hi - lo]
            self.support_parts.append([(lo + b[k], lo + b[k + 1], bool(fresh[b[k]]))
                                       for k in range(len(b) - 1)] if hi > lo else [])
            covered[lo:hi] = True
        fresh_any = np.zeros(n, dtype=bool)
        for a, b, fresh in (p for parts in self.support_parts for p in parts):
            fresh_any[a:b] |= fresh
        edges = np.flatnonzero(np.diff(np.r_[False, ~fresh_any, False].astype(np.int8)))
        self.zero_parts = [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]
        # Monotone runs of every term (general path): one crossing slot each.
        runs = [(t, a, b, inc) for t in range(T) for a, b, inc in _monotone_runs(self.m[t])]
        self.run_term = np.array([r[0] for r in runs], dtype=np.intp)
        self.run_start = np.array([r[1] for r in runs], dtype=np.intp)[:, None]
        self.run_stop = np.array([r[2] for r in runs], dtype=np.intp)[:, None]
        self.run_inc = np.array([r[3] for r in runs], dtype=bool)[:, None]
        vals = [self.m[t, a:b + 1] if inc else self.m[t, a:b + 1][::-1] for t, a, b, inc in runs]
        self.run_search = _Searcher(vals) if runs else None
        # searchsorted(values, 0, 'right'): used where the cut is exactly 0
        self.run_right0 = (np.array([np.searchsorted(v, 0.0, side="right") for v in vals],
                                    dtype=np.intp)[:, None] if runs else None)
        # Runs whose crossing at a cut of exactly 0 (where mf > 0 starts or ends) is a universe
        # point: every consumer drops such an extra point (np.union1d), so it is not computed.
        self.run_zero_on_grid = np.zeros((len(runs), 1), dtype=bool)
        if runs and T:
            _, kk0, z0, _ = self._raw_crossings(np.zeros((T, 1)))
            self.run_zero_on_grid[kk0[np.isin(z0, x)], 0] = True
        self.chain = _Chain.build(self) if self.method in ("centroid", "mom", "som", "lom") else None
        # Trapezoid sums on the universe as one product F @ W: column 0 the area, column 1 the
        # first moment about x[0] (segment j: dx^2 (F_j + 2 F_j+1) / 6 + (x_j - x_0) area_j).
        xs, d = x - x[0], np.diff(x)
        W = np.zeros((n, 2))
        W[:-1, 0] += 0.5 * d
        W[1:, 0] += 0.5 * d
        W[:-1, 1] += d * d / 6.0 + 0.5 * xs[:-1] * d
        W[1:, 1] += d * d / 3.0 + 0.5 * xs[:-1] * d
        self._trapezoid_weights = W
        # Bisector: half the width of each segment of each block of _AREA_BLOCK segments
        # (blocks x segments), 0 past the last segment.
        nb = -(-(n - 1) // _AREA_BLOCK)
        half_dx = np.zeros(nb * _AREA_BLOCK)
        half_dx[:n - 1] = 0.5 * self.dx
        self._block_half_dx = half_dx.reshape(nb, _AREA_BLOCK)
        self.x_search = _Searcher([x])

    @staticmethod
    def _parse_method(method: str, label: str) -> str:
        mode = str(method).lower()
        for name in DEFUZZ_METHODS:        # skfuzzy.defuzz's order of substring tests
            if name in mode:
                return name
        raise NotImplementedError(f"output '{label}': defuzzification method '{method}' is not "
                                  f"supported (supported: {', '.join(DEFUZZ_METHODS)})")

    def empty(self, cuts: np.ndarray) -> np.ndarray:
        """Points whose output membership is zero everywhere (skfuzzy: ``mfx.sum() == 0``)."""
        if cuts.shape[0] == 0:
            return np.ones(cuts.shape[1], dtype=bool)
        return ~np.any((cuts > 0) & self.mmax_pos[:, None], axis=0)

    def defuzz(self, cuts: np.ndarray, force_general: bool = False) -> np.ndarray:
        """Crisp outputs for cut levels ``cuts`` (used terms x points); no empty points."""
        if force_general:
            return self._general(cuts)
        if self.chain is None:
            P = cuts.shape[1]
            # Points sorted by their set of firing terms: a term then fires on a few runs of
            # points, and the output membership is built from the firing terms only.
            perm = self._by_firing_terms(cuts)
            if perm is not None:
                cuts = cuts[:, perm]
            if self.method in ("centroid", "bisector"):
                block = _SEGMENT_CENTROID_BLOCK
            else:
                block = max(64, _SEGMENT_ELEMENTS // self.n)
            if P <= block:
                res = self._segmented(cuts)
            else:
                res = np.empty(P)
                for start in range(0, P, block):
                    res[start:start + block] = self._segmented(cuts[:, start:start + block])
            if perm is None:
                return res
            out = np.empty(P)
            out[perm] = res
            return out
        # The fast path works on (rows x points) arrays; numpy is much faster while such
        # temporaries stay small (about 100 kB), so it runs on blocks of points.
        P = cuts.shape[1]
        if self.method == "centroid":
            block, fast = self.chain.block, self._centroid_fast
        else:
            block, fast = _MAXIMA_BLOCK, self._maxima_fast
        if P <= block:
            return fast(cuts)
        out = np.empty(P)
        for start in range(0, P, block):
            out[start:start + block] = fast(cuts[:, start:start + block])
        return out

    # -- general path: materialise skfuzzy's upsampled universe and membership per point ----

    def _knots(self, cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The output membership F on the universe (points x n) and skfuzzy's extra points:
        Z (points x slots) sorted per point, de-duplicated and without universe points, +inf
        after the last one (``fin`` marks the finite ones)."""
        F = self._output_membership(cuts)
        Z, fin = self._crossings(cuts)
        return F, Z, fin

    @staticmethod
    def _by_firing_terms(cuts: np.ndarray) -> np.ndarray | None:
        """A stable order of the points grouping equal sets of terms with a positive cut, or
        None when it would not help (one term, more than 62 terms, or already grouped)."""
        T, P = cuts.shape
        if T < 2 or T > 62 or P < 2:
            return None
        key = ((cuts > 0) * (np.int64(1) << np.arange(T, dtype=np.int64))[:, None]).sum(axis=0)
        if np.all(key[1:] >= key[:-1]):
            return None
        return np.argsort(key, kind="stable")

    @staticmethod
    def _firing_runs(cuts: np.ndarray) -> list[list[tuple[int, int]]]:
        """Per term, the runs [s, e) of consecutive points where its cut is positive (all
        points as one run when there are more than :data:`_MAX_RUNS`)."""
        P = cuts.shape[1]
        runs = []
        pos = cuts > 0
        for t in range(cuts.shape[0]):
            edges = np.flatnonzero(pos[t, 1:] != pos[t, :-1]) + 1
            if edges.size > 2 * _MAX_RUNS:
                runs.append([(0, P)])
                continue
            b = [0] + edges.tolist() + [P]
            first = bool(pos[t, 0]) if P else False
            runs.append(list(zip(b[0 if first else 1::2], b[1 if first else 2::2])))
        return runs

    def _output_membership(self, cuts: np.ndarray, runs=None, start: int = 0) -> np.ndarray:
        """The output membership on the universe, F = max(0, max_t min(cut_t, mf_t)) (points x
        n), as skfuzzy computes it. Only the terms' supports (elsewhere mf <= 0) and the points
        where their cut is positive (elsewhere min(cut, mf) <= 0) are visited: the max is the
        same, bit for bit. ``runs`` (from :meth:`_firing_runs` of a larger array whose points
        ``start:`` these are) saves finding them again."""
        P = cuts.shape[1]
        n = self.n
        F = np.zeros((P, n))
        tmp = np.empty((P, n))
        if runs is None:
            runs, start = self._firing_runs(cuts), 0
        stop = start + P
        for t, (lo, hi) in enumerate(self.support):
            if hi <= lo:
                continue
            c = cuts[t]
            m = self.m[t, lo:hi]
            for s0, s1 in runs[t]:
                if s1 <= start or s0 >= stop:
                    continue
                s0, s1 = max(s0, start) - start, min(s1, stop) - start
                g = tmp[s0:s1, :hi - lo]
                np.minimum(c[s0:s1, None], m, out=g)
                np.maximum(F[s0:s1, lo:hi], g, out=F[s0:s1, lo:hi])
        return F

    def _membership_at(self, cuts: np.ndarray, rows: np.ndarray, j: np.ndarray) -> np.ndarray:
        """F[rows, j] of :meth:`_output_membership` for index arrays (broadcast), without F
        (the same max of the same mins)."""
        f = np.zeros(np.broadcast_shapes(np.shape(rows), np.shape(j)))
        for t in range(self.m.shape[0]):
            np.maximum(f, np.minimum(cuts[t, rows], self.m[t, j]), out=f)
        return f

    def _segment_memberships(self, cuts: np.ndarray, rows: np.ndarray, j: np.ndarray,
                             z: np.ndarray, FT: np.ndarray | None = None
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points ``rows`` and universe segments ``j`` (0 <= j <= n - 2) holding ``z``
        (x[j] <= z < x[j+1]): the output membership at x[j], at x[j+1] and at z, as skfuzzy
        computes them (max(0, max_t min(cut_t, mf_t)) with ``np.interp``'s formula
        ``slope * (z - x[j]) + mf[j]`` at z), bit for bit. With ``FT`` (the same membership on
        the universe, samples first, from :meth:`_block_areas`) the first two are read from it."""
        f0 = np.zeros(rows.size)
        f1 = np.zeros(rows.size)
        fz = np.zeros(rows.size)
        if rows.size == 0:
            return f0, f1, fz
        dz = z - self.x[j]
        if FT is not None:
            flat = FT.base.reshape(-1)
            at = j * (FT.strides[0] // FT.itemsize) + rows
            f0 = flat[at]
            at += FT.strides[0] // FT.itemsize
            f1 = flat[at]
        for t in range(self.m.shape[0]):
            c = cuts[t, rows]
            m0 = self.m[t, j]
            if FT is None:
                np.maximum(f0, np.minimum(c, m0), out=f0)
                np.maximum(f1, np.minimum(c, self.m[t, j + 1]), out=f1)
            u = self.slopes[t, j] * dz
            u += m0
            np.maximum(fz, np.minimum(c, u, out=u), out=fz)
        return f0, f1, fz

    def _block_areas(self, cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The output membership on the universe transposed, FT (n x points, as
        :meth:`_output_membership` but samples first), and its trapezoid areas from x[0] to the
        end of each block of :data:`_AREA_BLOCK` segments (points x blocks; the last one is the
        total): per cache-sized block of points, the weighted samples summed block by block
        (sums over whole rows of points, by ``np.einsum``), a running sum over the blocks, plus
        the half segment before each block end."""
        P = cuts.shape[1]
        n, B = self.n, _AREA_BLOCK
        S = n - 1
        nb = -(-S // B)
        full = (S // B) * B
        ends = np.minimum(np.arange(1, nb + 1) * B, S)
        wa = self._trapezoid_weights[:, 0][:, None]
        half_dx = (0.5 * self.dx[ends - 1])[:, None]
        # rows padded off a power-of-two stride (4,096 points: cache-set conflicts)
        FT = np.zeros((n, P + 8))[:, :P]
        cb = np.empty((P, nb))
        runs = self._firing_runs(cuts)
        block = max(16, _AREA_ELEMENTS // n)
        tmp = np.empty((n, min(block, P)))
        wa_blocks = wa[:full, 0].reshape(S // B, B)
        if (cuts < 0).any():
            # a negative cut (custom rule functions) is never written: F from 0, max by max
            parts = [[(lo, hi, False)] if hi > lo else [] for lo, hi in self.support]
            zero = [(0, n)]
        else:
            parts, zero = self.support_parts, self.zero_parts
        for start in range(0, P, block):
            stop = min(start + block, P)
            for t, pieces in enumerate(parts):
                for s0, s1 in runs[t] if pieces else ():
                    s0, s1 = max(s0, start), min(s1, stop)
                    if s0 >= s1:
                        continue
                    c = cuts[t, None, s0:s1]
                    for a, b, fresh in pieces:
                        m = self.m[t, a:b, None]
                        if fresh:               # F is 0 here so far: one pass, no max
                            np.minimum(c, m, out=FT[a:b, s0:s1])
                        else:
                            g = np.minimum(c, m, out=tmp[:b - a, :s1 - s0])
                            np.maximum(FT[a:b, s0:s1], g, out=FT[a:b, s0:s1])
            w = stop - start
            bs = np.empty((nb, w))
            # weighted sums of each block's rows in one pass (einsum's own loop, no temporary)
            np.einsum("kbw,kb->kw", FT[:full, start:stop].reshape(S // B, B, w), wa_blocks,
                      out=bs[:S // B])
            if full < S:
                np.einsum("bw,b->w", FT[full:S, start:stop], wa[full:S, 0], out=bs[-1])
            for k in range(1, nb):          # np.cumsum's order; faster on short columns
                bs[k] += bs[k - 1]
            bs += half_dx * FT[ends, start:stop]
            cb[start:stop] = bs.T
        return FT, cb

    def _trapezoid_sums(self, cuts: np.ndarray) -> np.ndarray:
        """Area and first moment about x[0] of the output membership on the universe, by the
        trapezoid rule (points x 2), built in blocks that stay in cache."""
        P = cuts.shape[1]
        block = max(16, _MEMBERSHIP_ELEMENTS // self.n)
        sums = np.empty((P, 2))
        runs = self._firing_runs(cuts)
        for start in range(0, P, block):
            F = self._output_membership(cuts[:, start:start + block], runs, start)
            np.matmul(F, self._trapezoid_weights, out=sums[start:start + block])
        return sums

    def _crossings(self, cuts: np.ndarray):
        """skfuzzy's extra points (see :meth:`_knots`): Z (points x slots), ``fin``."""
        P = cuts.shape[1]
        n, x = self.n, self.x
        K = self.run_term.size
        Z = np.full((P, max(K, 1)), np.inf)
        pp, kk, z, _ = self._raw_crossings(cuts)
        if pp.size:
            Z[pp, kk] = z

        # Merge with the universe like np.union1d: sorted, duplicates (also of universe points)
        # removed.
        Z.sort(axis=1)
        fin = np.isfinite(Z)
        if fin.any():
            j = self.x_search.search(np.zeros(Z.shape[0], dtype=np.intp), np.where(fin, Z, x[0]),
                                     "right") - 1
            on_grid = fin & (j >= 0) & (x[np.clip(j, 0, n - 1)] == Z)
            dup = np.zeros_like(fin)
            dup[:, 1:] = fin[:, 1:] & (Z[:, 1:] == Z[:, :-1])
            Z[on_grid | dup] = np.inf
            Z.sort(axis=1)
            fin = np.isfinite(Z)
        return Z, fin

    def _crossing_list(self, cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The finite extra points of ``_crossings(cuts)``: their point, value and universe
        segment (x[j] <= z < x[j+1]), sorted by point, then value; the universe is searched for
        those points only."""
        P = cuts.shape[1]
        n, x = self.n, self.x
        K = self.run_term.size
        Z = np.full((P, max(K, 1)), np.inf)
        pp, kk, z, _ = self._raw_crossings(cuts)
        if pp.size:
            Z[pp, kk] = z
        Z.sort(axis=1)
        fr, fc = np.nonzero(np.isfinite(Z))
        zf = Z[fr, fc]
        jf = self.x_search.search1(0, zf, "right") - 1
        # merged like np.union1d: universe points and repeated values dropped
        drop = (jf >= 0) & (x[np.clip(jf, 0, n - 1)] == zf)
        drop[fc > 0] |= Z[fr[fc > 0], fc[fc > 0] - 1] == zf[fc > 0]
        keep = ~drop
        return fr[keep], zf[keep], jf[keep]

    def _raw_crossings(self, cuts: np.ndarray) -> tuple[np.ndarray, ...]:
        """The cut crossings before merging: point, slot, value and universe segment of each."""
        x = self.x
        # Crossing points (skfuzzy's _interp_universe_fast): where mf >= cut (mf > 0 for a cut
        # of exactly 0) changes along the universe; one slot per monotone run of each term.
        K = self.run_term.size
        c = cuts[self.run_term]                                    # (K, P)
        cnt = self.run_search.search(np.arange(K), c, "left")
        zero = c == 0.0
        if zero.any():
            cnt = np.where(zero, self.run_right0, cnt)
        length = self.run_stop - self.run_start + 1
        # increasing run: first index where the condition holds; decreasing: how many hold
        first_true = self.run_start + cnt
        n_true = length - cnt
        seg = np.where(self.run_inc, first_true - 1, self.run_start + n_true - 1)
        valid = np.where(self.run_inc, (first_true > self.run_start)
                         & (first_true <= self.run_stop), (n_true > 0) & (n_true < length))
        if zero.any():
            valid &= ~(zero & self.run_zero_on_grid)
        kk, pp = np.nonzero(valid)
        sv = seg[kk, pp]
        tk = self.run_term[kk]
        z = x[sv] + (c[kk, pp] - self.m[tk, sv]) * self.dx[sv] / self.dm[tk, sv]
        return pp, kk, z, sv

    def _general(self, cuts: np.ndarray) -> np.ndarray:
        P = cuts.shape[1]
        T, n, x = self.m.shape[0], self.n, self.x
        F, Z, fin = self._knots(cuts)
        ncross = fin.sum(axis=1)
        kmax = int(ncross.max()) if P else 0
        M = n + kmax
        X = np.empty((P, M))
        Y = np.zeros((P, M))
        is_cross = np.zeros((P, M), dtype=bool)
        if kmax:
            rows, cols = np.nonzero(fin[:, :kmax])
            zv = Z[rows, cols]
            pos = np.searchsorted(x, zv, side="right") + cols     # universe points below + rank
            fz = np.zeros(zv.size)
            for t in range(T):
                u = np.interp(zv, x, self.m[t], left=0.0, right=0.0)
                np.maximum(fz, np.minimum(cuts[t, rows], u), out=fz)
            is_cross[rows, pos] = True
            X[rows, pos] = zv
            Y[rows, pos] = fz
        length = n + ncross
        pad = np.arange(M)[None, :] >= length[:, None]
        base = ~is_cross & ~pad
        X[base] = np.broadcast_to(x, (P, n)).ravel()
        Y[base] = F.ravel()
        if kmax:
            # padding repeats the last point with membership 0: zero-width, skipped segments
            last = X[np.arange(P), length - 1]
            X[pad] = np.broadcast_to(last[:, None], (P, M))[pad]
        return _DEFUZZ[self.method](X, Y, ~pad)

    # -- segment path: the same upsampled function, summed per universe segment --------------

    def _segmented(self, cuts: np.ndarray) -> np.ndarray:
        """What :meth:`_general` computes, without materialising the merged universe.

        The upsampled output membership is piecewise linear between the universe points and
        skfuzzy's extra points. Its integrals are the trapezoid sums over the universe, one
        matrix product of F with fixed weights, corrected in the few segments that hold extra
        points (their chord replaced by the polyline through them). ``mom`` / ``som`` / ``lom``
        take the maximum over both sets of points. ``bisector`` finds the half-area segment from
        the corrected cumulative areas and applies skfuzzy's formula there; the points whose
        half-area segment (or the one before it) holds extra points go to :meth:`_general`.
        Results agree with :meth:`_general` to rounding (sums in another order), not bit for bit.
        """
        P = cuts.shape[1]
        T, n, x = self.m.shape[0], self.n, self.x
        method = self.method
        if method in ("centroid", "bisector"):
            # only sums of F and F at a few universe points per point (from the terms)
            F = None
            rows, z, j = self._crossing_list(cuts)
        else:
            F, Z, fin = self._knots(cuts)
            rows, cols = np.nonzero(fin)
            z = Z[rows, cols]
            j = self.x_search.search1(0, z, "right") - 1
        out_of_range = (j < 0) | (j > n - 2)
        fallback = np.zeros(P, dtype=bool)
        if out_of_range.any():
            fallback[rows[out_of_range]] = True
        if fallback.any():
            keep = ~fallback[rows]
            rows, z, j = rows[keep], z[keep], j[keep]
        if method == "bisector":
            # the membership on the universe, samples first, gives F at both segment ends
            areas = self._block_areas(cuts)
            fj, fj1, fz = self._segment_memberships(cuts, rows, j, z, areas[0])
        else:
            fj, fj1, fz = self._segment_memberships(cuts, rows, j, z)
        if method in ("mom", "som", "lom"):
            top = F.max(axis=1)
            if rows.size:
                np.maximum.at(top, rows, fz)
            at = F == top[:, None]
            zat = fz == top[rows]
            if method == "mom":
                total = (at * x).sum(axis=1)
                count = at.sum(axis=1).astype(float)
                np.add.at(total, rows[zat], z[zat])
                np.add.at(count, rows[zat], 1.0)
                res = total / count
            elif method == "som":
                res = np.where(at, x, np.inf).min(axis=1)
                np.minimum.at(res, rows[zat], z[zat])
            else:
                res = np.where(at, x, -np.inf).max(axis=1)
                np.maximum.at(res, rows[zat], z[zat])
        else:
            # polyline pieces through the extra points of one segment, minus its chord
            x0 = x[0]
            same_prev = np.zeros(z.size, dtype=bool)
            if z.size > 1:
                same_prev[1:] = (rows[1:] == rows[:-1]) & (j[1:] == j[:-1])
            last = np.ones(z.size, dtype=bool)
            last[:-1] = ~same_prev[1:]
            ax = np.where(same_prev, np.roll(z, 1), x[j]) - x0
            ay = np.where(same_prev, np.roll(fz, 1), fj)
            bx = z - x0
            d_area = 0.5 * (bx - ax) * (ay + fz)
            d_mom = (bx - ax) ** 2 * (ay + 2.0 * fz) / 6.0 + ax * d_area
            lr, lj, lz, lf = rows[last], j[last], z[last] - x0, fz[last]
            l0, l1 = fj[last], fj1[last]
            xa, xb = x[lj] - x0, x[lj + 1] - x0
            tail_area = 0.5 * (xb - lz) * (lf + l1)
            chord_area = 0.5 * (xb - xa) * (l0 + l1)
            if method == "centroid":
                sums = self._trapezoid_sums(cuts)
                area, moment = sums[:, 0].copy(), sums[:, 1].copy()
                tail_mom = (xb - lz) ** 2 * (lf + 2.0 * l1) / 6.0 + lz * tail_area
                chord_mom = (xb - xa) ** 2 * (l0 + 2.0 * l1) / 6.0 + xa * chord_area
                area += np.bincount(rows, weights=d_area, minlength=P)
                area += np.bincount(lr, weights=tail_area - chord_area, minlength=P)
                moment += np.bincount(rows, weights=d_mom, minlength=P)
                moment += np.bincount(lr, weights=tail_mom - chord_mom, minlength=P)
                # skfuzzy divides the moment about 0 by max(area, eps): below eps (terms cut
                # at ~1e-20, say) the result is near 0, not near x[0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    res = np.where(area >= _EPS, x0 + moment / area, (moment + x0 * area) / _EPS)
            else:
                tail = np.zeros(z.size)
                tail[last] = tail_area
                res = self._bisector_segments(cuts, areas, rows, j, z, fz, d_area, last, tail, chord_area,
                                              fallback)
        if fallback.any():
            res[fallback] = self._general(cuts[:, fallback])
        return res

    def _bisector_segments(self, cuts, areas, rows, j, z, fz, d_area, last, tail, chord_area,
                           fallback) -> np.ndarray:
        """skfuzzy's bisector (see :func:`_bisector_rows`) from per-segment areas.

        The half-area universe segment comes from the corrected cumulative areas: at the ends
        of blocks of :data:`_AREA_BLOCK` segments from the output membership on the universe
        (one product with fixed weights per cache-sized block of points), then inside the one
        block that reaches half from its segments. Where that segment holds extra points,
        skfuzzy's upsampled segment is one of its pieces (universe point or extra point to the
        next): the first whose cumulative area reaches half, from the pieces' own areas.
        skfuzzy's "previous accumulated area" is 0 where the previous upsampled segment is
        skipped (no membership at either end, or zero width): that segment is the piece before,
        or the last piece of the universe segment before. Marks in ``fallback`` the points whose
        cumulative area ties with half within rounding where the answer may jump (the general
        path decides them)."""
        x, dx, n = self.x, self.dx, self.n
        P = cuts.shape[1]
        S = n - 1
        B = _AREA_BLOCK
        nb = -(-S // B)
        # Skipped segments (no membership at either end, or zero width) have zero area, so
        # the first index with cum >= half (half > 0) is never one of them; skfuzzy's
        # accumulated area is 0 there, which only matters as the "previous" segment below.
        corr = d_area.copy()
        corr[last] += tail[last] - chord_area
        FT, cb = areas                             # from _block_areas: (P, nb) at block ends
        if rows.size:
            dcb = np.bincount(rows * nb + j // B, weights=corr, minlength=P * nb).reshape(P, nb)
            _cumsum_rows(dcb)
            cb += dcb
        total = cb[:, -1]
        half = total / 2.0
        r = np.arange(P)
        blk = np.argmax(cb >= half[:, None], axis=1)
        base = np.where(blk == 0, 0.0, cb[r, np.maximum(blk - 1, 0)])
        # the segments of that block: membership at their ends, areas, extra points' share
        cols = np.minimum(blk[:, None] * B + np.arange(B + 1), S)   # (P, B + 1)
        # FT is a view of a contiguous buffer with rows of `stride` elements: a flat gather
        stride = FT.strides[0] // FT.itemsize
        Fw = FT.base.reshape(-1)[cols * stride + r[:, None]]
        segw = Fw[:, :-1] + Fw[:, 1:]
        segw *= self._block_half_dx[blk]                            # 0 past the last segment
        if rows.size:
            inb = np.flatnonzero((j // B) == blk[rows])
            ri = rows[inb]
            segw += np.bincount(ri * B + (j[inb] - blk[ri] * B), weights=corr[inb],
                                minlength=P * B).reshape(P, B)
        local = _cumsum_rows(segw)
        local += base[:, None]
        hit = local >= half[:, None]
        # the block ends may reach half where the running sum inside the block, rounded
        # otherwise, stays just below it: then the block's last segment
        loc = np.where(hit.any(axis=1), np.argmax(hit, axis=1), B - 1)
        loc = np.minimum(loc, S - 1 - blk * B)
        index = blk * B + loc
        cum_at = local[r, loc]
        before = np.where(loc == 0, base, local[r, np.maximum(loc - 1, 0)])
        prev_i = np.maximum(index - 1, 0)
        nxt_i = np.minimum(index + 1, S - 1)
        f_idx, f_nxt = Fw[r, loc], Fw[r, loc + 1]                   # F at x[index], x[index+1]
        f_prev = FT[prev_i, r]
        key = rows * n + j                     # crossings sorted by point, then position

        def crossed(seg):
            """Whether point r's universe segment seg holds an extra point."""
            if key.size == 0:
                return np.zeros(P, dtype=bool)
            q = r * n + seg
            return key[np.minimum(np.searchsorted(key, q), key.size - 1)] == q

        c_idx, c_prev, c_nxt = crossed(index), crossed(prev_i), crossed(nxt_i)
        # Summed in another order than skfuzzy's (pieces of crossed segments, blocks of
        # segments), a cumulative area within rounding of half may fall on the other side of it.
        # Where the membership at that universe point is f > 0 and linear on both segments
        # beside it (no extra points there), either side gives the same point but for
        # (rounding / f); otherwise the answer can jump (a gap of zero membership follows):
        # those ties go to the general path.
        tie_tol = 64 * _EPS * total
        shift = _BISECTOR_TIE_SHIFT * (x[-1] - x[0])
        smooth_end = (f_nxt * shift > tie_tol) & ~c_idx & ~c_nxt
        smooth_start = (f_idx * shift > tie_tol) & ~c_idx & ~c_prev
        fallback |= (np.abs(cum_at - half) <= tie_tol) & ~smooth_end
        fallback |= (np.abs(before - half) <= tie_tol) & ~smooth_start
        # the upsampled segment before universe segment `index`: its last piece
        py1, pwidth = f_prev, dx[prev_i].copy()
        cp = (index > 0) & c_prev
        if cp.any():
            pk = np.searchsorted(key, r[cp] * n + prev_i[cp], side="right") - 1   # its last crossing
            py1[cp] = fz[pk]
            pwidth[cp] = x[index[cp]] - z[pk]
        prev_skipped = ((py1 == 0.0) & (f_idx == 0.0)) | (pwidth == 0.0)
        prev = np.where((index == 0) | prev_skipped, 0.0, before)
        a1, a2 = x[index], x[index + 1]
        b1, b2 = f_idx, f_nxt
        ci = c_idx
        if ci.any():
            a1, a2, b1, b2 = a1.copy(), a2.copy(), b1.copy(), b2.copy()
            pa = r[ci]
            k0 = np.searchsorted(key, pa * n + index[pa], side="left")
            m = np.searchsorted(key, pa * n + index[pa], side="right") - k0
            acc = before[pa].copy()
            piece = np.full(pa.size, -1)
            acc_at = acc.copy()
            for k in range(int(m.max()) + 1):
                open_ = (piece < 0) & (k <= m)
                idx = np.minimum(k0 + k, k0 + m - 1)
                area = np.where(k < m, d_area[idx], tail[k0 + m - 1])
                nxt = acc + area
                fallback[pa[open_ & (np.abs(nxt - half[pa]) <= tie_tol[pa])]] = True
                hit = open_ & ((nxt >= half[pa]) | (k == m))
                piece[hit] = k
                acc_at[hit] = acc[hit]
                acc = np.where(open_, nxt, acc)
            first, mid = piece == 0, piece > 0
            # start of the piece: the universe point or the extra point before it
            s_i = np.maximum(k0 + piece - 1, 0)
            sx = np.where(first, a1[pa], z[s_i])
            sy = np.where(first, b1[pa], fz[s_i])
            e_i = np.minimum(k0 + piece, k0 + m - 1)
            at_end = piece == m
            ex = np.where(at_end, a2[pa], z[e_i])
            ey = np.where(at_end, b2[pa], fz[e_i])
            # the piece before (piece >= 1): from the universe point or the extra point before
            b_i = np.maximum(k0 + piece - 2, 0)
            qx = np.where(piece == 1, x[index[pa]], z[b_i])
            qy = np.where(piece == 1, f_idx[pa], fz[b_i])
            q_skip = ((qy == 0.0) & (sy == 0.0)) | (sx - qx == 0.0)
            pv = np.where(mid, np.where(q_skip, 0.0, acc_at), prev[pa])
            prev = prev.copy()
            prev[pa] = pv
            a1[pa], a2[pa], b1[pa], b2[pa] = sx, ex, sy, ey
        subarea = half - prev
        # skfuzzy's general formula with a slope of a few ulps (two ends equal but for rounding)
        # amplifies the rounding of subarea without bound: the general path, summed as skfuzzy
        # sums, decides those
        fallback |= (b1 != b2) & (np.abs(b2 - b1) <= 1e-9 * np.maximum(np.abs(b1), np.abs(b2)))
        return _bisector_in_segment(a1, a2, b1, b2, subarea)

    # -- fast path: mom / som / lom of a chain of terms ---------------------------------------

    def _maxima_fast(self, cuts: np.ndarray) -> np.ndarray:
        """mom / som / lom of skfuzzy's upsampled output membership for a chain of terms.

        The largest value on the universe is top_F = max(0, max_t min(cut_t, max mf_t)), and
        F_i = top_F exactly where some term with cut_t >= top_F has mf_t,i >= top_F: for a
        unimodal term one index range [a_t, b_t] (two level searches), and in a chain only
        neighbours' ranges overlap, so the maxima on the universe are a union of sorted ranges,
        summed with prefix sums (extended precision) minus the neighbours' overlaps. The extra
        points (cut crossings) are then added as the segment path does: those whose membership
        equals the overall maximum (which they may exceed by rounding, emptying the universe's
        share). The same points as :meth:`_general`; mom's sum in another order.
        """
        ch = self.chain
        x, T = self.x, ch.T
        P = cuts.shape[1]
        C = cuts[ch.order] if ch.reorder else cuts                  # (T, P) chain order
        top_f = np.minimum(C, ch.mmax[:, None]).max(axis=0)
        np.maximum(top_f, 0.0, out=top_f)
        # The extra points need not be sorted here: duplicates change no maximum, minimum or
        # maximum position (mom removes them among its few maxima below). Those on a universe
        # point are dropped, as np.union1d does.
        rows, _, z, j = self._raw_crossings(cuts)
        off = (z < x[j]) | (z >= x[j + 1])                           # rounded out of its segment
        if off.any():
            j = j.copy()
            j[off] = np.searchsorted(x, z[off], side="right") - 1
        keep = x[np.clip(j, 0, self.n - 1)] != z
        if not keep.all():
            rows, z, j = rows[keep], z[keep], j[keep]
        j = np.clip(j, 0, self.n - 2)
        # membership at the extra points from the few terms with mf > 0 at either end of their
        # universe segment, in np.interp's operations (s * (z - x_j) + mf_j)
        Cf = np.zeros((T + 1, P))                                    # row T: "no term", cut 0
        Cf[:T] = C
        Cf = Cf.ravel()
        fz = np.zeros(z.size)
        dz = z - x[j]
        for col in range(len(ch.sact)):
            cut = Cf[ch.sact[col][j] * P + rows]
            lz = np.minimum(cut, ch.sact_s[col][j] * dz + ch.sact_m0[col][j])
            np.maximum(fz, lz, out=fz)
        top = top_f.copy()
        if rows.size:
            np.maximum.at(top, rows, fz)
        q = np.broadcast_to(top, (T, P))
        B = ch.search.buckets(top)[None, :]
        a = ch.lo[:, None] + ch.search.search(ch.rise_tables, B, q)
        b = (ch.p0 + ch.fall_len - 1)[:, None] - ch.search.search(ch.fall_tables, B, q)
        on = (C >= top) & (ch.mmax[:, None] >= top) & (top == top_f) & (top > 0)
        method = self.method
        if method == "som":
            res = np.where(on, x[np.minimum(a, self.n - 1)], np.inf).min(axis=0)
        elif method == "lom":
            res = np.where(on, x[np.maximum(b, 0)], -np.inf).max(axis=0)
        else:
            sx = ch.x_prefix
            a0 = np.where(on, a, 0)
            b1 = np.where(on, b + 1, 0)
            total = (sx[b1] - sx[a0]).sum(axis=0)
            count = (b1 - a0).sum(axis=0)
            if T > 1:
                # neighbours' ranges overlap on [a_t+1, b_t]
                both = on[:-1] & on[1:] & (a[1:] <= b[:-1])
                o0 = np.where(both, a[1:], 0)
                o1 = np.where(both, b[:-1] + 1, 0)
                total -= (sx[o1] - sx[o0]).sum(axis=0)
                count -= (o1 - o0).sum(axis=0)
        if rows.size:
            zat = fz == top[rows]
            rz, zz = rows[zat], z[zat]
            if method == "som":
                np.minimum.at(res, rz, zz)
            elif method == "lom":
                np.maximum.at(res, rz, zz)
            else:
                order = np.lexsort((zz, rz))
                rz, zz = rz[order], zz[order]
                first = np.ones(rz.size, dtype=bool)
                first[1:] = (rz[1:] != rz[:-1]) | (zz[1:] != zz[:-1])
                rz, zz = rz[first], zz[first]
                total += np.bincount(rz, weights=zz, minlength=P).astype(np.longdouble)
                count += np.bincount(rz, minlength=P)
        if method == "mom":
            res = (total / count).astype(np.float64)
        return res

    # -- fast path: centroid of a chain of terms ----------------------------------------------

    def _centroid_fast(self, cuts: np.ndarray) -> np.ndarray:
        """Centroid of skfuzzy's upsampled output membership for a chain of terms.

        With g_t = min(cut_t, mf_t), the output membership on the universe is F = g_t on the
        index range [s_t, s_t+1) owned by term t (s_t+1 is where g_t+1 starts to dominate g_t in
        their overlap), and g_t = cut_t on t's plateau [a_t, b_t] (where mf_t >= cut_t), mf_t
        elsewhere; the trapezoid sums of F are differences of prefix sums. Each cut crossing z
        then adds the triangle between the chord of its universe segment and (z, f(z)).
        """
        ch = self.chain
        x, n, T = self.x, self.n, ch.T
        P = cuts.shape[1]
        C = cuts[ch.order] if ch.reorder else cuts                  # (T, P)
        Cf = np.zeros((T + 1, P))                                    # row T: "no term", cut 0
        Cp = np.maximum(C, 0.0, out=Cf[:T])
        search = ch.search
        B = search.buckets(Cp)
        # plateau [a, b]: first index with mf >= cut on the rising side, last on the falling
        a = ch.lo[:, None] + search.search(ch.rise_tables, B, Cp)
        b = (ch.p0 + ch.fall_len - 1)[:, None] - search.search(ch.fall_tables, B, Cp)
        S = np.empty((T + 1, P), dtype=np.intp)
        S[0] = 0
        S[T] = n
        S[1:T] = ch.s_static[:, None]
        ov = ch.ov
        if ov.size:
            # g_t+1 >= g_t  <=>  (c' >= c or mf_t <= c') and (mf_t+1 >= c or mf_t+1 >= mf_t),
            # with c = cut_t, c' = cut_t+1; each clause holds from some index on.
            c, c2 = Cp[ov], Cp[ov + 1]
            olo = ch.lo[ov + 1][:, None]
            # first index with mf_t <= c' (falling side of t), first with mf_t+1 >= c
            alpha = ((ch.p0[ov] + ch.fall_len[ov])[:, None]
                     - search.search(ch.fall_tables[ov], B[ov + 1], c2, "right"))
            np.maximum(alpha, olo, out=alpha)
            alpha *= c2 < c
            beta = olo + search.search(ch.rise_tables[ov + 1], B[ov], c)
            np.minimum(beta, ch.gamma[:, None], out=beta)
            np.maximum(alpha, beta, out=alpha)
            np.maximum(alpha, olo, out=alpha)
            np.minimum(alpha, (ch.hi[ov] + 1)[:, None], out=alpha)
            S[ov + 1] = alpha
        u, v = S[:T], S[1:]
        q0 = np.minimum(np.maximum(a, u), v)
        q1 = np.maximum(b + 1, a)
        np.maximum(q1, u, out=q1)
        np.minimum(q1, v, out=q1)
        ro = ch.row_off
        pwm, pw = ch.pwm, ch.pw
        plateau = pw[q1] - pw[q0]
        plateau *= Cp                  # real factor: both parts scaled exactly
        sums = pwm[v + ro] - pwm[u + ro] - (pwm[q1 + ro] - pwm[q0 + ro])
        sums += plateau
        sums = sums.sum(axis=0)
        area = sums.real.copy()
        moment = sums.imag.copy()

        # Crossings: a rising one in segment a_t - 1, a falling one in segment b_t (slots:
        # the rising ones, then the falling ones).
        ar, bf = a[ch.rise_rows], b[ch.fall_rows]
        J = np.concatenate([ar - 1, bf])                             # (K, P)
        valid = np.concatenate([(ar <= ch.p1_rise) & (ar >= 1), (bf >= ch.p0_fall) & (bf <= n - 2)])
        Cs = C[ch.slot_term]
        valid &= Cs > 0
        Cf = Cf.ravel()
        general = None
        pairs = None
        if ch.pair1.size:
            # Two crossings in one universe segment (typically neighbouring terms whose cuts
            # add up to 1 meet in one point) are handled together; three or more: general path.
            Jd = (J + 1) * valid - 1                                 # -1 where no crossing
            j1 = Jd[ch.pair1_rows]
            coll = (j1 == Jd[ch.pair2_rows]) & (j1 >= 0)
            if coll.any():
                in_pair = np.zeros(valid.shape, dtype=np.int8)
                if isinstance(ch.pair1_rows, slice) and isinstance(ch.pair2_rows, slice):
                    in_pair[ch.pair1_rows] += coll
                    in_pair[ch.pair2_rows] += coll
                else:
                    for i in range(ch.pair1.size):
                        in_pair[ch.pair1[i]] += coll[i]
                        in_pair[ch.pair2[i]] += coll[i]
                if ch.shared_slots:
                    many = (in_pair > 1).any(axis=0)
                    if many.any():
                        general = many
                valid &= in_pair == 0
                pi, pp = np.nonzero(coll)
                pairs = (ch.pair1[pi], ch.pair2[pi], pp)

        def crossing(k, p, jv, x0, d):
            # skfuzzy's _interp_universe_fast, same operations
            tj = ch.slot_term[k] * n + jv
            return x0 + (Cs.ravel()[k * P + p] - ch.m_flat[tj]) * d / ch.dm_flat[tj]

        def memberships(p, jv, zs):
            # F at both ends of segment jv and f(z) = max(0, max over the segment's terms of
            # min(cut, interp(z))) for each z in zs, from the few terms with mf > 0 there
            f0 = f1 = None
            fz = [None] * len(zs)
            dz = [z - x[jv] for z in zs]
            for col in range(len(ch.sact)):
                cut = Cf[ch.sact[col][jv] * P + p]
                m0 = ch.sact_m0[col][jv]
                slope = ch.sact_s[col][jv]
                g0 = np.minimum(cut, m0)
                g1 = np.minimum(cut, ch.sact_m1[col][jv])
                f0 = g0 if f0 is None else np.maximum(f0, g0, out=f0)
                f1 = g1 if f1 is None else np.maximum(f1, g1, out=f1)
                for i in range(len(zs)):
                    lz = np.minimum(cut, slope * dz[i] + m0)    # np.interp: s * (z - x_j) + mf_j
                    fz[i] = lz if fz[i] is None else np.maximum(fz[i], lz, out=fz[i])
            for f in fz:
                np.maximum(f, 0.0, out=f)
            return f0, f1, fz

        # Single crossings: the triangle between the chord of the segment and (z, f(z)).
        flat = np.flatnonzero(valid)
        if flat.size:
            k = flat // P
            p = flat - k * P
            jv = J.ravel()[flat]
            x0, x1, d = x[jv], x[jv + 1], self.dx[jv]
            z = crossing(k, p, jv, x0, d)
            # z rounded onto or past x_j+1: skfuzzy's extra point has zero width there
            keep = z < x1
            f0, f1, (fz,) = memberships(p, jv, [z])
            da = 0.5 * d * (fz - (f0 + (f1 - f0) * ((z - x0) / d)))
            da *= keep
            area += np.bincount(p, weights=da, minlength=P)
            moment += np.bincount(p, weights=da * (x0 + x1 + z) / 3.0, minlength=P)

        # Pairs: the two triangles of the polyline x_j, z_lo, z_hi, x_j+1 over the chord.
        if pairs is not None:
            k1, k2, p = pairs
            jv = J[k1, p]
            x0, x1, d = x[jv], x[jv + 1], self.dx[jv]
            za = np.minimum(crossing(k1, p, jv, x0, d), x1)
            zb = np.minimum(crossing(k2, p, jv, x0, d), x1)
            zl, zr = np.minimum(za, zb), np.maximum(za, zb)
            f0, f1, (fl, fr) = memberships(p, jv, [zl, zr])
            t1 = 0.5 * d * (fl - (f0 + (f1 - f0) * ((zl - x0) / d)))
            w2 = x1 - zl
            with np.errstate(invalid="ignore", divide="ignore"):
                t2 = 0.5 * w2 * (fr - (fl + (f1 - fl) * ((zr - zl) / w2)))
            t2[w2 == 0] = 0.0
            area += np.bincount(p, weights=t1 + t2, minlength=P)
            moment += np.bincount(p, weights=(t1 * (x0 + x1 + zl) + t2 * (zl + x1 + zr)) / 3.0,
                                  minlength=P)
        out = moment / np.fmax(area, _EPS)
        if general is not None:
            out[general] = self._general(cuts[:, general])
        return out


# ----------------------------------------------------------------------------------------
# Defuzzification on materialised (X, Y) rows, as skfuzzy.defuzz does it
# ----------------------------------------------------------------------------------------

def _centroid_rows(X: np.ndarray, Y: np.ndarray, valid: np.ndarray) -> np.ndarray:
    x1, x2, y1, y2 = X[:, :-1], X[:, 1:], Y[:, :-1], Y[:, 1:]
    dx = x2 - x1
    with np.errstate(divide="ignore", invalid="ignore"):
        general_moment = (2.0 / 3.0 * dx * (y2 + 0.5 * y1)) / (y1 + y2) + x1
    moment = np.where(y1 == y2, 0.5 * (x1 + x2),
                      np.where(y1 == 0.0, 2.0 / 3.0 * dx + x1,
                               np.where(y2 == 0.0, 1.0 / 3.0 * dx + x1, general_moment)))
    area = 0.5 * dx * (y1 + y2)
    skip = ((y1 == 0.0) & (y2 == 0.0)) | (dx == 0.0)
    ma = np.where(skip, 0.0, moment * area)
    area = np.where(skip, 0.0, area)
    # skfuzzy adds the segments one by one; cumsum adds in the same order.
    sum_ma = np.cumsum(ma, axis=1)[:, -1]
    sum_a = np.cumsum(area, axis=1)[:, -1]
    return sum_ma / np.fmax(sum_a, _EPS)


def _cumsum_rows(a: np.ndarray) -> np.ndarray:
    """``np.cumsum(a, axis=1, out=a)`` for a 2-D array with few columns, in the same order
    (bit for bit), column by column: much faster than numpy's row-by-row loop there."""
    for k in range(1, a.shape[1]):
        a[:, k] += a[:, k - 1]
    return a


def _bisector_rows(X: np.ndarray, Y: np.ndarray, valid: np.ndarray) -> np.ndarray:
    x1, x2, y1, y2 = X[:, :-1], X[:, 1:], Y[:, :-1], Y[:, 1:]
    dx = x2 - x1
    skip = ((y1 == 0.0) & (y2 == 0.0)) | (dx == 0.0)
    area = np.where(skip, 0.0, 0.5 * dx * (y1 + y2))
    cum = np.cumsum(area, axis=1)
    sum_area = cum[:, -1]
    # skfuzzy leaves accum_area at 0.0 for the segments it skips.
    accum = np.where(skip, 0.0, cum)
    index = np.argmax(accum >= (sum_area / 2.0)[:, None], axis=1)
    rows = np.arange(X.shape[0])
    prev = np.where(index == 0, 0.0, accum[rows, np.maximum(index - 1, 0)])
    subarea = sum_area / 2.0 - prev
    a1, a2 = X[rows, index], X[rows, index + 1]
    b1, b2 = Y[rows, index], Y[rows, index + 1]
    return _bisector_in_segment(a1, a2, b1, b2, subarea)


def _bisector_in_segment(a1, a2, b1, b2, subarea):
    """skfuzzy's bisector inside the segment (a1, b1)-(a2, b2) that holds ``subarea`` of the
    half area beyond a1, in its operations (rectangle, rising / falling triangle, trapezoid)."""
    w = a2 - a1
    with np.errstate(divide="ignore", invalid="ignore"):
        rect = subarea / b1 + a1
        up = a1 + np.sqrt(2.0 * subarea * w / b2)
        down = a2 - np.sqrt(w * w - (2.0 * subarea * w / b1))
        slope = (b2 - b1) / w
        gen = a1 - (b1 - np.sqrt(b1 * b1 + 2.0 * slope * subarea)) / slope
    return np.where(b1 == b2, rect,
                    np.where((b1 == 0.0) & (b2 != 0.0), up,
                             np.where((b2 == 0.0) & (b1 != 0.0), down, gen)))


def _maxima_rows(X: np.ndarray, Y: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Yv = np.where(valid, Y, -np.inf)
    top = Yv.max(axis=1)
    return Yv == top[:, None], X


def _mom_rows(X, Y, valid):
    at, X = _maxima_rows(X, Y, valid)
    return np.where(at, X, 0.0).sum(axis=1) / at.sum(axis=1)


def _som_rows(X, Y, valid):
    at, X = _maxima_rows(X, Y, valid)
    return np.where(at, X, np.inf).min(axis=1)


def _lom_rows(X, Y, valid):
    at, X = _maxima_rows(X, Y, valid)
    return np.where(at, X, -np.inf).max(axis=1)


_DEFUZZ: dict[str, Callable] = {
    "centroid": _centroid_rows,
    "bisector": _bisector_rows,
    "mom": _mom_rows,
    "som": _som_rows,
    "lom": _lom_rows,
}


# ----------------------------------------------------------------------------------------
# Rules
# ----------------------------------------------------------------------------------------

def _compile_antecedent(node, and_func, or_func, var_index):
    """Turn a rule antecedent into nested tuples evaluated by :func:`_eval_node`."""
    if isinstance(node, Term):
        parent = node.parent
        if not isinstance(parent, ctrl.Antecedent):
            raise NotImplementedError(
                f"term {node.label!r} of {getattr(parent, 'label', parent)!r} is used in an "
                f"antecedent but is not an Antecedent's term (intermediary variables are not "
                f"supported)")
        return ("term", var_index(parent), node.label)
    if isinstance(node, TermAggregate):
        if node.kind == "not":
            return ("not", _compile_antecedent(node.term1, and_func, or_func, var_index))
        if node.kind in ("and", "or"):
            return (node.kind,
                    _compile_antecedent(node.term1, and_func, or_func, var_index),
                    _compile_antecedent(node.term2, and_func, or_func, var_index),
                    and_func if node.kind == "and" else or_func)
    raise NotImplementedError(f"unsupported antecedent element {node!r}")


def _functions(node):
    """The and/or functions used in a compiled antecedent."""
    if node[0] == "term":
        return []
    if node[0] == "not":
        return _functions(node[1])
    return [node[3]] + _functions(node[1]) + _functions(node[2])


def _eval_node(node, memberships):
    kind = node[0]
    if kind == "term":
        return memberships(node[1], node[2])
    if kind == "not":
        return 1.0 - _eval_node(node[1], memberships)
    return node[3](_eval_node(node[1], memberships), _eval_node(node[2], memberships))


# ----------------------------------------------------------------------------------------
# The evaluator
# ----------------------------------------------------------------------------------------

class Evaluator:
    """Vectorised, exact equivalent of ``skfuzzy.control.ControlSystemSimulation``.

    Build it with :meth:`from_control_system`; call :meth:`evaluate` with arrays of inputs.
    ``input_names`` / ``output_names`` list the antecedents / consequents in the order
    scikit-fuzzy's system yields them.
    """

    def __init__(self, inputs: list[_InputVar], outputs: list[_OutputVar], rules: list,
                 clip_to_bounds: bool, fast: bool = True) -> None:
        self._inputs = inputs
        self._outputs = outputs
        self._rules = rules
        self.clip_to_bounds = bool(clip_to_bounds)
        #: Use the fast centroid path where it applies (``False``: always the general path).
        self.fast = bool(fast)
        # With numpy's fmin/fmax/multiply and finite memberships no activation can be NaN.
        known = (np.fmin, np.fmax, np.minimum, np.maximum, np.multiply, _accumulation_max)
        funcs = [f for node, _ in rules for f in _functions(node)]
        funcs += [o.accumulate for o in outputs]
        self._custom_functions = any(f not in known for f in funcs)
        self.input_names: tuple[str, ...] = tuple(v.name for v in inputs)
        self.output_names: tuple[str, ...] = tuple(v.name for v in outputs)

    @classmethod
    def from_control_system(cls, system: ctrl.ControlSystem, clip_to_bounds: bool = True, *,
                            fast: bool = True) -> Evaluator:
        """Compile ``system`` as ``ControlSystemSimulation(system, clip_to_bounds=...)`` runs it.

        The system is read once, here: later changes to it are not seen. ``fast=False`` turns
        off the fast centroid path and the segment path (every output then uses the general path, which is slower
        and follows scikit-fuzzy's operations one by one).

        Raises
        ------
        NotImplementedError
            For features the evaluator does not reproduce (see the module documentation).
        """
        if not isinstance(system, ctrl.ControlSystem):
            raise TypeError("expected a skfuzzy.control.ControlSystem")
        antecedents = list(system.antecedents)
        consequents = list(system.consequents)
        inputs = [_InputVar(a) for a in antecedents]
        in_index = {id(a): i for i, a in enumerate(antecedents)}
        out_index = {id(c): i for i, c in enumerate(consequents)}

        def var_index(parent):
            try:
                return in_index[id(parent)]
            except KeyError:
                raise NotImplementedError(f"antecedent {parent.label!r} is not part of the "
                                          f"system") from None

        used: list[list[str]] = [[] for _ in consequents]
        rules = []
        for rule in system.rules:
            node = _compile_antecedent(rule.antecedent, rule.and_func, rule.or_func, var_index)
            cons = []
            for wt in rule.consequent:
                term = wt.term
                parent = term.parent
                if not isinstance(parent, ctrl.Consequent) or id(parent) not in out_index:
                    raise NotImplementedError(f"consequent term {term!r} does not belong to a "
                                              f"Consequent of the system")
                o = out_index[id(parent)]
                if term.label not in used[o]:
                    used[o].append(term.label)
                cons.append((o, term.label, wt.weight))
            rules.append((node, cons))
        outputs = []
        for o, c in enumerate(consequents):
            # keep the variable's term order (skfuzzy iterates var.terms)
            labels = [t for t in c.terms if t in used[o]]
            outputs.append(_OutputVar(c, labels))
        # rule consequents as (output, used-term index, weight)
        compiled = []
        for node, cons in rules:
            compiled.append((node, [(o, outputs[o].labels.index(t), w) for o, t, w in cons]))
        return cls(inputs, outputs, compiled, clip_to_bounds, fast)

    # -- evaluation --------------------------------------------------------------------------

    def _prepare_inputs(self, inputs: Mapping[str, ArrayLike]) -> tuple[list[np.ndarray], tuple]:
        if not isinstance(inputs, Mapping):
            raise InvalidInputError("inputs must be a mapping from input name to values")
        unknown = [k for k in inputs if k not in self.input_names]
        if unknown:
            raise InvalidInputError(f"unknown input(s) {', '.join(map(repr, unknown))}; the "
                                    f"inputs are {', '.join(self.input_names)}")
        missing = [k for k in self.input_names if k not in inputs]
        if missing:
            raise InvalidInputError(f"missing input(s) {', '.join(map(repr, missing))}: every "
                                    f"antecedent needs a value")
        arrays = []
        for name in self.input_names:
            try:
                a = np.asarray(inputs[name], dtype=np.float64)
            except (TypeError, ValueError):
                raise InvalidInputError(f"input '{name}' is not numeric") from None
            arrays.append(a)
        try:
            arrays = np.broadcast_arrays(*arrays)
        except ValueError:
            shapes = ", ".join(f"{n}: {a.shape}" for n, a in zip(self.input_names, arrays))
            raise InvalidInputError(f"input shapes do not broadcast ({shapes})") from None
        shape = arrays[0].shape if arrays else ()
        flat = [np.ascontiguousarray(a).ravel() for a in arrays]
        return flat, shape

    def _point(self, flat: list[np.ndarray], i: int) -> dict[str, float]:
        """The input values at flat index ``i``, by name."""
        return {n: float(a[i]) for n, a in zip(self.input_names, flat)}

    def _check_inputs(self, flat: list[np.ndarray]) -> list[np.ndarray]:
        out = []
        for var, a in zip(self._inputs, flat):
            bad = np.isnan(a)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise InvalidInputError(f"input '{var.name}' is NaN at input point "
                                        f"{self._point(flat, i)} (flat index {i})")
            if self.clip_to_bounds:
                a = np.fmax(np.fmin(a, var.umax), var.umin)
            else:
                bad = (a > var.umax) | (a < var.umin)
                if np.any(bad):
                    i = int(np.argmax(bad))
                    raise InputOutOfBoundsError(
                        f"input '{var.name}' = {float(a[i])!r} is outside its universe "
                        f"[{var.umin!r}, {var.umax!r}] at input point {self._point(flat, i)} "
                        f"(flat index {i}) and clip_to_bounds is off")
            out.append(a)
        return out

    def _cuts(self, values: list[np.ndarray]) -> list[np.ndarray]:
        """Accumulated activation of every used output term: per output, (terms, points)."""
        P = values[0].size if values else 0
        seg_cache: dict[int, tuple] = {}
        mem_cache: dict[tuple[int, str], np.ndarray] = {}

        def memberships(i: int, label: str) -> np.ndarray:
            key = (i, label)
            r = mem_cache.get(key)
            if r is None:
                var = self._inputs[i]
                if i not in seg_cache:
                    v = values[i]
                    outside = (v < var.x[0]) | (v > var.x[-1])
                    at_end = v == var.x[-1]
                    seg_cache[i] = (var.segment(v), outside if outside.any() else None,
                                    at_end if at_end.any() else None)
                j, outside, at_end = seg_cache[i]
                if label not in var.terms:
                    raise NotImplementedError(f"term {label!r} not found in input {var.name!r}")
                r = var.membership(label, values[i], j, outside, at_end)
                mem_cache[key] = r
            return r

        cuts: list[list[np.ndarray | None]] = [[None] * len(o.labels) for o in self._outputs]
        for node, cons in self._rules:
            firing = _eval_node(node, memberships)
            for o, t, w in cons:
                # skfuzzy multiplies by the weight; x * 1.0 == x exactly, so skip that
                value = firing if w == 1.0 else firing * w
                prev = cuts[o][t]
                cuts[o][t] = value if prev is None else self._outputs[o].accumulate(value, prev)
        result = []
        for o, cs in zip(self._outputs, cuts):
            arr = np.empty((len(cs), P))
            for t, c in enumerate(cs):
                arr[t] = np.broadcast_to(np.asarray(c, dtype=np.float64), (P,))
            if self._custom_functions and np.isnan(arr).any():
                raise EvaluatorError(f"the rules give output '{o.name}' a NaN activation; check "
                                     f"custom and/or/accumulation functions")
            result.append(arr)
        return result

    def evaluate(self, inputs: Mapping[str, ArrayLike], chunk: int = 4096, *,
                 on_empty: str = "raise") -> dict[str, np.ndarray]:
        """Evaluate the system at many points.

        Parameters
        ----------
        inputs:
            Input name -> values (scalars or arrays; shapes broadcast together).
        chunk:
            Points processed at a time. Memory is O(chunk x universe size) for outputs on the
            general path and O(chunk x terms) on the fast path.
        on_empty:
            ``"raise"`` (default): raise :class:`NoRuleFiredError` where no rule gives an output
            any membership; ``"nan"``: return NaN there.

        Returns
        -------
        dict
            Output name -> crisp values (float64 arrays shaped like the broadcast inputs; 0-d
            for scalar inputs), in :attr:`output_names` order.

        Raises
        ------
        InvalidInputError
            Unknown, missing, non-numeric, NaN or non-broadcastable inputs.
        InputOutOfBoundsError
            A value outside its universe while ``clip_to_bounds`` is off.
        NoRuleFiredError
            See ``on_empty``.
        """
        if on_empty not in ("raise", "nan"):
            raise ValueError("on_empty must be 'raise' or 'nan'")
        chunk = int(chunk)
        if chunk < 1:
            raise ValueError("chunk must be a positive integer")
        raw, shape = self._prepare_inputs(inputs)
        flat = self._check_inputs(raw)
        total = flat[0].size if flat else 1
        force_general = not self.fast
        results = {o.name: np.empty(total) for o in self._outputs}
        for start in range(0, total, chunk):
            stop = min(start + chunk, total)
            values = [a[start:stop] for a in flat]
            all_cuts = self._cuts(values)
            for out, cuts in zip(self._outputs, all_cuts):
                res = results[out.name]
                empty = out.empty(cuts)
                if np.any(empty):
                    if on_empty == "raise":
                        i = int(np.argmax(empty))
                        raise NoRuleFiredError(out.name, start + i, self._point(raw, start + i),
                                               int(empty.sum()))
                    res[start:stop][empty] = np.nan
                    keep = ~empty
                    if np.any(keep):
                        res[start:stop][keep] = out.defuzz(cuts[:, keep], force_general)
                else:
                    res[start:stop] = out.defuzz(cuts, force_general)
        return {k: v.reshape(shape) for k, v in results.items()}
