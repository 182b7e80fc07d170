"""Controllers in the loop, for one run or a batch of runs stepped in lock-step.

* :class:`CBatch` -- the generated C ``fz_step`` through cffi (software in the loop): the
  library and configuration of a :class:`fuzzygen.sil.CController`, one ``fz_state_t`` per run.
* :class:`ScalarBatch` -- any controllers with the ``fuzzygen.sil`` interface, one per run
  (used for :class:`fuzzygen.sil.ReferenceController`, the scikit-fuzzy mirror of fz_step).
* :class:`ReferenceBatch` -- the same mirror vectorised over runs: one scikit-fuzzy
  evaluation per controller and control period for all runs together (the scalar reference
  costs tens of ms per step, almost all of it per-call overhead). It follows
  ``ReferenceController.step`` line by line; tests hold the two to the same pulses.

Every batch has ``n``, ``reset()``, ``set_psi_ref(array)``, ``set_cruise_thrust(array)``,
``forget_obstacle(mask)`` (``fz_forget_obstacle`` on the runs where mask is true) and
``step(d_hat, psi_hat, status, depth, depth_ref, heading=None) -> dict`` of arrays (``status``: the
``lvs_status`` FZ_LVS_* per run, fuzzygen.fixed.LVS_*; ``heading``: the
IMU heading in degrees, clockwise, NaN where the IMU is not valid; None: no IMU): ``mode`` (0 cruise,
1 avoid, 2 hold as ``fz_mode_t``), ``t_n1``, ``t_n2_rm``, ``t_n2_lm``, ``t_z``, ``gain``,
``thrust`` (n, 3), ``pulse`` (n, 3) and ``pulse_us`` (n, 3).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import fixed, model, reference
from ..model import System, output_for
from ..sil import MODES, CController, ReferenceController, wrap_deg

CRUISE, AVOID, HOLD = 0, 1, 2
KINDS = ("c", "reference", "reference-scalar", "c-q15")


def _empty(n: int) -> dict:
    return {"mode": np.zeros(n, dtype=np.int8), "t_n1": np.zeros(n), "t_n2_rm": np.zeros(n),
            "t_n2_lm": np.zeros(n), "t_z": np.zeros(n), "gain": np.ones(n), "thrust": np.zeros((n, 3)),
            "pulse": np.zeros((n, 3)), "pulse_us": np.zeros((n, 3), dtype=np.int32)}


class CBatch:
    """``n`` independent instances of the generated C step."""

    kind = "c"

    def __init__(self, system: System, n: int, fmt: str = "f32") -> None:
        self.system = system
        self.n = int(n)
        self._c = CController(system, fmt)
        self.kind = "c" if fmt == "f32" else f"c-{fmt}"
        self.ffi, self.lib, self.cfg = self._c.ffi, self._c.lib, self._c.cfg
        self.states = self.ffi.new("fz_state_t[]", self.n)
        self._ptrs = [self.states + i for i in range(self.n)]
        self._in = self.ffi.new("fz_input_t *")
        self._out = self.ffi.new("fz_output_t *")
        self.reset()

    def reset(self) -> None:
        for p in self._ptrs:
            self.lib.fz_state_init(p, self.cfg)

    def set_psi_ref(self, psi_ref) -> None:
        for p, v in zip(self._ptrs, np.broadcast_to(psi_ref, (self.n,))):
            p.psi_ref_deg = float(v)

    def set_cruise_thrust(self, thrust) -> None:
        for p, v in zip(self._ptrs, np.broadcast_to(thrust, (self.n,))):
            p.cruise_thrust = float(v)

    def forget_obstacle(self, mask) -> None:
        for p, m in zip(self._ptrs, np.broadcast_to(mask, (self.n,))):
            if m:
                self.lib.fz_forget_obstacle(p)

    def set_heading_hold(self, mask, hold, heading) -> None:
        """``CController.set_heading_hold`` on the runs where mask is true."""
        for p, m, h, x in zip(self._ptrs, np.broadcast_to(mask, (self.n,)), np.broadcast_to(hold, (self.n,)),
                              np.broadcast_to(heading, (self.n,))):
            if m and math.isfinite(h) and math.isfinite(x):
                p.heading_hold_deg = float(h)
                p.heading.prev_e = float(2.0 * wrap_deg(float(x) - float(h)))
                p.heading.has_prev = 1

    def step(self, d_hat, psi_hat, status, depth, depth_ref, heading=None) -> dict:
        res = _empty(self.n)
        i_, o = self._in, self._out
        step = self.lib.fz_step
        cfg = self.cfg
        mode, tn1, tr, tl, tz, gain = (res[k] for k in ("mode", "t_n1", "t_n2_rm", "t_n2_lm", "t_z", "gain"))
        thrust, pulse, pulse_us = res["thrust"], res["pulse"], res["pulse_us"]
        dh, ph, va = d_hat.tolist(), psi_hat.tolist(), _status(status, self.n).tolist()
        dz, dr = depth.tolist(), np.broadcast_to(depth_ref, (self.n,)).tolist()
        hd = [float("nan")] * self.n if heading is None else np.broadcast_to(heading, (self.n,)).tolist()
        for k, ptr in enumerate(self._ptrs):
            i_.d_hat_m, i_.psi_hat_deg, i_.lvs_status = dh[k], ph[k], va[k]
            i_.depth_m, i_.depth_ref_m = dz[k], dr[k]
            i_.heading_deg, i_.imu_valid = (hd[k], 1) if hd[k] == hd[k] else (0.0, 0)
            if step(cfg, ptr, i_, o) != 0:
                raise RuntimeError("fz_step failed")
            mode[k], tn1[k], tr[k], tl[k], tz[k], gain[k] = o.mode, o.t_n1, o.t_n2_rm, o.t_n2_lm, o.t_z, o.gain
            thrust[k] = tuple(o.thrust)
            pulse[k] = tuple(o.pulse)
            pulse_us[k] = tuple(o.pulse_us)
        return res


class ScalarBatch:
    """A list of ``fuzzygen.sil``-style controllers (``.step``, ``.last``, ``.psi_ref_deg``)."""

    def __init__(self, controllers: list, kind: str = "reference-scalar") -> None:
        self.ctrls = list(controllers)
        self.n = len(self.ctrls)
        self.kind = kind

    def reset(self) -> None:
        for c in self.ctrls:
            c.reset()

    def set_psi_ref(self, psi_ref) -> None:
        for c, v in zip(self.ctrls, np.broadcast_to(psi_ref, (self.n,))):
            c.psi_ref_deg = float(v)

    def set_cruise_thrust(self, thrust) -> None:
        for c, v in zip(self.ctrls, np.broadcast_to(thrust, (self.n,))):
            c.cruise_thrust = float(v)

    def forget_obstacle(self, mask) -> None:
        for c, m in zip(self.ctrls, np.broadcast_to(mask, (self.n,))):
            if m:
                c.forget_obstacle()

    def set_heading_hold(self, mask, hold, heading) -> None:
        for c, m, h, x in zip(self.ctrls, np.broadcast_to(mask, (self.n,)), np.broadcast_to(hold, (self.n,)),
                              np.broadcast_to(heading, (self.n,))):
            if m and math.isfinite(h) and math.isfinite(x):
                c.set_heading_hold(float(h), float(x))

    def step(self, d_hat, psi_hat, status, depth, depth_ref, heading=None) -> dict:
        res = _empty(self.n)
        dr = np.broadcast_to(depth_ref, (self.n,))
        st = _status(status, self.n)
        hd = np.full(self.n, np.nan) if heading is None else np.broadcast_to(heading, (self.n,))
        for k, c in enumerate(self.ctrls):
            h = float(hd[k])
            c.step(float(d_hat[k]), float(psi_hat[k]), int(st[k]), float(depth[k]), float(dr[k]),
                   h if math.isfinite(h) else None)
            last = c.last
            res["mode"][k] = MODES.index(last["mode"])
            for key in ("t_n1", "t_n2_rm", "t_n2_lm", "t_z", "gain"):
                res[key][k] = last[key]
            res["thrust"][k] = last["thrust"]
            res["pulse"][k] = last["pulse"]
            res["pulse_us"][k] = last["pulse_us"]
        return res


class ReferenceBatch:
    """``ReferenceController`` (scikit-fuzzy surfaces) vectorised over ``n`` runs."""

    kind = "reference"

    def __init__(self, system: System, n: int) -> None:
        self.system = system
        self.n = int(n)
        v = system.vehicle
        self.sup = v.supervisor
        self.brake_k = self.sup.brake_k(system.control_period_s)
        roles = v.roles
        self.dist = system.controllers[roles["distance"]]
        self.orient = system.controllers[roles["orientation"]]
        self.depth = system.controllers[roles["depth"]]
        self._sys = {c.name: reference.build(c) for c in (self.dist, self.orient, self.depth)}
        self.out_rm = output_for(self.orient, "right").name
        self.out_lm = output_for(self.orient, "left").name
        self.pwm = [v.pwm[t] for t in ("right", "left", "vertical")]
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.prev = {k: np.full(n, np.nan) for k in ("distance", "orientation", "depth", "heading")}
        self.heading_hold = np.zeros(n)
        self.dir_n1 = np.zeros(n, dtype=np.int8)
        self.dir_n2 = np.zeros(n, dtype=np.int8)
        self.d_ref = np.full(n, self.sup.d_ref_m)
        self.psi_ref = np.full(n, self.sup.psi_ref_deg)
        self.cruise = np.full(n, self.sup.cruise_thrust)
        self.blind = np.zeros(n, dtype=np.int64)
        self.mode = np.zeros(n, dtype=np.int8)
        self.far = np.zeros(n, dtype=bool)     # distance has_prev 2 (FZ_SEEN_FAR) rather than 1
        self.wall_heading = np.full(n, np.nan)   # heading that faces the far wall last seen (NaN: none)

    def set_psi_ref(self, psi_ref) -> None:
        self.psi_ref = np.array(np.broadcast_to(psi_ref, (self.n,)), dtype=float)

    def set_cruise_thrust(self, thrust) -> None:
        self.cruise = np.array(np.broadcast_to(thrust, (self.n,)), dtype=float)

    def forget_obstacle(self, mask) -> None:
        m = np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,))
        for role in ("distance", "orientation"):
            self.prev[role] = np.where(m, np.nan, self.prev[role])

    def set_heading_hold(self, mask, hold, heading) -> None:
        hold = np.broadcast_to(np.asarray(hold, dtype=float), (self.n,))
        heading = np.broadcast_to(np.asarray(heading, dtype=float), (self.n,))
        m = np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,)) & np.isfinite(hold) & np.isfinite(heading)
        self.heading_hold = np.where(m, hold, self.heading_hold)
        with np.errstate(invalid="ignore"):
            self.prev["heading"] = np.where(m, 2.0 * wrap_deg(heading - hold), self.prev["heading"])

    def _fpd(self, role: str, controller, e: np.ndarray, active: np.ndarray, keep=None, periods=None) -> dict:
        """FPD on the rows where ``active``; rows where ``keep``: output 0, state kept; other
        rows: output 0 and state reset. ``periods``: the rate's span in control periods."""
        outs = {o.name: np.zeros(self.n) for o in controller.outputs}
        act = active & np.isfinite(e)
        prev = self.prev[role]
        T = self.system.control_period_s
        if periods is None:
            dt = T
        else:   # fz_step: period_s * (gap + 1) in float32, exact for one period
            dt = np.where(periods > 1, (np.float32(T) * periods.astype(np.float32)).astype(float), T)
        with np.errstate(invalid="ignore"):
            de = np.where(np.isnan(prev), 0.0, (e - prev) / dt)
        held = np.zeros(self.n, dtype=bool) if keep is None else (keep & ~active)
        self.prev[role] = np.where(act, e, np.where(held, prev, np.nan))
        idx = np.flatnonzero(act)
        if idx.size:
            vals = reference.evaluate(controller, e[idx] / controller.error.scale,
                                      de[idx] / controller.rate.scale, system=self._sys[controller.name])
            for o in controller.outputs:
                outs[o.name][idx] = o.scale * vals[o.name]
        return outs

    def step(self, d_hat, psi_hat, status, depth, depth_ref, heading=None) -> dict:
        n, sup = self.n, self.sup
        d_hat = np.asarray(d_hat, dtype=float)
        psi_hat = np.asarray(psi_hat, dtype=float)
        st = _status(status, n)
        usable = ((st == fixed.LVS_D_ONLY) | (st == fixed.LVS_D_PSI)) & np.isfinite(d_hat)
        psi_ok = (st == fixed.LVS_D_PSI) & np.isfinite(psi_hat)
        seen = ~np.isnan(self.prev["distance"])
        hd = np.full(n, np.nan) if heading is None else np.broadcast_to(np.asarray(heading, dtype=float), (n,))
        # a wall seen is not forgotten (HOLD while the frames stay lost), unless it was far and the
        # heading has turned away from it (NaN: no IMU at the sighting or now, never turned away)
        with np.errstate(invalid="ignore"):
            away = self.far & (np.abs(wrap_deg(hd - self.wall_heading)) >= fixed.WALL_AHEAD_DEG)
        # nothing seen and no frame (not a frame with nothing in range): HOLD, never CRUISE blind
        # (also once a far wall is forgotten)
        hold_seen = ~usable & seen & ~away
        forget = ~usable & seen & away
        blind = ~usable & ~hold_seen & (st != fixed.LVS_NO_WALL)
        hold = hold_seen | blind
        for role in ("distance", "orientation"):
            self.prev[role] = np.where(forget, np.nan, self.prev[role])
        with np.errstate(invalid="ignore"):
            near = usable & (d_hat <= sup.detect_range_m)
        # brake for the speed seen: CRUISE right after a usable frame, within the stopping distance
        brake = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(usable & ~near & seen & (self.blind == 0)) if self.brake_k else ():
            brake[i] = fixed.brake_entry_f32(self.brake_k, True, 0, float(d_hat[i]), float(self.d_ref[i]),
                                             float(self.prev["distance"][i]))
        mode = np.where(near, AVOID, np.where(hold, HOLD, CRUISE)).astype(np.int8)
        periods = np.minimum(self.blind, sup.hold_steps) + 1   # a longer gap: over hold_steps + 1
        self.blind = np.where(usable, 0, np.where(hold, np.minimum(self.blind + 1, 0xFFFF), self.blind))
        avoid = mode == AVOID
        held = mode == HOLD
        e_d, e_psi = d_hat - self.d_ref, self.psi_ref - psi_hat
        # HOLD, first hold_steps periods: the distance table at (e_last, de = 0), reverse only
        hold_fpd = held & seen & ~self.far & (self.blind <= sup.hold_steps)
        e_dist = np.where(hold_fpd, self.prev["distance"], e_d)
        dist = self._fpd("distance", self.dist, e_dist, avoid | hold_fpd | brake, held & ~hold_fpd, periods)
        # psi_hat untrusted in AVOID: no orientation FPD step (its state reset), the heading hold
        orient = self._fpd("orientation", self.orient, e_psi, avoid & psi_ok, held, periods)
        # CRUISE with a usable frame: the errors of the wall beyond detect_range are recorded
        # (psi_hat untrusted: e_d only, the wall taken as ahead)
        rec = (mode == CRUISE) & usable
        self.prev["distance"] = np.where(rec, e_d, self.prev["distance"])
        self.prev["orientation"] = np.where(rec, np.where(psi_ok, e_psi, np.nan), self.prev["orientation"])
        self.far = np.where(rec, True, np.where(avoid, False, self.far))
        self.wall_heading = np.where(rec, np.where(psi_ok, hd + (psi_hat - 90.0), hd), self.wall_heading)
        t_d = dist[self.dist.outputs[0].name]
        tn1 = np.where(avoid, t_d, np.where(hold_fpd, np.minimum(t_d, 0.0), np.where(mode == CRUISE, self.cruise, 0.0)))
        tn1 = np.where(brake, np.minimum(t_d, self.cruise), tn1)
        tn2_rm = orient[self.out_rm]
        tn2_lm = orient[self.out_lm]
        # heading hold in CRUISE and HOLD with a valid IMU: the orientation FPD on the heading change
        # since the hold began (captured when the heading state is empty); other rows: state reset
        # (CRUISE, HOLD far or with nothing seen, AVOID with psi_hat untrusted, the near HOLD after it)
        seen_now = ~np.isnan(self.prev["distance"])
        hh = np.where(avoid, ~psi_ok, ~seen_now | self.far | ~np.isnan(self.prev["heading"])) & np.isfinite(hd)
        self.heading_hold = np.where(hh & np.isnan(self.prev["heading"]), hd, self.heading_hold)
        with np.errstate(invalid="ignore"):
            e_h = 2.0 * wrap_deg(hd - self.heading_hold)     # twice the heading error
        hold_out = self._fpd("heading", self.orient, e_h, hh)
        tn2_rm = np.where(hh, hold_out[self.out_rm], tn2_rm)
        tn2_lm = np.where(hh, hold_out[self.out_lm], tn2_lm)
        # no chatter: T_N1 and T_N2,RM through the hysteresis (LM with RM)
        tn1, self.dir_n1 = _hysteresis(self.dir_n1, tn1, *fixed.HYST_N1)
        tn2_rm, self.dir_n2 = _hysteresis(self.dir_n2, tn2_rm, *fixed.HYST_N2)
        tn2_lm = np.where(self.dir_n2 == 0, 0.0, tn2_lm)
        self.mode = mode
        e_z = np.asarray(depth_ref, dtype=float) - np.asarray(depth, dtype=float)
        e_z = np.broadcast_to(e_z, (n,))
        tz = self._fpd("depth", self.depth, e_z, np.ones(n, dtype=bool))[self.depth.outputs[0].name]
        tz = np.where(np.isfinite(e_z), tz + float(np.float32(self.system.vehicle.vertical_trim)), tz)
        thrust = np.stack([tn1 + tn2_rm, tn1 + tn2_lm, tz], axis=1)
        thrust[:, :2] = np.where(np.isfinite(thrust[:, :2]), thrust[:, :2], 0.0)
        cmd = np.stack([_pwm_command(self.pwm[i], thrust[:, i]) for i in range(2)], axis=1)
        peak = np.maximum(1.0, np.max(np.abs(cmd), axis=1))
        gain = 1.0 / peak
        thrust[:, :2] = np.where((peak > 1.0)[:, None], thrust[:, :2] * gain[:, None], thrust[:, :2])
        thrust[:, 2] = np.clip(thrust[:, 2], -1.0, 1.0)
        pulse = np.stack([_pwm_pulse(self.pwm[i], thrust[:, i]) for i in range(3)], axis=1)
        return {"mode": mode, "t_n1": tn1, "t_n2_rm": tn2_rm, "t_n2_lm": tn2_lm, "t_z": tz, "gain": gain,
                "thrust": thrust, "pulse": pulse, "pulse_us": np.floor(pulse + 0.5).astype(np.int32)}


def _status(status, n: int) -> np.ndarray:
    """lvs_status as n uint8 values (FZ_LVS_*); a bool array is refused (it would read as 0 / 1)."""
    a = np.asarray(status)
    if a.dtype == bool:
        raise TypeError("status is an lvs_status (FZ_LVS_*) array, not a bool array")
    return np.broadcast_to(a, (n,)).astype(np.int64) & 0xFF


def _hysteresis(direction: np.ndarray, v: np.ndarray, on: float, off: float):
    """Vectorised ``fuzzygen.fixed.hysteresis``."""
    sg = np.sign(v).astype(np.int8)
    a = np.abs(v)
    with np.errstate(invalid="ignore"):
        passes = (a >= on) | ((sg == direction) & (sg != 0) & (a >= off))
    return np.where(passes, v, 0.0), np.where(passes, sg, 0).astype(np.int8)


def _pwm_command(p, t: np.ndarray) -> np.ndarray:
    """Vectorised ``fuzzygen.sil.pwm_command``."""
    t = np.where(np.isfinite(t), t, 0.0)
    return t * np.where(t > 0, p.forward_modifier, p.reverse_modifier)


def _pwm_pulse(p, t: np.ndarray) -> np.ndarray:
    """Vectorised ``fuzzygen.sil.pwm_pulse``."""
    finite = np.isfinite(t)
    m = np.clip(_pwm_command(p, t), -1.0, 1.0)
    fwd = p.neutral_us + p.deadband_us + m * (p.max_us - p.neutral_us - p.deadband_us)
    rev = p.neutral_us - p.deadband_us + m * (p.neutral_us - p.min_us - p.deadband_us)
    out = np.where(m > 0, fwd, rev)
    with np.errstate(invalid="ignore"):
        zero = ~finite | (np.abs(t) < p.zero_band)
    return np.where(zero, p.neutral_us, out)


def default_controller_path() -> Path:
    from ..cbind import firmware_dir
    return firmware_dir() / "controllers" / "openrov.yaml"


def make(kind: str, system: System | str | Path, n: int):
    """A batch of ``n`` controllers of ``kind`` ('c', 'c-q15', 'reference', 'reference-scalar')."""
    if not isinstance(system, System):
        system = model.load_system(system)
    if kind == "c":
        return CBatch(system, n)
    if kind == "c-q15":
        return CBatch(system, n, fmt="q15")
    if kind == "reference":
        return ReferenceBatch(system, n)
    if kind == "reference-scalar":
        return ScalarBatch([ReferenceController(system) for _ in range(n)])
    raise ValueError(f"unknown controller kind '{kind}' (one of {', '.join(KINDS)})")


def mode_name(code: int) -> str:
    return MODES[int(code)]


__all__ = ["CBatch", "ScalarBatch", "ReferenceBatch", "make", "KINDS", "CRUISE", "AVOID", "HOLD",
           "default_controller_path", "mode_name"]
