"""The intermediate form shared by the ``.fis`` and ``.fcl`` readers and writers.

:class:`FuzzySystem` is a direct transcription of one Mamdani system (inputs and outputs with
their ranges and terms, rules with connective, negation and weight), with the source line and a
human label (``[Input1] MF2``, ``FUZZIFY e TERM N``) of every part, so that each problem is
reported against the file the user wrote.

:func:`to_yaml` checks a parsed system against what the controller model can hold and writes
controller YAML; :func:`from_controller` goes the other way for export.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

import numpy as np
import yaml

from .. import limits
from ..errors import FuzzygenError
from ..model import MF_PARAMS, Controller, System

#: Universe resolution the formats do not carry (``universe.points`` of the YAML).
DEFAULT_POINTS = 201
#: Control period the formats do not carry (``control_period_s`` of the YAML).
DEFAULT_PERIOD_S = 0.1

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass
class FuzzyTerm:
    """A linguistic term: ``kind`` / ``params`` in scikit-fuzzy's names and order."""

    name: str
    kind: str
    params: tuple[float, ...]
    line: int
    label: str


@dataclass
class FuzzyVar:
    name: str
    lo: float
    hi: float
    terms: list[FuzzyTerm]
    line: int
    label: str
    defuzzify: str = "centroid"      # outputs only
    defuzzify_line: int = 0
    range_line: int = 0              # where the range is given (0: at ``line``)
    meta: dict = field(default_factory=dict)   # role, scale, unit, points, description, thrusters

    def term(self, name: str) -> FuzzyTerm | None:
        return next((t for t in self.terms if t.name == name), None)


@dataclass
class FuzzyClause:
    var: str
    term: str
    negated: bool = False


@dataclass
class FuzzyRule:
    antecedents: list[FuzzyClause]
    consequents: list[FuzzyClause]
    connective: str
    weight: float
    line: int
    label: str


@dataclass
class FuzzySystem:
    name: str
    inputs: list[FuzzyVar]
    outputs: list[FuzzyVar]
    rules: list[FuzzyRule]
    file: str
    fmt: str                        # "MATLAB FIS" or "IEC 61131-7 FCL"
    line: int = 1
    rules_line: int = 0
    meta: dict = field(default_factory=dict)   # system-level extras (FCL pragmas, export)
    warnings: list[FuzzygenError] = field(default_factory=list)

    def error(self, message: str, line: int | None, label: str | None) -> FuzzygenError:
        return FuzzygenError(message, file=self.file, line=line or None, field=label)

    def var(self, name: str) -> FuzzyVar | None:
        return next((v for v in self.inputs + self.outputs if v.name == name), None)


@dataclass
class ImportOptions:
    """What the formats do not say, supplied by the user (``None``: pragma, else default)."""

    error: str | None = None            # input that gets role 'error'
    rate: str | None = None             # input that gets role 'rate'
    points: int | None = None           # universe points of every variable
    period: float | None = None         # control_period_s
    scales: dict[str, float] = field(default_factory=dict)   # variable -> scale
    rules: str = "auto"                 # auto | table | list
    system_name: str | None = None


# ----------------------------------------------------------------------------------------
# Numbers and YAML scalars
# ----------------------------------------------------------------------------------------

def fnum(x: float) -> str:
    """Shortest text that reads back as the same float, and as a float in YAML 1.1."""
    x = float(x)
    if x == 0:
        x = 0.0   # no "-0.0"
    text = repr(x)
    if "e" in text:
        mant, exp = text.split("e")
        if "." not in mant:
            mant += ".0"
        if exp[0] not in "+-":
            exp = "+" + exp
        text = f"{mant}e{exp}"
    return text


def compact_num(x: float) -> str:
    """Shortest round-trip text, integers without a fraction (for .fis and .fcl)."""
    x = float(x)
    if x == 0:
        return "0"
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def ystr(s: str) -> str:
    """A YAML scalar for ``s``: plain when it reads back as the same string, else quoted."""
    if s and re.fullmatch(r"[A-Za-z0-9_./ -]+", s) and s == s.strip() and not s.startswith("-"):
        try:
            if yaml.safe_load(s) == s:
                return s
        except yaml.YAMLError:
            pass
    return json.dumps(s, ensure_ascii=False)


# ----------------------------------------------------------------------------------------
# Checks: what the model can hold, reported at the source line
# ----------------------------------------------------------------------------------------

def _check_ident(fs: FuzzySystem, name: str, what: str, line: int, label: str) -> None:
    if not _IDENT.match(name):
        raise fs.error(f"{what} '{name}' must be a C identifier (letters, digits, '_', not starting "
                       f"with a digit) to become a fuzzygen name; rename it in the source file",
                       line, label)


def check_term(fs: FuzzySystem, var: FuzzyVar, t: FuzzyTerm) -> None:
    """The model's membership-function rules (see fuzzygen.model._parse_mf)."""
    if t.kind not in MF_PARAMS:
        raise fs.error(f"membership function type '{t.kind}' of term '{t.name}' is not supported; "
                       f"fuzzygen supports {', '.join(MF_PARAMS)}", t.line, t.label)
    p = t.params
    if len(p) != MF_PARAMS[t.kind]:
        raise fs.error(f"{t.kind} takes {MF_PARAMS[t.kind]} parameters, got {len(p)}", t.line, t.label)
    if not all(math.isfinite(v) for v in p):
        raise fs.error(f"parameters must be finite numbers, got {list(p)}", t.line, t.label)
    if t.kind in ("trimf", "trapmf"):
        if list(p) != sorted(p):
            raise fs.error(f"{t.kind} parameters must be sorted (a <= b <= ...), got "
                           f"[{' '.join(compact_num(v) for v in p)}]", t.line, t.label)
        if p[-2] < var.lo or p[1] > var.hi:
            raise fs.error(f"term '{t.name}' peaks at {p[1]:g}..{p[-2]:g}, outside the range "
                           f"[{var.lo:g}, {var.hi:g}] of '{var.name}'", t.line, t.label)
    elif t.kind != "gaussmf":
        from ..model import MF, Universe, mf_problem

        problem = mf_problem(MF(t.kind, tuple(p)), Universe(var.lo, var.hi, DEFAULT_POINTS), t.name)
        if problem:
            raise fs.error(problem, t.line, t.label)
    else:
        mean, sigma = p
        if sigma <= 0:
            raise fs.error(f"gaussmf sigma must be > 0, got {sigma:g}", t.line, t.label)
        if not var.lo <= mean <= var.hi:
            raise fs.error(f"term '{t.name}' is centred at {mean:g}, outside the range "
                           f"[{var.lo:g}, {var.hi:g}] of '{var.name}'", t.line, t.label)


def check_system(fs: FuzzySystem) -> None:
    """Everything the controller model requires, with the source file's lines."""
    _check_ident(fs, fs.name, "system name", fs.line, "name")
    if not 1 <= len(fs.inputs) <= 4:
        names = ", ".join(v.name for v in fs.inputs) or "none"
        raise fs.error(f"the system has {len(fs.inputs)} inputs ({names}); a fuzzygen controller has "
                       f"1 to 4 inputs", fs.line, "inputs")
    if not fs.outputs:
        raise fs.error("the system has no outputs", fs.line, "outputs")
    seen: dict[str, FuzzyVar] = {}
    for v in fs.inputs + fs.outputs:
        _check_ident(fs, v.name, "variable name", v.line, v.label)
        if v.name in seen:
            raise fs.error(f"variable '{v.name}' is defined twice (first on line {seen[v.name].line})",
                           v.line, v.label)
        seen[v.name] = v
        if not (math.isfinite(v.lo) and math.isfinite(v.hi)) or not v.lo < v.hi:
            raise fs.error(f"range [{v.lo:g}, {v.hi:g}] of '{v.name}' must have min < max",
                           v.range_line or v.line, v.label)
        if len(v.terms) < 2:
            raise fs.error(f"'{v.name}' has {len(v.terms)} term(s); fuzzygen needs at least two",
                           v.line, v.label)
        names: dict[str, FuzzyTerm] = {}
        for t in v.terms:
            _check_ident(fs, t.name, "term name", t.line, t.label)
            if t.name in names:
                raise fs.error(f"term '{t.name}' of '{v.name}' is defined twice (first on line "
                               f"{names[t.name].line})", t.line, t.label)
            names[t.name] = t
            check_term(fs, v, t)
    if not fs.rules:
        raise fs.error("the system has no rules", fs.rules_line or fs.line, "rules")
    ins = {v.name: v for v in fs.inputs}
    outs = {v.name: v for v in fs.outputs}
    for r in fs.rules:
        if not r.antecedents:
            raise fs.error("the rule has no condition (every input is 'don't care')", r.line, r.label)
        if not r.consequents:
            raise fs.error("the rule has no conclusion (every output is 0)", r.line, r.label)
        used: set[str] = set()
        for c in r.antecedents:
            v = ins.get(c.var)
            if v is None:
                raise fs.error(f"'{c.var}' is not an input (inputs: {', '.join(ins)})", r.line, r.label)
            if v.term(c.term) is None:
                raise fs.error(f"unknown term '{c.term}' of '{c.var}' (terms: "
                               f"{', '.join(t.name for t in v.terms)})", r.line, r.label)
            if c.var in used:
                raise fs.error(f"'{c.var}' appears twice in the condition; a fuzzygen rule tests each "
                               f"input at most once", r.line, r.label)
            used.add(c.var)
        used = set()
        for c in r.consequents:
            v = outs.get(c.var)
            if v is None:
                raise fs.error(f"'{c.var}' is not an output (outputs: {', '.join(outs)})", r.line, r.label)
            if v.term(c.term) is None:
                raise fs.error(f"unknown term '{c.term}' of '{c.var}' (terms: "
                               f"{', '.join(t.name for t in v.terms)})", r.line, r.label)
            if c.negated:
                raise fs.error(f"negated conclusion ('{c.var}' is not '{c.term}'): fuzzygen rules "
                               f"cannot negate a consequent", r.line, r.label)
            if c.var in used:
                raise fs.error(f"'{c.var}' is concluded twice in one rule", r.line, r.label)
            used.add(c.var)
        if r.connective not in ("and", "or"):
            raise fs.error(f"connective '{r.connective}' is not supported (and, or)", r.line, r.label)
        if not (math.isfinite(r.weight) and 0.0 < r.weight <= 1.0):
            raise fs.error(f"rule weight {r.weight:g} is outside (0, 1]; fuzzygen rules need a "
                           f"weight above 0 (delete a rule of weight 0)", r.line, r.label)


# ----------------------------------------------------------------------------------------
# Parsed system -> controller YAML
# ----------------------------------------------------------------------------------------

def _roles(fs: FuzzySystem, opts: ImportOptions) -> tuple[FuzzyVar, FuzzyVar]:
    names = [v.name for v in fs.inputs]
    by = {v.name: v for v in fs.inputs}
    for opt, value in (("--error", opts.error), ("--rate", opts.rate)):
        if value is not None and value not in by:
            raise FuzzygenError(f"{opt} {value}: not an input of '{fs.name}' (inputs: {', '.join(names)})",
                                file=fs.file)
    if opts.error or opts.rate:
        err = opts.error or next(n for n in names if n != opts.rate)
        rate = opts.rate or next(n for n in names if n != err)
        if err == rate:
            raise FuzzygenError(f"--error and --rate name the same input '{err}'", file=fs.file)
        return by[err], by[rate]
    tagged = {v.meta.get("role"): v for v in fs.inputs if v.meta.get("role")}
    if set(tagged) == {"error", "rate"}:
        return tagged["error"], tagged["rate"]
    return fs.inputs[0], fs.inputs[1]


def _table_rules(fs: FuzzySystem, rows: FuzzyVar, cols: FuzzyVar):
    """Split the rules into a complete rule table plus the rest, or ``None`` if no table fits."""
    cells: dict[tuple[str, str], FuzzyRule] = {}
    rest: list[FuzzyRule] = []
    out_sets = set()
    for r in fs.rules:
        vars_ = {c.var for c in r.antecedents}
        if (len(r.antecedents) == 2 and vars_ == {rows.name, cols.name} and r.weight == 1.0
                and r.connective == "and" and not any(c.negated for c in r.antecedents)):
            a = {c.var: c.term for c in r.antecedents}
            key = (a[rows.name], a[cols.name])
            if key not in cells:
                cells[key] = r
                out_sets.add(frozenset(c.var for c in r.consequents))
                continue
        rest.append(r)
    missing = [(rt.name, ct.name) for rt in rows.terms for ct in cols.terms if (rt.name, ct.name) not in cells]
    if missing:
        return None, f"no rule for row '{missing[0][0]}' column '{missing[0][1]}'" + (
            f" and {len(missing) - 1} more cell(s)" if len(missing) > 1 else "")
    if len(out_sets) != 1:
        return None, "the cells conclude on different sets of outputs"
    return (cells, rest), ""


#: The most universe points an import chooses by itself to put every breakpoint on a sample.
MAX_ALIGNED_POINTS = 20001


def aligned_points(v: FuzzyVar, least: int = DEFAULT_POINTS) -> int:
    """Universe points for ``v``: the fewest from ``least`` on such that every membership-function
    breakpoint inside the range is a sample (a singleton must be one to be seen at all, and a
    corner between samples is smoothed by scikit-fuzzy's interpolation); ``least`` if none up to
    :data:`MAX_ALIGNED_POINTS` does."""
    from ..model import MF

    span = v.hi - v.lo
    fr = sorted({(b - v.lo) / span for t in v.terms for b in MF(t.kind, tuple(t.params)).breakpoints()
                 if v.lo < b < v.hi})
    if not fr:
        return least
    f = np.array(fr)
    cells = np.arange(least - 1, MAX_ALIGNED_POINTS)
    k = f[None, :] * cells[:, None]
    ok = np.all(np.abs(k - np.round(k)) <= 1e-9 * cells[:, None], axis=1)
    return int(cells[np.argmax(ok)] + 1) if ok.any() else least


def _mf_yaml(t: FuzzyTerm) -> str:
    return f"{{mf: {t.kind}, params: [{', '.join(fnum(p) for p in t.params)}]}}"


def _var_yaml(v: FuzzyVar, role: str | None, scale: float, points: int, indent: str,
              is_output: bool | None = None) -> list[str]:
    lines = [f"{indent}{ystr(v.name)}:"]
    i2 = indent + "  "
    if role:
        lines.append(f"{i2}role: {role}")
    if v.meta.get("description"):
        lines.append(f"{i2}description: {ystr(v.meta['description'])}")
    if v.meta.get("unit") is not None:
        lines.append(f"{i2}unit: {json.dumps(str(v.meta['unit']))}")
    lines.append(f"{i2}scale: {fnum(scale)}")
    if (role is None) if is_output is None else is_output:
        if v.meta.get("thrusters"):
            lines.append(f"{i2}thrusters: [{', '.join(v.meta['thrusters'])}]")
        lines.append(f"{i2}defuzzify: {v.defuzzify}")
        if v.meta.get("default") is not None:
            lines.append(f"{i2}default: {fnum(float(v.meta['default']))}")
    lines.append(f"{i2}universe: {{min: {fnum(v.lo)}, max: {fnum(v.hi)}, points: {points}}}")
    lines.append(f"{i2}terms:")
    x = np.linspace(v.lo, v.hi, points)
    for t in v.terms:
        if t.kind in ("trimf", "trapmf") and t.params[0] == t.params[-1]:
            # a singleton is seen only on a sample: put it exactly on the nearest one
            k = int(np.argmin(np.abs(x - t.params[0])))
            if abs(x[k] - t.params[0]) <= 1e-9 * (v.hi - v.lo):
                t = FuzzyTerm(t.name, t.kind, (float(x[k]),) * len(t.params), t.line, t.label)
        lines.append(f"{i2}  {ystr(t.name)}: {_mf_yaml(t)}")
    return lines


def _rule_yaml(r: FuzzyRule) -> str:
    cond = ", ".join(f"{ystr(c.var)}: {ystr(('not ' if c.negated else '') + c.term)}" for c in r.antecedents)
    concl = ", ".join(f"{ystr(c.var)}: {ystr(c.term)}" for c in r.consequents)
    text = f"{{if: {{{cond}}}, then: {{{concl}}}"
    if r.connective != "and":
        text += f", connective: {r.connective}"
    if r.weight != 1.0:
        text += f", weight: {fnum(r.weight)}"
    return text + "}"


def to_yaml(fs: FuzzySystem, opts: ImportOptions) -> str:
    """Check ``fs`` against the model and write it as a controller file (one controller).

    The result is validated by :func:`fuzzygen.model.loads_system` before it is returned.
    """
    from .. import model

    check_system(fs)
    nd = len(fs.inputs) != 2
    if nd:
        if opts.error or opts.rate:
            raise FuzzygenError(f"--error / --rate: roles belong to two-input (FPD) controllers; '{fs.name}' has "
                                f"{len(fs.inputs)} inputs", file=fs.file)
        err = rate = fs.inputs[0]
    else:
        err, rate = _roles(fs, opts)
    defaults: list[str] = []

    def scale_of(v: FuzzyVar) -> float:
        if v.name in opts.scales:
            return opts.scales[v.name]
        if v.meta.get("scale") is not None:
            return float(v.meta["scale"])
        defaults.append(v.name)
        return 1.0

    for k, s in opts.scales.items():
        if fs.var(k) is None:
            raise FuzzygenError(f"--scale {k}=...: no variable '{k}' in '{fs.name}'", file=fs.file)
        if not (math.isfinite(s) and s > 0):
            raise FuzzygenError(f"--scale {k}={s:g}: a scale must be > 0", file=fs.file)

    point_notes = []

    def points_of(v: FuzzyVar) -> int:
        if opts.points is not None:
            return opts.points
        if v.meta.get("points") is not None:
            return int(v.meta["points"])
        n = aligned_points(v)
        point_notes.append(f"{v.name} {n}")
        return n

    if opts.points is not None and not 3 <= opts.points <= 100001:
        raise FuzzygenError(f"--points {opts.points}: must be between 3 and 100001")

    period = opts.period if opts.period is not None else fs.meta.get("control_period_s")
    period_default = period is None
    if period_default:
        period = DEFAULT_PERIOD_S
    if not (math.isfinite(float(period)) and float(period) > 0):
        raise FuzzygenError(f"control period {period} must be > 0 seconds", file=fs.file)

    system_name = opts.system_name or fs.meta.get("system") or fs.name
    if not _IDENT.match(system_name):
        raise FuzzygenError(f"system name '{system_name}' must be a C identifier", file=fs.file)

    # rules: a table when they form one (rows = rate, columns = error, as the paper's tables)
    rows, cols = rate, err
    if fs.meta.get("table_rows") == err.name:
        rows, cols = err, rate
    table = None
    if nd:
        if opts.rules == "table":
            raise fs.error("--rules table: a rule table needs two inputs", fs.rules_line or fs.line, "rules")
    elif opts.rules in ("auto", "table"):
        table, why = _table_rules(fs, rows, cols)
        if table is None and opts.rules == "table":
            raise fs.error(f"--rules table: the rules do not form a complete rule table ({why})",
                           fs.rules_line or fs.line, "rules")
    elif opts.rules != "list":
        raise FuzzygenError(f"--rules {opts.rules}: use auto, table or list")

    body = [
        f"fuzzygen: {model.FORMAT_VERSION}",
        f"name: {ystr(system_name)}",
    ]
    if fs.meta.get("system_description"):
        body.append(f"description: {ystr(fs.meta['system_description'])}")
    body.append(f"control_period_s: {fnum(float(period))}")
    body += ["", "controllers:", f"  {ystr(fs.name)}:"]
    desc = fs.meta.get("controller_description") or f"imported from {_basename(fs.file)} ({fs.fmt})"
    body.append(f"    description: {ystr(desc)}")
    body.append("    inputs:")
    for v, role in ([(v, None) for v in fs.inputs] if nd else ((err, "error"), (rate, "rate"))):
        body += _var_yaml(v, role, scale_of(v), points_of(v), "      ", is_output=False)
    ops = fs.meta.get("operators") or {}
    if ops:
        body.append(f"    operators: {{{', '.join(f'{k}: {v}' for k, v in ops.items())}}}")
    body.append("    outputs:")
    default_notes: list[str] = []
    for v in fs.outputs:
        n = points_of(v)
        # a .fis defines the output where no rule fires as the middle of its range; one that
        # fuzzygen wrote says in its comments whether there is a default
        if v.meta.get("default") is None and fs.fmt == "MATLAB FIS" and "points" not in v.meta:
            v.meta["default"] = (v.lo + v.hi) / 2
            default_notes.append(f"{v.name} {fnum(v.meta['default'])}")
        body += _var_yaml(v, None, scale_of(v), n, "      ")
    body.append("    rules:")
    if table is not None:
        cells, rest = table
        first = next(iter(cells.values()))
        out_names = {c.var for c in first.consequents}
        outs = [o for o in fs.outputs if o.name in out_names]
        body.append("      table:")
        body.append(f"        rows: {ystr(rows.name)}")
        body.append(f"        columns: {ystr(cols.name)}")
        if len(outs) != len(fs.outputs):
            body.append(f"        outputs: [{', '.join(ystr(o.name) for o in outs)}]")
        body.append("        cells:")
        grid = []
        for rt in rows.terms:
            row = []
            for ct in cols.terms:
                cons = {c.var: c.term for c in cells[(rt.name, ct.name)].consequents}
                row.append("/".join(cons[o.name] for o in outs))
            grid.append(row)
        widths = [max(len(col.name), *(len(r[j]) for r in grid)) + 1 for j, col in enumerate(cols.terms)]
        keyw = max(len(ystr(t.name)) for t in rows.terms) + 1
        head = " ".join(col.name.ljust(w) for col, w in zip(cols.terms, widths)).rstrip()
        body.append(f"          #{' ' * keyw} {head}")
        for rt, row in zip(rows.terms, grid):
            row = [ystr(cell) for cell in row]
            items = [(cell + ",").ljust(w) for cell, w in zip(row[:-1], widths)] + [row[-1]]
            body.append(f"          {(ystr(rt.name) + ':').ljust(keyw)} [{' '.join(items)}]")
        if rest:
            body.append("      list:")
            body += [f"        - {_rule_yaml(r)}" for r in rest]
    else:
        body.append("      list:")
        body += [f"        - {_rule_yaml(r)}" for r in fs.rules]
    tp = fs.meta.get("table_points")
    td = fs.meta.get("table_dtype")
    if tp or td:
        parts = []
        if tp:
            parts.append(f"points: [{', '.join(str(n) for n in tp)}]")
        if td:
            parts.append(f"dtype: [{', '.join(td)}]")
        if fs.meta.get("table_scheme"):
            parts.append(f"scheme: {fs.meta['table_scheme']}")
        if fs.meta.get("table_tolerance"):
            tol = fs.meta["table_tolerance"]
            kind, value = tol if isinstance(tol, tuple) else (tol.partition(":")[0], float(tol.partition(":")[2]))
            parts.append(f"tolerance: {{{kind}: {fnum(value)}}}")
        if fs.meta.get("table_budget"):
            parts.append(f"budget_bytes: {fs.meta['table_budget']}")
        body.append(f"    table: {{{', '.join(parts)}}}")

    head = [f"# Controller file written by `fuzzygen import` from {limits.safe_text(_basename(fs.file))} "
            f"({fs.fmt} '{fs.name}')."]
    notes = []
    if period_default:
        notes.append(f"control_period_s {fnum(DEFAULT_PERIOD_S)} (set your control period)")
    if defaults:
        notes.append(f"scale 1.0 for {', '.join(defaults)} (the source ranges are the universes)")
    if point_notes:
        notes.append(f"universe points (every membership-function breakpoint a sample): {', '.join(point_notes)}")
    if default_notes:
        notes.append(f"default where no rule fires (MATLAB's convention, the middle of the range): "
                     f"{', '.join(default_notes)}")
    if notes:
        head.append("# Not in the source file, set by the importer (review them):")
        head += [f"#   {n}" for n in notes]
    text = "\n".join(head + body) + "\n"
    model.loads_system(text, name=f"<YAML imported from {fs.file}>")
    return text


def _basename(path: str) -> str:
    return path.replace("\\", "/").rsplit("/", 1)[-1]


# ----------------------------------------------------------------------------------------
# Controller -> intermediate form (export)
# ----------------------------------------------------------------------------------------

def from_controller(system: System, c: Controller) -> FuzzySystem:
    """The intermediate form of one validated controller, with the YAML's lines and labels."""
    where = f"controllers.{c.name}"

    def var(v, kind: str) -> FuzzyVar:
        label = f"{where}.{kind}.{v.name}"
        terms = [FuzzyTerm(t.name, t.mf.kind, tuple(t.mf.params), t.line, f"{label}.terms.{t.name}")
                 for t in v.terms]
        meta = {"scale": v.scale, "unit": v.unit, "points": v.universe.points,
                "description": v.description}
        if kind == "inputs":
            meta["role"] = v.role if c.roles_given else None
        else:
            meta["thrusters"] = list(v.thrusters)
            meta["default"] = v.default
        return FuzzyVar(v.name, v.universe.min, v.universe.max, terms, v.line, label,
                        defuzzify=v.defuzzify, defuzzify_line=v.line, meta=meta)

    order = {v.name: i for i, v in enumerate(c.inputs)}
    rules = [FuzzyRule([FuzzyClause(a.variable, a.term, a.negated)
                        for a in sorted(r.antecedents, key=lambda a: order[a.variable])],
                       [FuzzyClause(k.variable, k.term) for k in r.consequents],
                       r.connective, r.weight, r.line, f"{where}.rules: {r.origin}")
             for r in c.rules]
    meta = {"system": system.name, "control_period_s": system.control_period_s,
            "system_description": system.description, "controller_description": c.description,
            "table_points": list(c.table.points), "table_dtype": list(c.table.dtypes)}
    if c.table.scheme != "uniform":   # the table scheme "mesh" / "auto" and what it sizes to
        meta["table_scheme"] = c.table.scheme
        if c.table.tolerance is not None:
            meta["table_tolerance"] = f"{c.table.tolerance[0]}:{fnum(c.table.tolerance[1])}"
        if c.table.budget_bytes is not None:
            meta["table_budget"] = int(c.table.budget_bytes)
    ops = c.operators
    meta["operators"] = {k: v for k, v, d in (("and", ops.and_, "min"), ("or", ops.or_, "max"),
                                              ("implication", ops.implication, "min"),
                                              ("accumulation", ops.accumulation, "max")) if v != d}
    table_rows = next((r.antecedents[0].variable for r in c.rules if r.origin.startswith("rule table")), None)
    if table_rows:
        meta["table_rows"] = table_rows
    return FuzzySystem(c.name, [var(v, "inputs") for v in c.inputs],
                       [var(o, "outputs") for o in c.outputs], rules, system.source, "fuzzygen YAML",
                       line=c.line, meta=meta)
