"""The fixed-point step on the host: generated constants, C against its bit-exact Python mirror,
the Q15 lookup (including its 17-bit-difference path), and the derived bound against the float path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzygen import model, sampling
from fuzzygen import fixed
from fuzzygen.targets import golden, host, vectors

from conftest import FIGURES, GENERATED


@pytest.fixture(scope="module")
def g():
    return golden.load()


def test_scales_within_a_count_of_the_exact_map(g):
    for f in g.fv.fpds:
        for s in (f.e, f.de):
            v = np.arange(-4 * max(-s.lo, s.hi), 4 * max(-s.lo, s.hi) + 1)
            got = np.array([s(int(x)) for x in v])
            exact = np.clip(np.floor(v * s.slope + s.offset), -32768, 32767)
            assert np.abs(got - exact).max() <= 1, s
            # and before the floor within 0.25 count inside the clamp
            w = np.arange(s.lo, s.hi + 1)
            real = w * s.pre * (1 + s.mul / 65536) + s.add / 65536
            assert np.abs(real - s.ideal(w)).max() <= 0.25


def test_scales_saturate_at_their_clamps(g):
    """lo and hi are where q saturates (fz_q15_scale_t): the AVR FZ_SCALE returns -32768 below lo
    and 32767 above hi without the arithmetic, so every shipped map, the rate maps over a gap
    included, must give exactly that at its clamps."""
    n = 0
    for f in g.fv.fpds:
        for s in (f.e, f.de, *(gs.map for gs in f.gap_de)):
            assert s(s.lo) == -32768 and s(s.hi) == 32767, s
            n += 1
    assert n > 6   # the gap maps are there too


def test_c_scale_matches_mirror(g):
    ffi, lib = g.host_q15
    rng = np.random.default_rng(1)
    for f in g.fv.fpds:
        for s in (f.e, f.de):
            cs = ffi.new("fz_q15_scale_t *", {"lo": s.lo, "hi": s.hi, "pre": s.pre, "mul": s.mul, "add": s.add})
            vals = list(rng.integers(-(1 << 31), 1 << 31, 500)) + list(range(s.lo - 5, s.lo + 5)) + \
                list(range(s.hi - 5, s.hi + 5)) + [-(1 << 31), (1 << 31) - 1, 0]
            assert [lib.fz_q15_scale(cs, int(v)) for v in vals] == [s(int(v)) for v in vals]


def test_desaturation_ratio_within_its_derived_bound():
    # the knots' neighbours differ by less than 256 (the AVR assembly subtracts low bytes only)
    k = np.array(fixed.RECIP_Q15)
    assert np.all(np.diff(-k) >= 0) and np.all(-np.diff(k) < 256)
    # the reciprocal bound is exhaustive over every dh; the ratio's adds truncation (1) and rounding (0.5)
    assert 1.0 < fixed.RECIP_ERR < 1.2 and fixed.RATIO_ERR_LSB == 1.5 + fixed.RECIP_ERR
    rng = np.random.default_rng(5)
    d = rng.integers((1 << 28) + 1, 1 << 32, 20000)
    n = (rng.random(20000) * d).astype(np.int64)
    cases = list(zip(n.tolist(), d.tolist()))
    for dd in ((1 << 28) + 1, (1 << 29) - 1, 1 << 29, (1 << 31) - 1, 1 << 31, (1 << 32) - 1):
        cases += [(0, dd), (1, dd), (dd - 1, dd), (dd // 2, dd), (dd // 3, dd), (2 * dd // 3, dd)]
    err = max(abs(fixed._ratio_q15(a, b) - 32768 * a / b) for a, b in cases)
    assert err <= fixed.RATIO_ERR_LSB
    assert err > 1.0   # the bound is not loose by an order: the cut operands do cost a count
    assert all(0 <= fixed._ratio_q15(a, b) <= 32768 for a, b in cases)


def test_generated_config_is_the_derived_one(g):
    ffi, lib = g.host_q15
    c = lib.fzpy_vehicle_q15()
    for cf, f in ((c.distance, g.fv.distance), (c.orientation, g.fv.orientation), (c.depth, g.fv.depth)):
        for cs, s in ((cf.e, f.e), (cf.de, f.de)):
            assert (cs.lo, cs.hi, cs.pre, cs.mul, cs.add) == (s.lo, s.hi, s.pre, s.mul, s.add)
        assert tuple(cf.k_tau)[:len(f.k_tau)] == f.k_tau
    for cp, p in zip(c.pwm, g.fv.pwm):
        assert (tuple(cp.modifier), tuple(cp.zero_band), tuple(cp.base), tuple(cp.span), cp.neutral) == \
            (p.modifier, p.zero_band, p.base, p.span, p.neutral)
    assert (c.detect_range, c.d_ref, c.psi_ref, c.cruise_thrust, c.hold_steps) == \
        (g.fv.detect_range, g.fv.d_ref, g.fv.psi_ref, g.fv.cruise_thrust, g.fv.hold_steps)
    assert (GENERATED / "openrov_q15.c").read_text().count("fz_openrov_vehicle_q15") == 1


def test_c_step_matches_mirror_on_golden_vectors(g):
    step = host.HostFixed(*g.host_q15)
    for v, exp in zip(g.vectors, g.fixed_results):
        if v.reset:
            step.reset()
        step.state.d_ref, step.state.psi_ref = v.d_ref, v.psi_ref
        got = step.step(v.d_hat, v.psi_hat, v.depth, v.depth_ref, v.lvs_status, v.depth_valid, v.imu_valid, v.heading)
        assert got == {k: exp[k] for k in got}


def test_vector_status_from_a_boolean_is_a_sighting_or_a_lost_frame():
    # numpy's booleans (a random draw) too: int(numpy.True_) would read as 1, "no wall"
    assert vectors.lvs_status_of(np.True_, False) == vectors.lvs_status_of(True, False) == fixed.LVS_D_PSI
    assert vectors.lvs_status_of(np.False_, True) == vectors.lvs_status_of(False, True) == fixed.LVS_NO_FRAME
    assert vectors.lvs_status_of(np.False_, False) == vectors.lvs_status_of(False, False) == fixed.LVS_NO_WALL
    assert vectors.lvs_status_of(fixed.LVS_D_ONLY, True) == fixed.LVS_D_ONLY


def test_c_step_matches_mirror_on_random_steps(g):
    rng = np.random.default_rng(11)
    c, py = host.HostFixed(*g.host_q15), fixed.FixedStep(g.fv, g.q15)
    for ep in range(150):
        c.reset()
        py.reset()
        d, psi, z, zr = (int(x) for x in rng.integers(-3000, 6000, 4))
        for k in range(40):
            if rng.random() < 0.1:
                d = int(rng.integers(-(1 << 31), 1 << 31))
            else:
                d += int(rng.integers(-300, 300))
            psi += int(rng.integers(-3000, 3000))
            z += int(rng.integers(-400, 400))
            h = int(rng.integers(-(1 << 31), 1 << 31)) if rng.random() < 0.05 else int(rng.integers(-18000, 36000))
            args = (d, psi, z, zr, bool(rng.random() > 0.1), bool(rng.random() > 0.05), bool(rng.random() > 0.2), h)
            a, b = c.step(*args), py.step(*args)
            assert a == {k: b[k] for k in a}, (ep, k, args)


def test_q15_lookup_matches_mirror_including_steep_tables(g):
    """fz_lookup_q15 on uniform tables (a 65 x 65 one of the shipped controller's surface,
    and steep ones that take the 17-bit-difference path) and on the shipped tables (meshes)."""
    from fuzzygen import tables

    ffi, lib = g.host_q15
    rng = np.random.default_rng(5)
    xs, ys = rng.integers(-32768, 32768, 20000), rng.integers(-32768, 32768, 20000)
    steep = np.where(np.add.outer(np.arange(65), np.arange(65)) % 2 == 1, 32767, -32768).astype(np.int16)
    ramp = np.clip(np.add.outer(np.arange(17) * 4000, np.arange(17) * 4100) - 32768, -32768, 32767).astype(np.int16)
    c = g.system.controllers["orientation"]
    uniform = sampling.to_q15(tables.sample_uniform(c, c.output("T_N2_RM")), 2.0).astype(np.int16)
    for sym in g.surfaces:   # the generated tables as the step reads them (fz_table_q15_t)
        t = getattr(lib, f"fzpy_{sym}")()
        got = np.array([lib.fz_lookup_q15(t, int(x), int(y)) for x, y in zip(xs[:5000], ys[:5000])])
        mirror = g.q15[sym]
        want = mirror.lookup(xs[:5000], ys[:5000]) if not isinstance(mirror, np.ndarray) else \
            sampling.lookup_q15(mirror, xs[:5000], ys[:5000])
        assert (got == want).all(), sym
        assert [fixed.lookup_q15(mirror, int(x), int(y)) for x, y in zip(xs[:200], ys[:200])] == list(got[:200])
    for data in (uniform, steep, ramp):
        ny, nx = data.shape
        buf = ffi.new("int16_t[]", data.ravel().tolist())
        t = ffi.new("fz_table_q15_t *", {"nx": nx, "ny": ny, "shift_x": sampling.q15_shift(nx),
                                          "shift_y": sampling.q15_shift(ny), "data": buf})
        got = np.array([lib.fz_lookup_q15(t, int(x), int(y)) for x, y in zip(xs, ys)])
        assert (got == sampling.lookup_q15(data, xs, ys)).all()
        assert [fixed.lookup_q15(data, int(x), int(y)) for x, y in zip(xs[:500], ys[:500])] == list(got[:500])


def _trajectories(fv, n_episodes=200, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for ep in range(n_episodes):
        d, psi = rng.uniform(200, 1300), rng.uniform(0, 18000)
        z, zr = rng.uniform(0, 20000), rng.uniform(0, 20000)
        for k in range(30):
            d += rng.normal(0, 40)
            psi += rng.normal(0, 500)
            z += rng.normal(0, 80)
            out.append(vectors.Vector(k == 0, int(d), int(psi), int(z), int(zr),
                                      fixed.LVS_D_PSI if rng.random() > 0.05 else fixed.LVS_NO_FRAME,
                                      bool(rng.random() > 0.02), fv.d_ref,
                                      fv.psi_ref if ep % 5 else int(rng.uniform(3000, 15000))))
    return out


def test_fixed_step_within_the_derived_bound_of_the_float_path(g):
    """|fz_step_q15 - fz_step (float32 tables)| <= the per-step bound, away from the zero band."""
    vs = list(g.vectors) + _trajectories(g.fv)
    fres = vectors.expected_fixed(g.fv, g.q15, vs)
    hf = vectors.HostFloat(*g.host_f32, f"fz_{g.prefix}_vehicle")
    bt = fixed.BoundTracker(g.system, g.fv, g.f32)
    checked = skipped = whole_us_diff = gap_checked = 0
    worst_ratio = max_bound = gap_bound = gap_err = 0.0
    prev_big = False
    for v, fr in zip(vs, fres):
        w = hf.run([v])[0]
        b = bt.step(v, fr, tuple(hf.out.thrust))
        assert fr["mode"] == w[3]
        big = max(abs(x) for x in (v.d_hat, v.psi_hat, v.depth, v.depth_ref, v.d_ref, v.psi_ref, v.heading)) > 10 ** 6
        held = fr["e_heading"] is not None and abs(fr["heading_hold"]) > 10 ** 6
        big, prev_big = big or held or (prev_big and not v.reset), big
        if big:
            # outside the bound's domain: int32 differences may saturate (this step's inputs, the
            # previous step's, which its rates difference, or an extreme heading held)
            skipped += 3
            continue
        # the no-chatter hysteresis decided differently on the two sides (a command within the
        # bound of a threshold): the horizontal commands differ by a whole T_N1 / T_N2 there
        split = any((fr[k] == 0) != (vectors.bits_f32(w[j]) == 0) for k, j in (("t_n1", 7), ("t_n2_rm", 8)))
        for i in range(3):
            lo, hi = g.fv.pwm[i].limits_us
            assert lo <= fr["pulse_us"][i] <= hi
            if b.discontinuous[i] or (split and i < 2):
                skipped += 1
                continue
            err = abs(vectors.bits_f32(w[4 + i]) - fr["pulse_q19"][i] / 2 ** 19)
            assert err <= b.us[i], (v, i, err, b.us[i])
            worst_ratio = max(worst_ratio, err / b.us[i])
            checked += 1
            if b.gap:
                # the first AVOID step after a dropout: the fixed step rounds de over the gap to
                # whole input units (0.5 mm / 0.005 deg per period), the bound says how much that is
                gap_checked += 1
                gap_bound = max(gap_bound, b.us[i])
                gap_err = max(gap_err, err)
                continue
            assert b.us[i] < 1.0
            assert abs(fr["pulse_us"][i] - w[i]) <= 1
            whole_us_diff += fr["pulse_us"][i] != w[i]
            max_bound = max(max_bound, b.us[i])
    assert checked > 15000 and skipped < 0.1 * checked and gap_checked >= 9
    FIGURES.append(f"fz_step_q15 vs float path: {checked} pulses within the derived bound (max bound "
                   f"{max_bound:.3f} us, worst error/bound {worst_ratio:.2f}); whole-us pulses differ by 1 in "
                   f"{whole_us_diff}, by more in 0; {skipped} near the zero band or out of domain; "
                   f"{gap_checked} pulses of first steps after a dropout: max error {gap_err:.3f} us, "
                   f"max bound {gap_bound:.3f} us")


def test_mirror_and_gap_maps_of_the_shipped_controller(g):
    """The orientation pair is mirrored (its LM table is not referenced by the Q15 config); the
    gap maps divide the rate map's slope by n + 1 and keep at least one count per input unit."""
    from fuzzygen import fixed

    assert g.fv.orientation.mirror and not g.fv.distance.mirror and not g.fv.depth.mirror
    text = (GENERATED / "openrov_q15.c").read_text()
    assert "2u | FZ_FPD_Q15_MIRROR" in text and "&fz_openrov_orientation_t_n2_lm" not in text
    assert not g.fv.depth.gap_de
    for f in (g.fv.distance, g.fv.orientation):
        assert len(f.gap_de) == g.fv.hold_steps
        for n, m in enumerate(f.gap_de, start=1):
            assert math.isclose(m.map.slope, f.de.slope * (1 << m.shift) / (n + 1))
            assert m.map.slope >= 1.0 and (m.shift == 0 or m.map.slope < 2.0)
            # a rate of r units per period over n + 1 periods maps like r through the rate map
            for r in (0, 7, -13, 100):
                assert abs(m(r * (n + 1)) - f.de(r)) <= 1 + ((1 << m.shift) - 1) * f.de.slope / (n + 1)


def test_hold_steps_beyond_the_gap_maps_is_not_representable():
    from fuzzygen import fixed

    text = (GENERATED.parent / "controllers" / "openrov.yaml").read_text()
    bad = text.replace("hold_steps: 10 ", f"hold_steps: {fixed.MAX_GAP_MAPS + 1} ")
    assert bad != text
    system = model.loads_system(bad, "bad.yaml")
    with pytest.raises(fixed.NotRepresentable, match="hold_steps = 65.*at most 64"):
        fixed.derive(system)
    assert "hold_steps" in fixed.view(system)["error"]


def test_not_representable_configs_render_an_error(tmp_path):
    text = (GENERATED.parent / "controllers" / "openrov.yaml").read_text()
    bad = text.replace("scale: 1.0             # k_tau, Table 3 (-1.00 to 1.00)",
                       "scale: 1.5             # k_tau, Table 3 (-1.00 to 1.00)")
    assert bad != text
    system = model.loads_system(bad, "bad.yaml")
    with pytest.raises(fixed.NotRepresentable, match="at most full thrust"):
        fixed.derive(system)
    ctx = fixed.view(system)
    assert ctx["error"] and "k_tau" in ctx["error"]
    with pytest.raises(fixed.NotRepresentable):
        fixed.derive_scale(0.5, 0.5, "x")
    s = fixed.derive_scale(1.0, 0.5, "unit")
    assert s(0) == 0 and s(32767) == 32767 and s(-32768) == -32768 and s(100) == 100
    assert math.isclose(s.ideal(10), 10.5)


def test_a_wall_seen_is_not_forgotten_in_fixed_point(g):
    """fz_step_q15 (C and mirror): a lost frame after any sighting holds -- neutral horizontal,
    depth held -- for as long as the frames stay lost, and blind_steps saturates at 0xFFFF."""
    fv = g.fv
    for step in (host.HostFixed(*g.host_q15), fixed.FixedStep(fv, g.q15)):
        step.step(fv.detect_range - 100, 9000, 2000, 2000)          # seen within detect_range
        for _ in range(5 * fv.hold_steps):
            r = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME)
            assert r["mode"] == 2 and r["t_n1"] == 0 and r["t_n2_rm"] == r["t_n2_lm"] == 0
        assert step.step(fv.detect_range + 500, 9000, 2000, 2000)["mode"] == 0
        for _ in range(5 * fv.hold_steps):                          # seen beyond: held too (no IMU)
            r = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME)
            assert r["mode"] == 2 and r["t_n1"] == 0
        # with the IMU: forgotten once the heading is 90 deg from the one that faced the wall
        # (seen at heading 35000 with psi_hat 10000: its normal at 36000, i.e. 0)
        assert step.step(fv.detect_range + 500, 10000, 2000, 2000, imu_valid=True, heading=35000)["mode"] == 0
        for h in (35000, 2000, 8999, 27001, -8999, 35999):
            assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=True, heading=h)["mode"] == 2, h
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=False, heading=18000)["mode"] == 2
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL, imu_valid=True, heading=9000)["mode"] == 0
        # forgotten on a missing frame: as with nothing seen, HOLD (never CRUISE on a missing frame)
        assert step.step(fv.detect_range + 500, 10000, 2000, 2000, imu_valid=True, heading=35000)["mode"] == 0
        r = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=True, heading=9000)
        assert r["mode"] == 2 and r["t_n1"] == 0
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL, imu_valid=True, heading=9000)["mode"] == 0
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL, imu_valid=True, heading=0)["mode"] == 0
        assert step.step(fv.detect_range + 500, 8000, 2000, 2000, imu_valid=True, heading=100)["mode"] == 0
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL, imu_valid=True, heading=-17900)["mode"] == 0
        # saturated extremes: the offset saturates, wraps once and is far from the wall
        assert step.step(fv.detect_range + 500, -2**31, 2000, 2000, imu_valid=True, heading=2**31 - 1)["mode"] == 0
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL, imu_valid=True, heading=-2**31)["mode"] == 0
        assert step.step(fv.detect_range + 500, 9000, 2000, 2000, imu_valid=True, heading=-2**31)["mode"] == 0
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=True, heading=-2**31)["mode"] == 2
        step.reset()
        # nothing seen: a frame with nothing in range cruises, a missing frame holds (neutral)
        assert step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL)["mode"] == 0
        r = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME)
        assert r["mode"] == 2 and r["t_n1"] == 0
        for bad in (4, 17, 255):   # an unknown status byte is a missing frame
            assert step.step(0, 0, 2000, 2000, lvs_status=bad)["mode"] == 2
    c = host.HostFixed(*g.host_q15)
    c.step(500, 9000, 2000, 2000)
    c.state.blind_steps = 0xFFFE
    for _ in range(3):
        assert c.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME)["mode"] == 2
    assert c.state.blind_steps == 0xFFFF
    c.lib.fz_forget_obstacle_q15(c.state)
    assert c.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_WALL)["mode"] == 0
    c.lib.fz_forget_obstacle_q15(c.state)
    assert c.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME)["mode"] == 2


def test_untrusted_psi_holds_the_heading_in_fixed_point(g):
    """fz_step_q15 (C and mirror): psi_hat untrusted (FZ_LVS_D_ONLY) in AVOID holds the heading of
    the first such step (T_N2 against a heading change, psi_hat ignored), and so does the near
    HOLD after it; a trusted step (FZ_LVS_D_PSI) is the orientation FPD on psi_hat again, and a
    near HOLD after it has no yaw action."""
    fv = g.fv
    d = fv.detect_range - 100
    for step in (host.HostFixed(*g.host_q15), fixed.FixedStep(fv, g.q15)):
        r0 = step.step(d, 12000, 2000, 2000, lvs_status=fixed.LVS_D_ONLY, imu_valid=True, heading=1000)
        assert r0["mode"] == 1 and r0["t_n2_rm"] == 0            # the hold captured: no error yet
        r = step.step(d, 3000, 2000, 2000, lvs_status=fixed.LVS_D_ONLY, imu_valid=True, heading=2500)
        assert r["mode"] == 1 and r["t_n2_rm"] < 0 < r["t_n2_lm"] or r["t_n2_rm"] > 0 > r["t_n2_lm"]
        same = step.step(d, 15000, 2000, 2000, lvs_status=fixed.LVS_D_ONLY, imu_valid=True, heading=2500)
        assert same["mode"] == 1 and same["t_n2_rm"] != 0        # psi_hat ignored, the heading error stays
        h = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=True, heading=2500)
        assert h["mode"] == 2 and h["t_n2_rm"] != 0              # near HOLD after it: still held
        back = step.step(d, 9000, 2000, 2000, lvs_status=fixed.LVS_D_PSI, imu_valid=True, heading=2500)
        assert back["mode"] == 1 and back["t_n2_rm"] == 0        # psi on the setpoint, de = 0
        h = step.step(0, 0, 2000, 2000, lvs_status=fixed.LVS_NO_FRAME, imu_valid=True, heading=5000)
        assert h["mode"] == 2 and h["t_n2_rm"] == 0              # near HOLD after a trusted step: none


def test_hysteresis_thresholds_agree_with_the_headers():
    """fz_step.h FZ_HYST_* (float) and fz_step_q15.h FZ_HYST_*_Q15 are the mirror's HYST_N1 / HYST_N2,
    the Q15 ones round(x * 32768); a command in the band gives 0, one that passes keeps passing
    down to the off threshold, a reversal starts from 0."""
    import re

    inc = Path(__file__).resolve().parents[1] / "firmware" / "include"
    f = dict(re.findall(r"#define (FZ_HYST_N[12]_O(?:N|FF)) ([0-9.]+)f", (inc / "fz_step.h").read_text()))
    q = dict(re.findall(r"#define (FZ_HYST_N[12]_O(?:N|FF))_Q15 ([0-9]+)", (inc / "fz_step_q15.h").read_text()))
    assert (float(f["FZ_HYST_N1_ON"]), float(f["FZ_HYST_N1_OFF"])) == fixed.HYST_N1
    assert (float(f["FZ_HYST_N2_ON"]), float(f["FZ_HYST_N2_OFF"])) == fixed.HYST_N2
    assert (int(q["FZ_HYST_N1_ON"]), int(q["FZ_HYST_N1_OFF"])) == fixed.HYST_N1_Q15
    assert (int(q["FZ_HYST_N2_ON"]), int(q["FZ_HYST_N2_OFF"])) == fixed.HYST_N2_Q15
    on, off = fixed.HYST_N2_Q15
    d, seq = 0, []
    for v in (on - 1, on, off, off - 1, -off, -on, 0):
        y, d = fixed.hysteresis(d, v, on, off)
        seq.append(y)
    assert seq == [0, on, off, 0, 0, -on, 0]
