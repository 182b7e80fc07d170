"""The generated C tables against the scikit-fuzzy reference, held to the generator's bound.

The generator recorded, per surface, the max |table - reference| over the controller's check
set (10,000 random points, every cell centre and edge midpoint, points on and beside every MF
breakpoint, the domain edges). Here the C lookups are run on that same set, plus the edge
points pushed out of range and to +-Inf (which must clamp onto the edge), and the reference
is recomputed with scikit-fuzzy. Allowed: the recorded bound plus the float32 arithmetic
bound (f32) or exactly the recorded bound (Q15, whose C is bit-exact with its mirror).
"""

from __future__ import annotations

import numpy as np
import pytest

from fuzzygen import reference, sampling
from fuzzygen.tables import F32_LOOKUP_TOL

from conftest import FIGURES, surface_ptr


@pytest.fixture(scope="module")
def truth(system):
    """Per controller: (e, de, clipped e, clipped de, reference outputs) on the test points."""
    out = {}
    for c in system.controllers.values():
        e, de = sampling.check_set(c)
        lo, hi = c.error.universe.min, c.error.universe.max
        rlo, rhi = c.rate.universe.min, c.rate.universe.max
        on_edge = (e == lo) | (e == hi) | (de == rlo) | (de == rhi)
        pe, pd = e[on_edge], de[on_edge]
        far = []
        for push in (0.25, 10.0, np.inf):
            far.append((np.where(pe == lo, lo - push, np.where(pe == hi, hi + push, pe)),
                        np.where(pd == rlo, rlo - push, np.where(pd == rhi, rhi + push, pd))))
        ee = np.concatenate([e] + [f[0] for f in far])
        dd = np.concatenate([de] + [f[1] for f in far])
        assert e.size >= 10000 and ee.size > e.size
        ref = reference.evaluate(c, np.clip(ee, lo, hi), np.clip(dd, rlo, rhi))
        # scikit-fuzzy with clip_to_bounds must agree on out-of-range (finite) inputs itself:
        finite = np.isfinite(ee) & np.isfinite(dd) & ((np.abs(ee) > hi) | (np.abs(dd) > rhi))
        sel = np.flatnonzero(finite)[:200]
        raw = reference.evaluate(c, ee[sel], dd[sel])
        for k in raw:
            assert np.allclose(raw[k], ref[k][sel], atol=1e-12, rtol=0)
        out[c.name] = (ee, dd, ref)
    return out


def _surfaces(system):
    for c in system.controllers.values():
        for o in c.outputs:
            yield c, o, f"{c.name}_{o.name}".lower()


@pytest.mark.parametrize("fmt", ["f32", "q15"])
@pytest.mark.slow
def test_c_tables_within_recorded_bound(system, manifest, truth, c_f32, c_q15, fmt):
    ffi, lib = c_f32 if fmt == "f32" else c_q15
    lines = []
    for c, o, name in _surfaces(system):
        e, de, ref = truth[c.name]
        ptr = surface_ptr(lib, "openrov", name)
        got = np.array([lib.fz_surface_eval(ptr, a, b) for a, b in zip(e, de)])
        err = np.abs(got - ref[o.name])
        rec = manifest["surfaces"][name][f"error_{fmt}"]["max"]
        allowed = rec + (F32_LOOKUP_TOL if fmt == "f32" else 0.0)
        us = manifest["surfaces"][name]["us_per_unit"]
        i = int(np.argmax(err))
        lines.append(f"{fmt} {c.name}.{o.name}: max |C - skfuzzy| = {err[i]:.4g} ({err[i] * us:.3g} us of ESC pulse) "
                     f"on {err.size} points; recorded bound {rec:.4g}")
        assert err[i] <= allowed, (f"{c.name}.{o.name} at e={e[i]!r} de={de[i]!r}: C={got[i]!r} "
                                   f"reference={ref[o.name][i]!r} diff={err[i]:.4g} > {allowed:.4g}")
    FIGURES.extend(lines)


@pytest.mark.parametrize("fmt", ["f32", "q15"])
def test_nan_inputs_give_neutral(system, c_f32, c_q15, fmt):
    ffi, lib = c_f32 if fmt == "f32" else c_q15
    for c, o, name in _surfaces(system):
        ptr = surface_ptr(lib, "openrov", name)
        for a, b in [(np.nan, 0.3), (0.3, np.nan), (np.nan, np.nan), (np.nan, np.inf), (-np.inf, np.nan)]:
            assert lib.fz_surface_eval(ptr, a, b) == 0.0


def test_recorded_bounds_are_in_generated_header(manifest):
    """The banner and the macros carry the same figures as the manifest."""
    from conftest import GENERATED

    text = (GENERATED / "openrov_tables.h").read_text()
    assert manifest["sha256"] in text
    for name, s in manifest["surfaces"].items():
        assert f"FZ_OPENROV_{name.upper()}_MAX_ERR_F32" in text
        assert f"{s['bound_f32']['value']:.3g} (" in text and f"{s['bound_q15']['value']:.3g} (" in text
        assert f"{s['error_q15']['max']:.3g} (" in text  # the check-set maximum beside the bound


def test_reference_system_is_scikit_fuzzys_own(system):
    """reference.ControlSystem only keeps scikit-fuzzy's rule order: the same rules in the same
    order as a fresh ``RuleOrderGenerator``, and ``compute()`` gives identical outputs to a plain
    ``skfuzzy.control.ControlSystem`` built from the same rules."""
    from skfuzzy import control as ctrl

    rng = np.random.default_rng(20261221)
    for c in system.controllers.values():
        fast = reference.build(c)
        assert isinstance(fast, ctrl.ControlSystem)
        plain = ctrl.ControlSystem(list(ctrl.controlsystem.RuleOrderGenerator(fast)))
        assert list(fast.rules) == list(ctrl.controlsystem.RuleOrderGenerator(fast))
        assert list(fast.rules) == list(fast.rules)  # a fresh iterator on every access
        e, de = rng.uniform(-1.1, 1.1, 64), rng.uniform(-1.1, 1.1, 64)
        got = reference._simulate(c, fast, {c.error.name: e, c.rate.name: de}, 2048, [o.name for o in c.outputs])
        want = reference._simulate(c, plain, {c.error.name: e, c.rate.name: de}, 2048, [o.name for o in c.outputs])
        for o in c.outputs:
            assert np.array_equal(got[o.name], want[o.name]), o.name
    # scikit-fuzzy's own check of unique rule labels (of the rules added before each one) still runs
    r = list(reference.build(c).rules)
    twin = ctrl.Rule(r[0].antecedent, r[0].consequent, label=r[0].label)
    with pytest.raises(ValueError, match="same label"):
        reference.ControlSystem([twin] + r)
