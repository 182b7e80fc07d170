"""The AVR assembly of fz_mesh_lookup_q15 (firmware/src/fz_mesh_avr.S) under simavr against the
bit-exact Python mirror (sizing.MeshTableQ15.lookup): on every node / cell boundary and on the
crease diagonals of the shipped meshes, on random Q15 inputs, and on a synthetic mesh that takes
the paths the shipped ones do not (non-power-of-two widths, cells narrower than 256 counts,
multi-step scans, a 3-bit and a 10-bit map, corner differences beyond int16)."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from fuzzygen import sizing
from fuzzygen.targets import avr, build, golden

pytestmark = pytest.mark.skipif(not avr.available(), reason="simavr / avr-gcc not installed (make test installs them)")

# Held-out random inputs: seeds fixed before the assembly was measured, used nowhere else.
RANDOM_SEED = 20261221
SYNTH_SEED = 1313
# Held-out for the call-clobbered lookup body (fixed before that body was written, used nowhere else)
HELDOUT_SEED = 13250213
# The short-width paths (shift 7 / 8) on both axes: fixed before those paths were written
SHORT_SEED = 20261222
# The cells probed for the counted cycles (fixed before the probes were run)
CYCLES_SEED = 5
# The counted cycles of every axis kind on synthetic axes (fixed before the per-kind counts were measured)
KINDS_SEED = 20261223


@pytest.fixture(scope="module")
def g():
    return golden.load()


def _meshes(g):
    return [(k, g.q15[s]) for k, s in enumerate(g.surfaces) if isinstance(g.q15[s], sizing.MeshTableQ15)]


def _axis_points(ax: sizing.Q15Axis) -> np.ndarray:
    """Q15 inputs on both sides of every interval start, the axis ends and every bucket edge."""
    st = ax.start.astype(np.int64)
    edges = np.arange(1 << ax.mbits, dtype=np.int64) << (16 - ax.mbits)
    u = np.concatenate([st, st - 1, st + 1, edges, edges - 1, [0, 65535]])
    return np.unique(np.clip(u, 0, 65535)) - 32768


def _boundary_probes(k: int, m: sizing.MeshTableQ15, rng) -> list[tuple[int, int, int]]:
    xs, ys = _axis_points(m.x), _axis_points(m.y)
    out = [(k, int(x), int(rng.choice(ys))) for x in xs] + [(k, int(rng.choice(xs)), int(y)) for y in ys]
    # the crease diagonals of random cells: s = t and s + t = 1, and one count either side
    sx = np.append(m.x.start.astype(np.int64), 65536)
    sy = np.append(m.y.start.astype(np.int64), 65536)
    for _ in range(200):
        i, j = int(rng.integers(0, sx.size - 1)), int(rng.integers(0, sy.size - 1))
        f = float(rng.random())
        x = sx[i] + int(f * (sx[i + 1] - sx[i]))
        for y in (sy[j] + int(f * (sy[j + 1] - sy[j])), sy[j] + int((1.0 - f) * (sy[j + 1] - sy[j]))):
            for dy in (-1, 0, 1):
                out.append((k, int(min(x, 65535)) - 32768, int(np.clip(y + dy, 0, 65535)) - 32768))
    return out


class _Lookups:
    def __init__(self):
        self.lookups: list[int] = []
        self.elf = None


def _run(g, gen: Path, probes, tables: list[str]) -> _Lookups:
    """The probes in images of <= 4,000 (one int16 array in flash stays under 32 KB), with one
    golden vector (the harness wants one)."""
    out = _Lookups()
    for a in range(0, len(probes), 4000):
        r = avr.run(gen, [g.vectors[0].words()], probes[a:a + 4000], tables)
        out.lookups += r.lookups
        out.elf = r.elf
    return out


def test_shipped_meshes_every_boundary_and_random_inputs(g):
    meshes = _meshes(g)
    assert meshes, "the shipped tables carry meshes"
    rng = np.random.default_rng(RANDOM_SEED)
    probes = []
    for k, m in meshes:
        probes += _boundary_probes(k, m, rng)
        probes += [(k, int(x), int(y)) for x, y in rng.integers(-32768, 32768, size=(400, 2))]
    run = _run(g, g.generated_c, probes, g.surfaces)
    expect = [int(g.q15[g.surfaces[t]].lookup(np.array([x]), np.array([y]))[0]) for t, x, y in probes]
    bad = [(p, r, e) for p, r, e in zip(probes, run.lookups, expect) if r != e]
    assert len(run.lookups) == len(probes)
    assert not bad, bad[:10]
    # lpm reads the low 64 KB: every flash array the assembly reads must lie there
    from fuzzygen.targets import cortexm

    syms = cortexm.Elf.read(run.elf).symbols
    names = [f"{g.surfaces[k]}_{a}" for k, _ in meshes for a in ("xg", "yg", "xm", "ym", "mdata")]
    for n in names:
        assert n in syms, n
        assert syms[n] < 0x10000, n
    for k, m in meshes:
        assert syms[f"{g.surfaces[k]}_mdata"] + 2 * m.data.size <= 0x10000


def test_shipped_meshes_heldout_random_inputs(g):
    """Uniform random Q15 inputs (HELDOUT_SEED), 2,000 per shipped mesh, plus their corners."""
    meshes = _meshes(g)
    rng = np.random.default_rng(HELDOUT_SEED)
    probes = []
    for k, _ in meshes:
        probes += [(k, int(x), int(y)) for x, y in rng.integers(-32768, 32768, size=(2000, 2))]
        probes += [(k, x, y) for x in (-32768, 32767) for y in (-32768, 32767)]
    run = _run(g, g.generated_c, probes, g.surfaces)
    expect = [int(g.q15[g.surfaces[t]].lookup(np.array([x]), np.array([y]))[0]) for t, x, y in probes]
    assert len(run.lookups) == len(probes)
    bad = [(p, r, e) for p, r, e in zip(probes, run.lookups, expect) if r != e]
    assert not bad, bad[:10]


def test_mesh_only_images_leave_out_the_uniform_lookups(g, uniform_controller):
    """Every shipped table is a mesh: the images are built with FZ_Q15_MESH_ONLY and link no
    uniform-grid lookup; a controller with uniform tables gets them back, and its tables refuse
    to compile under the option (so no build reads a uniform table as a mesh)."""
    import subprocess

    from fuzzygen import cbind
    from fuzzygen.targets import build, cortexm

    assert build.mesh_only_flags(g.generated_c) == ("-DFZ_Q15_MESH_ONLY", "-DFZ_MESH_FAST_ONLY")
    run = _run(g, g.generated_c, [(0, 0, 0)], g.surfaces)
    syms = cortexm.Elf.read(run.elf).symbols
    assert "fz_mesh_lookup_q15" in syms and "fz_lookup_q15" in syms
    assert "fz_lookup_q15_c" not in syms
    gu = golden.load(str(uniform_controller))
    assert "-DFZ_Q15_MESH_ONLY" not in build.mesh_only_flags(gu.generated_c)
    ru = avr.run(gu.generated_c, [gu.vectors[0].words()], gu.probes[:50], gu.surfaces)
    assert "fz_lookup_q15_c" in cortexm.Elf.read(ru.elf).symbols
    assert ru.lookups == gu.expected_lookup_q15()[:50]
    fw = cbind.firmware_dir()
    proc = subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DFZ_TABLE_FORMAT=2", "-DFZ_Q15_MESH_ONLY", "-fsyntax-only",
                           f"-I{fw / 'include'}", f"-I{Path(gu.generated_c).parent}", str(gu.generated_c)],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "is a uniform Q15 table: build without FZ_Q15_MESH_ONLY" in proc.stderr


def _axis_of(u: np.ndarray, mbits: int) -> sizing.Q15Axis:
    start, width = u[:-1], np.diff(u)
    shift = np.floor(np.log2(width)).astype(np.int64)
    recip = np.floor(2.0 ** (shift + 15) / width + 0.5).astype(np.int64)
    edges = np.arange(1 << mbits, dtype=np.int64) << (16 - mbits)
    m = np.searchsorted(start, edges, side="right") - 1
    return sizing.Q15Axis(start.astype(np.uint16), recip.astype(np.uint16), shift.astype(np.uint8),
                          m.astype(np.uint16), mbits)


def _synthetic_axis(rng, n_int: int, mbits: int) -> sizing.Q15Axis:
    """Random interval starts: widths from 3 counts to several thousand, none a power of two
    by construction except by chance (maps with scan steps: not for the assembly)."""
    w = rng.choice([3, 5, 77, 200, 255, 300, 1000, 1500, 3001, 5000], size=n_int).astype(np.float64)
    w *= 65536.0 / w.sum()
    u = np.concatenate([[0], np.cumsum(np.maximum(np.round(w), 3))]).astype(np.int64)
    u = np.minimum(u, 65536 - 3 * (n_int - np.arange(n_int + 1)))  # strictly increasing, ends at 65536
    u[-1] = 65536
    assert np.all(np.diff(u) > 0)
    return _axis_of(u, mbits)


def _grid_axis(rng, n_int: int, mbits: int) -> sizing.Q15Axis:
    """Random widths that are multiples of the bucket (every breakpoint a bucket edge: the
    assembly's maps), powers of two and not, some under 256 counts."""
    q = 1 << (16 - mbits)
    k = np.ones(n_int, dtype=np.int64)
    extra = rng.choice(n_int, size=65536 // q - n_int, p=rng.dirichlet(np.full(n_int, 0.3)))
    np.add.at(k, extra, 1)
    u = np.concatenate([[0], np.cumsum(k)]) * q
    return _axis_of(u.astype(np.int64), mbits)


def _render(text: str, sym: str, ax: sizing.Q15Axis, ay: sizing.Q15Axis, diag: np.ndarray, data: np.ndarray) -> str:
    """text with the Q15 mesh sym_mesh replaced: the arrays and struct fuzzygen would write."""
    from types import SimpleNamespace

    from fuzzygen import codegen, meshgen

    ny, nx = data.shape
    view = meshgen._q15_mesh_view(SimpleNamespace(diag=diag.astype(np.uint8), order=1, shape=(nx, ny)), ax, ay, None)
    bits = np.packbits(diag.astype(np.uint8).ravel(), bitorder="little")
    view.update({"diag_n": bits.size, "diag": codegen._rows([str(int(b)) for b in bits], 16), "count": data.size,
                 "data": codegen._rows([str(int(v)) for v in data.ravel()], 12)})
    arrays = codegen._env().from_string('{% from "mesh_q15.j2" import q15_arrays %}{{ q15_arrays(m, sym, "mdata") }}'
                                        ).render(m=view, sym=sym)
    a = text.index(f"static const fz_mesh_seg_q15_t {sym}_xg[")
    head = re.compile(r"static const fz_mesh_q15_t " + re.escape(sym) + r"_mesh = \{\s*\d+u, \d+u, \d+u,\s*[^\n]*\n"
                      r"\s*\d+u, \d+u, \d+u, \d+u, \d+u,(?P<mid>.*?),\s*\w+\s*\};", re.S)
    mm = head.search(text, a)
    assert mm is not None
    xm = f"{sym}_xm" if view["x_map_n"] else "0"
    ym = f"{sym}_ym" if view["y_map_n"] else "0"
    # the generator's #error for a mesh without the fast flag (the build then keeps the portable C)
    mark = ('#if defined(FZ_MESH_FAST_ONLY)\n#error "synthetic is a Q15 mesh without the fast flag: '
            'build without FZ_MESH_FAST_ONLY"\n#endif\n') if view["fast"] == 0 else ""
    struct = mark + (f"static const fz_mesh_q15_t {sym}_mesh = {{\n    {view['fast']}u, {view['x_mmul']}u, {view['y_mmul']}u,\n"
              f"    {xm}, {sym}_xg, {ym}, {sym}_yg, {sym}_mdata,\n"
              f"    {nx}u, {ny}u, {ax.mbits}u, {ay.mbits}u, 1u,{mm.group('mid')},\n"
              f"    {sym + '_diag' if view['diag_stored'] else '0'}\n}};")
    return text[:a] + arrays + "\n" + struct + text[mm.end():], view


def _synthetic_run(g, tmp_path, ax_x, ax_y, diag, rng, extra=()):
    k, m = _meshes(g)[0]
    sym = g.surfaces[k]
    ny, nx = m.data.shape
    assert ax_x.start.size == nx - 1 and ax_y.start.size == ny - 1
    data = rng.integers(-32768, 32768, size=(ny, nx))
    data[::2, ::2] = 32767          # a checkerboard of extremes: differences beyond int16
    data[1::2, 1::2] = -32768
    synth = dataclasses.replace(m, x=ax_x, y=ax_y, diag=diag, data=data.astype(np.int16))
    src = Path(g.generated_c).parent
    for f in src.glob(f"{g.prefix}_*"):
        shutil.copy(f, tmp_path / f.name)
    p = tmp_path / Path(g.generated_c).name
    text, view = _render(p.read_text(), sym, ax_x, ax_y, diag, data)
    p.write_text(text)
    assert int(np.max(np.abs(np.diff(data.astype(np.int64), axis=1)))) > 32767
    sx = np.append(ax_x.start.astype(np.int64), 65536)
    probes = _boundary_probes(k, synth, rng)
    probes += [(k, int(x), int(y)) for x, y in rng.integers(-32768, 32768, size=(1500, 2))]
    # inside the narrowest cells (shift < 8)
    for i in np.flatnonzero(np.diff(sx) < 256)[:40]:
        for _ in range(5):
            probes.append((k, int(rng.integers(sx[i], sx[i + 1])) - 32768, int(rng.integers(0, 65536)) - 32768))
    probes += [(k, int(x), int(y)) for x, y in extra]
    run = _run(g, p, probes, g.surfaces)
    expect = [int(synth.lookup(np.array([x]), np.array([y]))[0]) for _, x, y in probes]
    bad = [(pr, r, e) for pr, r, e in zip(probes, run.lookups, expect) if r != e]
    assert len(run.lookups) == len(probes)
    assert not bad, bad[:10]
    return view


def test_synthetic_mesh_assembly_paths(g, tmp_path):
    """The first mesh with new axes the assembly takes (a 10-bit and a 3-bit map, widths that are
    not powers of two, cells under 256 counts), random separable diagonals, 17-bit differences."""
    k, m = _meshes(g)[0]
    ny, nx = m.data.shape
    rng = np.random.default_rng(SYNTH_SEED)
    ax_x = _grid_axis(rng, nx - 1, 10)
    ax_y = _grid_axis(rng, ny - 1, 3 if ny - 1 <= 8 else 6)
    hx, hy = rng.random(nx - 1) < 0.5, rng.random(ny - 1) < 0.5
    diag = hx[None, :] != hy[:, None]
    assert np.any(ax_x.recip != 32768) and np.any(ax_x.shift < 8) and np.any(ax_y.recip != 32768)
    view = _synthetic_run(g, tmp_path, ax_x, ax_y, diag, rng)
    assert view["fast"] == 0x81, "the assembly must take this mesh"


def test_synthetic_mesh_c_fallback(g, tmp_path):
    """Maps with scan steps and a diagonal bitmap that is not separable: the assembly hands the
    mesh to the C, which must agree too."""
    k, m = _meshes(g)[0]
    ny, nx = m.data.shape
    rng = np.random.default_rng(SYNTH_SEED + 1)
    ax_x, ax_y = _synthetic_axis(rng, nx - 1, 10), _synthetic_axis(rng, ny - 1, 3)
    diag = rng.random((ny - 1, nx - 1)) < 0.5
    assert sizing.diag_halves(diag) is None
    view = _synthetic_run(g, tmp_path, ax_x, ax_y, diag, rng)
    assert view["fast"] == 0
    assert build.mesh_only_flags(tmp_path / Path(g.generated_c).name) == ("-DFZ_Q15_MESH_ONLY",)


def test_fast_only_images_leave_out_the_portable_mesh_lookup(g, tmp_path):
    """Every shipped mesh is fast: the AVR image is built with FZ_MESH_FAST_ONLY and its
    fz_mesh_lookup_q15_c is the 6-byte stub (the portable C is about 1.4 KB); tables holding a
    mesh without the fast flag refuse to compile under the option."""
    import subprocess

    from fuzzygen import cbind
    from fuzzygen.targets import cortexm

    run = _run(g, g.generated_c, [(0, 0, 0)], g.surfaces)
    elf = cortexm.Elf.read(run.elf)
    assert "fz_mesh_lookup_q15_c" in elf.symbols
    nm = subprocess.run(["avr-nm", "-S", str(run.elf)], capture_output=True, text=True, check=True).stdout
    size = {ln.split()[3]: int(ln.split()[1], 16) for ln in nm.splitlines() if len(ln.split()) == 4}
    assert size["fz_mesh_lookup_q15_c"] <= 8, size["fz_mesh_lookup_q15_c"]
    k, m = _meshes(g)[0]
    ny, nx = m.data.shape
    rng = np.random.default_rng(SYNTH_SEED + 1)
    diag = rng.random((ny - 1, nx - 1)) < 0.5
    src = Path(g.generated_c).parent
    for f in src.glob(f"{g.prefix}_*"):
        shutil.copy(f, tmp_path / f.name)
    p = tmp_path / Path(g.generated_c).name
    text, view = _render(p.read_text(), g.surfaces[k], _synthetic_axis(rng, nx - 1, 10),
                         _synthetic_axis(rng, ny - 1, 3), diag, m.data)
    assert view["fast"] == 0
    p.write_text(text)
    fw = cbind.firmware_dir()
    proc = subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DFZ_TABLE_FORMAT=2", "-DFZ_MESH_FAST_ONLY", "-fsyntax-only",
                           f"-I{fw / 'include'}", f"-I{tmp_path}", str(p)], capture_output=True, text=True)
    assert proc.returncode != 0 and "without the fast flag: build without FZ_MESH_FAST_ONLY" in proc.stderr


def _short_axis(rng, n_int: int, mbits: int) -> sizing.Q15Axis:
    """A fast axis (every breakpoint a bucket edge) whose intervals are mostly 129 .. 511 counts
    wide (the assembly's shift-7 and shift-8 paths), the rest wide and of any width."""
    q = 1 << (16 - mbits)
    n_short = (2 * n_int) // 3
    short = rng.choice([c for c in range(129, 512) if c % q == 0 and c & (c - 1)], size=n_short)
    rest = 65536 - int(short.sum())
    k = np.ones(n_int - n_short, dtype=np.int64)
    extra = rng.choice(k.size, size=rest // q - k.size, p=rng.dirichlet(np.full(k.size, 0.5)))
    np.add.at(k, extra, 1)
    w = np.concatenate([short, k * q])
    rng.shuffle(w)
    return _axis_of(np.concatenate([[0], np.cumsum(w)]).astype(np.int64), mbits)


def test_synthetic_mesh_short_widths(g, tmp_path):
    """Widths of shift 7 (129 .. 255 counts) and 8 (257 .. 511), which the assembly turns into a
    fraction with two multiplies, on both axes (10-bit maps): every d of two cells of each kind
    per axis, besides the probes of the other synthetic meshes."""
    k, m = _meshes(g)[0]
    ny, nx = m.data.shape
    rng = np.random.default_rng(SHORT_SEED)
    ax_x, ax_y = _short_axis(rng, nx - 1, 10), _short_axis(rng, ny - 1, 10)
    for a in (ax_x, ax_y):
        odd = a.recip != 32768
        assert np.any(odd & (a.shift == 7)) and np.any(odd & (a.shift == 8))
    hx, hy = rng.random(nx - 1) < 0.5, rng.random(ny - 1) < 0.5
    diag = hx[None, :] != hy[:, None]
    extra = []
    for a, axis in ((ax_x, 0), (ax_y, 1)):
        st = np.append(a.start.astype(np.int64), 65536)
        for sh in (7, 8):   # every d of two such cells per axis, the other input random
            for i in np.flatnonzero((a.recip != 32768) & (a.shift == sh))[:2]:
                u = np.arange(st[i], st[i + 1]) - 32768
                o = rng.integers(-32768, 32768, size=u.size)
                extra += list(zip(u, o) if axis == 0 else zip(o, u))
    view = _synthetic_run(g, tmp_path, ax_x, ax_y, diag, rng, extra)
    assert view["fast"] == 0x83, "the assembly must take this mesh"


def test_counted_cycles_bound_every_lookup(g):
    """sizing.avr_lookup_cycles (the sizer's cycle model, the counts in fz_mesh_avr.S) is not
    exceeded on any of 4,680 probes per shipped mesh at 1 %, 30 %, 60 % and 99 % of every error
    interval, in random rate cells on both triangles (simavr cycles, call overhead removed)."""
    rng = np.random.default_rng(CYCLES_SEED)
    probes = []
    for k, m in _meshes(g):
        sx = np.append(m.x.start.astype(np.int64), 65536)
        sy = np.append(m.y.start.astype(np.int64), 65536)
        for i in range(sx.size - 1):
            for f in (0.99, 0.6, 0.3, 0.01):
                x = int(sx[i] + f * (sx[i + 1] - sx[i]))
                for j in rng.integers(0, sy.size - 1, 6):
                    for gy in (0.02, 0.98, 0.5):
                        probes.append((k, x - 32768, int(sy[j] + gy * (sy[j + 1] - sy[j])) - 32768))
    cycles: dict[int, list[int]] = {}
    for a in range(0, len(probes), 4000):
        r = avr.run(g.generated_c, [g.vectors[0].words()], probes[a:a + 4000], g.surfaces)
        assert len(r.cycles_lookup) == len(probes[a:a + 4000])
        for (k, _, _), c in zip(probes[a:a + 4000], r.cycles_lookup):
            cycles.setdefault(k, []).append(c)
    for k, m in _meshes(g):
        counted = sizing.avr_lookup_cycles(m.x, m.y)
        assert max(cycles[k]) <= counted, (g.surfaces[k], max(cycles[k]), counted)


def test_counted_cycles_bound_every_axis_kind(g, tmp_path):
    """sizing.avr_lookup_cycles per axis kind (maps of <= 8 bits with widths that are powers of
    two and not, wider maps with powers of two, shift 7, shift 8 and other widths, on either axis)
    bounds the simavr cycles of the shipped distance axes and of synthetic fast meshes on the first
    shipped mesh's corner values (no difference beyond int16, which the count leaves out), every
    result bit-exact; and the bound is reached within 6 cycles (fz_lookup_q15 enters one cycle
    after the C ABI's count), so it is no loose guess."""
    k, m = _meshes(g)[0]
    ny, nx = m.data.shape
    rng = np.random.default_rng(KINDS_SEED)
    assert int(np.max(np.abs(np.diff(m.data.astype(np.int64), axis=1)))) <= 32767
    assert int(np.max(np.abs(np.diff(m.data.astype(np.int64), axis=0)))) <= 32767
    # the shipped distance axes (wide error axis: shift 7 and 8 and powers of two; narrow rate axis),
    # and a wide axis of those kinds alone second: its 44 intervals with four pairs of equal
    # power-of-two neighbours merged, after 44 power-of-two widths of 1 to 4 KB
    assert (nx, ny) == (m.x.start.size + 1, m.y.start.size + 1) and m.x.mbits > 8
    st = np.append(m.x.start.astype(np.int64), 65536)
    w = np.diff(st)
    pairs = [i for i in range(w.size - 1) if w[i] == w[i + 1] and w[i] & (w[i] - 1) == 0][::2][:4]
    assert len(pairs) == 4 and all(b - a >= 2 for a, b in zip(pairs, pairs[1:]))
    wide_y = _axis_of(np.delete(st, [i + 1 for i in pairs]), m.x.mbits) if ny - 1 == w.size - 4 else None
    pow2_x = _axis_of(np.concatenate([[0], np.cumsum(rng.permutation([1024] * 32 + [2048] * 8 + [4096] * 4))]), 7)
    cases = [(m.x, m.y)] + ([(pow2_x, wide_y)] if wide_y is not None else []) + [
             (_grid_axis(rng, nx - 1, 8), _grid_axis(rng, ny - 1, 6)),     # narrow, odd widths on both
             (_short_axis(rng, nx - 1, 10), _grid_axis(rng, ny - 1, 7)),   # wide shift 7 / 8 first
             (_grid_axis(rng, nx - 1, 7), _short_axis(rng, ny - 1, 10)),   # and second
             (_grid_axis(rng, nx - 1, 10), _grid_axis(rng, ny - 1, 9))]    # wide, any width on both
    for ax_x, ax_y in cases:
        hx, hy = rng.random(nx - 1) < 0.5, rng.random(ny - 1) < 0.5
        diag = hx[None, :] != hy[:, None]
        synth = dataclasses.replace(m, x=ax_x, y=ax_y, diag=diag)
        src = Path(g.generated_c).parent
        for f in src.glob(f"{g.prefix}_*"):
            shutil.copy(f, tmp_path / f.name)
        p = tmp_path / Path(g.generated_c).name
        text, view = _render(p.read_text(), g.surfaces[k], ax_x, ax_y, diag, m.data)
        assert view["fast"] & 0x80
        p.write_text(text)
        sx = np.append(ax_x.start.astype(np.int64), 65536)
        sy = np.append(ax_y.start.astype(np.int64), 65536)
        probes = []
        for i in range(sx.size - 1):      # every x interval in random y cells, both triangles
            for j in rng.integers(0, sy.size - 1, 3):
                for fx, fy in ((0.99, 0.02), (0.02, 0.98), (0.6, 0.5), (0.3, 0.6)):
                    probes.append((k, int(sx[i] + fx * (sx[i + 1] - sx[i])) - 32768,
                                   int(sy[j] + fy * (sy[j + 1] - sy[j])) - 32768))
        for j in range(sy.size - 1):      # and every y interval
            for i in rng.integers(0, sx.size - 1, 3):
                for fx, fy in ((0.99, 0.02), (0.02, 0.98)):
                    probes.append((k, int(sx[i] + fx * (sx[i + 1] - sx[i])) - 32768,
                                   int(sy[j] + fy * (sy[j + 1] - sy[j])) - 32768))
        r = avr.run(p, [g.vectors[0].words()], probes, g.surfaces)
        expect = [int(synth.lookup(np.array([x]), np.array([y]))[0]) for _, x, y in probes]
        assert r.lookups == expect
        counted = sizing.avr_lookup_cycles(ax_x, ax_y)
        assert counted - 6 <= max(r.cycles_lookup) <= counted, (counted, max(r.cycles_lookup))


def test_fraction_never_needs_the_clamp():
    """fz_mesh_avr.S leaves out the C's min(s, 32768): for every width 2 .. 65536 the largest
    d = width - 1 gives (d * recip) >> shift <= 32768, and recip < 32768 unless the width is a
    power of two (so d' * recip < 2^31). (Width 65536, shift 16, is stored as recip 16384 with
    pmul 1: sizing.Q15Axis.recip_c.)"""
    w = np.arange(2, 65536, dtype=np.int64)
    sh = np.floor(np.log2(w)).astype(np.int64)
    r = np.floor(2.0 ** (sh + 15) / w + 0.5).astype(np.int64)
    assert int(np.max(((w - 1) * r) >> sh)) <= 32768
    pow2 = (w & (w - 1)) == 0
    assert np.all(r[pow2] == 32768) and np.all(r[~pow2] < 32768)
    assert np.all((w - 1) << (15 - sh) < 65536)


def test_avr_images_leave_out_the_quadratic_lookups_only_without_order2_meshes(tmp_path):
    """fuzzygen.targets.build passes FZ_MESH_ORDER1_ONLY to its AVR images as the Makefile does:
    when no generated table writes the order-2 mesh's #error mark (the shipped tables write none),
    and not when one does (that table's #error would stop the build)."""
    from conftest import ROOT

    shipped = ROOT / "firmware" / "generated" / "openrov_tables.c"
    assert build.ORDER2_MESH_MARK not in shipped.read_text()
    assert build.order1_flags(shipped) == ("-DFZ_MESH_ORDER1_ONLY",)
    quad = tmp_path / "quad_tables.c"
    quad.write_text(f'#if defined(FZ_MESH_ORDER1_ONLY)\n#error "q.y is an order-2 mesh: {build.ORDER2_MESH_MARK}"\n#endif\n')
    assert build.order1_flags(quad) == ()
    assert f"'{build.ORDER2_MESH_MARK}'" in (ROOT / "Makefile").read_text()   # the Makefile's own test
