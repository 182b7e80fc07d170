"""MATLAB Fuzzy Logic Toolbox ``.fis`` files: reading and writing Mamdani systems.

The format is line oriented: sections ``[System]``, ``[Input<i>]``, ``[Output<i>]`` and
``[Rules]``; ``Key=Value`` lines with quoted strings, numbers and ``[a b c]`` vectors; term lines
``MF<j>='name':'type',[params]``; one rule per line in ``[Rules]``::

    <input term indices>, <output term indices> (<weight>) : <1 = AND, 2 = OR>

An input index of 0 means "don't care", a negative one "NOT"; an output index of 0 means the
rule says nothing about that output. MATLAB's ``gaussmf`` takes ``[sigma c]``; scikit-fuzzy and
the YAML take ``(mean, sigma)``: the reader and writer swap them.

Only what scikit-fuzzy computes is accepted: ``Type='mamdani'``, ``AndMethod`` min / prod,
``OrMethod`` max / probor, ``ImpMethod='min'``, ``AggMethod='max'``, the five defuzzification
methods, and the membership functions trimf, trapmf, gaussmf, gbellmf, gauss2mf, sigmf, dsigmf,
psigmf, pimf, smf, zmf (parameters reordered to scikit-fuzzy's). Anything else is an error naming
the line. What MATLAB accepts and the model cannot hold as written is repaired, with a warning
naming the line: a ``NumRules`` that does not match the rule lines, float noise at the edges
(``-1.11e-16`` for 0), names that are not C identifiers (mapped, the mapping printed).
Blank lines and lines starting with ``%`` or ``#`` are skipped, except ``% fuzzygen: key=value ...``
lines, which fuzzygen's export writes (universe points, scale, role, default, control period: what a
.fis has no field for) and the reader takes back.
"""

from __future__ import annotations

import math
import re

from .. import limits
from ..errors import FuzzygenError
from ..model import DEFUZZ_METHODS
from .common import FuzzyClause, FuzzyRule, FuzzySystem, FuzzyTerm, FuzzyVar, compact_num

#: Methods fuzzygen's reference (scikit-fuzzy's Mamdani inference) computes, and the model's
#: operator each sets.
SUPPORTED = {"AndMethod": ("and", ("min", "prod")), "OrMethod": ("or", ("max", "probor")),
             "ImpMethod": ("implication", ("min",)), "AggMethod": ("aggregation", ("max",))}
#: Why a MATLAB method fuzzygen cannot reproduce is refused.
_UNSUPPORTED_WHY = {
    ("ImpMethod", "prod"): "scikit-fuzzy, fuzzygen's reference, cuts every consequent with min (its control "
                           "API has no product implication)",
    ("AggMethod", "sum"): "MATLAB adds the implied sets of all rules; scikit-fuzzy, fuzzygen's reference, "
                          "combines the rules of one term and then takes the max over the terms, which "
                          "differs wherever two output terms overlap",
    ("AggMethod", "probor"): "MATLAB combines the implied sets of all rules with probor; scikit-fuzzy, "
                             "fuzzygen's reference, combines the rules of one term and then takes the max "
                             "over the terms, which differs wherever two output terms overlap",
}
#: MATLAB parameter order -> scikit-fuzzy's (indices into the MATLAB vector) and counts.
_REORDER = {"trimf": (0, 1, 2), "trapmf": (0, 1, 2, 3), "gaussmf": (1, 0), "gbellmf": (0, 1, 2),
            "gauss2mf": (1, 0, 3, 2), "sigmf": (1, 0), "dsigmf": (1, 0, 3, 2), "psigmf": (1, 0, 3, 2),
            "pimf": (0, 1, 2, 3), "smf": (0, 1), "zmf": (0, 1)}
#: Relative size of what is taken as float noise (of the variable's range).
NOISE = 1e-12
_SYSTEM_KEYS = {"Name", "Type", "Version", "NumInputs", "NumOutputs", "NumRules", "AndMethod", "OrMethod",
                "ImpMethod", "AggMethod", "DefuzzMethod", "DisableStructuralChecks"}
_VAR_KEYS = {"Name", "Range", "NumMFs"}
_MATLAB_MFS = {"trimf", "trapmf", "gaussmf", "gbellmf", "gauss2mf", "sigmf", "dsigmf", "psigmf",
               "pimf", "smf", "zmf", "linsmf", "linzmf", "constant", "linear"}

_SECTION = re.compile(r"\[\s*([A-Za-z]+)\s*(\d*)\s*\]\s*\Z")
_KEYVAL = re.compile(r"([A-Za-z][A-Za-z0-9]*)\s*=\s*(.*?)\s*\Z")
_MF = re.compile(r"'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]\s*\Z")
_RULE = re.compile(r"([^,]*),([^(]*)\(\s*([^)]*?)\s*\)\s*:\s*(\S+)\s*\Z")


class _Section:
    def __init__(self, kind: str, index: int, line: int, label: str) -> None:
        self.kind = kind
        self.index = index
        self.line = line
        self.label = label
        self.values: dict[str, tuple[str, int]] = {}
        self.mfs: dict[int, tuple[str, int]] = {}
        self.rules: list[tuple[str, int]] = []
        self.meta: dict[str, tuple[str, int]] = {}    # from '% fuzzygen: key=value' lines


def _err(name: str, line: int | None, label: str | None, message: str) -> FuzzygenError:
    return FuzzygenError(message, file=name, line=line, field=label)


def _string(value: str, name: str, line: int, label: str) -> str:
    if len(value) >= 2 and value[0] == value[-1] == "'":
        return value[1:-1]
    raise _err(name, line, label, f"expected a quoted string like 'text', got {value!r}")


def _number(text: str, name: str, line: int, label: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise _err(name, line, label, f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise _err(name, line, label, f"expected a finite number, got {text!r}")
    return v


def _int(text: str, name: str, line: int, label: str) -> int:
    v = _number(text, name, line, label)
    if not v.is_integer():
        raise _err(name, line, label, f"expected an integer, got {text!r}")
    return int(v)


def _vector(text: str, name: str, line: int, label: str) -> list[float]:
    text = text.strip()
    if text.startswith("[") and text.endswith("]"):
        text = text[1:-1]
    elif text.startswith("["):
        raise _err(name, line, label, f"unterminated vector {text!r} (missing ']')")
    parts = [p for p in re.split(r"[\s,;]+", text.strip()) if p]
    return [_number(p, name, line, label) for p in parts]


def _sections(text: str, name: str) -> list[_Section]:
    sections: list[_Section] = []
    cur: _Section | None = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if line.startswith("% fuzzygen:") and cur is not None:
            for item in line[len("% fuzzygen:"):].split():
                k, _, v = item.partition("=")
                cur.meta[k] = (v, lineno)
            continue
        if not line or line[0] in "%#":
            continue
        m = _SECTION.match(line)
        if m:
            kind, idx = m.group(1), m.group(2)
            if kind not in ("System", "Input", "Output", "Rules"):
                raise _err(name, lineno, line, f"unknown section [{kind}{idx}]; a .fis has [System], "
                                               f"[Input<i>], [Output<i>] and [Rules]")
            if kind in ("Input", "Output") and not idx:
                raise _err(name, lineno, line, f"section [{kind}] needs a number, like [{kind}1]")
            if kind in ("System", "Rules") and idx:
                raise _err(name, lineno, line, f"section [{kind}] takes no number")
            label = f"[{kind}{idx}]"
            if any(s.label == label for s in sections):
                raise _err(name, lineno, label, f"section {label} appears twice")
            cur = _Section(kind, int(idx or 0), lineno, label)
            sections.append(cur)
            continue
        if cur is None:
            raise _err(name, lineno, None, f"text before the first section: {line!r} "
                                           f"(a .fis starts with [System])")
        if cur.kind == "Rules":
            cur.rules.append((line, lineno))
            continue
        m = _KEYVAL.match(line)
        if not m:
            raise _err(name, lineno, cur.label, f"expected Key=Value, got {line!r}")
        key, value = m.group(1), m.group(2)
        mfm = re.fullmatch(r"MF(\d+)", key)
        if mfm and cur.kind in ("Input", "Output"):
            j = int(mfm.group(1))
            if j in cur.mfs:
                raise _err(name, lineno, f"{cur.label} {key}",
                           f"{key} appears twice in {cur.label} (first on line {cur.mfs[j][1]})")
            cur.mfs[j] = (value, lineno)
            continue
        allowed = _SYSTEM_KEYS if cur.kind == "System" else _VAR_KEYS
        if key not in allowed:
            raise _err(name, lineno, f"{cur.label} {key}",
                       f"unknown key '{key}' in {cur.label}; fuzzygen reads {', '.join(sorted(allowed))}"
                       + ("" if cur.kind == "System" else " and MF<j>"))
        if key in cur.values:
            raise _err(name, lineno, f"{cur.label} {key}",
                       f"{key} appears twice in {cur.label} (first on line {cur.values[key][1]})")
        cur.values[key] = (value, lineno)
    return sections


def _require(sec: _Section, key: str, name: str) -> tuple[str, int]:
    if key not in sec.values:
        raise _err(name, sec.line, sec.label, f"{sec.label} has no {key}=")
    return sec.values[key]


def _identifier(text: str) -> str:
    """``text`` as a C identifier: other characters become '_', a leading digit gets a '_'."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", text.strip()) or "_"
    return "_" + out if out[0].isdigit() else out


def _ident(text: str, taken: set[str], what: str, name: str, line: int, label: str,
           warnings: list) -> str:
    """A C identifier for ``text`` not in ``taken``; a warning when it had to be changed."""
    new = _identifier(text)
    if new == text:         # a valid name stays as written (a repeated one is an error later)
        taken.add(new)
        return new
    base, k = new, 2
    while new in taken:
        new, k = f"{base}_{k}", k + 1
    taken.add(new)
    if new != text:
        warnings.append(_err(name, line, label, f"{what.format(text=text)} is not a C identifier; "
                                                f"imported as '{new}'"))
    return new


def _denoise(values: list[float], lo: float, hi: float, name: str, line: int, label: str,
             warnings: list) -> list[float]:
    """Values within NOISE of the range's span from 0 or an edge, snapped to it (with a warning)."""
    tol = NOISE * max(hi - lo, abs(lo), abs(hi))
    out = []
    for v in values:
        for target in (0.0, lo, hi):
            if v != target and abs(v - target) <= tol:
                warnings.append(_err(name, line, label, f"{v!r} is {target:g} up to float noise "
                                                        f"(|difference| {abs(v - target):.3g}); read as {target:g}"))
                v = target
                break
        out.append(v)
    return out


def _variable(sec: _Section, name: str, is_output: bool, warnings: list, taken: set[str]) -> FuzzyVar:
    vname, vline = _require(sec, "Name", name)
    vname = _string(vname, name, vline, f"{sec.label} Name")
    vname = _ident(vname, taken, "variable name '{text}'", name, vline, f"{sec.label} Name", warnings)
    rtext, rline = _require(sec, "Range", name)
    rng = _vector(rtext, name, rline, f"{sec.label} Range")
    if len(rng) != 2:
        raise _err(name, rline, f"{sec.label} Range", f"Range takes [min max], got {len(rng)} numbers")
    if rng[0] < rng[1]:
        rng = _denoise(rng, rng[0], rng[1], name, rline, f"{sec.label} Range", warnings)
    ntext, nline = _require(sec, "NumMFs", name)
    nmfs = _int(ntext, name, nline, f"{sec.label} NumMFs")
    if not 0 <= nmfs <= limits.MAX_TERMS:
        raise _err(name, nline, f"{sec.label} NumMFs", f"NumMFs={nmfs}: at most {limits.MAX_TERMS} terms per variable")
    if sorted(sec.mfs) != list(range(1, nmfs + 1)):
        have = ", ".join(f"MF{j}" for j in sorted(sec.mfs)) or "none"
        raise _err(name, nline, f"{sec.label} NumMFs",
                   f"NumMFs={nmfs} but {sec.label} defines {have}; expected MF1..MF{nmfs}")
    terms = []
    term_names: set[str] = set()
    for j in range(1, nmfs + 1):
        text, line = sec.mfs[j]
        label = f"{sec.label} MF{j}"
        m = _MF.match(text)
        if not m:
            raise _err(name, line, label, f"expected MF{j}='name':'type',[params], got {text!r}")
        tname, kind, ptext = m.group(1), m.group(2), m.group(3)
        params = _vector(ptext, name, line, label)
        if kind not in _REORDER:
            known = "a MATLAB" if kind in _MATLAB_MFS else "an unknown"
            raise _err(name, line, label, f"membership function '{kind}' (term '{tname}') is {known} "
                                          f"type fuzzygen cannot represent; supported: {', '.join(_REORDER)}")
        need = len(_REORDER[kind])
        if len(params) != need:
            raise _err(name, line, label, f"{kind} takes {need} parameters, got {len(params)}")
        params = [params[i] for i in _REORDER[kind]]       # MATLAB order -> scikit-fuzzy's
        if rng[0] < rng[1]:
            params = _denoise(params, rng[0], rng[1], name, line, label, warnings)
        tname = _ident(tname, term_names, "term '{text}' of '" + vname + "'", name, line, label, warnings)
        terms.append(FuzzyTerm(tname, kind, tuple(params), line, label))
    v = FuzzyVar(vname, rng[0], rng[1], terms, vline, sec.label, range_line=rline)
    for key, (value, line) in sec.meta.items():
        v.meta[key] = _meta_value(key, value, name, line)
    return v


_META_KEYS = {"points": int, "scale": float, "role": str, "default": float, "control_period_s": float}


def _meta_value(key: str, value: str, name: str, line: int):
    kind = _META_KEYS.get(key)
    if kind is None:
        raise _err(name, line, f"% fuzzygen: {key}", f"unknown fuzzygen comment key '{key}'; known: "
                                                   f"{', '.join(_META_KEYS)}")
    if kind is str:
        return value
    v = _number(value, name, line, f"% fuzzygen: {key}")
    return _int(value, name, line, f"% fuzzygen: {key}") if kind is int else v


def parse(text: str, name: str = "<string>") -> FuzzySystem:
    """Parse ``.fis`` text. Every problem is a FuzzygenError with the file, line and key."""
    sections = _sections(text, name)
    system = next((s for s in sections if s.kind == "System"), None)
    if system is None:
        raise _err(name, 1, None, "no [System] section: not a MATLAB .fis file")
    sname, sline = _require(system, "Name", name)
    sname = _string(sname, name, sline, "[System] Name")
    ttext, tline = system.values.get("Type", ("'mamdani'", system.line))
    ftype = _string(ttext, name, tline, "[System] Type")
    if ftype.lower() != "mamdani":
        raise _err(name, tline, "[System] Type",
                   f"Type='{ftype}': fuzzygen reads Mamdani systems only (a Sugeno system's outputs "
                   f"are functions of the inputs, not fuzzy sets)")
    warnings: list[FuzzygenError] = []
    operators = {}
    for key, (op, allowed) in SUPPORTED.items():
        if key in system.values:
            vtext, vline = system.values[key]
            value = _string(vtext, name, vline, f"[System] {key}").lower()
            if value not in allowed:
                why = _UNSUPPORTED_WHY.get((key, value))
                raise _err(name, vline, f"[System] {key}",
                           f"{key}='{value}' is not supported: " + (
                               why if why else f"fuzzygen's inference takes {key} {' or '.join(allowed)}"))
            if value != allowed[0] and op in ("and", "or"):
                operators[op] = value
    dtext, dline = system.values.get("DefuzzMethod", ("'centroid'", system.line))
    defuzz = _string(dtext, name, dline, "[System] DefuzzMethod").lower()
    if defuzz not in DEFUZZ_METHODS:
        raise _err(name, dline, "[System] DefuzzMethod",
                   f"DefuzzMethod='{defuzz}' is not supported; supported: {', '.join(DEFUZZ_METHODS)}")

    counts = {}
    for key in ("NumInputs", "NumOutputs"):
        vtext, vline = _require(system, key, name)
        counts[key] = (_int(vtext, name, vline, f"[System] {key}"), vline)
        if not 0 <= counts[key][0] <= limits.MAX_OUTPUTS:
            raise _err(name, vline, f"[System] {key}", f"{key}={counts[key][0]}: at most {limits.MAX_OUTPUTS}")
    inputs_s = sorted((s for s in sections if s.kind == "Input"), key=lambda s: s.index)
    outputs_s = sorted((s for s in sections if s.kind == "Output"), key=lambda s: s.index)
    for key, secs, kind in (("NumInputs", inputs_s, "Input"), ("NumOutputs", outputs_s, "Output")):
        n, vline = counts[key]
        if [s.index for s in secs] != list(range(1, n + 1)):
            have = ", ".join(s.label for s in secs) or "none"
            raise _err(name, vline, f"[System] {key}",
                       f"{key}={n} but the file has {have}; expected [{kind}1]..[{kind}{n}]")
    taken: set[str] = set()
    inputs = [_variable(s, name, False, warnings, taken) for s in inputs_s]
    outputs = [_variable(s, name, True, warnings, taken) for s in outputs_s]
    for o in outputs:
        o.defuzzify, o.defuzzify_line = defuzz, dline

    rules_s = next((s for s in sections if s.kind == "Rules"), None)
    rules: list[FuzzyRule] = []
    if rules_s is not None:
        for text_, line in rules_s.rules:
            rules.append(_rule(text_, line, len(rules) + 1, inputs, outputs, name))
    if "NumRules" in system.values:
        rtext, rline = system.values["NumRules"]
        n = _int(rtext, name, rline, "[System] NumRules")
        if n != len(rules):
            warnings.append(_err(name, rline, "[System] NumRules",
                                 f"NumRules={n} but [Rules] has {len(rules)} rule line(s); all "
                                 f"{len(rules)} are imported"))
    sname = _ident(sname, set(), "system name '{text}'", name, sline, "[System] Name", warnings)
    fs = FuzzySystem(sname, inputs, outputs, rules, name, "MATLAB FIS", line=sline,
                     rules_line=rules_s.line if rules_s else system.line, warnings=warnings)
    if operators:
        fs.meta["operators"] = operators
    for key, (value, line) in system.meta.items():
        fs.meta[key] = _meta_value(key, value, name, line)
    if not 1 <= len(inputs) <= 4:
        raise _err(name, counts["NumInputs"][1], "[System] NumInputs",
                   f"NumInputs={len(inputs)}: a fuzzygen controller has 1 to 4 inputs")
    return fs


def _rule(text: str, line: int, number: int, inputs: list[FuzzyVar], outputs: list[FuzzyVar],
          name: str) -> FuzzyRule:
    label = f"[Rules] rule {number}"
    m = _RULE.match(text)
    if not m:
        raise _err(name, line, label, f"expected '<inputs>, <outputs> (<weight>) : <1|2>', got {text!r}")
    ins = [_int(p, name, line, label) for p in m.group(1).split()]
    outs = [_int(p, name, line, label) for p in m.group(2).split()]
    weight = _number(m.group(3), name, line, label)
    conn = _int(m.group(4), name, line, label)
    if len(ins) != len(inputs):
        raise _err(name, line, label, f"{len(ins)} input indices for {len(inputs)} inputs")
    if len(outs) != len(outputs):
        raise _err(name, line, label, f"{len(outs)} output indices for {len(outputs)} outputs")
    if conn not in (1, 2):
        raise _err(name, line, label, f"connective {conn}: 1 is AND, 2 is OR")
    ants, cons = [], []
    for var, idx in zip(inputs, ins):
        if idx == 0:
            continue
        if abs(idx) > len(var.terms):
            raise _err(name, line, label, f"input '{var.name}' has {len(var.terms)} terms, index {idx} is out of range")
        ants.append(FuzzyClause(var.name, var.terms[abs(idx) - 1].name, idx < 0))
    for var, idx in zip(outputs, outs):
        if idx == 0:
            continue
        if abs(idx) > len(var.terms):
            raise _err(name, line, label, f"output '{var.name}' has {len(var.terms)} terms, index {idx} is out of range")
        cons.append(FuzzyClause(var.name, var.terms[abs(idx) - 1].name, idx < 0))
    return FuzzyRule(ants, cons, "and" if conn == 1 else "or", weight, line, label)


# ----------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------

def _q(s: str) -> str:
    return f"'{s}'"


def write(fs: FuzzySystem) -> str:
    """``.fis`` text of a system from :func:`fuzzygen.interop.common.from_controller`.

    The format has no comments: scales, units, descriptions, universe points and the table spec
    are not written (docs/interop.md, "What a round trip keeps").
    """
    methods = {o.defuzzify for o in fs.outputs}
    if len(methods) > 1:
        desc = ", ".join(f"{o.name}: {o.defuzzify}" for o in fs.outputs)
        o = fs.outputs[1]
        raise FuzzygenError(f"the outputs use different defuzzification methods ({desc}); a .fis has "
                            f"one DefuzzMethod for the whole system", file=fs.file, line=o.line, field=o.label)
    for v in fs.inputs + fs.outputs:
        for t in v.terms:
            if "'" in t.name or "'" in v.name:
                raise FuzzygenError("names cannot contain a quote in a .fis", file=fs.file, line=t.line, field=t.label)
    ops = fs.meta.get("operators") or {}
    if ops.get("accumulation", "max") != "max":
        raise FuzzygenError(f"accumulation '{ops['accumulation']}' cannot be written to a .fis: MATLAB's "
                            f"AggMethod combines the implied sets of all rules, scikit-fuzzy's accumulation "
                            f"only the rules of one term", file=fs.file, line=fs.line)
    lines = [
        "[System]",
        f"Name={_q(fs.name)}",
        "Type='mamdani'",
        "Version=2.0",
        f"NumInputs={len(fs.inputs)}",
        f"NumOutputs={len(fs.outputs)}",
        f"NumRules={len(fs.rules)}",
        f"AndMethod={_q(ops.get('and', 'min'))}",
        f"OrMethod={_q(ops.get('or', 'max'))}",
        "ImpMethod='min'",
        "AggMethod='max'",
        f"DefuzzMethod={_q(fs.outputs[0].defuzzify)}",
    ]
    if fs.meta.get("control_period_s") is not None:
        lines.append(f"% fuzzygen: control_period_s={compact_num(fs.meta['control_period_s'])}")
    for kind, vars_ in (("Input", fs.inputs), ("Output", fs.outputs)):
        for i, v in enumerate(vars_, 1):
            lines += ["", f"[{kind}{i}]", f"Name={_q(v.name)}",
                      f"Range=[{compact_num(v.lo)} {compact_num(v.hi)}]", f"NumMFs={len(v.terms)}"]
            for j, t in enumerate(v.terms, 1):
                order = _REORDER[t.kind]
                params = [0.0] * len(order)
                for sk, mat in enumerate(order):    # scikit-fuzzy order -> MATLAB's
                    params[mat] = t.params[sk]
                lines.append(f"MF{j}={_q(t.name)}:{_q(t.kind)},[{' '.join(compact_num(p) for p in params)}]")
            extra = [f"{k}={compact_num(v.meta[k]) if k != 'role' else v.meta[k]}"
                     for k in ("points", "scale", "role", "default") if v.meta.get(k) not in (None, "")]
            if extra:   # what a .fis has no field for, in a comment (MATLAB skips '%' lines)
                lines.append(f"% fuzzygen: {' '.join(extra)}")
    lines += ["", "[Rules]"]
    for r in fs.rules:
        a = {c.var: c for c in r.antecedents}
        k = {c.var: c for c in r.consequents}
        ins = []
        for v in fs.inputs:
            c = a.get(v.name)
            ins.append("0" if c is None else str((-1 if c.negated else 1) * _index(v, c.term)))
        outs = [str(_index(v, k[v.name].term)) if v.name in k else "0" for v in fs.outputs]
        lines.append(f"{' '.join(ins)}, {' '.join(outs)} ({compact_num(r.weight)}) : "
                     f"{1 if r.connective == 'and' else 2}")
    return "\n".join(lines) + "\n"


def _index(v: FuzzyVar, term: str) -> int:
    return next(i for i, t in enumerate(v.terms, 1) if t.name == term)
