"""Prototype for README Deviations "brake for the speed you have" (issue item 2), not shipped:
the shipped C step (kind 'c') in the stress campaign with the supervisor's detection rule changed
from outside, per run and per step, so no C, assembly or config change is needed to measure it.

    PYTHONPATH=. .venv/bin/python benchmarks/proto_brake_stress.py fast,oblique,bursts,combined,model40 300 30001 out.json

v_hat: the closing speed from the sightings, (previous e_d - e_d) / ((gap + 1) T), clipped to
[0, PROTO_V_MAX]; t_brake = PROTO_T_BRAKE (s). PROTO_MODE:
  all   AVOID when d_hat - v_hat t_brake <= detect_range (a writable copy of the config with
        detect_range_m moved per step);
  far   the same, only after a far sighting (distance has_prev 2);
  latch like all, and once in AVOID (has_prev 1) it is left only beyond detect_range + t_brake V_MAX;
  coast detection unchanged; while detect_range < d_hat <= detect_range + v_hat t_brake, CRUISE
        runs with cruise thrust PROTO_COAST (0: neutral, heading still held).
PROTO_T_BRAKE=0 reproduces the shipped step (same figures as `fuzzygen campaign --stress`).
"""
import os, sys, json, numpy as np
from fuzzygen.sim import controllers as ctl, stress
from fuzzygen.sim.scenario import load_scenario

T_BRAKE = float(os.environ.get("PROTO_T_BRAKE", "0"))
V_MAX = float(os.environ.get("PROTO_V_MAX", "1.5"))
COAST = float(os.environ.get("PROTO_COAST", "0"))
MODE = os.environ.get("PROTO_MODE", "all")   # all: any recorded error; far: only after a far sighting

class ProtoC(ctl.CBatch):
    def step(self, d_hat, psi_hat, valid, depth, depth_ref, heading=None):
        res = ctl._empty(self.n)
        i_, o = self._in, self._out
        step = self.lib.fz_step
        if not hasattr(self, '_mcfg'):
            self._mcfg = self.ffi.new('fz_vehicle_config_t *', self.cfg[0])
        cfg = self._mcfg
        R = float(cfg.detect_range_m)
        T = float(self.system.control_period_s)
        H = int(self.system.vehicle.supervisor.hold_steps)
        mode, tn1, tr, tl, tz, gain = (res[k] for k in ("mode", "t_n1", "t_n2_rm", "t_n2_lm", "t_z", "gain"))
        thrust, pulse, pulse_us = res["thrust"], res["pulse"], res["pulse_us"]
        dh, ph, va = d_hat.tolist(), psi_hat.tolist(), valid.tolist()
        dz, dr = depth.tolist(), np.broadcast_to(depth_ref, (self.n,)).tolist()
        hd = [float("nan")] * self.n if heading is None else np.broadcast_to(heading, (self.n,)).tolist()
        for k, ptr in enumerate(self._ptrs):
            hp = ptr.distance.has_prev
            v = 0.0
            if va[k] >= 2 and hp and dh[k] == dh[k] and (MODE == "all" or hp == 2):
                v = (ptr.distance.prev_e - (dh[k] - ptr.d_ref_m)) / (T * (min(ptr.blind_steps, H) + 1))
                v = min(max(v, 0.0), V_MAX)
            if MODE == "latch" and va[k] >= 2 and hp == 1:   # in AVOID: leave only beyond R + t_brake * V_MAX
                v = V_MAX
            coast = False
            if MODE == "coast":   # detection unchanged; CRUISE thrust replaced while d_hat - v t_brake <= R < d_hat
                coast = va[k] >= 2 and dh[k] == dh[k] and dh[k] > R and dh[k] - T_BRAKE * v <= R
                if coast:
                    ct = ptr.cruise_thrust
                    ptr.cruise_thrust = COAST
            else:
                cfg.detect_range_m = R + T_BRAKE * v
            i_.d_hat_m, i_.psi_hat_deg, i_.lvs_status = dh[k], ph[k], int(va[k]) & 0xFF   # lvs_status
            i_.depth_m, i_.depth_ref_m = dz[k], dr[k]
            i_.heading_deg, i_.imu_valid = (hd[k], 1) if hd[k] == hd[k] else (0.0, 0)
            r = step(cfg, ptr, i_, o)
            cfg.detect_range_m = R
            if coast:
                ptr.cruise_thrust = ct
            if r != 0:
                raise RuntimeError("fz_step failed")
            mode[k], tn1[k], tr[k], tl[k], tz[k], gain[k] = o.mode, o.t_n1, o.t_n2_rm, o.t_n2_lm, o.t_z, o.gain
            thrust[k] = tuple(o.thrust); pulse[k] = tuple(o.pulse); pulse_us[k] = tuple(o.pulse_us)
        return res

_make = ctl.make
def make(kind, system, n):
    if kind == "c":
        if not isinstance(system, ctl.System):
            system = ctl.model.load_system(system)
        return ProtoC(system, n)
    return _make(kind, system, n)
ctl.make = make

if __name__ == "__main__":
    conds = sys.argv[1].split(",")
    n = int(sys.argv[2]); seed = int(sys.argv[3]); out = sys.argv[4]
    scn = load_scenario("campaign")
    r = stress.run_stress(scn, conds, n=n, base_seed=seed, workers=2, batch=150, kind="c")
    print(f"COAST={COAST} T_BRAKE={T_BRAKE} V_MAX={V_MAX} MODE={MODE}"); print(r.report())
    json.dump({"t_brake": T_BRAKE, "rows": r.rows(), "seeds": r.seeds.tolist(),
               "metrics": {k: {m: np.asarray(v).tolist() for m, v in d.items()} for k, d in r.metrics.items()}}, open(out, "w"))
