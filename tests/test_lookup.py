"""C table lookups against their Python mirrors (same tables, same inputs)."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzygen import sampling
from fuzzygen.tables import F32_LOOKUP_TOL, f32_lookup_bound, f32_table_fields

from conftest import FIGURES, surface_ptr

SPECIAL = np.array([-np.inf, -1e30, -1.5, -1.0, -0.999, 0.0, 1e-7, 0.5, 0.999, 1.0, 1.5, 1e30, np.inf])


def _inputs(rng, n=20000):
    x = np.concatenate([rng.uniform(-1.2, 1.2, n), np.repeat(SPECIAL, SPECIAL.size)])
    y = np.concatenate([rng.uniform(-1.2, 1.2, n), np.tile(SPECIAL, SPECIAL.size)])
    return x.astype(np.float32).astype(np.float64), y.astype(np.float32).astype(np.float64)


def _c_f32(ffi, lib, table, lo=-1.0, hi=1.0):
    ny, nx = table.shape
    data = ffi.new("float[]", [float(v) for v in table.astype(np.float32).ravel()])
    t = ffi.new("fz_table_f32_t *", {**f32_table_fields(nx, ny, (lo, hi), (lo, hi)), "data": data})
    return t, data


def _c_q15(ffi, lib, table):
    ny, nx = table.shape
    data = ffi.new("int16_t[]", [int(v) for v in table.ravel()])
    t = ffi.new("fz_table_q15_t *", {"nx": nx, "ny": ny, "shift_x": sampling.q15_shift(nx),
                                     "shift_y": sampling.q15_shift(ny), "data": data})
    return t, data


@pytest.mark.parametrize("shape", [(2, 2), (3, 5), (65, 65), (17, 129)])
def test_f32_lookup_matches_python(c_f32, shape):
    ffi, lib = c_f32
    rng = np.random.default_rng(1)
    table = rng.uniform(-1, 1, shape).astype(np.float32)
    t, _keep = _c_f32(ffi, lib, table)
    x, y = _inputs(rng)
    got = np.array([lib.fz_lookup_f32(t, a, b) for a, b in zip(x, y)])
    want = sampling.lookup_f32(table, (-1.0, 1.0), (-1.0, 1.0), x, y)
    diff = np.abs(got - want)
    i = int(np.argmax(diff))
    assert diff[i] <= f32_lookup_bound(table), f"x={x[i]!r} y={y[i]!r} C={got[i]!r} Python={want[i]!r} diff={diff[i]:.3g}"


@pytest.mark.parametrize("axis", [(-1.0, 1.0), (-0.3, 0.7), (-3.0, 10.0)])
@pytest.mark.parametrize("shape", [(2, 2), (3, 5), (65, 65), (17, 129), (5, 1000)])
def test_f32_lookup_bit_exact_with_its_float32_mirror(c_f32, shape, axis):
    ffi, lib = c_f32
    rng = np.random.default_rng(6)
    table = rng.uniform(-1, 1, shape).astype(np.float32)
    lo, hi = (float(np.float32(v)) for v in axis)
    t, _keep = _c_f32(ffi, lib, table, lo, hi)
    x, y = _inputs(rng, 5000)
    x, y = lo + (x + 1.0) / 2.0 * (hi - lo), lo + (y + 1.0) / 2.0 * (hi - lo)
    x = np.concatenate([x, [lo, hi, np.nan, -0.0, 1e-45]]).astype(np.float32)
    y = np.concatenate([y, [hi, lo, 0.0, np.nan, -1e-45]]).astype(np.float32)
    got = np.array([lib.fz_lookup_f32(t, float(a), float(b)) for a, b in zip(x, y)], dtype=np.float32)
    want = sampling.lookup_f32_bits(table, (lo, hi), (lo, hi), x, y)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


def test_f32_lookup_nan_is_neutral(c_f32):
    ffi, lib = c_f32
    t, _keep = _c_f32(ffi, lib, np.full((3, 3), 0.75, dtype=np.float32))
    for x, y in [(np.nan, 0.0), (0.0, np.nan), (np.nan, np.nan), (np.nan, np.inf)]:
        assert lib.fz_lookup_f32(t, x, y) == 0.0


def test_f32_lookup_clamps_to_edges(c_f32):
    ffi, lib = c_f32
    table = np.arange(9, dtype=np.float32).reshape(3, 3)  # value = 3*iy + ix
    t, _keep = _c_f32(ffi, lib, table)
    assert lib.fz_lookup_f32(t, -np.inf, -np.inf) == 0.0
    assert lib.fz_lookup_f32(t, np.inf, np.inf) == 8.0
    assert lib.fz_lookup_f32(t, 5.0, -7.0) == 2.0
    assert lib.fz_lookup_f32(t, 0.0, 0.0) == 4.0


@pytest.mark.parametrize("axis", [(-1.0, 1.0), (0.0, 1.0), (-0.3, 0.7), (-3.0, 10.0), (0.1, 0.2)])
@pytest.mark.parametrize("shape", [(2, 2), (5, 3), (65, 65), (129, 17)])
def test_f32_lookup_corners_are_exact(c_f32, shape, axis):
    """At and beyond the axis ends (finite or infinite) the lookup returns the corner entries
    bit for bit, on any axis (the scale is rounded so that x_max saturates) up to 129 points."""
    ffi, lib = c_f32
    table = np.random.default_rng(5).uniform(-1, 1, shape).astype(np.float32)
    lo, hi = (float(np.float32(v)) for v in axis)
    t, _keep = _c_f32(ffi, lib, table, lo, hi)
    for x, ix in [(lo, 0), (-np.inf, 0), (lo - 1.0, 0), (hi, -1), (np.inf, -1), (hi + 1.0, -1)]:
        for y, iy in [(lo, 0), (-np.inf, 0), (hi, -1), (np.inf, -1)]:
            assert np.float32(lib.fz_lookup_f32(t, x, y)) == table[iy, ix], (x, y)


@pytest.mark.parametrize("shape", [(3, 3), (17, 33), (65, 65), (257, 5)])
def test_q15_lookup_bit_exact_and_within_one_lsb(c_f32, shape):
    ffi, lib = c_f32
    rng = np.random.default_rng(2)
    table = rng.integers(-32768, 32768, shape).astype(np.int16)
    table[0, 0], table[-1, -1] = -32768, 32767
    t, _keep = _c_q15(ffi, lib, table)
    qx = np.concatenate([rng.integers(-32768, 32768, 20000), [-32768, 32767, 0, -1, 1]])
    qy = np.concatenate([rng.integers(-32768, 32768, 20000), [32767, -32768, 0, 1, -1]])
    got = np.array([lib.fz_lookup_q15(t, int(a), int(b)) for a, b in zip(qx, qy)])
    mirror = sampling.lookup_q15(table, qx, qy)
    assert np.array_equal(got, mirror), "C and the Python mirror of fz_lookup_q15 differ"
    # Against the exact bilinear value of the same Q15 entries: <= 1 LSB (two rounding stages of 1/2).
    ny, nx = shape
    u, v = (qx + 32768) / 65536 * (nx - 1), (qy + 32768) / 65536 * (ny - 1)
    exact = sampling.lookup_f32(table.astype(np.float64), (0, nx - 1), (0, ny - 1), u, v)
    err = np.abs(got - exact)
    i = int(np.argmax(err))
    assert err[i] <= 1.0, f"qx={qx[i]} qy={qy[i]} C={got[i]} exact={exact[i]:.3f}"


def test_q15_input_conversion_matches_mirror(c_f32, system):
    ffi, lib = c_f32
    var = system.controllers["distance"].error
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1.3, 1.3, 20000), SPECIAL, [np.nan]]).astype(np.float32)
    lo, hi, qs = var.universe.min, var.universe.max, float(sampling.q15_input_scale(var))
    got = np.array([lib.fz_input_q15(float(a), lo, hi, qs) for a in x])
    assert np.array_equal(got, sampling.input_to_q15(x, var))
    assert lib.fz_input_q15(-5.0, lo, hi, qs) == -32768 and lib.fz_input_q15(5.0, lo, hi, qs) == 32767


@pytest.mark.parametrize("name", ["distance_t_n1", "orientation_t_n2_rm", "orientation_t_n2_lm", "depth_t_z"])
def test_generated_tables_match_python_mirrors(c_f32, c_q15, system, name):
    """The committed tables (meshes, the table scheme "mesh") evaluate in C as the mirrors say:
    Q15 bit-exact (fz_mesh_lookup_q15 read back from the build), float32 within the derived
    float32 arithmetic bound of the exact interpolation of its float32 nodes and values."""
    from fuzzygen import sizing
    from fuzzygen.targets import host

    ctrl_name = name.split("_t_")[0]
    ctrl = system.controllers[ctrl_name]
    out = next(o for o in ctrl.outputs if f"{ctrl_name}_{o.name}".lower() == name)
    rng = np.random.default_rng(4)
    x, y = _inputs(rng, 5000)
    ffi, lib = c_f32
    s32 = surface_ptr(lib, "openrov", name)
    assert s32.mesh != ffi.NULL and s32.data == ffi.NULL
    m32 = host.mesh_f32(ffi, s32.mesh)
    got = np.array([lib.fz_surface_eval(s32, a, b) for a, b in zip(x, y)])
    mesh = sizing.Mesh(m32.x_node.astype(float), m32.y_node.astype(float), m32.data.astype(float),
                       m32.diag.astype(np.uint8), sampling.output_span(out), 1)
    fin = np.isfinite(x) & np.isfinite(y)
    xc = np.clip(x[fin], mesh.xb[0], mesh.xb[-1])
    yc = np.clip(y[fin], mesh.yb[0], mesh.yb[-1])
    diff = float(np.max(np.abs(got[fin] - sizing.interp(mesh.xb, mesh.yb, mesh.values, mesh.diag, xc, yc))))
    FIGURES.append(f"lookup {name} (mesh {m32.shape[1]}x{m32.shape[0]}): max |C float32 - exact interpolation| = "
                   f"{diff:.3g} (derived bound {sizing.f32_slack(mesh):.3g}); Q15 bit-exact with its mirror")
    assert diff <= sizing.f32_slack(mesh)
    assert np.all(got[~fin & (np.isnan(x) | np.isnan(y))] == 0.0)
    ffi, lib = c_q15
    sq = surface_ptr(lib, "openrov", name)
    mq = host.mesh_q15(ffi, sq.mesh)
    got_q = np.array([lib.fz_surface_eval(sq, a, b) for a, b in zip(x, y)])
    q = mq.lookup(sampling.input_to_q15(x, ctrl.error), sampling.input_to_q15(y, ctrl.rate))
    mirror = np.where(np.isnan(x) | np.isnan(y), 0.0,
                      (q.astype(np.float32) * np.float32(sampling.output_span(out) / 32768)).astype(np.float64))
    assert np.array_equal(got_q, mirror)