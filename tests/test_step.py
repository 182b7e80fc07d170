"""The C control step: supervisor, FPD, mixing; against the Python mirror of fz_step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzygen import sil
from fuzzygen.fixed import LVS_D_ONLY as DO, LVS_D_PSI as DP, LVS_NO_FRAME as NF, LVS_NO_WALL as NW

from conftest import CONTROLLER, FIGURES


@pytest.fixture(scope="module")
def pair(system):
    c = sil.CController(system, "f32")
    r = sil.ReferenceController(system, surfaces="f32")
    return c, r


def _sequence(rng, n):
    """A random but physically plausible measurement sequence with dropouts and bad values."""
    d, psi, depth = 3.0, 90.0, 2.0
    for k in range(n):
        d = float(np.clip(d + rng.normal(-0.02, 0.08), 0.05, 4.0))
        psi = float(np.clip(psi + rng.normal(0, 4), 30, 150))
        depth = float(np.clip(depth + rng.normal(0, 0.05), 0, 10))
        valid = rng.random() > 0.1
        # lvs_status: a usable frame with psi_hat untrusted one time in three, a lost one is no
        # frame or a frame with nothing in range
        valid = (DP if k % 3 else DO) if valid else (NF if k % 2 else NW)
        dd, pp = d, psi
        if rng.random() < 0.02:
            dd = math.nan
        if rng.random() < 0.02:
            pp = math.inf
        yield dd, pp, valid, depth, 2.5 if k < n // 2 else 1.5


def _step_bound_us(system, r, e_max: dict[str, float]) -> float:
    """Derived bound on |C float32 pulse - float64 mirror pulse| for the same float32 inputs.

    The C forms e, de = (e - e_prev) / T and the normalised inputs in float32: e is off by
    <= 3u|e| (u = 2^-24), de by <= 3u(|e| + |e_prev|) / T (plus one rounding, in the 3).
    Through the table slopes S_e, S_de, the lookup's own float32 error, k_tau and the steepest
    PWM slope (us per unit thrust), summed over the controllers that add into one thruster.
    """
    u = 2.0 ** -24
    T = system.control_period_s
    total = 0.0
    per_ctrl = {}
    for (cname, oname), rep in r._tables.items():
        c = rep.surface.controller
        role = next(k for k, v in system.vehicle.roles.items() if v == cname)
        E = e_max[role]
        se, sd = rep.slopes()   # table slopes per normalised unit (uniform grid or mesh)
        de_err = 3 * u * 2 * E / T / c.rate.scale
        e_err = 3 * u * E / c.error.scale
        per_ctrl[(role, oname)] = rep.surface.output.scale * (se * e_err + sd * de_err + rep.f32_lookup_err())
    pwm = system.vehicle.pwm["right"]
    slope = max(pwm.forward_modifier * (pwm.max_us - pwm.neutral_us - pwm.deadband_us),
                pwm.reverse_modifier * (pwm.neutral_us - pwm.min_us - pwm.deadband_us))
    horiz = per_ctrl[("distance", "T_N1")] + max(v for (role, _), v in per_ctrl.items() if role == "orientation")
    vert = per_ctrl[("depth", "T_z")]
    total = slope * max(horiz, vert) * 2  # x2: the desaturation gain divides by a value off by as much
    return total + 8 * u * pwm.max_us   # pulse arithmetic


def test_step_matches_python_mirror(pair, system):
    """Same tables (f32 mirror), same supervisor, same float32 inputs: pulses agree within the
    derived float32 bound, and the rounded pulses are equal unless the unrounded pulse is
    within that bound of a .5 boundary."""
    c, r = pair
    c.reset()
    r.reset()
    rng = np.random.default_rng(7)
    seq = [tuple(float(np.float32(v)) if not isinstance(v, bool) else v for v in m) for m in _sequence(rng, 1500)]
    sup = system.vehicle.supervisor
    e_max = {"distance": max(abs(m[0] - sup.d_ref_m) for m in seq if math.isfinite(m[0])),
             "orientation": max(abs(sup.psi_ref_deg - m[1]) for m in seq if math.isfinite(m[1])),
             "depth": max(abs(m[4] - m[3]) for m in seq)}
    tol_us = _step_bound_us(system, r, e_max)
    assert tol_us < 0.05, f"derived bound {tol_us} us is too loose to mean anything"
    modes = set()
    worst = 0.0
    for k, meas in enumerate(seq):
        pc = c.step(*meas)
        pr = r.step(*meas)
        assert c.last["mode"] == r.last["mode"], f"step {k} {meas}: modes {c.last['mode']} vs {r.last['mode']}"
        modes.add(c.last["mode"])
        for i in range(3):
            diff = abs(c.last["pulse"][i] - r.last["pulse"][i])
            worst = max(worst, diff)
            assert diff <= tol_us, (
                f"step {k} {meas}: thruster {i} pulse C {c.last['pulse'][i]} vs mirror {r.last['pulse'][i]}")
            frac = r.last["pulse"][i] - math.floor(r.last["pulse"][i])
            if abs(frac - 0.5) > tol_us:
                assert pc[i] == pr[i]
    FIGURES.append(f"step: max |C float32 - Python mirror| pulse = {worst:.3g} us (derived bound {tol_us:.3g} us)")
    assert modes == {"cruise", "avoid", "hold"}


def test_supervisor_modes(system):
    c = sil.CController(system, "f32")
    sup = system.vehicle.supervisor
    trim_us = int(math.floor(sil.pwm_pulse(system.vehicle.pwm["vertical"], system.vehicle.vertical_trim) + 0.5))
    # cruise: 0.3 forward; depth on target: the vertical thruster holds the trim
    assert c.step(3.0, 90.0, DP, 2.0, 2.0) == (1685, 1685, trim_us)
    assert c.last["mode"] == "cruise"
    c.step(sup.detect_range_m - 0.01, 90.0, DP, 2.0, 2.0)
    assert c.last["mode"] == "avoid"
    # a dead sensor next to the wall: HOLD (horizontal neutral, depth held) for as long as the
    # frames stay lost -- far beyond hold_steps -- never cruise forward into what it last saw
    for k in range(10 * sup.hold_steps + 7):
        assert c.step(math.nan, 90.0, DP, 2.0, 2.0) == (1500, 1500, trim_us)
        assert c.last["mode"] == "hold"
    c.step(0.7, 90.0, NW, 2.0, 2.0)
    assert c.last["mode"] == "hold", "an invalid frame after a sighting is not 'nothing in range'"
    c.step(2.5, 90.0, DP, 2.0, 2.0)
    assert c.last["mode"] == "cruise", "a usable frame beyond detect_range cruises again"
    # a wall seen beyond detect_range and lost: HOLD (neutral: slow down) for as long as the
    # frames stay lost too -- a long gap never drives forward (no IMU: never forgotten)
    for k in range(10 * sup.hold_steps + 7):
        assert c.step(0.7, 90.0, NW, 2.0, 2.0)[:2] == (1500, 1500)
        assert c.last["mode"] == "hold"
    # with the IMU: forgotten once the heading is turned 90 deg away from the one that faced it
    # (seen at heading 350 with psi_hat 100: the wall's normal lies at heading 0)
    c.step(2.5, 100.0, DP, 2.0, 2.0, 350.0)
    assert c.last["mode"] == "cruise"
    for h in (350.0, 20.0, 60.0, 89.5, 271.0):
        c.step(0.7, 90.0, NW, 2.0, 2.0, h)
        assert c.last["mode"] == "hold", h
    c.step(0.7, 90.0, NW, 2.0, 2.0, 90.5)
    assert c.last["mode"] == "cruise", "turned away from the far wall: it no longer lies ahead"
    c.step(0.7, 90.0, NW, 2.0, 2.0, 0.0)
    assert c.last["mode"] == "cruise", "forgotten: turning back does not bring it back"
    c.step(2.5, 100.0, DP, 2.0, 2.0, 350.0)
    c.step(0.7, 90.0, NW, 2.0, 2.0, 269.5)
    assert c.last["mode"] == "cruise", "turned 90.5 deg the other way"
    c.reset()
    for _ in range(3):
        c.step(0.7, 90.0, NW, 2.0, 2.0)
        assert c.last["mode"] == "cruise", "never saw a wall: a frame with nothing in range cruises"
    for st in (NF, 4, 255):
        assert c.step(0.7, 90.0, st, 2.0, 2.0)[:2] == (1500, 1500)
        assert c.last["mode"] == "hold", "never saw a wall: a missing frame holds, never cruises blind"
    with pytest.raises(TypeError):
        c.step(0.7, 90.0, True, 2.0, 2.0)


def test_hold_keeps_reverse_thrust_only_and_ends_neutral(system):
    """HOLD inside d_ref: for hold_steps periods the distance table at (e_last, 0) -- reverse,
    the thrust that held the vehicle off the wall -- then neutral; never forward, no yaw."""
    from fuzzygen import reference

    sup = system.vehicle.supervisor
    dist = system.controllers["distance"]
    for kind in ("c", "mirror"):
        c = sil.CController(system, "f32") if kind == "c" else sil.ReferenceController(system)
        c.step(0.36, 97.0, DP, 2.0, 2.0)
        e = (0.36 - sup.d_ref_m) / dist.error.scale
        want = dist.outputs[0].scale * reference.evaluate(dist, np.array([e]), np.array([0.0]))["T_N1"][0]
        assert want < -0.05
        for k in range(sup.hold_steps):
            c.step(math.nan, math.nan, NF, 2.0, 2.0)
            assert c.last["mode"] == "hold"
            assert c.last["t_n1"] == pytest.approx(want, abs=0.01) and c.last["t_n2_rm"] == c.last["t_n2_lm"] == 0
            assert c.last["pulse_us"][0] == c.last["pulse_us"][1] < 1450
        for k in range(3):
            c.step(math.nan, math.nan, NF, 2.0, 2.0)
            assert c.last["mode"] == "hold" and c.last["pulse_us"][:2] == (1500, 1500)


def _recorded_bound(system, surface: str) -> float:
    """The generated manifest's bound of |table - scikit-fuzzy| of one surface (float32)."""
    import json

    from conftest import GENERATED
    man = json.loads((GENERATED / f"{system.name.lower()}.json").read_text())
    return float(man["surfaces"][surface]["bound_f32"]["value"])


def test_first_avoid_step_has_zero_rate_only_without_a_sighting(system):
    """Entering AVOID with no earlier sighting the rate is 0: the output equals the table at
    (e/k_e, 0); after a sighting in CRUISE it is the closing rate over the period."""
    from fuzzygen import reference

    dist = system.controllers["distance"]
    T = system.control_period_s
    tol = dist.outputs[0].scale * _recorded_bound(system, "distance_t_n1") + 1e-6

    def table(e, de):
        out = reference.evaluate(dist, np.array([e / dist.error.scale]), np.array([de / dist.rate.scale]))
        return dist.outputs[0].scale * out["T_N1"][0]

    d_ref = system.vehicle.supervisor.d_ref_m
    c = sil.CController(system, "f32")
    c.step(0.8, 90.0, NW, 2.0, 2.0)
    c.step(0.8, 90.0, DP, 2.0, 2.0)
    assert c.last["mode"] == "avoid"
    assert c.last["t_n1"] == pytest.approx(table(0.8 - d_ref, 0.0), abs=tol)
    c.reset()
    c.step(1.1, 90.0, DP, 2.0, 2.0)
    assert c.last["mode"] == "cruise"
    c.step(0.98, 90.0, DP, 2.0, 2.0)
    assert c.last["mode"] == "avoid"
    want = table(0.98 - d_ref, (0.98 - 1.1) / T)
    assert c.last["t_n1"] == pytest.approx(want, abs=tol)
    assert abs(want - table(0.98 - d_ref, 0.0)) > 10 * tol, "the test must tell the two rates apart"


def _stops_within(system, e_mm: int, step_mm: int) -> bool:
    """The speed test of fz_step.h in whole mm: e <= s + (s^2 brake_k >> 16) + 500, s <= 255."""
    k = system.vehicle.supervisor.brake_k(system.control_period_s)
    s = min(step_mm, 255)
    return step_mm > 0 and e_mm <= s + ((s * s * k) >> 16) + 500


@pytest.mark.parametrize("kind", ["c", "reference"])
def test_brake_for_the_speed_seen(system, kind):
    """Beyond detect_range, right after a usable frame: within the stopping distance of the closing
    step the distance FPD brakes (mode CRUISE, heading hold kept); slower, after a lost frame, or
    with the speed entry off (no brake_decel_mps2): the cruise thrust."""
    from fuzzygen import fixed, reference

    dist = system.controllers["distance"]
    T = system.control_period_s
    d_ref = system.vehicle.supervisor.d_ref_m
    cruise = system.vehicle.supervisor.cruise_thrust
    tol = dist.outputs[0].scale * _recorded_bound(system, "distance_t_n1") + 1e-6
    assert system.vehicle.supervisor.brake_decel_mps2 == 0.86 and _stops_within(system, 950, 250)
    assert not _stops_within(system, 890, 10) and not _stops_within(system, 900, 50) and not _stops_within(system, 1700, 250)

    def table(e, de):
        out = reference.evaluate(dist, np.array([e / dist.error.scale]), np.array([de / dist.rate.scale]))
        return dist.outputs[0].scale * out["T_N1"][0]

    def make(sys_):
        return sil.CController(sys_, "f32") if kind == "c" else sil.ReferenceController(sys_)

    c = make(system)
    c.step(1.70, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)
    c.step(1.45, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)      # e = 950 mm, closing 250 mm a period: brake
    assert c.last["mode"] == "cruise"
    want = table(1.45 - d_ref, (1.45 - 1.70) / T)
    assert want < -0.05 and c.last["t_n1"] == pytest.approx(want, abs=tol)
    c.step(1.40, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)      # e = 900, closing 50: stop 50 + 36 + 500 = 586
    assert c.last["mode"] == "cruise" and c.last["t_n1"] == pytest.approx(cruise)
    c.step(1.39, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)      # slow: cruise
    assert c.last["t_n1"] == pytest.approx(cruise)
    c.step(1.39, 90.0, fixed.LVS_NO_FRAME, 2.0, 2.0, 10.0)     # lost, then seen closing fast: no rate, cruise
    c.step(1.05, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)
    assert c.last["mode"] == "cruise" and c.last["t_n1"] == pytest.approx(cruise)
    c.step(0.95, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)      # within detect_range: AVOID
    c.step(1.02, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)      # out of it again, receding: cruise
    assert c.last["mode"] == "cruise" and c.last["t_n1"] == pytest.approx(cruise)
    from fuzzygen import model
    off = model.loads_system(CONTROLLER.read_text().replace("    brake_decel_mps2: 0.86\n", ""), "off.yaml")
    assert off.vehicle.supervisor.brake_k(T) == 0
    c = make(off)
    c.step(1.70, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)
    c.step(1.45, 90.0, fixed.LVS_D_PSI, 2.0, 2.0, 10.0)
    assert c.last["mode"] == "cruise" and c.last["t_n1"] == pytest.approx(cruise)


@pytest.mark.parametrize("lost", [1, 2, 3])
def test_rate_after_a_dropout_spans_the_gap(system, lost):
    """HOLD keeps the FPD states: the first AVOID step after n lost frames uses
    de = (e - e_last) / ((n + 1) T), not de = 0 (a reset) and not (e - e_last) / T."""
    from fuzzygen import reference

    c = sil.CController(system, "f32")
    d0, d1, psi0, psi1 = 0.70, 0.58, 125.0, 118.0   # T_N2 beyond the no-chatter band
    c.step(d0, psi0, DP, 2.0, 2.0)
    for _ in range(lost):
        c.step(math.nan, math.nan, NF, 2.0, 2.0)
        assert c.last["mode"] == "hold"
    c.step(d1, psi1, DP, 2.0, 2.0)
    assert c.last["mode"] == "avoid"
    T = system.control_period_s
    dist, orient = system.controllers["distance"], system.controllers["orientation"]
    sup = system.vehicle.supervisor

    def table(ctrl, e, de):
        out = reference.evaluate(ctrl, np.array([e / ctrl.error.scale]), np.array([de / ctrl.rate.scale]))
        return {o.name: o.scale * float(out[o.name][0]) for o in ctrl.outputs}

    e0, e1 = d0 - sup.d_ref_m, d1 - sup.d_ref_m
    tol = dist.outputs[0].scale * _recorded_bound(system, "distance_t_n1") + 1e-6
    want = table(dist, e1, (e1 - e0) / ((lost + 1) * T))["T_N1"]
    assert c.last["t_n1"] == pytest.approx(want, abs=tol)
    for wrong in (0.0, (e1 - e0) / T):   # what a reset or the one-period rate would give
        assert abs(table(dist, e1, wrong)["T_N1"] - want) > 2 * tol
    p0, p1 = sup.psi_ref_deg - psi0, sup.psi_ref_deg - psi1
    o = table(orient, p1, (p1 - p0) / ((lost + 1) * T))
    tol_o = orient.outputs[0].scale * _recorded_bound(system, "orientation_t_n2_rm") + 1e-6
    assert c.last["t_n2_rm"] == pytest.approx(o["T_N2_RM"], abs=tol_o)
    assert c.last["t_n2_lm"] == pytest.approx(o["T_N2_LM"], abs=tol_o)


def test_vertical_trim_is_added_while_depth_is_valid(system):
    """T_z = vertical_trim + the depth FPD: at zero depth error and rate it is the trim; with
    an invalid depth the vertical thruster is neutral (T_z = 0)."""
    trim = system.vehicle.vertical_trim
    assert trim > 0
    c = sil.CController(system, "f32")
    c.step(3.0, 90.0, DP, 2.0, 2.0)
    c.step(3.0, 90.0, DP, 2.0, 2.0)
    assert c.last["t_z"] == pytest.approx(trim, abs=1e-6)
    assert c.last["pulse_us"][2] > 1500 + system.vehicle.pwm["vertical"].deadband_us
    c.step(3.0, 90.0, DP, math.nan, 2.0)
    assert c.last["t_z"] == 0.0 and c.last["pulse_us"][2] == 1500


def test_signs_follow_the_conventions(system):
    c = sil.CController(system, "f32")
    c.step(0.9, 90.0, DP, 2.0, 2.0)   # enter avoid, far side of d_ref
    assert c.last["t_n1"] > 0, "wall farther than d_ref: forward"
    c.reset()
    c.step(0.3, 90.0, DP, 2.0, 2.0)
    assert c.last["t_n1"] < 0, "wall nearer than d_ref: reverse"
    c.reset()
    c.step(0.5, 60.0, DP, 2.0, 2.0)   # psi < 90: e_psi > 0: left turn, RM forward, LM reverse
    assert c.last["t_n2_rm"] > 0 > c.last["t_n2_lm"]
    c.reset()
    c.step(0.5, 120.0, DP, 2.0, 2.0)
    assert c.last["t_n2_rm"] < 0 < c.last["t_n2_lm"]
    c.reset()
    c.step(3.0, 90.0, DP, 1.0, 2.0)   # too shallow: push down, vertical pulse above neutral
    assert c.last["t_z"] > 0 and c.last["pulse_us"][2] > 1500


def test_null_pointers_are_rejected(c_f32):
    ffi, lib = c_f32
    cfg = lib.fzpy_fz_openrov_vehicle()
    st = ffi.new("fz_state_t *")
    inp = ffi.new("fz_input_t *")
    out = ffi.new("fz_output_t *")
    lib.fz_state_init(st, cfg)
    assert lib.fz_step(ffi.NULL, st, inp, out) == lib.FZ_ERR_NULL
    assert lib.fz_step(cfg, ffi.NULL, inp, out) == lib.FZ_ERR_NULL
    assert lib.fz_step(cfg, st, ffi.NULL, out) == lib.FZ_ERR_NULL
    assert lib.fz_step(cfg, st, inp, ffi.NULL) == lib.FZ_ERR_NULL
    assert lib.fz_step(cfg, st, inp, out) == lib.FZ_OK


def test_pulses_always_within_limits(system):
    c = sil.CController(system, "f32")
    rng = np.random.default_rng(8)
    vals = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e30, -1e30, 1e-30]
    for _ in range(20000):
        meas = [float(rng.choice(vals)) if rng.random() < 0.2 else float(rng.uniform(-10, 200)) for _ in range(5)]
        meas[2] = int(rng.integers(0, 6))   # every lvs_status and unknown ones
        for p in c.step(*meas):
            assert 1000 <= p <= 2000


def test_demo_program(tmp_path):
    """The host demo prints the same pulses as the bindings."""
    import subprocess
    from pathlib import Path

    demo = Path(CONTROLLER).parents[2] / "build" / "host" / "fz_demo"
    if not demo.exists():
        pytest.skip("build/host/fz_demo not built (make firmware builds it)")
    out = subprocess.run([str(demo), "0.8", "80", "3", "2", "2.5"], capture_output=True, text=True, check=True)
    c = sil.CController.from_yaml(CONTROLLER)
    rm, lm, v = c.step(0.8, 80.0, DP, 2.0, 2.5)
    assert out.stdout.split()[:4] == ["avoid", str(rm), str(lm), str(v)]
    bad = subprocess.run([str(demo), "x", "80", "3", "2", "2.5"], capture_output=True, text=True)
    assert bad.returncode == 2 and "not a number" in bad.stderr
