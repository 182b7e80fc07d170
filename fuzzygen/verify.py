"""``fuzzygen verify``: re-check the generated files' error claims, independently of the generator.

The tables are read back from the generated C (``<name>_tables.c``: the float32 and the Q15
arrays), the claims from the header (``*_MAX_ERR_F32`` / ``*_MAX_ERR_Q15``) and the manifest
(``bound_f32`` / ``bound_q15``). For every surface and format:

* the C lookup itself (the bit-exact Python mirror of ``fz_lookup_q15`` / ``fz_lookup_f32``) is
  compared with the reference on a grid twice as dense as the generator's (:data:`PER_CELL`
  points per cell and axis, MF breakpoints added): any point above a claim fails;
* the branch-and-bound search of :mod:`fuzzygen.bound` is run again on that denser grid on the
  tables as read: a bound above a claim fails (the claim is not confirmed).

Tables of the scheme "mesh" are read back the same way (the mesh arrays and struct): the grid
is the mesh's own nodes densified :data:`PER_CELL` times, the Q15 lookup is the bit-exact mirror
of ``fz_mesh_lookup_q15`` (:class:`fuzzygen.sizing.MeshTableQ15`), the float32 one the exact
interpolation of the stored float32 values, and the search adds the mesh lookups' derived C
arithmetic (:func:`fuzzygen.sizing.q15_slack`, :func:`fuzzygen.sizing.f32_slack`).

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


def sizing_interp(mesh, x, y):
    """Exact linear-triangle interpolation of a mesh's stored values (:func:`fuzzygen.sizing.interp`)."""
    from . import sizing

    return sizing.interp(mesh.xb, mesh.yb, mesh.values, mesh.diag, x, y)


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


def _values(text: str, path: Path, symbol: str, ctype: str) -> tuple[np.ndarray, int]:
    """A generated array of any length (mesh arrays), as float64, with its line."""
    m = re.search(rf"static const {ctype} {symbol}\[(\d+)\][^=]*=\s*\{{(.*?)\}};", text, re.S)
    if m is None:
        raise FuzzygenError(f"no {ctype} array {symbol}", file=str(path))
    return _array(text, path, symbol, ctype, int(m.group(1)))


def _mesh_struct(text: str, path: Path, symbol: str, ctype: str) -> tuple[int, int, int, int, int]:
    """(nx, ny, mbits_x, mbits_y, order) of a generated mesh struct."""
    m = re.search(rf"static const {ctype} {symbol} = \{{\s*(\d+)u, (\d+)u, (\d+)u, (\d+)u, (\d+)u,", text)
    if m is None:
        raise FuzzygenError(f"no {ctype} {symbol}", file=str(path))
    return tuple(int(v) for v in m.groups())


def _mesh_struct_q15(text: str, path: Path, symbol: str):
    """(fast, (x_mmul, y_mmul), nx, ny, mbits_x, mbits_y, order, has a diag bitmap) of a generated
    fz_mesh_q15_t (layout since table ABI 4)."""
    m = re.search(rf"static const fz_mesh_q15_t {symbol} = \{{\s*(\d+)u, (\d+)u, (\d+)u,\s*(\w+), \w+, (\w+), \w+, \w+,"
                  rf"\s*(\d+)u, (\d+)u, (\d+)u, (\d+)u, (\d+)u,[^}}]*?,\s*(\w+)\s*\}};", text)
    if m is None:
        raise FuzzygenError(f"no fz_mesh_q15_t {symbol}", file=str(path))
    g = m.groups()
    return (int(g[0]), (int(g[1]), int(g[2])), int(g[5]), int(g[6]), int(g[7]), int(g[8]), int(g[9]), g[10] != "0")


def _records(text: str, path: Path, symbol: str, count: int) -> np.ndarray:
    """The (count, 4) fields {start, pmul, off, recip} of a generated fz_mesh_seg_q15_t array."""
    m = re.search(rf"static const fz_mesh_seg_q15_t {symbol}\[(\d+)\][^=]*=\s*\{{(.*?)\}};", text, re.S)
    if m is None:
        raise FuzzygenError(f"no fz_mesh_seg_q15_t array {symbol}", file=str(path))
    recs = re.findall(r"\{\s*(\d+)u?,\s*(\d+)u?,\s*(\d+)u?,\s*(\d+)u?\s*\}", m.group(2))
    if len(recs) != count or int(m.group(1)) != count:
        raise FuzzygenError(f"{symbol} has {len(recs)} records, the mesh needs {count}", file=str(path),
                            line=_line_of(text, m.start()))
    v = np.array(recs, dtype=np.int64).reshape(count, 4)
    if np.any(v > 0xFFFF):
        raise FuzzygenError(f"{symbol}: a field is out of range", file=str(path), line=_line_of(text, m.start()))
    return v


def _read_mesh(sec: str, path: Path, sym: str, fmt: str, controller, span: float):
    """The mesh of a table of the scheme "mesh" as written in ``sec``: (looked-up function on
    normalised inputs, sizing.Mesh of the stored values, C arithmetic slack, data line)."""
    from . import sizing

    if fmt == "q15":
        fast, mmul, nx, ny, mbx, mby, order, has_diag = _mesh_struct_q15(sec, path, f"{sym}_mesh")
    else:
        nx, ny, mbx, mby, order = _mesh_struct(sec, path, f"{sym}_mesh", "fz_mesh_f32_t")
        has_diag = True
    if order != 1:
        raise FuzzygenError(f"{sym}_mesh: order {order}; the tables of the scheme mesh are order 1", file=str(path))
    diag = None
    if has_diag:
        diag_bytes, _ = _values(sec, path, f"{sym}_diag", "uint8_t")
        bits = np.unpackbits(diag_bytes.astype(np.uint8), bitorder="little")[:(nx - 1) * (ny - 1)]
        if bits.size != (nx - 1) * (ny - 1):
            raise FuzzygenError(f"{sym}_diag: too few bits for the mesh's {nx} x {ny} nodes", file=str(path))
        diag = bits.reshape(ny - 1, nx - 1).astype(bool)
    ex, ey = controller.error.universe, controller.rate.universe
    if fmt == "q15":
        axes, halves = [], []
        for a, mb, n, step, mm, wide in (("x", mbx, nx, 1, mmul[0], 0x01), ("y", mby, ny, nx, mmul[1], 0x02)):
            rec = _records(sec, path, f"{sym}_{a}g", n - 1)
            st, pm, off, rc = (rec[:, k] for k in range(4))
            p = pm & 0x7FFF
            sh = np.where(p == 0, 0, 15 - np.log2(np.maximum(p, 1)).astype(np.int64))
            if np.any((p != 0) & ((p & (p - 1)) != 0)) or np.any(((pm & 0x8000) != 0) != (rc != 32768)):
                raise FuzzygenError(f"{sym}_{a}g: a pmul field does not match its recip", file=str(path))
            if mb and re.search(rf"\b{sym}_{a}m\b", sec):
                mp = _values(sec, path, f"{sym}_{a}m", "uint8_t")[0].astype(np.uint16)
                if mp.size != 1 << mb:
                    raise FuzzygenError(f"{sym}: the {a} map does not match mbits {mb}", file=str(path))
            else:
                edges = np.arange(1 << mb, dtype=np.int64) << (16 - mb)
                mp = (np.searchsorted(st, edges, side="right") - 1).astype(np.uint16)
            ax = sizing.Q15Axis(st.astype(np.uint16), rc.astype(np.uint16), sh.astype(np.uint8), mp, mb)
            if fast:   # what only the AVR assembly reads: data offsets, exact map, bucket multiplier
                want = (1 << (mb - 1)) if mb <= 8 else (1 << (mb - 8))
                if (not ax.exact_map or np.any((off & 0x7FFF) != np.arange(n - 1) * step) or mm != want
                        or bool(fast & wide) != (mb > 8)):
                    raise FuzzygenError(f"{sym}_{a}g: the fast-path fields do not match the axis", file=str(path))
            axes.append(ax)
            halves.append((off >> 15).astype(bool))
        if diag is None:
            diag = halves[0][None, :] != halves[1][:, None]
        data, line = _values(sec, path, f"{sym}_mdata", "int16_t")
        q = data.astype(np.int64).reshape(ny, nx)
        table = sizing.MeshTableQ15(axes[0], axes[1], diag, q.astype(np.int16), 1)
        lsb = span / sampling.Q15_ONE
        xb = ex.min + np.append(axes[0].start.astype(float), 65536.0) / 65536.0 * (ex.max - ex.min)
        yb = ey.min + np.append(axes[1].start.astype(float), 65536.0) / 65536.0 * (ey.max - ey.min)
        mesh = sizing.Mesh(xb, yb, q.astype(np.float64) * lsb, diag.astype(np.uint8), span, 1)

        def looked(e, d):
            return table.lookup(sampling.input_to_q15(e, controller.error),
                                sampling.input_to_q15(d, controller.rate)).astype(np.float64) * lsb
        return looked, mesh, sizing.q15_slack(mesh), line
    xn = _values(sec, path, f"{sym}_xn", "float")[0]
    yn = _values(sec, path, f"{sym}_yn", "float")[0]
    data, line = _values(sec, path, f"{sym}_mdata", "float")
    if xn.size != nx or yn.size != ny or data.size != nx * ny:
        raise FuzzygenError(f"{sym}: the arrays do not match the mesh's {nx} x {ny} nodes", file=str(path))
    vals = data.astype(np.float32).astype(np.float64).reshape(ny, nx)
    mesh = sizing.Mesh(xn.astype(np.float32).astype(float), yn.astype(np.float32).astype(float), vals,
                       diag.astype(np.uint8), span, 1)

    def looked(e, d):
        return sizing.interp(mesh.xb, mesh.yb, mesh.values, mesh.diag, e, d)
    return looked, mesh, sizing.f32_slack(mesh), line


def _section(text: str, fmt_macro: str) -> str:
    start = text.find(f"FZ_TABLE_FORMAT == {fmt_macro}")
    if start < 0:
        return ""
    end = text.find("#elif", start + 1)
    return text[start:end if end > 0 else len(text)]


def _nd_array(text: str, path: Path, symbol: str, ctype: str) -> tuple[np.ndarray, int]:
    m = re.search(rf"static const {ctype} {symbol}\[(\d+)\][^=]*=\s*\{{(.*?)\}};", text, re.S)
    if m is None:
        raise FuzzygenError(f"no {ctype} array {symbol}", file=str(path))
    items = [x.strip().rstrip("uUlLf") for x in m.group(2).replace("\n", " ").split(",") if x.strip()]
    if len(items) != int(m.group(1)):
        raise FuzzygenError(f"{symbol} has {len(items)} values, its declaration {m.group(1)}", file=str(path),
                            line=_line_of(text, m.start()))
    try:
        return np.array([float(x) for x in items]), _line_of(text, m.start())
    except ValueError:
        raise FuzzygenError(f"{symbol}: a value is not a number", file=str(path), line=_line_of(text, m.start())) from None


def verify_nd(system, d: Path, progress=None) -> tuple[list[Check], list[Finding]]:
    """The N-input tables (``<name>_nd.c`` / ``<name>_nd.h``): per controller the axes and the
    float32 and Q15 tables are read back from the C, the claims (``*_MAX_ERR_F32`` / ``_Q15``)
    from the header; the C lookups (the float64 interpolation of the stored float32 values on the
    stored float32 nodes, and the bit-exact mirror of ``fz_ndlookup_q15``) are compared with the
    reference on a dense grid twice as fine as the generator's, and the branch and bound of
    :func:`fuzzygen.ndtable.bounds` is run again on the tables as read with the claims as its
    targets: a grid point above a claim, or a box the search cannot bring below it, fails."""
    from . import ndtable

    prefix = system.name.lower()
    c_path, h_path = d / f"{prefix}_nd.c", d / f"{prefix}_nd.h"
    c_text, h_text = _read(c_path), _read(h_path)
    m = re.search(r'#define FZ_\w+_ND_SHA256 "([0-9a-f]{64})"', h_text)
    if m is None or m.group(1) != system.sha256:
        raise FuzzygenError(f"the files in {d} were not generated from this version of {system.basename}: "
                            "regenerate them (fuzzygen generate)", file=str(h_path))
    findings: list[Finding] = []
    checks: list[Check] = []
    m_path = d / f"{prefix}.json"
    try:
        nd_man = json.loads(_read(m_path)).get("nd_tables", {})
    except (FuzzygenError, ValueError, AttributeError):
        raise FuzzygenError("no readable manifest with the N-D tables' bounds (nd_tables): regenerate the files "
                            "(fuzzygen generate)", file=str(m_path)) from None
    for ctrl in system.controllers.values():
        if ctrl.dims == 2:
            continue
        if progress:
            progress(f"verifying {ctrl.name} (N-D)")
        cbase = f"fz_{prefix}_{ctrl.name}".lower()
        n32, counts = [], []
        for k, v in enumerate(ctrl.inputs):
            node, _ = _nd_array(c_text, c_path, f"{cbase}_node{k}", "float")
            start, sl = _nd_array(c_text, c_path, f"{cbase}_start{k}", "uint16_t")
            recip, _ = _nd_array(c_text, c_path, f"{cbase}_recip{k}", "uint32_t")
            inv, _ = _nd_array(c_text, c_path, f"{cbase}_inv{k}", "float")
            cnt = np.append(start, ndtable.COUNTS).astype(np.int64)
            if (cnt.size != node.size or inv.size != node.size - 1 or recip.size != start.size
                    or np.any(np.diff(cnt) <= 0) or np.any(np.diff(node) <= 0)
                    or np.any(recip.astype(np.int64) != np.floor(2.0 ** 31 / np.diff(cnt) + 0.5).astype(np.int64))
                    or np.any(inv.astype(np.float32) != ndtable.inv_f32(node.astype(np.float32)))):
                findings.append(Finding(str(c_path), sl, f"{cbase} axis {k} ({v.name}): the node, inverse, start and "
                                                         f"reciprocal arrays do not describe one increasing axis"))
                break
            n32.append(node.astype(np.float32).astype(np.float64))
            counts.append(cnt)
        else:
            grid = ndtable.NdGrid(ctrl, tuple(counts))
            # the float32 nodes as stored stand for themselves; the bound's grid is built on them
            for o in ctrl.outputs:
                base = f"fz_{prefix}_{ctrl.name}_{o.name}".lower()
                M = base.upper()
                v32, l32 = _nd_array(c_text, c_path, f"{base}_f32_data", "float")
                v15, l15 = _nd_array(c_text, c_path, f"{base}_q15_data", "int16_t")
                size = int(np.prod(grid.sizes))
                if v32.size != size or v15.size != size:
                    findings.append(Finding(str(c_path), l32, f"{base}: {v32.size} / {v15.size} values, the axes need {size}"))
                    continue
                t32 = v32.astype(np.float32).reshape(grid.shape)
                t15 = v15.astype(np.int16).reshape(grid.shape)
                claims = {}
                for fmt in ("F32", "Q15"):
                    hm = re.search(rf"#define {M}_MAX_ERR_{fmt} ([0-9.eE+-]+)f", h_text)
                    if hm is None:
                        findings.append(Finding(str(h_path), 1, f"{M}_MAX_ERR_{fmt} is missing"))
                    else:
                        claims[fmt] = (float(hm.group(1)), _line_of(h_text, hm.start()))
                if len(claims) < 2:
                    continue
                for fmt in ("F32", "Q15"):
                    mv = nd_man.get(ctrl.name, {}).get(o.name, {}).get(f"bound_{fmt.lower()}", {}).get("value")
                    if mv is None or abs(float(mv) - claims[fmt][0]) > 1e-6 * max(claims[fmt][0], 1e-9) + 1e-12:
                        findings.append(Finding(str(m_path), 1, f"nd_tables.{ctrl.name}.{o.name}.bound_{fmt.lower()}.value "
                                                                f"{mv} differs from {M}_MAX_ERR_{fmt} {claims[fmt][0]} "
                                                                f"({h_path.name}:{claims[fmt][1]})"))
                # the C lookups on a dense grid (twice the generator's density)
                pc = 2 * ndtable.PER_CELL_ND.get(ctrl.dims, 2)
                ax = ndtable.dense_axes(ctrl, grid.nodes(), pc)
                pts = bound._mesh(ax)
                truth = reference.evaluate_fast_at(ctrl, {v.name: x for v, x in zip(ctrl.inputs, pts)})[o.name]
                e32 = np.abs(ndtable.lookup(t32, n32, [p.astype(np.float32) for p in pts]) - truth)
                e15 = np.abs(ndtable.eval_q15(ctrl, grid, t15, o, pts) - truth)
                tgt = {}
                for fmt, err, line in (("F32", e32, l32), ("Q15", e15, l15)):
                    claim, cl = claims[fmt]
                    k = int(np.argmax(err))
                    if err[k] > claim:
                        where = ", ".join(f"{p[k]:.6g}" for p in pts)
                        checks.append(Check(f"{ctrl.name}.{o.name}", fmt.lower(), claim, float(err[k]), float("nan"), 0.0))
                        findings.append(Finding(str(h_path), cl, f"{M}_MAX_ERR_{fmt}: claims {claim:.6g}, the C lookup "
                                                                 f"errs by {err[k]:.6g} at ({where}) (table {c_path.name}:{line})"))
                    else:
                        tgt[fmt] = (claim, float(err[k]))
                if not tgt:
                    continue
                b = ndtable.bounds(ctrl, grid, {o.name: t32} if "F32" in tgt else {}, {o.name: t15} if "Q15" in tgt else {},
                                   per_cell=pc, target={o.name: (tgt.get("F32", (0, 0))[0], tgt.get("Q15", (0, 0))[0])})
                for fmt, res in zip(("F32", "Q15"), b[o.name]):
                    if res is None:
                        continue
                    claim, gmax = tgt[fmt]
                    checks.append(Check(f"{ctrl.name}.{o.name}", fmt.lower(), claim, gmax, res.found + res.rho, 0.0))
                    if res.open_boxes or res.found + res.rho > claim:
                        findings.append(Finding(str(h_path), claims[fmt][1],
                                                f"{M}_MAX_ERR_{fmt}: claims {claim:.6g}, not confirmed: {res.open_boxes} "
                                                f"boxes of the search may exceed it (their bound reaches {res.value:.6g}; "
                                                f"largest error found {res.found:.6g} + C arithmetic {res.rho:.3g})"))
    return checks, findings


def verify(controller_path: str | Path, directory: str | Path, *, progress=None) -> tuple[list[Check], list[Finding]]:
    system = model.load_system(controller_path)
    d = Path(directory)
    prefix = system.name.lower()
    nd_checks: list[Check] = []
    nd_findings: list[Finding] = []
    if any(c.dims != 2 for c in system.controllers.values()):
        nd_checks, nd_findings = verify_nd(system, d, progress)
    if all(c.dims != 2 for c in system.controllers.values()):
        return nd_checks, nd_findings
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
        if controller.dims != 2:
            continue          # verify_nd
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
                mesh = None
                if controller.table.scheme != "uniform":
                    looked_fn, mesh, rho, line = _read_mesh(sec, c_path, f"fz_{prefix}_{name}", fmt, controller, surf.span)
                else:
                    vals, line = _array(sec, c_path, f"fz_{prefix}_{name}_data", ctype, nx * ny)
                    vals = vals.reshape(ny, nx)
                line += _line_of(c_text, off) - 1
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
                if mesh is not None:   # the table scheme "mesh": its nodes, densified, and the mesh's slack
                    pe_m, pd_m = bound.dense_grid(controller, (mesh.xb, mesh.yb), PER_CELL)
                    truth_m = reference.evaluate_fast(controller, pe_m, pd_m)
                    err = np.abs(looked_fn(pe_m, pd_m) - truth_m[out.name])
                    k = int(np.argmax(err))
                    grid_max = float(err[k])
                    where = (pe_m[k], pd_m[k])
                    if grid_max <= claim:
                        b = bound.search(controller, {out.name: lambda x, y, m=mesh: sizing_interp(m, x, y)},
                                         reference.evaluate_fast, (mesh.xb, mesh.yb), per_cell=PER_CELL,
                                         rho={out.name: rho}, target={out.name: claim}, truth=truth_m)[out.name]
                elif fmt == "q15":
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
                if mesh is None:
                    err = np.abs(looked - truth[out.name])
                    k = int(np.argmax(err))
                    grid_max = float(err[k])
                    where = (pe[k], pd[k])
                if grid_max > claim:  # exceeded at a grid point: no search needed
                    checks.append(Check(f"{controller.name}.{out.name}", fmt, claim, grid_max, float("nan"), us))
                    findings.append(Finding(str(h_path), claim_line,
                                            f"{macro}_MAX_ERR_{fmt.upper()}: claims {claim:.6g} ({claim * us:.3g} us), the "
                                            f"C lookup errs by {grid_max:.6g} ({grid_max * us:.3g} us) at (e, de) = "
                                            f"({where[0]:.6g}, {where[1]:.6g}) (table {c_path.name}:{line})"))
                    continue
                if mesh is None:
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
    return checks + nd_checks, findings + nd_findings
