"""Error-bounded table sizing: the mesh scheme, its C lookup and the report.

The shipped controller is sized once per session (1 µs of ESC pulse, 16 KB per surface,
both formats); the C meshes built from the generated sources are then held, over the dense
check set, to the figure the generator recorded plus the derived float32 / Q15 bounds.
"""

from __future__ import annotations

import numpy as np
import pytest

from fuzzygen import meshgen, model, sampling, sizing
from fuzzygen.errors import FuzzygenError

from conftest import CONTROLLER, UNIFORM_TABLE, uniform_text


@pytest.fixture(scope="module", params=[1, 2], ids=["linear", "quadratic"])
def sized(system, tmp_path_factory, request):
    result = meshgen.size_system(system, tolerance_us=1.0, budget=16384, orders=(request.param,))
    for s in result:
        assert all(d.mesh.order == request.param for d in s.designs.values())
    out = tmp_path_factory.mktemp(f"mesh{request.param}")
    for name, text in meshgen.render(system, result).items():
        (out / name).write_text(text)
    return result, meshgen.load(out / f"{system.name}_mesh.c")


def _slope(mesh):
    v = mesh.values
    sx = np.max(np.abs(np.diff(v, axis=1)) / np.diff(mesh.xb)[None, :])
    sy = np.max(np.abs(np.diff(v, axis=0)) / np.diff(mesh.yb)[:, None])
    return float(sx + sy)


def _check_points(s, mesh):
    e, d = sizing.mesh_check_set(s.controller, mesh)
    # the C takes float32 inputs: measure the reference at exactly those points
    return e.astype(np.float32).astype(float), d.astype(np.float32).astype(float)


def test_recorded_figures_are_consistent(sized):
    result, _ = sized
    assert len(result) == 4
    for s in result:
        for dt, d in s.designs.items():
            assert d.bytes <= s.budget, s.title
            assert d.met == (d.stats.max <= s.tolerance), s.title
            assert d.stats.rms <= d.stats.p999 <= d.stats.max
            # Q15 / float32 rounding on top of the exact mesh stays inside the derived bound
            extra = sizing.q15_slack(d.mesh) if dt == "q15" else sizing.f32_slack(d.mesh) + 1e-7
            assert d.stats.max <= d.stats_exact.max + extra, (s.title, dt)


def test_distance_meets_one_us_in_q15_within_16k(sized):
    result, _ = sized
    d = next(s for s in result if s.title == "distance.T_N1").designs["q15"]
    assert d.met and d.stats.max * d.us_per_unit <= 1.0 and d.bytes <= 16384


def test_quadratic_meets_one_us_in_q15_within_16k_everywhere(sized):
    result, _ = sized
    if result[0].designs["q15"].mesh.order != 2:
        # linear triangles alone need 46.7 KB for depth (docs/tables.md): the quadratic order is
        # what makes every surface fit
        depth = next(s for s in result if s.title == "depth.T_z").designs["q15"]
        assert not depth.met
        return
    for s in result:
        d = s.designs["q15"]
        assert d.met and d.bytes <= 16384, (s.title, d.bytes, d.stats.max * d.us_per_unit)


@pytest.mark.parametrize("dtype", ["q15", "float32"])
@pytest.mark.slow
def test_c_mesh_within_recorded_tolerance(sized, system, dtype):
    result, (ffi, lib) = sized
    for s in result:
        d = s.designs[dtype]
        e, de = _check_points(s, d.mesh)
        truth = sizing.fast_evaluate(s.controller, e, de)[s.output.name]
        got = meshgen.c_eval(ffi, lib, meshgen.symbol_of(system, s, dtype), dtype, e, de)
        # recorded on float64 points; the float32-rounded points move the reference by <= slope x 2^-24
        move = _slope(d.mesh) * 2.0 ** -23
        if dtype == "q15":
            mirror = sizing.mesh_eval_q15(d.mesh, s.controller, e, de)
            assert np.array_equal(got, mirror.astype(np.float32).astype(float)), s.title
            bound = d.stats.max + move + 1e-12
        else:
            bound = d.stats.max + sizing.f32_slack(d.mesh) + move + 1e-12
        err = np.abs(got - truth)
        i = int(np.argmax(err))
        assert err[i] <= bound, f"{s.title} {dtype}: at ({e[i]!r}, {de[i]!r}) C error {err[i]:.4g} > {bound:.4g}"


def test_c_q15_lookup_bit_exact_on_raw_inputs(sized, system):
    result, (ffi, lib) = sized
    rng = np.random.default_rng(3)
    q = np.concatenate([rng.integers(-32768, 32768, 3000), [-32768, -32767, -1, 0, 1, 32766, 32767]])
    qx, qy = np.meshgrid(q[::50], q[::50])
    qx = np.concatenate([q, qx.ravel()])
    qy = np.concatenate([q[::-1], qy.ravel()])
    for s in result:
        m = s.designs["q15"].mesh
        p = getattr(lib, f"fzpy_{meshgen.symbol_of(system, s, 'q15')}")()
        got = np.array([lib.fz_mesh_lookup_q15(p, int(a), int(b)) for a, b in zip(qx, qy)])
        want = sizing.mesh_lookup_q15(sampling.to_q15(m.values, m.span), sizing.q15_axis(m.ex, s.controller.error),
                                      sizing.q15_axis(m.ey, s.controller.rate), m.diag, qx, qy, m.order)
        assert np.array_equal(got, want), s.title


@pytest.mark.parametrize("dtype", ["q15", "float32"])
@pytest.mark.slow
def test_binary_search_equals_coarse_map(sized, system, dtype):
    result, (ffi, lib) = sized
    rng = np.random.default_rng(4)
    s = result[1]
    d = s.designs[dtype]
    x = np.concatenate([rng.uniform(-1.1, 1.1, 4000), d.mesh.xb]).astype(np.float32)
    y = np.concatenate([rng.uniform(-1.1, 1.1, 4000), d.mesh.yb[::-1][:d.mesh.xb.size]
                        if d.mesh.yb.size >= d.mesh.xb.size else rng.uniform(-1, 1, d.mesh.xb.size)]).astype(np.float32)
    ctype = "fz_mesh_q15_t" if dtype == "q15" else "fz_mesh_f32_t"
    p = getattr(lib, f"fzpy_{meshgen.symbol_of(system, s, dtype)}")()
    nomap = ffi.new(f"{ctype} *", p[0])
    nomap.x_map = ffi.NULL
    nomap.y_map = ffi.NULL
    fn = lib.fz_mesh_eval_q15 if dtype == "q15" else lib.fz_mesh_eval_f32
    a = np.array([fn(p, float(u), float(v)) for u, v in zip(x, y)])
    b = np.array([fn(nomap, float(u), float(v)) for u, v in zip(x, y)])
    assert np.array_equal(a, b)


@pytest.mark.parametrize("dtype", ["q15", "float32"])
def test_c_mesh_nan_and_edges(sized, system, dtype):
    result, (ffi, lib) = sized
    s = result[0]
    p = getattr(lib, f"fzpy_{meshgen.symbol_of(system, s, dtype)}")()
    fn = lib.fz_mesh_eval_q15 if dtype == "q15" else lib.fz_mesh_eval_f32
    nan, inf = float("nan"), float("inf")
    for x, y in [(nan, 0.0), (0.0, nan), (nan, nan), (nan, inf)]:
        assert fn(p, x, y) == 0.0
    for v in (-0.7, 0.0, 0.3):
        assert fn(p, inf, v) == fn(p, 1.0, v) == fn(p, 1e30, v)
        assert fn(p, -inf, v) == fn(p, -1.0, v)
        assert fn(p, v, inf) == fn(p, v, 1.0)
        assert fn(p, v, -inf) == fn(p, v, -1.0) == fn(p, v, -5.0)
    mesh = s.designs[dtype].mesh
    # Q15 inputs stop one count (of 65536) short of the last node, as for the uniform Q15 tables
    bound = sizing.q15_slack(mesh) if dtype == "q15" else 1e-6
    assert abs(fn(p, inf, inf) - mesh.values[-1, -1]) <= bound


@pytest.mark.parametrize("fmt, dtype", [("mesh_q15", "q15"), ("mesh_f32", "float32")])
def test_mesh_build_format_serves_fz_surface_eval(sized, system, tmp_path, fmt, dtype):
    """FZ_TABLE_FORMAT = FZ_FORMAT_MESH_*: fz_surface_t is the mesh and fz_surface_eval looks it up."""
    result, _ = sized
    for name, text in meshgen.render(system, result).items():
        (tmp_path / name).write_text(text)
    ffi, lib = meshgen.load(tmp_path / f"{system.name}_mesh.c", table_format=fmt)
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-1.2, 1.2, 3000), [np.nan, 0.0, np.inf, -np.inf]])
    y = np.concatenate([rng.uniform(-1.2, 1.2, 3000), [0.0, np.nan, 0.3, -0.3]])
    for s in result:
        surf = getattr(lib, f"fzpy_fz_{system.name}_{s.designs[dtype].name}")()
        got = np.array([lib.fz_surface_eval(surf, float(a), float(b)) for a, b in zip(x, y)])
        want = meshgen.c_eval(ffi, lib, meshgen.symbol_of(system, s, dtype), dtype, x, y)
        assert np.array_equal(got, want), s.title


@pytest.mark.slow
def test_crease_aligned_mesh_converges_faster_than_bilinear(system):
    c = system.controllers["orientation"]
    out = c.outputs[0]
    e, d = sizing.mesh_check_set(c)
    truth = sizing.fast_evaluate(c, e, d)[out.name]
    bil = [sizing.uniform_error(c, out, n, e, d, truth) for n in (65, 129)]
    uj = [sizing.union_jack_error(c, out, n, e, d, truth) for n in (65, 129)]
    assert bil[0] / bil[1] < 2.5          # O(h): creases cut the bilinear cells
    assert uj[0] / uj[1] > 2.8            # ~O(h^2) once the strong creases lie on triangle edges
    assert uj[1] < bil[1] / 3


def test_reference_discretisation_error_is_small(system):
    disc = sizing.discretisation_error(system.controllers["distance"], n=3000)
    assert 0 < disc["T_N1"].max < 1e-3


def test_report_cli_says_when_the_budget_is_too_small(capsys):
    from fuzzygen.cli import main

    rc = main(["report", str(CONTROLLER), "--budget", "4096", "--tolerance-us", "0.05", "--dtype", "q15", "-q"])
    captured = capsys.readouterr()
    assert rc == 3
    assert "NOT MET" in captured.out and "tolerance not met" in captured.err
    assert "ref disc." in captured.out and "us@span" in captured.out


def test_report_cli_budget_below_the_coarsest_mesh_is_an_error(capsys):
    from fuzzygen.cli import main

    assert main(["report", str(CONTROLLER), "--budget", "300", "--dtype", "q15", "-q"]) == 1
    assert "does not hold even the coarsest mesh" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# YAML
# ---------------------------------------------------------------------------------------

_TABLE = UNIFORM_TABLE


def _with(extra: str) -> str:
    """The shipped controller with uniform tables, the first spec extended by ``extra``."""
    text = uniform_text()
    assert _TABLE in text
    return text.replace(_TABLE, _TABLE[:-1] + ", " + extra + "}", 1)


def test_yaml_sizing_fields_parse():
    s = model.loads_system(_with("scheme: mesh, tolerance: {us: 1.5}, budget_bytes: 8192"), name="x.yaml")
    t = s.controllers["distance"].table
    assert (t.scheme, t.tolerance, t.budget_bytes) == ("mesh", ("us", 1.5), 8192)
    c = s.controllers["distance"]
    assert sizing.tolerance_of(s, c, c.outputs[0]) == pytest.approx(1.5 / 450.0)
    default = model.loads_system(uniform_text(), name="u.yaml").controllers["distance"].table
    assert (default.scheme, default.tolerance, default.budget_bytes) == ("uniform", None, None)
    shipped = model.load_system(CONTROLLER).controllers["distance"].table
    assert (shipped.scheme, shipped.tolerance, shipped.budget_bytes) == ("mesh", ("us", 1.0), 16384)


@pytest.mark.parametrize("extra, message", [
    ("scheme: grid", "unknown table scheme 'grid'"),
    ("scheme: auto", "add tolerance"),
    ("tolerance: {us: 0}", "tolerance must be positive"),
    ("tolerance: {us: 1, value: 0.01}", "exactly one of"),
    ("tolerance: {mm: 1}", "unknown field 'mm'"),
    ("budget_bytes: 12", "at least 256"),
])
def test_yaml_sizing_errors_point_at_the_line(extra, message):
    with pytest.raises(FuzzygenError) as info:
        model.loads_system(_with(extra), name="bad.yaml")
    text = str(info.value)
    assert message in text and text.startswith("bad.yaml:")


def test_generate_emits_meshes_when_the_yaml_asks(tmp_path, capsys):
    """table.scheme: mesh (on any controller) makes `fuzzygen generate` size that controller's
    surfaces and put the meshes into <name>_tables.c (the tables fz_lookup_* read); a tolerance
    whose bound is not met within the budget exits 3 and names the surface (the best tables
    reached are written). Here depth asks 1 us in 16 KB, which the sizer does not reach."""
    from fuzzygen.cli import main

    src = tmp_path / "m.yaml"
    text = uniform_text().replace(UNIFORM_TABLE, UNIFORM_TABLE[:-1] + ", scheme: mesh, tolerance: {us: 1.0}}")
    src.write_text(text)
    out = tmp_path / "gen"
    rc = main(["generate", str(src), "-o", str(out), "-q"])
    names = sorted(p.name for p in out.iterdir())
    assert "openrov_mesh.c" not in names and {"openrov_tables.c", "openrov_tables.h"} <= set(names)
    c_text = (out / "openrov_tables.c").read_text()
    for sym in ("distance_t_n1", "orientation_t_n2_rm", "depth_t_z"):
        assert f"static const fz_mesh_q15_t fz_openrov_{sym}_mesh = {{" in c_text
        assert f"&fz_openrov_{sym}_mesh" in c_text
    err = capsys.readouterr().err
    assert rc == 3 and "depth.T_z (q15" in err and "distance" not in err and "orientation" not in err

def test_fast_only_refuses_meshes_without_the_fast_flag(sized, system, tmp_path):
    """Q15 meshes the AVR assembly cannot take (order 2 here) write the #error that keeps
    FZ_MESH_FAST_ONLY (which leaves the portable C out) away from them; fast ones write none."""
    import subprocess

    from fuzzygen import cbind

    result, _ = sized
    files = meshgen.render(system, result)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    views = [meshgen._surface_view(system.name.lower(), s, dt) for s in result for dt in s.designs]
    slow = [v for v in views if v["dtype"] == "q15" and not v["fast"]]
    assert bool(slow) == all(d.mesh.order == 2 for s in result for d in s.designs.values())
    text = files[f"{system.name.lower()}_mesh.c"]
    assert ("build without FZ_MESH_FAST_ONLY" in text) == bool(slow)
    fw = cbind.firmware_dir()
    proc = subprocess.run(["gcc", "-std=c99", "-fsyntax-only", "-DFZ_MESH_FAST_ONLY", f"-I{fw / 'include'}",
                           f"-I{tmp_path}", str(tmp_path / f"{system.name.lower()}_mesh.c")],
                          capture_output=True, text=True)
    assert (proc.returncode != 0) == bool(slow), proc.stderr
    if slow:
        assert "without the fast flag: build without FZ_MESH_FAST_ONLY" in proc.stderr


# Held-out points for the flat-interval checks (fixed before fast_axis was written)
FLAT_SEED = 20261223


def test_flat_intervals_carry_no_nodes_and_look_up_the_same(system):
    """The distance surface does not depend on e_d where N or P is 1 alone (its shoulders): the
    sizer puts no node inside those MF intervals, cuts them into power-of-two widths for the
    ATmega2560's cycle budget, and the Q15 lookup there is bit-identical to a mesh that keeps
    nodes inside (held-out random inputs)."""
    c = system.controllers["distance"]
    out = c.outputs[0]
    fx = sizing.flat_intervals(c, out, sizing.fast_evaluate, 0)
    fy = sizing.flat_intervals(c, out, sizing.fast_evaluate, 1)
    assert fx.any() and not fy.all()
    rng = np.random.default_rng(FLAT_SEED)
    mf = sizing.mf_breakpoints(c.error)
    for k in np.flatnonzero(fx):
        d = rng.uniform(-1.0, 1.0, 400)
        a = sizing.fast_evaluate(c, rng.uniform(mf[k], mf[k + 1], 400), d)[out.name]
        b = sizing.fast_evaluate(c, rng.uniform(mf[k], mf[k + 1], 400), d)[out.name]
        assert np.allclose(a, b, rtol=0, atol=1e-12)
    tol = meshgen.resolve_tolerance(system, c, out, None, None)
    design = sizing.design_mesh(system, c, out, tol, 16384, "q15", cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
    m = design.mesh
    u, mu = sizing.to_counts(m.xb, c.error), sizing.to_counts(mf, c.error)
    for k in np.flatnonzero(fx):
        piece = np.diff(u[(u >= mu[k]) & (u <= mu[k + 1])])
        assert piece.size <= 4 and np.all(piece & (piece - 1) == 0), piece
    ax = sizing.q15_axis(m.xb, c.error)
    for k in np.flatnonzero(fx):    # no reciprocal multiply there
        st = ax.start.astype(np.int64)
        assert np.all(ax.recip_c[(st >= mu[k]) & (st < mu[k + 1])] == 32768)
    # the same mesh with 15 more nodes inside every flat interval
    inner = [np.linspace(mf[k], mf[k + 1], 17)[1:-1] for k in np.flatnonzero(fx)]
    xb = np.unique(np.concatenate([m.xb, sizing.snap(np.concatenate(inner), c.error)]))
    full = sizing.Mesh(xb, m.yb, sizing.fast_evaluate(c, *np.meshgrid(xb, m.yb))[out.name],
                       sizing.union_jack(xb, m.yb, c.error, c.rate), m.span, 1)
    tq, tf = sizing.mesh_table_q15(m, c), sizing.mesh_table_q15(full, c)
    for k in np.flatnonzero(fx):
        qx = rng.integers(mu[k], mu[k + 1], 4000) - 32768
        qy = rng.integers(-32768, 32768, 4000)
        assert np.array_equal(tq.lookup(qx, qy), tf.lookup(qx, qy))
    # and the cycles: counted for this layout against the same nodes without the cut
    plain = sizing.q15_axis(sizing.fast_axis(m.xb, c.error, fx, False), c.error)
    assert sizing.avr_lookup_cycles(ax, tq.y) < sizing.avr_lookup_cycles(plain, tq.y)


@pytest.fixture(scope="module")
def depth_quadratic(system):
    """The depth surface as an order-2 Q15 mesh at 1 µs within 16 KB (docs/tables.md, "The depth
    surface at 1 µs")."""
    c = system.controllers["depth"]
    out = c.outputs[0]
    tol = 1.0 / sampling.us_per_unit(system, c, out)
    return sizing.design_mesh(system, c, out, tol, 16384, "q15", order=2), tol


def test_quadratic_q15_slack_holds_on_dense_points(system, depth_quadratic):
    """|Q15 lookup (the C's bit-exact mirror) - exact quadratic mesh| <= sizing.q15_slack, on
    random points, the nodes and points just beside them (fractions near 0 and 1)."""
    d, _ = depth_quadratic
    m, c = d.mesh, d.controller
    rng = np.random.default_rng(11)
    gx, gy = np.meshgrid(m.xb, m.yb)
    near = rng.uniform(-1e-4, 1e-4, (2, gx.size))
    e = np.clip(np.concatenate([rng.uniform(-1, 1, 200_000), gx.ravel(), gx.ravel() + near[0]]), -1, 1)
    de = np.clip(np.concatenate([rng.uniform(-1, 1, 200_000), gy.ravel(), gy.ravel() + near[1]]), -1, 1)
    err = np.abs(sizing.mesh_eval_q15(m, c, e, de) - sizing.mesh_lookup(m, e, de))
    slack = sizing.q15_slack(m)
    assert err.max() <= slack
    # the derivation is not vacuous: the arithmetic uses a fair part of it
    assert err.max() >= 0.2 * slack


def test_quadratic_element_slopes_bound_the_interpolant(depth_quadratic):
    """p2_element_terms' largest |dp/ds|, |dp/dt| per element bound finite differences of the
    interpolant inside every element."""
    d, _ = depth_quadratic
    m = d.mesh
    gs, gt, _ = sizing.p2_element_terms(m)
    rng = np.random.default_rng(12)
    n = 100_000
    i = rng.integers(0, m.ex.size - 1, n)
    j = rng.integers(0, m.ey.size - 1, n)
    w, h = np.diff(m.ex)[i], np.diff(m.ey)[j]
    s, t = rng.uniform(0.01, 0.99, n), rng.uniform(0.01, 0.99, n)
    k = 1e-3
    x, y = m.ex[i] + s * w, m.ey[j] + t * h
    ds = np.abs(sizing.mesh_lookup(m, x + k * w, y) - sizing.mesh_lookup(m, x - k * w, y)) / (2 * k)
    dt = np.abs(sizing.mesh_lookup(m, x, y + k * h) - sizing.mesh_lookup(m, x, y - k * h)) / (2 * k)
    assert np.all(ds <= gs[j, i] * (1 + 1e-9) + 1e-12)
    assert np.all(dt <= gt[j, i] * (1 + 1e-9) + 1e-12)
    assert ds.max() >= 0.5 * gs.max()


def test_depth_one_us_within_16k_needs_the_quadratic_order(system, depth_quadratic):
    """Order 2 bounds depth at <= 1 µs within 16 KB; order 1 (what the AVR build takes) does not
    reach it within 16 KB (docs/tables.md)."""
    d, tol = depth_quadratic
    assert d.met and d.bytes <= 16384
    assert meshgen.mesh_bound(d).value <= tol
    c = system.controllers["depth"]
    linear = sizing.design_mesh(system, c, c.outputs[0], tol, 16384, "q15", order=1,
                                cycle_budget=sizing.DEFAULT_LOOKUP_CYCLES)
    assert not linear.met
