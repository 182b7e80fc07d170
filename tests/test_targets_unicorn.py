"""Cortex-M4F and Cortex-M0+ under Unicorn: the cross-compiled step and lookup functions on the golden
vectors; every result word must equal the Python mirror / host build. Instructions are counted."""

from __future__ import annotations

import statistics

import pytest

from fuzzygen.targets import build, cortexm, golden, vectors

from conftest import FIGURES

pytestmark = pytest.mark.skipif(not (cortexm.available() and build.available("cortex-m4f")),
                                reason="unicorn / arm-none-eabi-gcc not installed (make test installs them)")

IMAGES = [("cortex-m4f", "m4", True), ("cortex-m4f-q15", "m4", True), ("cortex-m0plus", "m0", False)]


@pytest.fixture(scope="module")
def g():
    return golden.load()


@pytest.fixture(scope="module", params=IMAGES, ids=[i[0] for i in IMAGES])
def machine(request, g):
    target, cpu, hard = request.param
    return target, cortexm.Machine(build.build(target, g.generated_c), cpu, hard)


def test_golden_vectors_match(g, machine):
    target, m = machine
    q15 = build.TARGETS[target].has_fixed
    run = cortexm.run_vectors(m, g.vectors, g.prefix, q15)
    mismatches = vectors.diff(g.expected_q15 if q15 else g.expected_f32, run.results)
    assert not mismatches, "\n".join(mismatches[:20])
    parts = [f"fz_step mean {statistics.mean(run.instr_float):.0f} max {max(run.instr_float)}"]
    if q15:
        parts.insert(0, f"fz_step_q15 mean {statistics.mean(run.instr_q15):.0f} max {max(run.instr_q15)}")
    FIGURES.append(f"{target} (Unicorn): instructions per step: " + ", ".join(parts))


def test_lookups_match(g, machine):
    target, m = machine
    if build.TARGETS[target].has_fixed:
        res, counts = cortexm.run_lookups_q15(m, g.probes, g.surfaces)
        assert res == g.expected_lookup_q15()
        name = "fz_lookup_q15"
    else:
        res, counts = cortexm.run_lookups_f32(m, g.float_points(), g.surfaces)
        assert res == g.expected_lookup_f32()
        name = "fz_lookup_f32"
    FIGURES.append(f"{target} (Unicorn): {name} {statistics.mean(counts):.1f} instructions per call "
                   f"(max {max(counts)})")


@pytest.mark.parametrize("scheme", ["uniform", "mesh"])
def test_f32_lookup_bits_on_awkward_inputs(g, uniform_controller, scheme):
    """The M4F assembly and the portable C (host, and the M4F with -DFZ_NO_ASM) give the same bits on
    random points, the edges, beyond them, +-Inf, NaN, signed zeros and subnormals, on uniform
    tables (the count stays <= 40 instructions) and on the shipped meshes (fz_lookup_f32 tail-calls
    fz_mesh_lookup_f32)."""
    import numpy as np

    if scheme == "uniform":
        g = golden.load(str(uniform_controller))

    special = [float(v) for v in np.float32([-np.inf, -1e30, -1.0000001, -1.0, -0.99999994, -1e-40, -0.0, 0.0,
                                             1e-45, 0.015625, 0.5, 0.99999994, 1.0, 1.0000001, 3e38, np.inf,
                                             np.nan])]
    rng = np.random.default_rng(11)
    pts = [(t, x, y) for t in range(len(g.surfaces)) for x in special for y in special]
    pts += [(int(rng.integers(len(g.surfaces))), float(np.float32(a)), float(np.float32(b)))
            for a, b in rng.uniform(-1.1, 1.1, (400, 2))]
    ffi, lib = g.host_f32
    want = [vectors.f32_bits(lib.fz_lookup_f32(getattr(lib, f"fzpy_{g.surfaces[t]}")(), x, y)) for t, x, y in pts]
    asm = cortexm.Machine(build.build("cortex-m4f", g.generated_c), "m4", True)
    c = cortexm.Machine(build.build("cortex-m4f", g.generated_c, extra_flags=("-DFZ_NO_ASM",), tag="no-asm"), "m4",
                        True)
    res, counts = cortexm.run_lookups_f32(asm, pts, g.surfaces)
    assert res == want
    assert cortexm.run_lookups_f32(c, pts, g.surfaces)[0] == want
    finite = [n for n, (_, x, y) in zip(counts, pts) if not (np.isnan(x) or np.isnan(y))]
    if scheme == "uniform":
        assert max(finite) <= 40
    else:
        FIGURES.append(f"cortex-m4f (Unicorn): fz_lookup_f32 on the shipped meshes {statistics.mean(finite):.0f} "
                       f"instructions per call (max {max(finite)})")
