"""``fuzzygen verify``: re-check the generated files' error claims, independently of the generator.

The tables are read back from the generated C (``<name>_tables.c``: the float32 and the Q15
arrays), the claims from the header (``*_MAX_ERR_F32`` / ``*_MAX_ERR_Q15``) and the manifest
(``bound_f32`` / ``bound_q15``). For every surface and format:

* the C lookup itself (the bit-exact Python mirror of ``fz_lookup_q15`` / ``fz_lookup_f32``) is
  compared with the reference on a grid twice as dense as the generator's (:data:`PER_CELL`
  points per cell and axis, MF breakpoints added): any point above a claim fails;
* the branch-and-bound search of :mod:`fuzzygen.bound` is run again on that denser grid on the
  tables as read: a bound above a claim fails (the claim is not confirmed).

Nothing is regenerated: a corrupted table entry, a lowered claim or files of another controller
version are reported as ``file:line: error:`` and the exit status is 1.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import bound, model, reference, sampling, tables
from .errors import FuzzygenError

#: the verifying grid: twice the generator's density
PER_CELL = 2 * bound.PER_CELL


@dataclass(frozen=True)
class Finding:
    file: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: error: {self.message}"


@dataclass(frozen=True)
class Check:
    surface: str
    fmt: str
    claim: float
    grid_max: float
    bound: float
    us_per_unit: float


def _line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FuzzygenError(f"cannot read: {exc.strerror}", file=str(path)) from None


def _array(text: str, path: Path, symbol: str, ctype: str, count: int) -> tuple[np.ndarray, int]:
    m = re.search(rf"static const {ctype} {symbol}\[(\d+)\][^=]*=\s*\{{(.*?)\}};", text, re.S)
    if m is None:
        raise FuzzygenError(f"no {ctype} array {symbol}", file=str(path))
    items = [x.strip().rstrip("f") for x in m.group(2).replace("\n", " ").split(",") if x.strip()]
    if len(items) != count or int(m.group(1)) != count:
        raise FuzzygenError(f"{symbol} has {len(items)} values, the grid needs {count}", file=str(path),
                            line=_line_of(text, m.start()))
    try:
        vals = np.array([float(x) for x in items])
    except ValueError:
        raise FuzzygenError(f"{symbol}: a value is not a number", file=str(path), line=_line_of(text, m.start())) from None
    return vals, _line_of(text, m.start())


def _section(text: str, fmt_macro: str) -> str:
    start = text.find(f"FZ_TABLE_FORMAT == {fmt_macro}")
    if start < 0:
        return ""
    end = text.find("#elif", start + 1)
    return text[start:end if end > 0 else len(text)]


def verify(controller_path: str | Path, directory: str | Path, *, progress=None) -> tuple[list[Check], list[Finding]]:
    system = model.load_system(controller_path)
    d = Path(directory)
    prefix = system.name.lower()
    c_path, h_path, m_path = d / f"{prefix}_tables.c", d / f"{prefix}_tables.h", d / f"{prefix}.json"
    c_text, h_text = _read(c_path), _read(h_path)
    try:
        man = json.loads(_read(m_path))
    except ValueError as exc:
        raise FuzzygenError(f"the manifest is not JSON: {exc}", file=str(m_path)) from None
    findings: list[Finding] = []
    checks: list[Check] = []
    m = re.search(r'#define FZ_\w+_SHA256 "([0-9a-f]{64})"', h_text)
    if m is None or m.group(1) != system.sha256 or man.get("sha256") != system.sha256:
        raise FuzzygenError(f"the files in {d} were not generated from this version of {system.basename}: "
                            "regenerate them (fuzzygen generate)", file=str(h_path))
    sections = {"f32": _section(c_text, "FZ_FORMAT_F32"), "q15": _section(c_text, "FZ_FORMAT_Q15")}
    for controller in system.controllers.values():
        if progress:
            progress(f"verifying {controller.name}")
        nx, ny = controller.table.points
        xr = (controller.error.universe.min, controller.error.universe.max)
        yr = (controller.rate.universe.min, controller.rate.universe.max)
        pe, pd = bound.dense_grid(controller, (nx, ny), PER_CELL)
        truth = reference.evaluate_fast(controller, pe, pd)
        for out in controller.outputs:
            surf = sampling.Surface(controller, out, np.zeros((ny, nx)))
            name = surf.c_name
            macro = f"FZ_{prefix.upper()}_{name.upper()}"
            entry = man.get("surfaces", {}).get(name, {})
            us = float(entry.get("us_per_unit", 0.0)) or sampling.us_per_unit(system, controller, out)
            for fmt, dtype, ctype in (("f32", "float32", "float"), ("q15", "q15", "int16_t")):
                if dtype not in controller.table.dtypes:
                    continue
                sec = sections[fmt]
                off = c_text.find(sec) if sec else 0
                vals, line = _array(sec, c_path, f"fz_{prefix}_{name}_data", ctype, nx * ny)
                line += _line_of(c_text, off) - 1
                vals = vals.reshape(ny, nx)
                hm = re.search(rf"#define {macro}_MAX_ERR_{fmt.upper()} ([0-9.eE+-]+)f", h_text)
                if hm is None:
                    findings.append(Finding(str(h_path), 1, f"{macro}_MAX_ERR_{fmt.upper()} is missing"))
                    continue
                claim = float(hm.group(1))
                claim_line = _line_of(h_text, hm.start())
                mclaim = entry.get(f"bound_{fmt}", {}).get("value")
                if mclaim is None:
                    findings.append(Finding(str(m_path), 1, f"surfaces.{name}.bound_{fmt}: no bound recorded"))
                elif abs(float(mclaim) - claim) > 1e-6 * max(claim, 1e-9) + 1e-12:
                    findings.append(Finding(str(m_path), 1, f"surfaces.{name}.bound_{fmt}.value {mclaim} differs from "
                                                            f"{macro}_MAX_ERR_{fmt.upper()} {claim} ({h_path.name}:{claim_line})"))
                if fmt == "q15":
                    q = vals.astype(np.int64)
                    lsb = surf.span / sampling.Q15_ONE
                    looked = sampling.lookup_q15(q, sampling.input_to_q15(pe, controller.error),
                                                 sampling.input_to_q15(pd, controller.rate)).astype(np.float64) * lsb
                    exact = q.astype(np.float64) * lsb
                    rho = bound.q15_rho(exact, surf.span, xr, yr)
                else:
                    f32 = vals.astype(np.float32)
                    looked = sampling.lookup_f32(f32, xr, yr, pe, pd)
                    exact = f32.astype(np.float64)
                    rho = tables.f32_lookup_bound(f32)
                err = np.abs(looked - truth[out.name])
                k = int(np.argmax(err))
                grid_max = float(err[k])
                if grid_max > claim:  # exceeded at a grid point: no search needed
                    checks.append(Check(f"{controller.name}.{out.name}", fmt, claim, grid_max, float("nan"), us))
                    findings.append(Finding(str(h_path), claim_line,
                                            f"{macro}_MAX_ERR_{fmt.upper()}: claims {claim:.6g} ({claim * us:.3g} us), the "
                                            f"C lookup errs by {grid_max:.6g} ({grid_max * us:.3g} us) at (e, de) = "
                                            f"({pe[k]:.6g}, {pd[k]:.6g}) (table {c_path.name}:{line})"))
                    continue
                b = bound.search(controller, {out.name: lambda x, y, v=exact: bound.bilinear(v, xr, yr, x, y)},
                                 reference.evaluate_fast, (nx, ny), per_cell=PER_CELL, rho={out.name: rho},
                                 target={out.name: claim}, truth=truth)[out.name]
                checks.append(Check(f"{controller.name}.{out.name}", fmt, claim, grid_max, b.found + rho, us))
                if b.open_boxes or b.found + rho > claim:
                    findings.append(Finding(str(h_path), claim_line,
                                            f"{macro}_MAX_ERR_{fmt.upper()}: claims {claim:.6g} ({claim * us:.3g} us), "
                                            f"not confirmed: {b.open_boxes} boxes of the search may exceed it (their "
                                            f"bound reaches {b.value:.6g}, {b.value * us:.3g} us; largest error of the "
                                            f"interpolant found {b.found:.6g} + C arithmetic {rho:.3g})"))
    return checks, findings
