"""Controllers of 1, 3 and 4 inputs: model, scikit-fuzzy reference, and the C multilinear lookups
(firmware/src/fz_ndtable.c, through cffi) against their Python mirrors and scikit-fuzzy.

Held out (tests/data/heldout, written before the code): washer4.fis (4 inputs), tipper3.fis
(3 inputs), blender1.yaml (1 input); dryer3.yaml (3 inputs) as written does not load (its term
'off' is the YAML 1.1 boolean false), so it is also run with the term quoted. Held out for the
N-D bounds and breakpoint-aligned axes (tests/data/heldout_nd, chosen before that code): kiln4.yaml
(4 inputs), still3.yaml (3 inputs).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli

from fuzzygen import interop, model, ndtable, reference
from fuzzygen.errors import FuzzygenError
from fuzzygen.sampling import Q15_ONE

ROOT = Path(__file__).resolve().parent.parent
HELDOUT = Path(__file__).resolve().parent / "data" / "heldout"


def heldout(name: str) -> model.Controller:
    if name.endswith(".fis"):
        text, _ = interop.import_file(HELDOUT / name)
        system = model.loads_system(text, name)
    elif name == "dryer3.yaml":
        text = (HELDOUT / name).read_text().replace("          off:", '          "off":').replace(
            "{power: off}", '{power: "off"}')
        system = model.loads_system(text, name)
    else:
        system = model.load_system(HELDOUT / name)
    (c,) = system.controllers.values()
    return c


CASES = [("blender1.yaml", 1), ("tipper3.fis", 3), ("dryer3.yaml", 3), ("washer4.fis", 4)]


def test_dryer3_as_written_is_a_clear_error():
    with pytest.raises(FuzzygenError, match="dryer3.yaml:31: error: .*mapping keys must be plain names"):
        model.load_system(HELDOUT / "dryer3.yaml")


@pytest.mark.parametrize("name, dims", CASES)
def test_evaluator_matches_scikit_fuzzy(name, dims):
    c = heldout(name)
    assert c.dims == dims and not c.roles_given
    check = ndtable.check_set(c, n=600)
    inputs = {v.name: x for v, x in zip(c.inputs, check)}
    want = reference.evaluate_at(c, inputs)          # scikit-fuzzy
    got = reference.evaluate_fast_at(c, inputs)
    for o in c.outputs:
        assert np.max(np.abs(got[o.name] - want[o.name])) <= 1e-9 * (o.universe.max - o.universe.min)


HELDOUT_ND = Path(__file__).resolve().parent / "data" / "heldout_nd"

#: seed of the random points the C lookups are checked on against scikit-fuzzy
SEED = 1616


def _bounded_case(c, n=2000):
    grid = ndtable.NdGrid.of(c)
    tabs = ndtable.sample(c, grid)
    f32 = {k: v.astype(np.float32) for k, v in tabs.items()}
    q15 = {o.name: ndtable.table_q15(tabs[o.name], o) for o in c.outputs}
    bnds = ndtable.bounds(c, grid, f32, q15)
    rng = np.random.default_rng(SEED)
    x = [rng.uniform(v.universe.min, v.universe.max, n) for v in c.inputs]
    truth = reference.evaluate_at(c, {v.name: xi for v, xi in zip(c.inputs, x)})     # scikit-fuzzy
    return grid, tabs, bnds, x, truth


def _check_c_against_bound(c):
    grid, tabs, bnds, x, truth = _bounded_case(c)
    for o in c.outputs:
        t = tabs[o.name]
        assert t.shape == grid.shape
        ct = ndtable.CTable(c, t, o, grid)
        b32, b15 = bnds[o.name]
        # float32: C vs the exact multilinear value of the same float32 table on its float32 nodes
        x32 = [xi.astype(np.float32) for xi in x]
        c32 = ct.f32(x32).astype(np.float64)
        py = ndtable.lookup(t.astype(np.float32), grid.nodes_f32(), x32)
        assert np.max(np.abs(c32 - py)) <= ndtable.f32_rho(t.astype(np.float32), grid)
        # Q15: C bit-exact with its mirror
        q = ndtable.inputs_q15(c, x)
        tq = ndtable.table_q15(t, o)
        cq = ct.q15(q)
        assert np.array_equal(cq, ndtable.lookup_q15(tq, grid.q15_axes(), q))
        # against scikit-fuzzy: within the bound the header states (over the whole input box)
        assert np.max(np.abs(c32 - truth[o.name])) <= b32.value
        off, lsb = ndtable.q15_map(o)
        cq_units = np.float32(off) + cq.astype(np.float32) * np.float32(lsb)
        assert np.max(np.abs(cq_units - truth[o.name])) <= b15.value
        # the bound is not vacuous where the surface is continuous: within the trivial |B - f| <= range
        assert b15.value <= (o.universe.max - o.universe.min) + b15.rho


@pytest.mark.parametrize("name, dims", CASES)
def test_c_lookups_against_mirrors_and_scikit_fuzzy(name, dims):
    _check_c_against_bound(heldout(name))


@pytest.mark.parametrize("name", ["still3.yaml", "kiln4.yaml"])
def test_held_out_nd_controllers_within_their_bounds(name):
    """tests/data/heldout_nd: chosen before the N-D bound and axes, not tuned on."""
    (c,) = model.load_system(HELDOUT_ND / name).controllers.values()
    _check_c_against_bound(c)


def test_every_breakpoint_is_a_node():
    for name, _ in CASES:
        c = heldout(name)
        grid = ndtable.NdGrid.of(c)
        for v, counts in zip(c.inputs, grid.counts):
            lo, hi = v.universe.min, v.universe.max
            for t in v.terms:
                for bp in t.mf.breakpoints():
                    if lo < bp < hi:
                        # within half a count of the Q15 axis: the nearest count is a node
                        k = np.floor((bp - lo) / (hi - lo) * ndtable.COUNTS + 0.5)
                        assert k in counts, (name, v.name, bp)
            assert counts[0] == 0 and counts[-1] == ndtable.COUNTS
            assert np.max(np.diff(counts)) <= ndtable.COUNTS / (c.table.points[0] - 1) + 1


def test_bound_search_covers_a_hidden_peak():
    """A 3-D error with one narrow bump between grid lines: the search's bound covers its height."""
    from fuzzygen import bound

    axes = [np.linspace(0, 1, 5)] * 3
    peak = np.array([0.61, 0.37, 0.52])

    def err(p):
        r2 = sum((pi - c) ** 2 for pi, c in zip(p, peak))
        return 0.01 + np.exp(-r2 / 0.01)

    b = bound.search_nd(axes, err, lambda p: np.zeros_like(p[0]), max_depth=8)
    assert b.value >= 1.0 and b.found > 0.95


def test_nan_and_out_of_range_inputs():
    c = heldout("washer4.fis")
    g = ndtable.NdGrid.of(c, (5, 5, 5, 5))
    t = ndtable.sample(c, g)["minutes"]
    ct = ndtable.CTable(c, t, c.output("minutes"), g)
    x = [np.array([np.nan, -1e9, 1e9]), np.array([50.0, -np.inf, np.inf]), np.array([4.0, 4.0, 4.0]),
         np.array([5.0, 5.0, 5.0])]
    got = ct.f32(x)
    assert got[0] == 0.0
    lo = [v.universe.min for v in c.inputs]
    assert got[1] == pytest.approx(ndtable.lookup(t, g.nodes(), [np.array([lo[0]]), np.array([lo[1]]),
                                                                 np.array([4.0]), np.array([5.0])])[0], rel=1e-6)


@pytest.mark.parametrize("cc", ["gcc", "arm-none-eabi-gcc", "avr-gcc"])
def test_c_unit_compiles_with_the_makefile_warnings(cc, tmp_path):
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow",
             "-Wdouble-promotion", "-Wfloat-equal", "-Wcast-align", "-Os"]
    arch = {"gcc": [], "arm-none-eabi-gcc": ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"],
            "avr-gcc": ["-mmcu=atmega2560"]}[cc]
    p = subprocess.run([cc, *flags, *arch, f"-I{ROOT / 'firmware' / 'include'}", "-c",
                        str(ROOT / "firmware" / "src" / "fz_ndtable.c"), "-o", str(tmp_path / "nd.o")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_nd_model_errors():
    base = (HELDOUT / "blender1.yaml").read_text()
    with pytest.raises(FuzzygenError, match="roles .* belong to FPD controllers"):
        model.loads_system(base.replace("      thickness:\n", "      thickness:\n        role: error\n"), "b.yaml")
    with pytest.raises(FuzzygenError, match="needs 2\\^k \\+ 1 points per axis"):
        model.loads_system(base + "    table: {points: 100}\n", "b.yaml")
    s = model.loads_system(base + "    table: {points: [33], dtype: [q15]}\n", "b.yaml")
    assert s.controllers["speed"].table.points == (33,)


@pytest.mark.parametrize("cmd", ["lint", "plot"])
def test_lint_and_plot_run_on_nd_controllers(cmd, tmp_path):
    """(they refused N-input controllers once; tests/test_nd_cli.py checks what they do on them)"""
    args = [cmd, str(HELDOUT / "blender1.yaml")] + (["-o", str(tmp_path)] if cmd == "plot" else [])
    p = run_cli(*args)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert ("FZL018" in p.stdout) if cmd == "lint" else (tmp_path / "blender_speed_surfaces.png").exists()


def test_generate_writes_nd_tables_that_compile_and_regenerate_identically(tmp_path):
    y = tmp_path / "washer.yaml"
    p = run_cli("import", str(HELDOUT / "washer4.fis"), "-o", str(y))
    assert p.returncode == 0, p.stderr
    out = tmp_path / "gen"
    p = run_cli("generate", str(y), "-o", str(out))
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    c = model.load_system(y).controllers["washer"]
    g = ndtable.NdGrid.of(c)
    assert f"washer.minutes: {'x'.join(map(str, g.sizes))} table, max error (bound over the input box) float32" in p.stdout
    h = (out / "washer_nd.h").read_text()
    ((b32, b15),) = ndtable.table_bounds(c, g).values()
    assert f"max error (bound over the input box) float32 {b32.value:.3g} (" in h
    assert f"{g.bytes(4)} bytes as float32, {g.bytes(2)} as Q15" in h
    p = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow",
                        "-Wdouble-promotion", "-Wfloat-equal", "-Wcast-align", f"-I{ROOT / 'firmware' / 'include'}",
                        f"-I{out}", "-c", str(out / "washer_nd.c"), "-o", str(tmp_path / "w.o")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    p = run_cli("generate", str(y), "-o", str(out), "--check")
    assert p.returncode == 0, p.stderr


def _held_out_files(tmp_path) -> list[Path]:
    files = [HELDOUT / n for n in ("greenhouse.yaml", "dryer3.yaml", "blender1.yaml")]
    for n in ("washer4.fis", "tipper3.fis", "quirks.fis"):
        y = tmp_path / (n[:-4] + ".yaml")
        text, _ = interop.import_file(HELDOUT / n)
        y.write_text(text)
        files.append(y)
    return files


@pytest.mark.slow   # every held-out file through every command: a sweep (~30 s); CI runs it
@pytest.mark.parametrize("cmd", ["generate", "lint", "plot", "export"])
def test_no_traceback_from_any_command_on_the_held_out_files(cmd, tmp_path):
    for f in _held_out_files(tmp_path):
        if cmd == "plot" and f.name not in ("greenhouse.yaml", "blender1.yaml"):
            continue          # plotting is slow; one two-input and one N-input file
        args = {"generate": ["generate", str(f), "-o", str(tmp_path / "g"), "-q"],
                "lint": ["lint", str(f)], "plot": ["plot", str(f), "-o", str(tmp_path / "p")],
                "export": ["export", str(f), "--to", "fis", "-o", str(tmp_path / "x.fis")]}[cmd]
        p = run_cli(*args)
        assert "Traceback" not in p.stderr, (f, p.stderr)
        assert p.returncode in (0, 1, 2, 3), (f, p.returncode)   # 3: findings / goal not met
        if p.returncode == 1:
            assert f"{f}:" in p.stderr, (f, p.stderr)


def test_q15_offset_keeps_resolution_on_any_range():
    """An output on [100000, 100025]: the zero point in the middle keeps 16 bits (1 LSB = range / 65536)."""
    text = (HELDOUT / "blender1.yaml").read_text().replace(
        "universe: {min: 0.0, max: 1.0, points: 101}", "universe: {min: 100000.0, max: 100025.0, points: 101}").replace(
        "params: [0.0, 0.0, 0.5]", "params: [100000.0, 100000.0, 100012.5]").replace(
        "params: [0.3, 1.0, 1.0]", "params: [100007.5, 100025.0, 100025.0]")
    c = model.loads_system(text, "far.yaml").controllers["speed"]
    o = c.output("rpm")
    off, lsb = ndtable.q15_map(o)
    assert off == 100012.5 and lsb == pytest.approx(25 / 65536, rel=1e-6)
    t = ndtable.sample(c)["rpm"]
    back = np.float32(off) + ndtable.table_q15(t, o).astype(np.float32) * np.float32(lsb)
    # quantisation of the table: 1/2 LSB plus the float32 rounding of offset + q * lsb near 1e5 (2^-7 / 2)
    assert np.max(np.abs(back - t)) <= lsb / 2 + 2.0 ** -8
    # scaling by max |edge| (the two-input tables') would give 1 LSB = 100025 / 32768 = 3.05, 12 % of the range
    assert lsb < 1e-3 * (100025.0 / 32768)


SMOOTH3 = """\
fuzzygen: 1
name: smooth
controllers:
  mix:
    table: {tolerance: {percent: 1.0}, dtype: [q15]}
    inputs:
      a: {scale: 1.0, universe: {min: -1, max: 1, points: 81}, terms: {N: {mf: trimf, params: [-2, -1, 1]}, P: {mf: trimf, params: [-1, 1, 2]}}}
      b: {scale: 1.0, universe: {min: -1, max: 1, points: 81}, terms: {N: {mf: trimf, params: [-2, -1, 1]}, P: {mf: trimf, params: [-1, 1, 2]}}}
      c: {scale: 1.0, universe: {min: 0, max: 4, points: 81}, terms: {L: {mf: trimf, params: [-4, 0, 4]}, H: {mf: trimf, params: [0, 4, 8]}}}
    outputs:
      y:
        scale: 1.0
        universe: {min: -1, max: 1, points: 201}
        terms: {lo: {mf: trimf, params: [-2, -1, 0.2]}, mid: {mf: trimf, params: [-0.8, 0, 0.8]}, hi: {mf: trimf, params: [-0.2, 1, 2]}}
    rules:
      list:
        - {if: {a: N, b: N}, then: {y: lo}}
        - {if: {a: N, b: P}, then: {y: mid}}
        - {if: {a: P, b: N}, then: {y: mid}}
        - {if: {a: P, b: P, c: L}, then: {y: hi}}
        - {if: {a: P, b: P, c: H}, then: {y: mid}}
"""


def test_nd_tables_are_sized_to_the_tolerance(tmp_path):
    """table.tolerance on a controller of 3 inputs: the points per axis are chosen (not the
    default 9), the written table's errors on its check set are within the tolerance, exit 0."""
    y = tmp_path / "smooth.yaml"
    y.write_text(SMOOTH3)
    system = model.load_system(y)
    c = system.controllers["mix"]
    sized = ndtable.size_to_tolerance(system, c)
    assert sized.met and max(sized.worst.values()) <= 1.0
    ((_, b15),) = ndtable.table_bounds(c, ndtable.NdGrid.of(c, sized.points), ("q15",)).values()
    assert b15.value <= 0.01 * 2.0                        # 1 % of the output range [-1, 1], bounded
    coarser = [tuple((n - 1) // 2 + 1 if i == k else n for i, n in enumerate(sized.points))
               for k in range(3) if sized.points[k] > 3]
    # not oversized: halving any axis misses the tolerance
    assert coarser and all(max(b[1].value for b in ndtable.table_bounds(c, ndtable.NdGrid.of(c, p), ("q15",)).values())
                           > 0.01 * 2.0 for p in coarser)
    out = tmp_path / "gen"
    p = run_cli("generate", str(y), "-o", str(out))
    assert p.returncode == 0, p.stderr
    assert f"mix.y: {'x'.join(map(str, sized.points))} table" in p.stdout
    assert f"mix: {'x'.join(map(str, sized.points))} points per axis" in p.stderr
    h = (out / "smooth_nd.h").read_text()
    assert "bounds of |table lookup -" in h


def test_nd_tolerance_not_met_exits_3_with_the_best_table(tmp_path):
    """The 4-input washer asks for 0.5 % of range: its centroid jumps where a rule's strength
    leaves zero (load 3, fabric 4, dirt 90), which no multilinear table within the budget follows:
    exit 3, the figure reached named, the files written."""
    y = tmp_path / "washer.yaml"
    text, _ = interop.import_file(HELDOUT / "washer4.fis")
    text = text.replace('    description: "imported from washer4.fis (MATLAB FIS)"\n',
                        '    description: "imported from washer4.fis (MATLAB FIS)"\n'
                        '    table: {tolerance: {percent: 0.5}}\n', 1)
    assert "tolerance" in text
    y.write_text(text)
    out = tmp_path / "gen"
    p = run_cli("generate", str(y), "-o", str(out))
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr
    assert "tolerance not met within the budget for the N-D tables of: washer (worst error / tolerance" in p.stderr
    assert (out / "washer_nd.h").exists() and (out / "washer_nd.c").exists()
    bad = text.replace("table: {tolerance: {percent: 0.5}}", "table: {tolerance: {percent: 0.5}, budget_bytes: 256}")
    y.write_text(bad)
    p = run_cli("generate", str(y), "-o", str(tmp_path / "g2"))
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert f"{y}:" in p.stderr and "budget_bytes 256 is below the smallest table of 4 inputs" in p.stderr


@pytest.fixture(scope="module")
def smooth3_generated(tmp_path_factory):
    d = tmp_path_factory.mktemp("smooth3")
    y = d / "smooth.yaml"
    y.write_text(SMOOTH3.replace("    table: {tolerance: {percent: 1.0}, dtype: [q15]}\n", ""))
    out = d / "gen"
    p = run_cli("generate", str(y), "-o", str(out), "-q")
    assert p.returncode == 0, p.stderr
    return y, out


def test_verify_confirms_correct_nd_files(smooth3_generated):
    y, out = smooth3_generated
    p = run_cli("verify", str(y), str(out))
    assert p.returncode == 0, p.stderr
    assert "all 2 claims hold" in p.stdout
    import json

    man = json.loads((out / "smooth.json").read_text())["nd_tables"]["mix"]["y"]
    h = (out / "smooth_nd.h").read_text()
    for fmt in ("f32", "q15"):
        claim = float(re.search(rf"#define FZ_SMOOTH_MIX_Y_MAX_ERR_{fmt.upper()} ([0-9.eE+-]+)f", h).group(1))
        assert man[f"bound_{fmt}"]["value"] == pytest.approx(claim, rel=1e-7)
        assert man[f"bound_{fmt}"]["open_boxes"] == 0 and man[f"bound_{fmt}"]["found"] <= claim


def _copy(out, tmp_path):
    import shutil

    dst = tmp_path / "g"
    shutil.copytree(out, dst)
    return dst


def test_verify_fails_on_a_corrupted_nd_table_entry(smooth3_generated, tmp_path):
    y, out = smooth3_generated
    dst = _copy(out, tmp_path)
    c = dst / "smooth_nd.c"
    text = c.read_text()
    start = text.index("static const int16_t fz_smooth_mix_y_q15_data")
    body = text.index("{", start) + 1
    first = text.index(",", body)
    v = int(text[body:first].strip())
    c.write_text(text[:body] + f"\n    {v + 3000 if v < 0 else v - 3000}" + text[first:])
    p = run_cli("verify", str(y), str(dst))
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert "smooth_nd.h:" in p.stderr and "FZ_SMOOTH_MIX_Y_MAX_ERR_Q15" in p.stderr


def test_verify_fails_on_a_lowered_nd_claim(smooth3_generated, tmp_path):
    y, out = smooth3_generated
    dst = _copy(out, tmp_path)
    h = dst / "smooth_nd.h"
    text = h.read_text()
    m = re.search(r"#define FZ_SMOOTH_MIX_Y_MAX_ERR_F32 ([0-9.eE+-]+)f", text)
    claim = float(m.group(1))
    h.write_text(text.replace(m.group(0), f"#define FZ_SMOOTH_MIX_Y_MAX_ERR_F32 {0.8 * claim:.9g}f"))
    p = run_cli("verify", str(y), str(dst))
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert "FZ_SMOOTH_MIX_Y_MAX_ERR_F32: claims" in p.stderr
    assert "smooth.json:1: error: nd_tables.mix.y.bound_f32.value" in p.stderr   # and the manifest differs


def test_verify_fails_when_the_header_and_the_manifest_are_both_lowered(smooth3_generated, tmp_path):
    import json

    y, out = smooth3_generated
    dst = _copy(out, tmp_path)
    h = dst / "smooth_nd.h"
    text = h.read_text()
    m = re.search(r"#define FZ_SMOOTH_MIX_Y_MAX_ERR_Q15 ([0-9.eE+-]+)f", text)
    low = float(np.float32(0.8 * float(m.group(1))))
    h.write_text(text.replace(m.group(0), f"#define FZ_SMOOTH_MIX_Y_MAX_ERR_Q15 {low:.9g}f"))
    man = json.loads((dst / "smooth.json").read_text())
    man["nd_tables"]["mix"]["y"]["bound_q15"]["value"] = low
    (dst / "smooth.json").write_text(json.dumps(man))
    p = run_cli("verify", str(y), str(dst))
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert "FZ_SMOOTH_MIX_Y_MAX_ERR_Q15: claims" in p.stderr and "nd_tables" not in p.stderr
