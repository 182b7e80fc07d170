"""Controllers in the loop: the batched C and the vectorised reference against fuzzygen.sil."""

from __future__ import annotations

import numpy as np

from fuzzygen import fixed
import pytest

from fuzzygen import model
from fuzzygen.sil import CController, ReferenceController
from fuzzygen.sim import controllers as ctl


@pytest.fixture(scope="module")
def system():
    return model.load_system(ctl.default_controller_path())


def _inputs(rng, k, n):
    """A sequence exercising every supervisor branch: far, near, invalid runs, NaN depth."""
    d = rng.uniform(0.2, 1.6, (k, n))
    psi = rng.uniform(40.0, 140.0, (k, n))
    # lvs_status: usable (psi_hat untrusted one time in three) or lost (no frame or nothing in range)
    usable, untrusted, noframe = rng.random((k, n)) > 0.25, rng.random((k, n)) < 0.3, rng.random((k, n)) < 0.5
    valid = np.where(usable, np.where(untrusted, fixed.LVS_D_ONLY, fixed.LVS_D_PSI),
                     np.where(noframe, fixed.LVS_NO_FRAME, fixed.LVS_NO_WALL)).astype(np.uint8)
    valid[5:18, 0] = fixed.LVS_NO_FRAME         # a long blind stretch: AVOID -> HOLD
    depth = rng.uniform(0.0, 2.0, (k, n))
    depth_ref = np.where(rng.random((k, n)) > 0.1, 1.0, np.nan)
    return d, psi, valid, depth, depth_ref


def test_c_batch_is_the_c_controller(system):
    rng = np.random.default_rng(7)
    k, n = 120, 3
    d, psi, valid, depth, depth_ref = _inputs(rng, k, n)
    batch = ctl.CBatch(system, n)
    singles = [CController(system) for _ in range(n)]
    for j in range(k):
        if j == 60:                              # a setpoint change, as the turn-away makes
            batch.set_psi_ref(np.array([120.0, 90.0, 60.0]))
            for c, v in zip(singles, (120.0, 90.0, 60.0)):
                c.psi_ref_deg = v
        out = batch.step(d[j], psi[j], valid[j], depth[j], depth_ref[j])
        for i, c in enumerate(singles):
            pulses = c.step(float(d[j, i]), float(psi[j, i]), int(valid[j, i]), float(depth[j, i]),
                            float(depth_ref[j, i]))
            assert tuple(out["pulse_us"][i]) == pulses
            assert ctl.mode_name(out["mode"][i]) == c.last["mode"]
            assert out["t_n1"][i] == c.last["t_n1"]


def test_vectorised_reference_is_the_reference_controller(system):
    # same float64 arithmetic and the same scikit-fuzzy evaluation, one call for all runs
    rng = np.random.default_rng(11)
    k, n = 22, 2
    d, psi, valid, depth, depth_ref = _inputs(rng, k, n)
    batch = ctl.ReferenceBatch(system, n)
    singles = [ReferenceController(system) for _ in range(n)]
    modes = set()
    for j in range(k):
        out = batch.step(d[j], psi[j], valid[j], depth[j], depth_ref[j])
        for i, c in enumerate(singles):
            pulses = c.step(float(d[j, i]), float(psi[j, i]), int(valid[j, i]), float(depth[j, i]),
                            float(depth_ref[j, i]))
            assert tuple(out["pulse_us"][i]) == pulses
            assert ctl.mode_name(out["mode"][i]) == c.last["mode"]
            modes.add(c.last["mode"])
            np.testing.assert_allclose(out["thrust"][i], c.last["thrust"], rtol=0, atol=1e-12)
            assert out["t_z"][i] == pytest.approx(c.last["t_z"], abs=1e-12)
    assert modes == {"cruise", "avoid", "hold"}


def _headings(rng, k, n):
    """IMU headings drifting across 0/360 deg, with outages (NaN)."""
    h = (350.0 + np.cumsum(rng.normal(0.0, 4.0, (k, n)), axis=0)) % 360.0
    return np.where(rng.random((k, n)) > 0.1, h, np.nan)


def test_heading_hold_in_every_copy(system):
    """CBatch = CController and ReferenceBatch = ReferenceController step by step with the IMU
    heading (wrap across 0/360, outages, AVOID / HOLD between CRUISE stretches)."""
    rng = np.random.default_rng(13)
    k, n = 30, 3
    d, psi, valid, depth, depth_ref = _inputs(rng, k, n)
    d[:, 1] += 1.0                               # run 1 cruises mostly (beyond detect_range)
    heading = _headings(rng, k, n)
    for batch, singles in ((ctl.CBatch(system, n), [CController(system) for _ in range(n)]),
                           (ctl.ReferenceBatch(system, n), [ReferenceController(system) for _ in range(n)])):
        held = 0
        for j in range(k):
            out = batch.step(d[j], psi[j], valid[j], depth[j], depth_ref[j], heading[j])
            for i, c in enumerate(singles):
                h = float(heading[j, i])
                pulses = c.step(float(d[j, i]), float(psi[j, i]), int(valid[j, i]), float(depth[j, i]),
                                float(depth_ref[j, i]), None if np.isnan(h) else h)
                assert tuple(out["pulse_us"][i]) == pulses
                assert out["t_n2_rm"][i] == pytest.approx(c.last["t_n2_rm"], abs=1e-12)
                held += c.last["mode"] != "avoid" and c.last["t_n2_rm"] != 0.0
        assert held > 10


def test_heading_hold_turns_back(system):
    """Cruising, a heading that drifts to starboard (clockwise) gives T_N2,RM > 0 > T_N2,LM (turn
    left), to port the opposite; across 0/360 the error is wrapped; no IMU: T_N2 = 0."""
    for c in (CController(system), ReferenceController(system)):
        c.step(5.0, 90.0, fixed.LVS_NO_WALL, 1.0, 1.0, 359.0)              # captures 359 deg
        c.step(5.0, 90.0, fixed.LVS_NO_WALL, 1.0, 1.0, 9.0)                # 10 deg to starboard across 0
        assert c.last["mode"] == "cruise" and c.last["t_n2_rm"] > 0 > c.last["t_n2_lm"]
        c.step(5.0, 90.0, fixed.LVS_NO_WALL, 1.0, 1.0, 349.0)              # 10 deg to port
        assert c.last["t_n2_rm"] < 0 < c.last["t_n2_lm"]
        c.step(5.0, 90.0, fixed.LVS_NO_WALL, 1.0, 1.0, None)               # IMU lost: no heading action
        assert c.last["t_n2_rm"] == 0.0 and c.last["t_n2_lm"] == 0.0


def test_make_rejects_unknown_kinds(system):
    with pytest.raises(ValueError):
        ctl.make("matlab", system, 1)


def test_a_far_wall_lost_is_held_until_the_heading_turns_away(system):
    """fz_step, ReferenceController and ReferenceBatch: a far wall lost gives HOLD for any number of
    lost frames and is forgotten (CRUISE) once the heading is 90 deg or more from the one that
    faced it (heading + psi_hat - 90); seen without an IMU, it is never forgotten that way."""
    nan = float("nan")
    DP, NW, NF = fixed.LVS_D_PSI, fixed.LVS_NO_WALL, fixed.LVS_NO_FRAME
    seq = [(2.0, 100.0, DP, 350.0)] + [(nan, nan, NW, h) for h in (350.0, 30.0, 89.0, 89.9, 91.0, 0.0)]
    seq += [(2.0, 80.0, DP, 10.0)] + [(nan, nan, NW, h) for h in (300.0, 271.0, 269.0)]
    seq += [(2.0, 90.0, DP, None)] + [(nan, nan, NW, h) for h in (None, 180.0, None, 270.0)]
    # forgotten on a missing frame: HOLD (never CRUISE on a missing frame), a frame with nothing: CRUISE
    seq += [(2.0, 80.0, DP, 10.0)] + [(nan, nan, NF, h) for h in (269.0, 269.0)] + [(nan, nan, NW, 269.0)]
    expect = ["cruise"] + ["hold"] * 4 + ["cruise"] * 2 + ["cruise", "hold", "hold", "cruise"] + ["cruise"] + ["hold"] * 4
    expect += ["cruise", "hold", "hold", "cruise"]
    # the supervisor's modes do not depend on the surfaces: the mirror evaluates scikit-fuzzy
    # itself here (its table path is test_step's; sizing the meshes for it would take 10 s)
    c, r = CController(system), ReferenceController(system, "reference")
    cb, rb = ctl.CBatch(system, 1), ctl.ReferenceBatch(system, 1)
    for (d, psi, valid, h), want in zip(seq, expect):
        c.step(d, psi, valid, 1.0, 1.0, h)
        r.step(d, psi, valid, 1.0, 1.0, h)
        hb = np.array([nan if h is None else h])
        args = (np.array([d]), np.array([psi]), np.array([valid], dtype=np.uint8), np.array([1.0]), np.array([1.0]), hb)
        mc = ctl.mode_name(cb.step(*args)["mode"][0])
        mr = ctl.mode_name(rb.step(*args)["mode"][0])
        assert (c.last["mode"], r.last["mode"], mc, mr) == (want,) * 4, (d, psi, valid, h)
        if want == "hold":
            assert c.last["t_n1"] == 0.0 and r.last["t_n1"] == 0.0   # never forward


def test_missing_frames_hold_and_untrusted_psi_holds_the_heading(system):
    """fz_step, ReferenceController, CBatch and ReferenceBatch alike: no frame with nothing seen is
    HOLD (neutral), a frame with nothing in range CRUISE; in AVOID with psi_hat untrusted
    (LVS_D_ONLY) the heading of the first such step is held (T_N2 against a heading change, psi_hat
    ignored), also in the near HOLD after it; after a trusted step the near HOLD has no yaw action."""
    nan = float("nan")
    DO, DP, NW, NF = fixed.LVS_D_ONLY, fixed.LVS_D_PSI, fixed.LVS_NO_WALL, fixed.LVS_NO_FRAME
    seq = [(nan, nan, NF, 0.0, "hold", 0), (nan, nan, NF, 20.0, "hold", 1), (nan, nan, NW, 20.0, "cruise", 1),
           (0.85, 90.0, DP, 20.0, "avoid", 0), (0.8, 130.0, DO, 20.0, "avoid", 0), (0.75, 50.0, DO, 40.0, "avoid", 1),
           (nan, nan, NF, 40.0, "hold", 1), (0.7, 90.0, DP, 40.0, "avoid", 0), (nan, nan, NF, 60.0, "hold", 0)]
    c, r = CController(system), ReferenceController(system, "reference")
    cb, rb = ctl.CBatch(system, 1), ctl.ReferenceBatch(system, 1)
    for d, psi, st, h, want, yaw in seq:
        outs = [c.step(d, psi, st, 1.0, 1.0, h) and c.last, r.step(d, psi, st, 1.0, 1.0, h) and r.last]
        args = (np.array([d]), np.array([psi]), np.array([st], dtype=np.uint8), np.array([1.0]), np.array([1.0]),
                np.array([h]))
        for b in (cb, rb):
            o = b.step(*args)
            outs.append({"mode": ctl.mode_name(o["mode"][0]), "t_n1": o["t_n1"][0], "t_n2_rm": o["t_n2_rm"][0]})
        for o in outs:
            assert o["mode"] == want, (d, psi, st, h, o)
            if want == "hold":
                assert o["t_n1"] <= 0.0
            # yaw: the heading hold against the heading change (turned to starboard: turn left, RM
            # forward), else none
            assert (o["t_n2_rm"] > 0.0) if yaw else (o["t_n2_rm"] == 0.0), (d, psi, st, h, o)
    with pytest.raises(TypeError):
        cb.step(np.array([1.0]), np.array([90.0]), np.array([True]), np.array([1.0]), np.array([1.0]))
