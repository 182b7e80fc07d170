"""Design checks of a rule base: ``fuzzygen lint``.

Each check reads a validated :class:`~fuzzygen.model.Controller` and returns :class:`Finding`
objects with a severity (``error``: the controller cannot be evaluated everywhere or is broken;
``warning``: very likely a slip; ``info``: worth knowing), a code, the YAML line and a message
that names the cell, rule or term. The codes (docs/lint.md has the details and examples):

======  ========  ===========================================================================
code    severity  finding
======  ========  ===========================================================================
FZL001  warning   an (error term, rate term) combination no rule concludes on for an output
FZL002  error     a gap in an input universe: no term has membership > 0 there
FZL003  info      weak coverage: the best term stays below 0.5 somewhere in an input universe
FZL004  warning   a gap in an output universe (values no term can produce)
FZL005  error     input points where no rule fires for an output (nothing to defuzzify; a warning
                   when the output has a ``default``)
FZL006  warning   a rule-table step against the trend of its output along an input
FZL007  info      an output with no monotone trend along an input (up and down steps balance)
FZL008  warning   duplicate rules (same condition, same conclusion)
FZL009  warning   conflicting rules (same condition, different terms for one output)
FZL010  warning   a term no rule uses
FZL011  error     an input no rule tests, or an output no rule concludes on
FZL012  warning   a cell breaking a requested antisymmetry A = -B (by term mirror)
FZL013  warning   a requested antisymmetry A = -B fails on the surface (scikit-fuzzy)
FZL014  warning   a cell breaking a requested point symmetry out(-e, -de) = -out(e, de)
FZL015  warning   a requested point symmetry fails on the surface (scikit-fuzzy)
FZL016  info      a term with no mirror image (the symmetry check skips its cells)
FZL017  info      a requested symmetry that holds (max deviation on the surface)
FZL018  info      a controller of 1, 3 or 4 inputs: the two-input checks (FZL006 / FZL007, the
                   symmetries) are skipped; FZL001 and FZL005 run over all its inputs
======  ========  ===========================================================================

Monotonicity: terms are ordered by the centre of their membership function (trimf peak,
trapmf core midpoint, gaussmf mean). Along one input, a rule table *implies* a trend when its
steps between neighbouring cells (all rows for the error axis, all columns for the rate axis)
go one way at least twice as often as the other; every step the other way is reported, naming
both cells.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass

import numpy as np

from .errors import FuzzygenError
from .model import MF, Controller, Rule, System, Variable
from .symmetry import mirror_term

SEVERITIES = ("error", "warning", "info")


@dataclass(frozen=True)
class Finding:
    severity: str
    code: str
    controller: str
    message: str
    line: int
    subject: str = ""       # the cell, rule, term or variable the finding is about

    def format(self, file: str) -> str:
        where = f"{file}:{self.line}: " if self.line else f"{file}: "
        return f"{where}{self.severity}: {self.code} {self.controller}: {self.message}"

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Antisymmetry:
    """``a(e, de) = -b(e, de)`` for two outputs of one controller."""

    controller: str | None
    a: str
    b: str


@dataclass(frozen=True)
class PointSymmetry:
    """``out(-e, -de) = -out(e, de)``."""

    controller: str | None
    output: str


def parse_antisymmetry(text: str) -> Antisymmetry:
    """``[CONTROLLER.]A=-B`` (``-`` required: the check is A = -B)."""
    left, sep, right = text.replace(" ", "").partition("=")
    if not sep or not right.startswith("-") or not left or len(right) < 2:
        raise FuzzygenError(f"--antisymmetric {text}: expected [CONTROLLER.]A=-B, e.g. T_N2_RM=-T_N2_LM")
    ctrl, _, a = left.rpartition(".")
    b = right[1:]
    ctrl_b, _, b = b.rpartition(".")
    if ctrl_b and ctrl and ctrl_b != ctrl:
        raise FuzzygenError(f"--antisymmetric {text}: both outputs must belong to one controller")
    return Antisymmetry(ctrl or ctrl_b or None, a, b)


def parse_point_symmetry(text: str) -> PointSymmetry:
    ctrl, _, out = text.strip().rpartition(".")
    if not out:
        raise FuzzygenError(f"--point-symmetric {text}: expected [CONTROLLER.]OUTPUT")
    return PointSymmetry(ctrl or None, out)


# ----------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------

def centre(mf: MF) -> float:
    """Where a term is 'at' for ordering: trimf peak, trapmf core midpoint, gaussmf mean."""
    p = mf.params
    if mf.kind == "trimf":
        return p[1]
    if mf.kind in ("trapmf", "pimf"):
        return (p[1] + p[2]) / 2
    if mf.kind == "gbellmf":
        return p[2]
    if mf.kind in ("gauss2mf", "dsigmf", "psigmf"):
        return (p[0] + p[2]) / 2
    if mf.kind == "smf":
        return p[1]
    return p[0]      # gaussmf mean, sigmf centre, zmf shoulder


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _membership_exact(mf: MF, x: np.ndarray) -> np.ndarray:
    from .reference import membership

    return np.asarray(membership(mf, np.asarray(x, dtype=float)), dtype=float)


def _axis_points(var: Variable, cap: int | None = None) -> np.ndarray:
    """The universe samples (at most ``cap`` of them), every MF breakpoint inside the universe,
    and the midpoints between them."""
    u = var.universe
    pts = [np.linspace(u.min, u.max, u.points if cap is None else min(u.points, cap))]
    for t in var.terms:
        pts.append(np.array([b for b in t.mf.breakpoints() if u.min <= b <= u.max]))
    x = np.unique(np.concatenate(pts))
    mids = (x[:-1] + x[1:]) / 2
    return np.unique(np.concatenate([x, mids]))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [i, j] of consecutive True values."""
    runs, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(mask) - 1))
    return runs


def _interval(x: np.ndarray, i: int, j: int) -> str:
    return f"at {_fmt(x[i])}" if i == j else f"on [{_fmt(x[i])}, {_fmt(x[j])}]"


def _rule_label(rule: Rule) -> str:
    return rule.origin or "rule"


# ----------------------------------------------------------------------------------------
# The checks
# ----------------------------------------------------------------------------------------

class _Linter:
    def __init__(self, c: Controller) -> None:
        self.c = c
        self.findings: list[Finding] = []
        self.inputs = {v.name: v for v in c.inputs}
        self.outputs = {v.name: v for v in c.outputs}
        # cells: (error term, rate term) -> output -> [(term, rule)], from plain two-input AND rules
        self.cells: dict[tuple[str, str], dict[str, list[tuple[str, Rule]]]] = defaultdict(lambda: defaultdict(list))
        for r in c.rules:
            ants = {a.variable: a for a in r.antecedents}
            if (len(r.antecedents) == 2 and set(ants) == {c.error.name, c.rate.name}
                    and not any(a.negated for a in r.antecedents)
                    and (r.connective == "and")):
                key = (ants[c.error.name].term, ants[c.rate.name].term)
                for k in r.consequents:
                    self.cells[key][k.variable].append((k.term, r))
        self.table_rows = next((r.antecedents[0].variable for r in c.rules
                                if r.origin.startswith("rule table")), c.rate.name)

    def add(self, severity: str, code: str, message: str, line: int, subject: str = "") -> None:
        self.findings.append(Finding(severity, code, self.c.name, message, line, subject))

    def cell_label(self, e_term: str, r_term: str) -> str:
        c = self.c
        outs = self.cells.get((e_term, r_term), {})
        rule = next((r for lst in outs.values() for _, r in lst), None)
        if rule is not None and rule.origin.startswith("rule table"):
            return rule.origin
        return f"rules for {c.error.name} '{e_term}', {c.rate.name} '{r_term}'"

    def cell_line(self, e_term: str, r_term: str, output: str | None = None) -> int:
        outs = self.cells.get((e_term, r_term), {})
        if output and outs.get(output):
            return outs[output][0][1].line
        rule = next((r for lst in outs.values() for _, r in lst), None)
        return rule.line if rule else self.c.line

    def cell_term(self, e_term: str, r_term: str, output: str) -> str | None:
        """The one term a cell gives ``output`` (None when missing or ambiguous)."""
        got = {t for t, _ in self.cells.get((e_term, r_term), {}).get(output, [])}
        return next(iter(got)) if len(got) == 1 else None

    # -- usage ------------------------------------------------------------------------------
    def usage(self) -> None:
        c = self.c
        used_in: dict[str, set[str]] = defaultdict(set)
        for r in c.rules:
            for a in r.antecedents:
                used_in[a.variable].add(a.term)
            for k in r.consequents:
                used_in[k.variable].add(k.term)
        for v in list(c.inputs) + list(c.outputs):
            kind = "input" if v in c.inputs else "output"
            if not used_in.get(v.name):
                what = "no rule tests it" if kind == "input" else "no rule concludes on it"
                self.add("error", "FZL011", f"{kind} '{v.name}': {what}; scikit-fuzzy cannot evaluate "
                                            f"the controller", v.line, v.name)
                continue
            for t in v.terms:
                if t.name not in used_in[v.name]:
                    where = "condition" if kind == "input" else "conclusion"
                    self.add("warning", "FZL010", f"term '{t.name}' of {kind} '{v.name}' is in no rule's {where}",
                             t.line, f"{v.name}.{t.name}")

    # -- completeness ---------------------------------------------------------------------
    def completeness(self) -> None:
        c = self.c
        for out in c.outputs:
            rules = [r for r in c.rules if any(k.variable == out.name for k in r.consequents)]
            if not rules:
                continue
            missing = []
            for rt in c.rate.terms:
                for et in c.error.terms:
                    assign = {c.error.name: et.name, c.rate.name: rt.name}
                    if not any(_crisp(r, assign) for r in rules):
                        missing.append((et.name, rt.name))
            for et, rt in missing:
                self.add("warning", "FZL001",
                         f"no rule concludes on '{out.name}' for {c.error.name} '{et}' and {c.rate.name} '{rt}' "
                         f"(rule base incomplete)", c.line, f"{et}/{rt}")

    # -- coverage -----------------------------------------------------------------------------
    def coverage(self) -> None:
        c = self.c
        for v in list(c.inputs) + list(c.outputs):
            x = _axis_points(v)
            mu = np.max([_membership_exact(t.mf, x) for t in v.terms], axis=0)
            is_input = v in c.inputs
            for i, j in _runs(mu <= 0.0):
                if is_input:
                    self.add("error", "FZL002",
                             f"input '{v.name}': no term covers {_interval(x, i, j)} (membership 0 for every "
                             f"term: no rule can fire there)", v.line, v.name)
                else:
                    self.add("warning", "FZL004",
                             f"output '{v.name}': no term covers {_interval(x, i, j)} of its universe",
                             v.line, v.name)
            if is_input:
                weak = (mu > 0.0) & (mu < 0.5 - 1e-12)
                for i, j in _runs(weak):
                    lo = float(np.min(mu[i:j + 1]))
                    self.add("info", "FZL003",
                             f"input '{v.name}': the best term's membership drops to {_fmt(lo)} "
                             f"{_interval(x, i, j)} (below 0.5: weak coverage)", v.line, v.name)

    def firing(self) -> None:
        """Points of the input plane where no rule concluding on an output fires."""
        from .reference import membership, universe_array

        c = self.c
        xs = {c.error.name: _axis_points(c.error, 1001), c.rate.name: _axis_points(c.rate, 1001)}
        mu: dict[tuple[str, str], np.ndarray] = {}
        for v in c.inputs:
            u = universe_array(v)
            for t in v.terms:
                mu[(v.name, t.name)] = np.interp(xs[v.name], u, np.asarray(membership(t.mf, u), dtype=float))
        ex, rx = xs[c.error.name], xs[c.rate.name]
        for out in c.outputs:
            fire = np.zeros((rx.size, ex.size))
            n = 0
            for r in c.rules:
                if not any(k.variable == out.name for k in r.consequents):
                    continue
                n += 1
                acc = None
                for a in r.antecedents:
                    m = mu[(a.variable, a.term)]
                    if a.negated:
                        m = 1.0 - m
                    m2 = m[None, :] if a.variable == c.error.name else m[:, None]
                    m2 = np.broadcast_to(m2, fire.shape)
                    acc = m2 if acc is None else (np.fmin(acc, m2) if r.connective == "and" else np.fmax(acc, m2))
                fire = np.fmax(fire, acc * r.weight)
            if n == 0:
                continue
            dead = fire <= 0.0
            if dead.any():
                iy, ix = np.nonzero(dead)
                what = ("there is nothing to defuzzify" if out.default is None
                        else f"the output is its default {_fmt(out.default)} there")
                self.add("error" if out.default is None else "warning", "FZL005",
                         f"no rule concluding on '{out.name}' fires at {int(dead.sum())} of {dead.size} "
                         f"points with {c.error.name} in [{_fmt(ex[ix.min()])}, {_fmt(ex[ix.max()])}] and "
                         f"{c.rate.name} in [{_fmt(rx[iy.min()])}, {_fmt(rx[iy.max()])}] (e.g. "
                         f"{c.error.name} = {_fmt(ex[ix[0]])}, {c.rate.name} = {_fmt(rx[iy[0]])}): {what}",
                         out.line, out.name)

    # -- N inputs (1, 3, 4) ---------------------------------------------------------------
    #: term combinations completeness_nd enumerates at most (beyond: not checked, said so)
    MAX_COMBINATIONS = 100_000

    def completeness_nd(self) -> None:
        """Every combination of one term per input that no rule concluding on an output covers
        (crisply: each input fully in its term), reported once per output with a count and an example."""
        from itertools import product

        c = self.c
        total = int(np.prod([len(v.terms) for v in c.inputs]))
        if total > self.MAX_COMBINATIONS:
            self.add("info", "FZL018", f"rule-base completeness not checked: {total} term combinations "
                                       f"(more than {self.MAX_COMBINATIONS})", c.line, c.name)
            return
        for out in c.outputs:
            rules = [r for r in c.rules if any(k.variable == out.name for k in r.consequents)]
            if not rules:
                continue
            missing = []
            for combo in product(*[[t.name for t in v.terms] for v in c.inputs]):
                assign = {v.name: t for v, t in zip(c.inputs, combo)}
                if not any(_crisp(r, assign) for r in rules):
                    missing.append(combo)
            if missing:
                ex = ", ".join(f"{v.name} '{t}'" for v, t in zip(c.inputs, missing[0]))
                self.add("warning", "FZL001",
                         f"no rule concludes on '{out.name}' for {len(missing)} of {total} combinations of one term "
                         f"per input (rule base incomplete; e.g. {ex})", c.line, out.name)

    def firing_nd(self) -> None:
        """Points of the input box (a tensor grid of every input's breakpoints, midpoints and
        samples, about 10^6 points in all) where no rule concluding on an output fires."""
        from .reference import membership, universe_array

        c = self.c
        cap = {1: 1001, 3: 101, 4: 31}.get(c.dims, 31)
        xs = {v.name: _axis_points(v, cap) for v in c.inputs}
        axis = {v.name: k for k, v in enumerate(c.inputs)}
        shape = tuple(xs[v.name].size for v in c.inputs)
        mu: dict[tuple[str, str], np.ndarray] = {}
        for v in c.inputs:
            u = universe_array(v)
            for t in v.terms:
                mu[(v.name, t.name)] = np.interp(xs[v.name], u, np.asarray(membership(t.mf, u), dtype=float))
        for out in c.outputs:
            fire = np.zeros(shape)
            n = 0
            for r in c.rules:
                if not any(k.variable == out.name for k in r.consequents):
                    continue
                n += 1
                acc = None
                for a in r.antecedents:   # > 0 exactly where min / prod (max / probor) is > 0
                    m = mu[(a.variable, a.term)]
                    if a.negated:
                        m = 1.0 - m
                    sh = [1] * c.dims
                    sh[axis[a.variable]] = m.size
                    m = np.broadcast_to(m.reshape(sh), shape)
                    acc = m if acc is None else (np.fmin(acc, m) if r.connective == "and" else np.fmax(acc, m))
                fire = np.fmax(fire, acc * r.weight)
            if n == 0:
                continue
            dead = fire <= 0.0
            if dead.any():
                idx = np.nonzero(dead)
                first = [int(i[0]) for i in idx]
                box = ", ".join(f"{v.name} in [{_fmt(xs[v.name][i.min()])}, {_fmt(xs[v.name][i.max()])}]"
                                for v, i in zip(c.inputs, idx))
                eg = ", ".join(f"{v.name} = {_fmt(xs[v.name][k])}" for v, k in zip(c.inputs, first))
                what = ("there is nothing to defuzzify" if out.default is None
                        else f"the output is its default {_fmt(out.default)} there")
                self.add("error" if out.default is None else "warning", "FZL005",
                         f"no rule concluding on '{out.name}' fires at {int(dead.sum())} of {dead.size} points "
                         f"with {box} (e.g. {eg}): {what}", out.line, out.name)

    # -- monotonicity ---------------------------------------------------------------------
    def monotonicity(self) -> None:
        c = self.c
        e_terms = sorted(c.error.terms, key=lambda t: centre(t.mf))
        r_terms = sorted(c.rate.terms, key=lambda t: centre(t.mf))
        for out in c.outputs:
            cen = {t.name: centre(t.mf) for t in out.terms}
            for axis, along, across in (("error", e_terms, r_terms), ("rate", r_terms, e_terms)):
                axis_var = c.error if axis == "error" else c.rate
                steps = []   # (sign, (e,r) before, (e,r) after, term before, term after)
                for fixed in across:
                    prev = None
                    for t in along:
                        key = (t.name, fixed.name) if axis == "error" else (fixed.name, t.name)
                        term = self.cell_term(*key, out.name)
                        if term is None:
                            prev = None
                            continue
                        if prev is not None:
                            d = cen[term] - cen[prev[1]]
                            if d != 0:
                                steps.append((1 if d > 0 else -1, prev[0], key, prev[1], term))
                        prev = (key, term)
                up = sum(1 for s in steps if s[0] > 0)
                down = len(steps) - up
                if up == 0 or down == 0:
                    continue
                if up >= 2 * down:
                    trend, bad = "rises", -1
                elif down >= 2 * up:
                    trend, bad = "falls", 1
                else:
                    self.add("info", "FZL007",
                             f"'{out.name}' has no monotone trend along {axis_var.name} in the rule table "
                             f"({up} steps up, {down} down)", out.line, out.name)
                    continue
                for sign, k0, k1, t0, t1 in steps:
                    if sign != bad:
                        continue
                    self.add("warning", "FZL006", self._step_message(out, axis_var, trend, k0, k1, t0, t1, up, down),
                             self.cell_line(*k1, out.name), f"{k1[0]}/{k1[1]}")

    def _step_message(self, out, axis_var, trend, k0, k1, t0, t1, up, down) -> str:
        c = self.c
        rows_is_rate = self.table_rows == c.rate.name
        e0, r0 = k0
        e1, r1 = k1
        moving = "column" if (axis_var is c.error) == rows_is_rate else "row"
        fixed_kind = "row" if moving == "column" else "column"
        if axis_var is c.error:
            fixed, a, b = r0, e0, e1
        else:
            fixed, a, b = e0, r0, r1
        first = self.cell_label(*k1)
        if first.startswith("rule table"):
            where = f"rule table {fixed_kind} '{fixed}': {moving} '{a}' gives {t0}, {moving} '{b}' gives {t1}"
        else:
            where = (f"{c.error.name} '{e0}', {c.rate.name} '{r0}' gives {t0}; {c.error.name} '{e1}', "
                     f"{c.rate.name} '{r1}' gives {t1}")
        opposite = "falls" if trend == "rises" else "rises"
        return (f"{where}: '{out.name}' {opposite} from {a} to {b} along {axis_var.name}, against the "
                f"table's trend ('{out.name}' {trend} along {axis_var.name}: {up} steps up, {down} down)")

    # -- duplicates and conflicts ----------------------------------------------------------
    def duplicates(self) -> None:
        groups: dict[tuple, list[Rule]] = defaultdict(list)
        for r in self.c.rules:
            conn = r.connective if len(r.antecedents) > 1 else "and"
            key = (conn, frozenset((a.variable, a.term, a.negated) for a in r.antecedents))
            groups[key].append(r)
        for rules in groups.values():
            if len(rules) < 2:
                continue
            first_by_out: dict[str, tuple[str, Rule]] = {}
            for r in rules:
                for k in r.consequents:
                    seen = first_by_out.get(k.variable)
                    if seen is None:
                        first_by_out[k.variable] = (k.term, r)
                    elif seen[0] == k.term:
                        self.add("warning", "FZL008",
                                 f"{_rule_label(r)} repeats {_rule_label(seen[1])} (line {seen[1].line}): same "
                                 f"condition, '{k.variable}' is {k.term} in both", r.line, _rule_label(r))
                    else:
                        self.add("warning", "FZL009",
                                 f"{_rule_label(r)} conflicts with {_rule_label(seen[1])} (line {seen[1].line}): "
                                 f"same condition, '{k.variable}' is {k.term} here and {seen[0]} there",
                                 r.line, _rule_label(r))

    # -- symmetry -----------------------------------------------------------------------------
    def _mirror_map(self, src: Variable, dst: Variable, reported: set) -> dict[str, str | None]:
        out = {}
        for t in src.terms:
            m = mirror_term(t, dst)
            out[t.name] = m.name if m else None
            if m is None and (src.name, t.name, dst.name) not in reported:
                reported.add((src.name, t.name, dst.name))
                self.add("info", "FZL016", f"term '{t.name}' of '{src.name}' has no mirror image (reflected "
                                           f"about 0) among the terms of '{dst.name}'; cells with it are not "
                                           f"checked", t.line, f"{src.name}.{t.name}")
        return out

    def antisymmetry(self, spec: Antisymmetry, grid: int, tol: float, numeric: bool = True) -> None:
        c = self.c
        a, b = self.outputs[spec.a], self.outputs[spec.b]
        reported: set = set()
        mirror = self._mirror_map(a, b, reported)
        for (et, rt), outs in sorted(self.cells.items(), key=lambda kv: self.cell_line(*kv[0])):
            ta, tb = self.cell_term(et, rt, a.name), self.cell_term(et, rt, b.name)
            if ta is None or tb is None or mirror.get(ta) is None:
                continue
            if mirror[ta] != tb:
                self.add("warning", "FZL012",
                         f"{self.cell_label(et, rt)}: {a.name} = -{b.name} asks for {b.name} = {mirror[ta]} "
                         f"(the mirror of {a.name} = {ta}), the cell gives {b.name} = {tb}",
                         self.cell_line(et, rt), f"{et}/{rt}")
        if not numeric:
            return
        e, de = _grid(c, grid, symmetric=False)
        from .reference import evaluate

        res = evaluate(c, e, de)
        dev = np.abs(res[a.name] + res[b.name])
        self._numeric(dev, e, de, tol, "FZL013", f"{a.name} = -{b.name}", f"|{a.name} + {b.name}|", a)

    def point_symmetry(self, spec: PointSymmetry, grid: int, tol: float, numeric: bool = True) -> None:
        c = self.c
        out = self.outputs[spec.output]
        for v in (c.error, c.rate, out):
            if v.universe.min != -v.universe.max:
                self.add("warning", "FZL014",
                         f"'{v.name}' has the universe [{_fmt(v.universe.min)}, {_fmt(v.universe.max)}], not "
                         f"symmetric about 0: {out.name}(-e, -de) = -{out.name}(e, de) cannot hold", v.line, v.name)
                return
        reported: set = set()
        me = self._mirror_map(c.error, c.error, reported)
        mr = self._mirror_map(c.rate, c.rate, reported)
        mo = self._mirror_map(out, out, reported)
        done = set()
        for (et, rt) in sorted(self.cells, key=lambda k: self.cell_line(*k)):
            t = self.cell_term(et, rt, out.name)
            if t is None or me.get(et) is None or mr.get(rt) is None or mo.get(t) is None:
                continue
            pair = frozenset([(et, rt), (me[et], mr[rt])])
            if pair in done:
                continue
            done.add(pair)
            tm = self.cell_term(me[et], mr[rt], out.name)
            if tm is None:
                continue
            if tm != mo[t]:
                self.add("warning", "FZL014",
                         f"{self.cell_label(et, rt)} gives {out.name} = {t} but its mirror "
                         f"{self.cell_label(me[et], mr[rt])} gives {tm}, not {mo[t]}: breaks "
                         f"{out.name}(-e, -de) = -{out.name}(e, de)", self.cell_line(et, rt), f"{et}/{rt}")
        if not numeric:
            return
        e, de = _grid(c, grid, symmetric=True)
        from .reference import evaluate

        res = evaluate(c, np.concatenate([e, -e]), np.concatenate([de, -de]))[out.name]
        n = e.size
        dev = np.abs(res[:n] + res[n:])
        self._numeric(dev, e, de, tol, "FZL015", f"{out.name}(-e, -de) = -{out.name}(e, de)",
                      f"|{out.name}(e, de) + {out.name}(-e, -de)|", out)

    def _numeric(self, dev, e, de, tol, code, what, expr, var) -> None:
        c = self.c
        k = int(np.argmax(dev))
        worst = float(dev[k])
        n = dev.size
        if worst > tol:
            bad = int(np.sum(dev > tol))
            self.add("warning", code,
                     f"{what} fails on the surface: {expr} up to {_fmt(worst)} at {c.error.name} = {_fmt(e[k])}, "
                     f"{c.rate.name} = {_fmt(de[k])} ({bad} of {n} grid points beyond {tol:g})", var.line, var.name)
        else:
            self.add("info", "FZL017", f"{what} holds on the surface: max {expr} = {worst:.2g} over {n} "
                                       f"grid points", var.line, var.name)


def _crisp(rule: Rule, assign: dict[str, str]) -> bool:
    vals = [(assign.get(a.variable) == a.term) != a.negated for a in rule.antecedents]
    return all(vals) if rule.connective == "and" else any(vals)


def _grid(c: Controller, n: int, symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid over the universes (flattened); ``symmetric``: only the points whose mirror
    (-e, -de) is checked against them, built so that the mirror is exact."""
    eu, ru = c.error.universe, c.rate.universe
    if symmetric:
        ex = np.linspace(0.0, eu.max, n // 2 + 1)
        rx = np.linspace(ru.min, ru.max, n)
        E, R = np.meshgrid(ex, rx)
        return E.ravel(), R.ravel()
    E, R = np.meshgrid(np.linspace(eu.min, eu.max, n), np.linspace(ru.min, ru.max, n))
    return E.ravel(), R.ravel()


# ----------------------------------------------------------------------------------------
# Entry point
# ----------------------------------------------------------------------------------------

def lint(system: System, *, controllers: list[str] | None = None,
         antisymmetric: list[Antisymmetry] = (), point_symmetric: list[PointSymmetry] = (),
         grid: int = 21, tol: float = 1e-9) -> list[Finding]:
    """All findings for ``system`` (or the named controllers), sorted by line.

    Symmetry specs without a controller apply to the one controller that has the outputs
    (an error if none or several do).
    """
    names = controllers or list(system.controllers)
    for n in names:
        if n not in system.controllers:
            raise FuzzygenError(f"no controller named '{n}' (controllers: {', '.join(system.controllers)})",
                                file=system.source)

    def owner(ctrl: str | None, outs: list[str], opt: str) -> str:
        if ctrl is not None:
            if ctrl not in system.controllers:
                raise FuzzygenError(f"{opt}: no controller named '{ctrl}'", file=system.source)
            c = system.controllers[ctrl]
            for o in outs:
                if o not in {v.name for v in c.outputs}:
                    raise FuzzygenError(f"{opt}: controller '{ctrl}' has no output '{o}' (outputs: "
                                        f"{', '.join(v.name for v in c.outputs)})", file=system.source)
            return ctrl
        have = [n for n, c in system.controllers.items() if set(outs) <= {v.name for v in c.outputs}]
        if len(have) != 1:
            raise FuzzygenError(f"{opt}: {'no' if not have else 'several'} controller(s) with output(s) "
                                f"{', '.join(outs)}{'' if not have else ' (' + ', '.join(have) + ')'}; "
                                f"write CONTROLLER.OUTPUT", file=system.source)
        return have[0]

    anti = [(owner(s.controller, [s.a, s.b], f"--antisymmetric {s.a}=-{s.b}"), s) for s in antisymmetric]
    point = [(owner(s.controller, [s.output], f"--point-symmetric {s.output}"), s) for s in point_symmetric]
    for cname, opt in [(n, f"--antisymmetric {s.a}=-{s.b}") for n, s in anti] + \
                      [(n, f"--point-symmetric {s.output}") for n, s in point]:
        c = system.controllers[cname]
        if c.dims != 2:
            raise FuzzygenError(f"{opt}: controller '{cname}' has {c.dims} input(s); the symmetries are "
                                f"about (-e, -de) of a two-input (error, rate) controller",
                                file=system.source, line=c.line or None, field=f"controllers.{cname}")
    findings: list[Finding] = []
    for name in names:
        c = system.controllers[name]
        lt = _Linter(c)
        if c.dims != 2:
            lt.usage()
            lt.coverage()
            lt.completeness_nd()
            lt.firing_nd()
            lt.duplicates()
            lt.add("info", "FZL018", f"controller '{c.name}' has {c.dims} input(s): the rule-table monotonicity "
                                     f"(FZL006, FZL007) and symmetry checks (FZL012-FZL017) are for two-input "
                                     f"controllers and are skipped; completeness (FZL001) and firing (FZL005) "
                                     f"run over {'its input' if c.dims == 1 else f'all {c.dims} inputs'}", c.line, c.name)
            findings += lt.findings
            continue
        lt.usage()
        lt.completeness()
        lt.coverage()
        lt.firing()
        lt.monotonicity()
        lt.duplicates()
        can_eval = not any(f.severity == "error" for f in lt.findings)
        for cname, s in anti:
            if cname == name:
                lt.antisymmetry(s, grid, tol, numeric=can_eval)
        for cname, s in point:
            if cname == name:
                lt.point_symmetry(s, grid, tol, numeric=can_eval)
        findings += lt.findings
    order = {s: i for i, s in enumerate(SEVERITIES)}
    return sorted(findings, key=lambda f: (f.line, order[f.severity], f.code, f.message))


def declared(system: System, controllers: list[str] | None = None) -> tuple[list[Antisymmetry], list[PointSymmetry]]:
    """The symmetries of the file's ``lint:`` section (restricted to ``controllers`` if given);
    a malformed or unknown entry is an error naming its line."""
    anti: list[Antisymmetry] = []
    point: list[PointSymmetry] = []
    spec = system.lint
    if spec is None:
        return anti, point
    for kind, items, parse, out in (("antisymmetric", spec.antisymmetric, parse_antisymmetry, anti),
                                    ("point_symmetric", spec.point_symmetric, parse_point_symmetry, point)):
        for i, (text, line) in enumerate(items):
            where = dict(file=system.source, line=line, field=f"lint.{kind}[{i}]")
            try:
                s = parse(text)
                outs = [s.a, s.b] if kind == "antisymmetric" else [s.output]
                owner = _owner_of(system, s.controller, outs)
            except FuzzygenError as exc:
                msg = exc.message.replace("--antisymmetric ", "").replace("--point-symmetric ", "")
                raise FuzzygenError(msg, **where) from None
            if controllers is None or owner in controllers:
                out.append(s)
    return anti, point


def _owner_of(system: System, ctrl: str | None, outs: list[str]) -> str:
    if ctrl is not None:
        if ctrl not in system.controllers:
            raise FuzzygenError(f"no controller named '{ctrl}' (controllers: {', '.join(system.controllers)})")
        have = {v.name for v in system.controllers[ctrl].outputs}
        missing = [o for o in outs if o not in have]
        if missing:
            raise FuzzygenError(f"controller '{ctrl}' has no output '{missing[0]}' (outputs: {', '.join(sorted(have))})")
        return ctrl
    have = [n for n, c in system.controllers.items() if set(outs) <= {v.name for v in c.outputs}]
    if len(have) != 1:
        raise FuzzygenError(f"{'no' if not have else 'several'} controller(s) with output(s) {', '.join(outs)}; "
                            f"write CONTROLLER.OUTPUT")
    return have[0]


def summary(findings: list[Finding]) -> str:
    counts = {s: sum(1 for f in findings if f.severity == s) for s in SEVERITIES}
    return ", ".join(f"{n} {s}{'s' if n != 1 else ''}" for s, n in counts.items())


def exit_status(findings: list[Finding], strict: bool = False) -> int:
    if any(f.severity == "error" for f in findings):
        return 1
    if strict and any(f.severity == "warning" for f in findings):
        return 1
    return 0


__all__ = ["Antisymmetry", "Finding", "PointSymmetry", "centre", "declared", "exit_status", "lint", "mirror_term",
           "parse_antisymmetry", "parse_point_symmetry", "summary"]
