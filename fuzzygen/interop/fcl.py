"""IEC 61131-7 Fuzzy Control Language (FCL): reading and writing one function block.

Read::

    FUNCTION_BLOCK name
    VAR_INPUT  e : REAL; de : REAL; END_VAR
    VAR_OUTPUT u : REAL; END_VAR
    FUZZIFY e  TERM N := (-1, 1) (0, 0);  ...  [RANGE := (-1 .. 1);]  END_FUZZIFY
    DEFUZZIFY u  TERM R := (-1, 1) (0, 0); ...  METHOD : COG;  [DEFAULT := 0;]  [RANGE := (lo .. hi);]
    END_DEFUZZIFY
    RULEBLOCK rules  AND : MIN;  ACT : MIN;  ACCU : MAX;
        RULE 1 : IF e IS N AND de IS NOT Z THEN u IS R WITH 0.5;
    END_RULEBLOCK
    END_FUNCTION_BLOCK

Keywords are case-insensitive; comments are ``(* ... *)``, ``/* ... */`` and ``// ...``.

Membership functions are point lists ``(x, mu) ...``, linear between the points and constant
beyond the first and last (IEC 61131-7). fuzzygen's terms are ``trimf`` / ``trapmf`` /
``gaussmf``, so a point list must be a triangle, a trapezoid or a shoulder (one ramp to the edge
of the range); anything else (several peaks, membership levels other than 0 and 1 at a corner)
is an error naming the term. jFuzzyLogic's ``trian a b c``, ``trape a b c d`` and
``gauss mean sigma`` are read too. Output singletons and COGS cannot be represented (the
model's outputs are fuzzy sets) and are errors. ``DEFAULT`` is read and reported as a warning:
fuzzygen has no default output, its rules must fire everywhere (``fuzzygen lint`` checks).

Methods: COG = centroid, COA = bisector, LM = som (left-most maximum), RM = lom (right-most
maximum), MM = mom (mean of maximum; not in IEC 61131-7, written by jFuzzyLogic and by fuzzygen
for ``mom``). ``AND : MIN`` / ``OR : MAX`` / ``ACT : MIN`` / ``ACCU : MAX`` only.

Written files carry what FCL cannot say (scales, units, roles, universe points, descriptions,
thrusters, the table spec) in comments of the form ``(* fuzzygen NAME: key=value ... *)``; the
reader takes them back, so YAML -> FCL -> YAML keeps them.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

from .. import __version__
from .. import limits
from ..errors import FuzzygenError
from .common import FuzzyClause, FuzzyRule, FuzzySystem, FuzzyTerm, FuzzyVar, compact_num

METHODS_IN = {"COG": "centroid", "COA": "bisector", "LM": "som", "RM": "lom", "MM": "mom", "MOM": "mom"}
METHODS_OUT = {"centroid": "COG", "bisector": "COA", "som": "LM", "lom": "RM", "mom": "MM"}

_TOKEN = re.compile(r"""
    (?P<ws>[ \t\r\f\v]+) |
    (?P<nl>\n) |
    (?P<c1>\(\*) | (?P<c2>/\*) | (?P<c3>//[^\n]*) |
    (?P<num>[-+]?(?:\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)) |
    (?P<id>[A-Za-z_][A-Za-z0-9_]*) |
    (?P<sym>:=|\.\.|[:;(),])
""", re.VERBOSE)


@dataclass
class Tok:
    kind: str      # id, num, sym, eof
    text: str
    line: int

    @property
    def up(self) -> str:
        return self.text.upper()


def tokenize(text: str, name: str) -> tuple[list[Tok], list[tuple[str, int]]]:
    """Tokens and comments (text, line)."""
    toks: list[Tok] = []
    comments: list[tuple[str, int]] = []
    pos, line = 0, 1
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m:
            raise FuzzygenError(f"unexpected character {text[pos]!r}", file=name, line=line)
        kind = m.lastgroup
        if kind == "nl":
            line += 1
        elif kind in ("c1", "c2"):
            end = "*)" if kind == "c1" else "*/"
            stop = text.find(end, m.end())
            if stop < 0:
                raise FuzzygenError(f"comment opened with {m.group()} is never closed", file=name, line=line)
            body = text[m.end():stop]
            comments.append((body, line))
            line += body.count("\n")
            pos = stop + 2
            continue
        elif kind == "c3":
            comments.append((m.group()[2:], line))
        elif kind != "ws":
            toks.append(Tok(kind, m.group(), line))
        pos = m.end()
    last = text.count("\n") + (0 if text.endswith("\n") else 1)
    toks.append(Tok("eof", "end of file", max(1, last)))
    return toks, comments


class _Parser:
    def __init__(self, text: str, name: str) -> None:
        self.name = name
        self.toks, self.comments = tokenize(text, name)
        self.i = 0

    # -- token helpers ----------------------------------------------------------------------
    @property
    def tok(self) -> Tok:
        return self.toks[self.i]

    def next(self) -> Tok:
        t = self.toks[self.i]
        if t.kind != "eof":
            self.i += 1
        return t

    def error(self, message: str, tok: Tok | None = None, label: str | None = None) -> FuzzygenError:
        return FuzzygenError(message, file=self.name, line=(tok or self.tok).line, field=label)

    def is_kw(self, *words: str) -> bool:
        return self.tok.kind == "id" and self.tok.up in words

    def kw(self, word: str, label: str | None = None) -> Tok:
        if not self.is_kw(word):
            raise self.error(f"expected {word}, got '{self.tok.text}'", label=label)
        return self.next()

    def sym(self, s: str, label: str | None = None) -> Tok:
        if not (self.tok.kind == "sym" and self.tok.text == s):
            raise self.error(f"expected '{s}', got '{self.tok.text}'", label=label)
        return self.next()

    def accept_sym(self, s: str) -> bool:
        if self.tok.kind == "sym" and self.tok.text == s:
            self.next()
            return True
        return False

    def ident(self, what: str, label: str | None = None) -> Tok:
        if self.tok.kind != "id":
            raise self.error(f"expected {what}, got '{self.tok.text}'", label=label)
        return self.next()

    def number(self, what: str, label: str | None = None) -> float:
        if self.tok.kind != "num":
            raise self.error(f"expected {what} (a number), got '{self.tok.text}'", label=label)
        v = float(self.next().text)
        if not math.isfinite(v):
            raise self.error(f"{what} must be finite", label=label)
        return v

    # -- grammar ----------------------------------------------------------------------------
    def parse(self) -> FuzzySystem:
        if self.tok.kind == "eof":
            raise self.error("the file is empty: expected FUNCTION_BLOCK")
        fb = self.kw("FUNCTION_BLOCK")
        fname = self.ident("the function block name", "FUNCTION_BLOCK")
        inputs: dict[str, Tok] = {}
        outputs: dict[str, Tok] = {}
        fuzzify: dict[str, FuzzyVar] = {}
        defuzz: dict[str, FuzzyVar] = {}
        rules: list[FuzzyRule] = []
        methods: dict[str, tuple[str, Tok]] = {}
        warnings: list[FuzzygenError] = []
        rules_line = 0
        while not self.is_kw("END_FUNCTION_BLOCK"):
            t = self.tok
            if t.kind == "eof":
                raise self.error(f"missing END_FUNCTION_BLOCK (FUNCTION_BLOCK {fname.text} opened on line {fb.line})")
            if self.is_kw("VAR_INPUT", "VAR_OUTPUT"):
                self._vars(inputs if t.up == "VAR_INPUT" else outputs, t.up, inputs, outputs)
            elif self.is_kw("VAR", "VAR_IN_OUT", "VAR_TEMP"):
                raise self.error(f"{t.text} blocks are not supported: a fuzzygen controller has only "
                                 f"VAR_INPUT and VAR_OUTPUT (REAL) variables", label=t.text)
            elif self.is_kw("FUZZIFY"):
                v = self._fuzzify(inputs)
                if v.name in fuzzify:
                    raise self.error(f"FUZZIFY {v.name} appears twice (first on line {fuzzify[v.name].line})",
                                     t, f"FUZZIFY {v.name}")
                fuzzify[v.name] = v
            elif self.is_kw("DEFUZZIFY"):
                v = self._defuzzify(outputs, warnings)
                if v.name in defuzz:
                    raise self.error(f"DEFUZZIFY {v.name} appears twice (first on line {defuzz[v.name].line})",
                                     t, f"DEFUZZIFY {v.name}")
                defuzz[v.name] = v
            elif self.is_kw("RULEBLOCK"):
                rules_line = rules_line or t.line
                self._ruleblock(rules, methods)
            elif self.is_kw("OPTION"):
                raise self.error("OPTION blocks (manufacturer-specific parameters) cannot be represented",
                                 label="OPTION")
            elif self.is_kw("FUNCTION_BLOCK"):
                raise self.error("a second FUNCTION_BLOCK: fuzzygen imports one function block per file",
                                 label="FUNCTION_BLOCK")
            else:
                raise self.error(f"unexpected '{t.text}': expected VAR_INPUT, VAR_OUTPUT, FUZZIFY, "
                                 f"DEFUZZIFY, RULEBLOCK or END_FUNCTION_BLOCK")
        end = self.next()
        if self.tok.kind != "eof":
            if self.is_kw("FUNCTION_BLOCK"):
                raise self.error("a second FUNCTION_BLOCK: fuzzygen imports one function block per file",
                                 label="FUNCTION_BLOCK")
            raise self.error(f"unexpected '{self.tok.text}' after END_FUNCTION_BLOCK")
        for n, t in inputs.items():
            if n not in fuzzify:
                raise self.error(f"input '{n}' has no FUZZIFY block", t, f"VAR_INPUT {n}")
        for n, t in outputs.items():
            if n not in defuzz:
                raise self.error(f"output '{n}' has no DEFUZZIFY block", t, f"VAR_OUTPUT {n}")
        ins = [fuzzify[n] for n in inputs]
        outs = [defuzz[n] for n in outputs]
        fs = FuzzySystem(fname.text, ins, outs, rules, self.name, "IEC 61131-7 FCL", line=fb.line,
                         rules_line=rules_line or end.line, warnings=warnings)
        self._pragmas(fs)
        if not 1 <= len(ins) <= 4:
            first = next(iter(inputs.values()), fb)
            raise self.error(f"VAR_INPUT declares {len(ins)} input(s) ({', '.join(inputs) or 'none'}); a "
                             f"fuzzygen controller has 1 to 4 inputs", first, "VAR_INPUT")
        return fs

    def _vars(self, into: dict[str, Tok], block: str, inputs: dict, outputs: dict) -> None:
        self.next()
        while not self.is_kw("END_VAR"):
            if self.tok.kind == "eof":
                raise self.error(f"missing END_VAR of {block}")
            t = self.ident("a variable name", block)
            if t.text in inputs or t.text in outputs:
                raise self.error(f"variable '{t.text}' is declared twice", t, f"{block} {t.text}")
            self.sym(":", f"{block} {t.text}")
            ty = self.ident("a type", f"{block} {t.text}")
            if ty.up != "REAL":
                raise self.error(f"type {ty.text} of '{t.text}' is not supported: fuzzy variables are REAL",
                                 ty, f"{block} {t.text}")
            if self.accept_sym(":="):
                raise self.error(f"initial values are not supported ('{t.text}')", t, f"{block} {t.text}")
            self.sym(";", f"{block} {t.text}")
            into[t.text] = t
        self.next()

    def _points(self, label: str) -> list[tuple[float, float]]:
        pts = []
        while self.accept_sym("("):
            if self.tok.kind == "id":
                raise self.error(f"point x given by a variable ('{self.tok.text}') cannot be represented; "
                                 f"use numbers", label=label)
            x = self.number("a point's x", label)
            self.sym(",", label)
            mu = self.number("a point's membership", label)
            self.sym(")", label)
            pts.append((x, mu))
        return pts

    def _term(self, var: str, block: str) -> tuple[str, int, str, object]:
        """TERM name := points | singleton | jFuzzyLogic function ; -> (name, line, kind, data)."""
        t = self.kw("TERM")
        name = self.ident("a term name", f"{block} {var} TERM")
        label = f"{block} {var} TERM {name.text}"
        self.sym(":=", label)
        if self.tok.kind == "sym" and self.tok.text == "(":
            kind, data = "points", self._points(label)
        elif self.tok.kind == "num":
            kind, data = "singleton", self.number("a singleton", label)
        elif self.is_kw("TRIAN", "TRAPE", "GAUSS"):
            fn = self.next().up
            n = {"TRIAN": 3, "TRAPE": 4, "GAUSS": 2}[fn]
            data = tuple(self.number(f"parameter {i + 1} of {fn.lower()}", label) for i in range(n))
            kind = {"TRIAN": "trimf", "TRAPE": "trapmf", "GAUSS": "gaussmf"}[fn]
        elif self.tok.kind == "id":
            raise self.error(f"membership function '{self.tok.text}' cannot be represented; fuzzygen reads "
                             f"point lists, trian, trape and gauss", label=label)
        else:
            raise self.error(f"expected a point list '(x, mu) ...' or a number, got '{self.tok.text}'",
                             label=label)
        self.sym(";", label)
        return name.text, t.line, kind, data

    def _range(self, label: str) -> tuple[float, float, int]:
        t = self.kw("RANGE")
        self.sym(":=", label)
        self.sym("(", label)
        lo = self.number("the range minimum", label)
        self.sym("..", label)
        hi = self.number("the range maximum", label)
        self.sym(")", label)
        self.sym(";", label)
        return lo, hi, t.line

    def _block_terms(self, block: str, var: str, end: str, extra) -> tuple[list, tuple | None]:
        terms, rng = [], None
        while not self.is_kw(end):
            if self.tok.kind == "eof":
                raise self.error(f"missing {end} of {block} {var}")
            if self.is_kw("TERM"):
                terms.append(self._term(var, block))
            elif self.is_kw("RANGE"):
                if rng is not None:
                    raise self.error(f"RANGE appears twice in {block} {var}", label=f"{block} {var} RANGE")
                rng = self._range(f"{block} {var} RANGE")
            elif not extra():
                raise self.error(f"unexpected '{self.tok.text}' in {block} {var}", label=f"{block} {var}")
        self.next()
        return terms, rng

    def _make_var(self, block: str, vt: Tok, terms: list, rng) -> FuzzyVar:
        var = vt.text
        label = f"{block} {var}"
        range_line = 0
        if rng is not None:
            lo, hi, range_line = rng
        else:
            xs = [x for _, _, kind, data in terms if kind == "points" for x, _ in data]
            xs += [v for _, _, kind, data in terms if kind in ("trimf", "trapmf") for v in data]
            xs += [d[0] for _, _, kind, d in terms if kind == "gaussmf"]
            if len(set(xs)) < 2:
                raise self.error(f"{label} has no RANGE and its terms do not span a range", vt, label)
            lo, hi = min(xs), max(xs)
        if not lo < hi:
            raise FuzzygenError(f"RANGE of '{var}' must have min < max, got ({lo:g} .. {hi:g})",
                                file=self.name, line=range_line or vt.line, field=f"{label} RANGE")
        out = []
        for name, line, kind, data in terms:
            tl = f"{label} TERM {name}"
            if kind == "singleton":
                what = "an output" if block == "DEFUZZIFY" else "an input"
                raise FuzzygenError(f"term '{name}' is a singleton ({data:g}); fuzzygen's terms are trimf, "
                                    f"trapmf or gaussmf fuzzy sets, so singletons in {what} cannot be "
                                    f"represented (COGS systems included); give it as points",
                                    file=self.name, line=line, field=tl)
            if kind == "points":
                mfkind, params = points_to_mf(data, lo, hi, self.name, line, tl)
            else:
                mfkind, params = kind, tuple(data)
            out.append(FuzzyTerm(name, mfkind, tuple(params), line, tl))
        return FuzzyVar(var, lo, hi, out, vt.line, label, range_line=range_line)

    def _fuzzify(self, inputs: dict[str, Tok]) -> FuzzyVar:
        self.next()
        vt = self.ident("the input name", "FUZZIFY")
        if vt.text not in inputs:
            raise self.error(f"FUZZIFY '{vt.text}': not declared in VAR_INPUT", vt, f"FUZZIFY {vt.text}")
        terms, rng = self._block_terms("FUZZIFY", vt.text, "END_FUZZIFY", lambda: False)
        return self._make_var("FUZZIFY", vt, terms, rng)

    def _defuzzify(self, outputs: dict[str, Tok], warnings: list) -> FuzzyVar:
        self.next()
        vt = self.ident("the output name", "DEFUZZIFY")
        label = f"DEFUZZIFY {vt.text}"
        if vt.text not in outputs:
            raise self.error(f"DEFUZZIFY '{vt.text}': not declared in VAR_OUTPUT", vt, label)
        state = {"method": None, "line": vt.line}

        def extra() -> bool:
            if self.is_kw("METHOD"):
                t = self.next()
                self.sym(":", f"{label} METHOD")
                m = self.ident("a defuzzification method", f"{label} METHOD")
                if m.up == "COGS":
                    raise self.error("METHOD : COGS (centre of gravity of singletons) cannot be "
                                     "represented: fuzzygen outputs are fuzzy sets; use COG with "
                                     "triangular terms", m, f"{label} METHOD")
                if m.up not in METHODS_IN:
                    raise self.error(f"METHOD : {m.text} is not supported; supported: COG, COA, LM, RM, MM",
                                     m, f"{label} METHOD")
                self.sym(";", f"{label} METHOD")
                state["method"], state["line"] = METHODS_IN[m.up], t.line
                return True
            if self.is_kw("DEFAULT"):
                t = self.next()
                self.sym(":=", f"{label} DEFAULT")
                if self.is_kw("NC"):
                    value = self.next().text
                else:
                    value = compact_num(self.number("the default value", f"{label} DEFAULT"))
                self.sym(";", f"{label} DEFAULT")
                warnings.append(FuzzygenError(
                    f"DEFAULT := {value} is not kept: a fuzzygen controller has no default output, its "
                    f"rules must fire for every input (check with fuzzygen lint)",
                    file=self.name, line=t.line, field=f"{label} DEFAULT"))
                return True
            if self.is_kw("ACCU"):
                raise self.error("ACCU belongs in the RULEBLOCK", label=label)
            return False

        terms, rng = self._block_terms("DEFUZZIFY", vt.text, "END_DEFUZZIFY", extra)
        v = self._make_var("DEFUZZIFY", vt, terms, rng)
        if state["method"] is None:
            raise self.error(f"DEFUZZIFY {vt.text} has no METHOD", vt, label)
        v.defuzzify, v.defuzzify_line = state["method"], state["line"]
        return v

    def _ruleblock(self, rules: list[FuzzyRule], methods: dict) -> None:
        self.next()
        bname = self.ident("the rule block name", "RULEBLOCK")
        label = f"RULEBLOCK {bname.text}"
        want = {"AND": "MIN", "OR": "MAX", "ACT": "MIN", "ACCU": "MAX"}
        while not self.is_kw("END_RULEBLOCK"):
            if self.tok.kind == "eof":
                raise self.error(f"missing END_RULEBLOCK of {label}")
            if self.is_kw(*want):
                t = self.next()
                self.sym(":", f"{label} {t.up}")
                m = self.ident("a method", f"{label} {t.up}")
                self.sym(";", f"{label} {t.up}")
                if m.up != want[t.up]:
                    raise self.error(f"{t.up} : {m.text} is not supported: fuzzygen's inference uses "
                                     f"{t.up} : {want[t.up]} (scikit-fuzzy's Mamdani min/max)", m, f"{label} {t.up}")
                methods[t.up] = (m.up, t)
            elif self.is_kw("RULE"):
                rules.append(self._rule(label, len(rules) + 1))
            else:
                raise self.error(f"unexpected '{self.tok.text}' in {label}: expected AND, OR, ACT, ACCU, "
                                 f"RULE or END_RULEBLOCK", label=label)
        self.next()

    # -- rules ------------------------------------------------------------------------------
    def _rule(self, block: str, number: int) -> FuzzyRule:
        t = self.kw("RULE")
        if self.tok.kind in ("num", "id") and not self.is_kw("IF"):
            num = self.next().text
        else:
            num = str(number)
        label = f"{block} RULE {num}"
        self.sym(":", label)
        self.kw("IF", label)
        cond = self._or(label)
        self.kw("THEN", label)
        cons, weights = [], []
        while True:
            v = self.ident("an output name", label)
            if not self.is_kw("IS"):
                raise self.error(f"conclusion '{v.text}' without IS <term> cannot be represented", v, label)
            self.next()
            neg = False
            if self.is_kw("NOT"):
                self.next()
                neg = True
            term = self.ident("a term name", label)
            cons.append(FuzzyClause(v.text, term.text, neg))
            if self.is_kw("WITH"):
                self.next()
                weights.append(self.number("the weighting factor", label))
            if not self.accept_sym(","):
                break
        if self.is_kw("WITH"):
            self.next()
            weights.append(self.number("the weighting factor", label))
        self.sym(";", label)
        if len(set(weights)) > 1:
            raise self.error(f"conclusions with different weights ({', '.join(compact_num(w) for w in weights)}) "
                             f"cannot be represented: a fuzzygen rule has one weight", t, label)
        literals, connective = _flatten(cond, False, self, t, label)
        return FuzzyRule(literals, cons, connective or "and", weights[0] if weights else 1.0, t.line, label)

    def _or(self, label):
        items = [self._and(label)]
        while self.is_kw("OR"):
            self.next()
            items.append(self._and(label))
        return items[0] if len(items) == 1 else ("or", items)

    def _and(self, label):
        items = [self._unary(label)]
        while self.is_kw("AND"):
            self.next()
            items.append(self._unary(label))
        return items[0] if len(items) == 1 else ("and", items)

    def _unary(self, label):
        if self.is_kw("NOT"):
            self.next()
            return ("not", self._unary(label))
        if self.accept_sym("("):
            inner = self._or(label)
            self.sym(")", label)
            return inner
        v = self.ident("an input name", label)
        if not self.is_kw("IS"):
            raise self.error(f"condition '{v.text}' without IS <term> (a boolean variable) cannot be "
                             f"represented", v, label)
        self.next()
        neg = False
        if self.is_kw("NOT"):
            self.next()
            neg = True
        term = self.ident("a term name", label)
        return ("lit", FuzzyClause(v.text, term.text, neg))

    # -- fuzzygen pragmas ------------------------------------------------------------------
    def _pragmas(self, fs: FuzzySystem) -> None:
        for text, line in self.comments:
            m = re.match(r"\s*fuzzygen(?:\s+([A-Za-z_][A-Za-z0-9_]*))?\s*:(.*)\Z", text, re.S)
            if not m:
                continue
            target, body = m.group(1), m.group(2)
            pairs = _pragma_pairs(body, self.name, line)
            if target is None:
                for k, v in pairs.items():
                    if k not in _SYSTEM_PRAGMAS:
                        raise FuzzygenError(f"unknown fuzzygen comment key '{k}'; known: "
                                            f"{', '.join(sorted(_SYSTEM_PRAGMAS))}", file=self.name, line=line)
                    fs.meta[k] = _SYSTEM_PRAGMAS[k](v, self.name, line, k)
            else:
                var = fs.var(target)
                if var is None:
                    raise FuzzygenError(f"fuzzygen comment names '{target}', which is not a variable",
                                        file=self.name, line=line)
                for k, v in pairs.items():
                    if k not in _VAR_PRAGMAS:
                        raise FuzzygenError(f"unknown fuzzygen comment key '{k}'; known: "
                                            f"{', '.join(sorted(_VAR_PRAGMAS))}", file=self.name, line=line)
                    var.meta[k] = _VAR_PRAGMAS[k](v, self.name, line, k)


def _flatten(node, negate: bool, p: _Parser, tok: Tok, label: str) -> tuple[list[FuzzyClause], str | None]:
    """A condition as one connective over literals (NOT pushed down with De Morgan)."""
    kind = node[0]
    if kind == "lit":
        c = node[1]
        return [FuzzyClause(c.var, c.term, c.negated != negate)], None
    if kind == "not":
        return _flatten(node[1], not negate, p, tok, label)
    conn = kind if not negate else {"and": "or", "or": "and"}[kind]
    lits: list[FuzzyClause] = []
    for sub in node[1]:
        sl, sc = _flatten(sub, negate, p, tok, label)
        if sc is not None and sc != conn:
            raise p.error("the condition mixes AND and OR: a fuzzygen rule has one connective; split it "
                          "into several rules", tok, label)
        lits += sl
    return lits, conn


def _pragma_pairs(body: str, name: str, line: int) -> dict[str, str]:
    pairs = {}
    pos = 0
    body = body.strip()
    pat = re.compile(r'\s*([A-Za-z_][A-Za-z0-9_]*)=("(?:[^"\\]|\\.)*"|[^\s"]+)\s*')
    while pos < len(body):
        m = pat.match(body, pos)
        if not m:
            raise FuzzygenError(f"cannot read fuzzygen comment at {body[pos:pos + 20]!r}: expected key=value",
                                file=name, line=line)
        v = m.group(2)
        try:
            pairs[m.group(1)] = json.loads(v) if v.startswith('"') else v
        except ValueError as exc:
            raise FuzzygenError(f"fuzzygen comment: {m.group(1)}: not a valid quoted string "
                                f"({getattr(exc, 'msg', exc)})", file=name, line=line) from None
        pos = m.end()
    return pairs


def _p_float(v, name, line, key):
    try:
        f = float(v)
    except ValueError:
        raise FuzzygenError(f"fuzzygen comment: {key}={v} is not a number", file=name, line=line) from None
    if not (math.isfinite(f) and f > 0):
        raise FuzzygenError(f"fuzzygen comment: {key}={v} must be > 0", file=name, line=line)
    return f


def _p_int(v, name, line, key):
    try:
        return int(v)
    except ValueError:
        raise FuzzygenError(f"fuzzygen comment: {key}={v} is not an integer", file=name, line=line) from None


def _p_str(v, name, line, key):
    return str(v)


def _p_list(v, name, line, key):
    return [s for s in str(v).split(",") if s]


def _p_points(v, name, line, key):
    parts = _p_list(v, name, line, key)
    if not 1 <= len(parts) <= 4:
        raise FuzzygenError(f"fuzzygen comment: {key}={v} takes one number per input (two: along error, "
                            f"along rate)", file=name, line=line)
    return [_p_int(x, name, line, key) for x in parts]


def _p_role(v, name, line, key):
    if v not in ("error", "rate"):
        raise FuzzygenError(f"fuzzygen comment: role={v} must be error or rate", file=name, line=line)
    return v


def _p_scheme(v, name, line, key):
    if v not in ("uniform", "mesh", "auto"):
        raise FuzzygenError(f"fuzzygen comment: {key}={v} must be uniform, mesh or auto", file=name, line=line)
    return v


def _p_tolerance(v, name, line, key):
    kind, _, value = str(v).partition(":")
    if kind not in ("us", "percent", "value"):
        raise FuzzygenError(f"fuzzygen comment: {key}={v} takes us:X, percent:X or value:X", file=name, line=line)
    return (kind, _p_float(value, name, line, key))


_SYSTEM_PRAGMAS = {"system": _p_str, "control_period_s": _p_float, "system_description": _p_str,
                   "controller_description": _p_str, "table_points": _p_points, "table_dtype": _p_list,
                   "table_rows": _p_str, "table_scheme": _p_scheme, "table_tolerance": _p_tolerance,
                   "table_budget": _p_int}
_VAR_PRAGMAS = {"role": _p_role, "scale": _p_float, "unit": _p_str, "points": _p_int,
                "description": _p_str, "thrusters": _p_list}


# ----------------------------------------------------------------------------------------
# Point lists <-> trimf / trapmf
# ----------------------------------------------------------------------------------------

def points_to_mf(pts: list[tuple[float, float]], lo: float, hi: float, name: str, line: int,
                 label: str) -> tuple[str, tuple[float, ...]]:
    """The trimf / trapmf equal to a point list on [lo, hi], or an error naming the term."""
    def fail(why: str) -> FuzzygenError:
        shown = " ".join(f"({compact_num(x)}, {compact_num(m)})" for x, m in pts)
        return FuzzygenError(f"points {shown}: {why}; fuzzygen terms are triangles, trapezoids and "
                             f"shoulders (membership 0 or 1 at every corner)", file=name, line=line, field=label)

    if len(pts) < 2:
        raise fail("a term needs at least two points")
    xs = [x for x, _ in pts]
    if any(b < a for a, b in zip(xs, xs[1:])):
        raise fail("the x values must not decrease")
    if any(not 0.0 <= m <= 1.0 for _, m in pts):
        raise fail("memberships must be in [0, 1]")
    pts = list(pts)
    direct = _match(pts, lo, hi)
    if direct is not None:
        return direct
    # constant runs at either end say nothing beyond their last point
    while len(pts) > 2 and pts[0][1] == pts[1][1]:
        pts.pop(0)
    while len(pts) > 2 and pts[-1][1] == pts[-2][1]:
        pts.pop()
    found = _match(pts, lo, hi)
    if found is None:
        raise fail("not a triangle, trapezoid or shoulder")
    return found


def _match(pts, lo, hi):
    xs = [x for x, _ in pts]
    ms = [m for _, m in pts]
    if ms == [0, 1, 0]:
        return "trimf", tuple(xs)
    if ms == [0, 1, 1, 0]:
        return "trapmf", tuple(xs)
    if ms == [1, 0]:      # left shoulder
        return ("trimf", (xs[0], xs[0], xs[1])) if xs[0] <= lo else ("trapmf", (lo, lo, xs[0], xs[1]))
    if ms == [1, 1, 0]:
        return ("trapmf", (xs[0], xs[0], xs[1], xs[2])) if xs[0] <= lo else ("trapmf", (lo, lo, xs[1], xs[2]))
    if ms == [0, 1]:      # right shoulder
        return ("trimf", (xs[0], xs[1], xs[1])) if xs[1] >= hi else ("trapmf", (xs[0], xs[1], hi, hi))
    if ms == [0, 1, 1]:
        return ("trapmf", (xs[0], xs[1], xs[2], xs[2])) if xs[2] >= hi else ("trapmf", (xs[0], xs[1], hi, hi))
    if ms == [1, 1] and xs[0] <= lo and xs[1] >= hi:
        return "trapmf", (xs[0], xs[0], xs[1], xs[1])
    return None


def mf_to_points(t: FuzzyTerm, lo: float, hi: float, file: str) -> list[tuple[float, float]]:
    """The point list of a trimf / trapmf term on [lo, hi] (constant beyond the end points)."""
    if t.kind not in ("trimf", "trapmf"):
        raise FuzzygenError(f"term '{t.name}' is a {t.kind}, which IEC 61131-7 FCL cannot express: FCL "
                            f"terms are point lists (use trimf or trapmf to export to FCL, or export to .fis)",
                            file=file, line=t.line, field=t.label)
    p = t.params
    a, d = p[0], p[-1]
    core = [p[1]] if t.kind == "trimf" else [p[1], p[2]]
    pts = []
    if not (a == core[0] and a <= lo):
        pts.append((a, 0.0))
    pts += [(x, 1.0) for x in core]
    if not (d == core[-1] and d >= hi):
        pts.append((d, 0.0))
    return pts


# ----------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------

def _pragma_value(v) -> str:
    s = str(v)
    if s and re.fullmatch(r"[A-Za-z0-9_.,+/-]+", s):
        return s
    return json.dumps(s, ensure_ascii=True).replace("*)", "*\\u0029")


def _pragma(target: str | None, items: dict) -> str:
    body = " ".join(f"{k}={_pragma_value(v)}" for k, v in items.items() if v not in (None, "", []))
    head = "fuzzygen" + (f" {target}" if target else "")
    return f"(* {head}: {body} *)"


def write(fs: FuzzySystem) -> str:
    """FCL text of a system from :func:`fuzzygen.interop.common.from_controller`."""
    m = fs.meta
    if m.get("operators"):   # the reader (and this writer) know AND MIN / OR MAX / ACT MIN / ACCU MAX only
        k, v = next(iter(m["operators"].items()))
        raise FuzzygenError(f"operator {k}: {v} is not written to FCL (fuzzygen's FCL has AND : MIN, OR : MAX, "
                            f"ACT : MIN, ACCU : MAX only); export to .fis, which keeps it",
                            file=fs.file, line=fs.line or None, field=f"controllers.{fs.name}.operators.{k}")
    out = [f"(* Written by fuzzygen {__version__} from {limits.safe_text(fs.file)}, controller '{fs.name}'.",
           "   Universes are normalised: physical value = scale * normalised (the fuzzygen comments",
           "   carry scales, units and the other fields FCL has no place for). *)",
           f"FUNCTION_BLOCK {fs.name}",
           _pragma(None, {"system": m.get("system"), "control_period_s": _num_or_none(m.get("control_period_s")),
                          "table_points": ",".join(map(str, m.get("table_points") or [])),
                          "table_dtype": ",".join(m.get("table_dtype") or []),
                          "table_rows": m.get("table_rows"), "table_scheme": m.get("table_scheme"),
                          "table_tolerance": m.get("table_tolerance"), "table_budget": m.get("table_budget")}),
           ]
    for key in ("system_description", "controller_description"):
        if m.get(key):
            out.append(_pragma(None, {key: m[key]}))
    for block, vars_ in (("VAR_INPUT", fs.inputs), ("VAR_OUTPUT", fs.outputs)):
        out += ["", block]
        for v in vars_:
            out.append(f"    {v.name} : REAL;")
        out.append("END_VAR")
    for v in fs.inputs + fs.outputs:
        meta = {"role": v.meta.get("role"), "scale": _num_or_none(v.meta.get("scale")),
                "unit": v.meta.get("unit"), "points": v.meta.get("points"),
                "thrusters": ",".join(v.meta.get("thrusters") or [])}
        out.append(_pragma(v.name, meta))
        if v.meta.get("description"):
            out.append(_pragma(v.name, {"description": v.meta["description"]}))
    for block, vars_ in (("FUZZIFY", fs.inputs), ("DEFUZZIFY", fs.outputs)):
        for v in vars_:
            out += ["", f"{block} {v.name}"]
            for t in v.terms:
                pts = mf_to_points(t, v.lo, v.hi, fs.file)
                out.append(f"    TERM {t.name} := " + " ".join(
                    f"({compact_num(x)}, {compact_num(mu)})" for x, mu in pts) + ";")
            if block == "DEFUZZIFY":
                out.append(f"    METHOD : {METHODS_OUT[v.defuzzify]};")
            out.append(f"    RANGE := ({compact_num(v.lo)} .. {compact_num(v.hi)});")
            out.append(f"END_{block}")
    out += ["", "RULEBLOCK rules", "    AND : MIN;"]
    if any(r.connective == "or" for r in fs.rules):
        out.append("    OR : MAX;")
    out += ["    ACT : MIN;", "    ACCU : MAX;"]
    for i, r in enumerate(fs.rules, 1):
        cond = f" {r.connective.upper()} ".join(
            f"{c.var} IS {'NOT ' if c.negated else ''}{c.term}" for c in r.antecedents)
        concl = ", ".join(f"{c.var} IS {c.term}" for c in r.consequents)
        with_ = f" WITH {compact_num(r.weight)}" if r.weight != 1.0 else ""
        out.append(f"    RULE {i} : IF {cond} THEN {concl}{with_};")
    out += ["END_RULEBLOCK", "", "END_FUNCTION_BLOCK"]
    return "\n".join(out) + "\n"


def _num_or_none(v):
    return None if v is None else compact_num(v)


def parse(text: str, name: str = "<string>") -> FuzzySystem:
    """Parse FCL text. Every problem is a FuzzygenError with the file, line and block."""
    return _Parser(text, name).parse()
