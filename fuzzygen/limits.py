"""Resource limits and load-time validation of what the generated C can hold.

Everything here is checked before anything large is allocated or computed, and every failure is
a :class:`~fuzzygen.errors.FuzzygenError` naming the file, the line and the field. The limits are
stated in README.md ("The controller format": "Limits").

* :func:`check_text` — size, control and bidirectional-text characters of an input file.
* :func:`check_document` — every number of a parsed YAML document fits a float32.
* :func:`check_system` — the fields the C divides by or stores in integers, per field.
* :func:`check_symbols` — C symbols and macros of the generated files: no two equal, none in
  the core's namespace.
* :func:`safe_text` — text that may reach a generated file's comment or a properties line.
"""

from __future__ import annotations

import math
import re
import unicodedata
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np

from .errors import FuzzygenError

if TYPE_CHECKING:  # pragma: no cover
    from .model import System
    from .yamlio import Node

# -- documented limits (README "Limits") ---------------------------------------------------------
#: Largest controller, scenario, .fis or .fcl file read (bytes).
MAX_FILE_BYTES = 256 * 1024
#: Deepest nesting of YAML mappings and lists.
MAX_DEPTH = 32
#: Most YAML nodes in a document, counting every alias at each place it is used.
MAX_NODES = 50_000
#: Longest integer literal (digits): Python refuses longer ones anyway.
MAX_INT_DIGITS = 30
#: Per controller: most terms of one variable, outputs, and rules (table cells plus list).
MAX_TERMS = 64
MAX_OUTPUTS = 16
MAX_RULES = 4096
#: Most controllers in a file.
MAX_CONTROLLERS = 16
#: Universe samples per variable.
MAX_UNIVERSE_POINTS = 10_001
#: Table points per axis, and per table.
MAX_TABLE_AXIS = 513
MAX_TABLE_CELLS = 513 * 513
#: check_points (random check points per controller).
MAX_CHECK_POINTS = 200_000
#: budget_bytes of an error-bounded mesh.
MAX_BUDGET_BYTES = 32_768
#: Evaluations of the reference per controller: (grid + check set) x universe samples of an output.
MAX_WORK = 4e9
#: ESC pulses (µs) a PWM map may produce: min_us..max_us inside this range.
PWM_RANGE_US = (500.0, 2500.0)
#: Modifiers of the ESC map.
MAX_MODIFIER = 16.0
#: Setpoints of the supervisor.
MAX_RANGE_M = 30.0            # detect_range_m (the Q15 step holds lengths in mm in int16)
PSI_REF_RANGE_DEG = (0.0, 180.0)

FLT_MAX = float(np.finfo(np.float32).max)
FLT_MIN = float(np.finfo(np.float32).tiny)   # smallest normal float32

#: Characters never accepted in an input file: C0/C1 controls except tab, line feed and carriage
#: return, DEL, and the bidirectional overrides/isolates that reorder source text.
_BAD_CHARS = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069"
                        "\u2028\u2029\ufff9-\ufffb]")


def char_name(ch: str) -> str:
    name = unicodedata.name(ch, "")
    return f"U+{ord(ch):04X}" + (f" {name}" if name else "")


def check_size(path: str | Path, limit: int = MAX_FILE_BYTES) -> None:
    """Refuse a file larger than ``limit`` before reading it."""
    try:
        size = Path(path).stat().st_size
    except OSError:
        return  # the reader reports it
    if size > limit:
        raise FuzzygenError(f"the file is {size:,} bytes; the limit is {limit:,} bytes", file=str(path), line=1)


def check_text(text: str, name: str) -> None:
    """Refuse control and bidirectional-text characters anywhere in ``text`` (comments too)."""
    m = _BAD_CHARS.search(text)
    if m:
        line = text.count("\n", 0, m.start()) + 1
        col = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
        raise FuzzygenError(f"character {char_name(m.group())} at column {col} is not allowed "
                            "(control and bidirectional-text characters are refused)", file=name, line=line)


def safe_text(text: str, limit: int = 200) -> str:
    """``text`` for a generated comment, banner or properties value: one line, printable ASCII
    (anything else escaped as ``\\uXXXX``), no comment terminators, at most ``limit`` characters."""
    out = []
    for ch in str(text):
        if " " <= ch <= "~":
            out.append(ch)
        else:
            out.append(f"\\u{ord(ch):04x}" if ord(ch) < 0x10000 else f"\\U{ord(ch):08x}")
    s = "".join(out).replace("*/", "* /").replace("/*", "/ *").replace("*)", "* )").replace("(*", "( *")
    s = s.replace("??", "?\\?")  # no trigraphs
    return s if len(s) <= limit else s[:limit - 3] + "..."


# -- documents ------------------------------------------------------------------------------

def check_document(root: "Node") -> None:
    """Every number in the document is finite and within float32 (normal or zero)."""
    stack = [root]
    while stack:
        node = stack.pop()
        v = node.value
        if isinstance(v, dict):
            stack.extend(reversed(list(v.values())))   # document order
        elif isinstance(v, list):
            stack.extend(reversed(v))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            check_float32(node, v)


def check_float32(node: "Node", v: float) -> None:
    f = float(v) if abs(v) < 1e308 or isinstance(v, float) else math.inf
    if not math.isfinite(f):
        raise node.error(f"expected a finite number, got {v}")
    if abs(f) > FLT_MAX:
        raise node.error(f"{v:g} is beyond the float32 range of the generated C (|x| <= {FLT_MAX:.7g})")
    if f != 0.0 and abs(f) < FLT_MIN:
        raise node.error(f"{v:g} is below the smallest normal float32 ({FLT_MIN:.7g}); "
                         "the generated C would round it to 0 or a denormal")


def _at(root: "Node", *keys: str) -> "Node":
    """The node at ``keys`` (the deepest existing one)."""
    node = root
    for k in keys:
        nxt = node.value.get(k) if isinstance(node.value, dict) else None
        if nxt is None:
            return node
        node = nxt
    return node


def _f32(x: float) -> float:
    return float(np.float32(x))


def check_system(root: "Node", system: "System") -> None:
    """Load-time checks of what the generated C divides by, stores and indexes."""
    if len(system.controllers) > MAX_CONTROLLERS:
        raise _at(root, "controllers").error(f"{len(system.controllers)} controllers; the limit is {MAX_CONTROLLERS}")
    if system.control_period_s is not None and not _f32(system.control_period_s) > 0:
        raise _at(root, "control_period_s").error("must be a positive float32")
    for cname, c in system.controllers.items():
        cnode = _at(root, "controllers", cname)
        _check_controller(cnode, c)
    if system.vehicle is not None:
        _check_vehicle(_at(root, "vehicle"), system)
    check_symbols(root, system)


def _check_controller(cnode: "Node", c) -> None:
    if len(c.outputs) > MAX_OUTPUTS:
        raise _at(cnode, "outputs").error(f"{len(c.outputs)} outputs; the limit is {MAX_OUTPUTS}")
    if len(c.rules) > MAX_RULES:
        raise _at(cnode, "rules").error(f"{len(c.rules)} rules; the limit is {MAX_RULES}")
    for kind, variables in (("inputs", c.inputs), ("outputs", c.outputs)):
        for v in variables:
            vnode = _at(cnode, kind, v.name)
            if len(v.terms) > MAX_TERMS:
                raise _at(vnode, "terms").error(f"{len(v.terms)} terms; the limit is {MAX_TERMS}")
            u = v.universe
            unode = _at(vnode, "universe")
            if u.points > MAX_UNIVERSE_POINTS:
                raise _at(unode, "points").error(f"universe points must be at most {MAX_UNIVERSE_POINTS:,}, got {u.points:,}")
            lo, hi = _f32(u.min), _f32(u.max)
            span = _f32(np.float32(hi) - np.float32(lo))
            if not (lo < hi and math.isfinite(span) and span >= FLT_MIN):
                raise _at(unode, "max").error(f"universe [{u.min:g}, {u.max:g}] is empty or not finite in float32 "
                                              "(the generated C stores its bounds and width as float32)")
            if not math.isfinite(u.max - u.min) or (u.max - u.min) < 1e-6 * max(abs(u.min), abs(u.max)):
                raise _at(unode, "max").error(f"universe [{u.min:g}, {u.max:g}] is narrower than float32 can resolve "
                                              "(width below 1e-6 of its magnitude)")
            if not math.isfinite(_f32(65536.0 / span)) or not math.isfinite(_f32(4294967296.0 / span)):
                raise _at(unode, "max").error(f"universe width {span:g} is too small for the table's index scale")
            if not _f32(v.scale) >= FLT_MIN:
                raise _at(vnode, "scale").error(f"scale {v.scale:g} is not a positive normal float32 (the C divides by it)")
            for t in v.terms:
                tnode = _at(vnode, "terms", t.name, "params")
                if t.mf.kind == "gaussmf":
                    sigma = t.mf.params[1]
                    width = u.max - u.min
                    if sigma < width * 1e-6 or sigma > width * 1e6:
                        raise tnode.error(f"gaussmf sigma {sigma:g} must be within 1e-6..1e6 times the universe "
                                          f"width ({width:g})")
    t = c.table
    tnode = _at(cnode, "table")
    pts = tuple(int(n) for n in t.points)   # one per input (1 to 4)
    cells = math.prod(pts)
    if max(pts) > MAX_TABLE_AXIS or cells > MAX_TABLE_CELLS:
        raise _at(tnode, "points").error(f"table points {list(pts)}: at most {MAX_TABLE_AXIS} per axis and "
                                         f"{MAX_TABLE_CELLS:,} in all")
    if t.check_points > MAX_CHECK_POINTS:
        raise _at(tnode, "check_points").error(f"check_points must be at most {MAX_CHECK_POINTS:,}, got {t.check_points:,}")
    if t.budget_bytes is not None and t.budget_bytes > MAX_BUDGET_BYTES:
        raise _at(tnode, "budget_bytes").error(f"budget_bytes must be at most {MAX_BUDGET_BYTES:,}, got {t.budget_bytes:,}")
    # the check set is ~ check_points + 4 per cell; every point evaluates every output's universe
    work = (t.check_points + 5 * cells) * sum(o.universe.points for o in c.outputs) * max(1, len(c.rules)) ** 0.5
    if work > MAX_WORK:
        raise tnode.error(f"this table needs ~{work:.2g} evaluations (check points and grid times output universe "
                          f"samples); the limit is {MAX_WORK:.2g}: fewer points or samples")


def _check_vehicle(vnode: "Node", system: "System") -> None:
    v = system.vehicle
    lo_lim, hi_lim = PWM_RANGE_US
    for thruster, p in v.pwm.items():
        tnode = _at(vnode, "thrusters", thruster, "pwm")
        if tnode is _at(vnode, "thrusters", thruster):
            tnode = _at(vnode, "pwm")
        if not (lo_lim <= p.min_us and p.max_us <= hi_lim):
            raise tnode.error(f"thruster '{thruster}': min_us..max_us ({p.min_us:g}..{p.max_us:g}) must lie in "
                              f"{lo_lim:g}..{hi_lim:g} us")
        for k in ("forward_modifier", "reverse_modifier"):
            if getattr(p, k) > MAX_MODIFIER:
                raise _at(tnode, k).error(f"{k} must be at most {MAX_MODIFIER:g}, got {getattr(p, k):g}")
        if p.zero_band != 0 and p.zero_band < 1e-6:
            raise _at(tnode, "zero_band").error(f"zero_band must be 0 or at least 1e-6, got {p.zero_band:g}")
    s = v.supervisor
    snode = _at(vnode, "supervisor")
    if s.detect_range_m > MAX_RANGE_M:
        raise _at(snode, "detect_range_m").error(f"detect_range_m must be at most {MAX_RANGE_M:g} m, got {s.detect_range_m:g}")
    if s.d_ref_m < 1e-3:
        raise _at(snode, "d_ref_m").error(f"d_ref_m must be at least 1 mm, got {s.d_ref_m:g}")
    if not PSI_REF_RANGE_DEG[0] <= s.psi_ref_deg <= PSI_REF_RANGE_DEG[1]:
        raise _at(snode, "psi_ref_deg").error(f"psi_ref_deg must be in [{PSI_REF_RANGE_DEG[0]:g}, "
                                              f"{PSI_REF_RANGE_DEG[1]:g}] (LVS convention), got {s.psi_ref_deg:g}")


# -- C names ---------------------------------------------------------------------------------

#: Prefixes of the C core's own symbols and macros (firmware/include, firmware/src): a generated
#: symbol may not take one of the core's names.
CORE_PREFIXES = ("fz_", "FZ_")
#: Names the core defines (functions, types, macros, headers' stems), read from its headers.
_CORE_NAMES: set[str] | None = None


def core_names() -> set[str]:
    global _CORE_NAMES
    if _CORE_NAMES is None:
        from . import cbind

        names: set[str] = set()
        inc = cbind.firmware_dir()
        for d in ("include", "src"):
            for h in sorted((inc / d).glob("*.[ch]")):
                text = h.read_text(errors="replace")
                names.update(re.findall(r"\b((?:fz|FZ)_[A-Za-z0-9_]+)\b", text))
                names.add(h.stem)
        _CORE_NAMES = names
    return _CORE_NAMES


_SYMBOL_SUFFIXES = ("", "_data", "_size_check", "_xm", "_ym", "_diag", "_xs", "_ys", "_xr", "_yr", "_xn", "_yn",
                    "_xi", "_yi", "_xh", "_yh", "_xg", "_yg")
_MACRO_SUFFIXES = ("", "_NX", "_NY", "_MAX_ERR_Q15", "_MAX_ERR_F32", "_TOLERANCE", "_MAX_ERR")


def generated_symbols(system: "System") -> list[tuple[str, str, str]]:
    """(C name, what, YAML path) of every symbol and macro the generated files define per name."""
    prefix = system.name.lower()
    P = prefix.upper()
    out = [(f"fz_{prefix}_vehicle", "the vehicle configuration", "name"),
           (f"fz_{prefix}_vehicle_q15", "the Q15 vehicle configuration", "name"),
           (f"FZ_GEN_{P}_TABLES_H", "the header guard", "name"), (f"FZ_GEN_{P}_Q15_H", "the Q15 header guard", "name"),
           (f"FZ_GEN_{P}_MESH_H", "the mesh header guard", "name"),
           (f"FZ_{P}_SHA256", "the hash macro", "name"), (f"FZ_{P}_PERIOD_S", "the period macro", "name")]
    for c in system.controllers.values():
        for o in c.outputs:
            cn = f"{c.name}_{o.name}".lower()
            path = f"controllers.{c.name}.outputs.{o.name}"
            out += [(f"fz_{prefix}_{cn}{s}", f"the table of {c.name}.{o.name}", path) for s in _SYMBOL_SUFFIXES]
            out += [(f"FZ_{P}_{cn.upper()}{s}", f"the macros of {c.name}.{o.name}", path) for s in _MACRO_SUFFIXES]
    return out


def check_symbols(root: "Node", system: "System") -> None:
    """Two surfaces with one C symbol (``T_N2_RM`` and ``t_n2_rm``; ``distance.T_N1`` and
    ``distance_T.N1``; ``x`` and ``x_data``), or a symbol the core already defines, is an error
    naming both lines."""
    seen: dict[str, tuple[str, str]] = {}
    core = core_names()
    for sym, what, path in generated_symbols(system):
        node = _at(root, *path.split("."))
        if sym in core:
            raise node.error(f"{what} would be the C name '{sym}', which the fuzzygen core already defines "
                             f"(the core's names start with {' or '.join(CORE_PREFIXES)}; choose another name)",
                             path=path, line=node.key_line or node.line)
        if sym in seen and seen[sym][1] != path:
            first_what, first_path = seen[sym]
            first = _at(root, *first_path.split("."))
            raise node.error(f"{what} would be the C name '{sym}', the same as {first_what} "
                             f"({first.file}:{first.key_line or first.line}: {first_path})", path=path,
                             line=node.key_line or node.line)
        seen.setdefault(sym, (what, path))


# -- generate-time failures --------------------------------------------------------------------

@contextmanager
def evaluation_errors(system: "System") -> Iterator[None]:
    """Turn an error of the reference evaluation (a point no rule covers, an input no rule uses)
    into a FuzzygenError at the controller's rules."""
    from .evaluator import EvaluatorError

    try:
        yield
    except EvaluatorError as exc:
        out = getattr(exc, "output", None)
        point = getattr(exc, "point", {}) or {}
        ctrl = next((c for c in system.controllers.values()
                     if (out is None or any(o.name == out for o in c.outputs))
                     and (not point or set(point) <= {c.error.name, c.rate.name})), None)
        line = None
        field = "controllers"
        if ctrl is not None:
            rnode = None
            try:
                rnode = system.data["controllers"][ctrl.name]["rules"]
            except (KeyError, TypeError):
                pass
            field = f"controllers.{ctrl.name}.rules"
            line = ctrl.line if rnode is None else None
            line = line or ctrl.line
        msg = str(exc)
        if out is not None and point:
            where = ", ".join(f"{k} = {float(v):.6g}" for k, v in point.items())
            msg = (f"no rule fires for output '{out}' at {where}: the rule base has a gap there "
                   f"(add a rule that covers it)")
        raise FuzzygenError(msg, file=system.source, line=line, field=field) from None
