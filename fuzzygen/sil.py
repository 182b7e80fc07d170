"""Controllers in the loop: the generated C step (through cffi) and its Python mirror.

:class:`CController` runs ``fz_step`` of the generated tables for a controller file.
:class:`ReferenceController` is a line-by-line Python mirror of ``fz_step`` (supervisor, FPD,
mixing, PWM) whose surfaces are evaluated by scikit-fuzzy (``surfaces="reference"``) or by the
Python mirrors of the table lookups (``"f32"``/``"q15"``), so a difference between C and
reference points at one stage. Both have the same interface::

    c = CController.from_yaml("firmware/controllers/openrov.yaml")
    rm_us, lm_us, v_us = c.step(d_hat_m, psi_hat_deg, lvs_status, depth_m, depth_ref_m)
    c.last            # dict of the step's intermediate signals (mode, T_N1, T_N2, thrust, pulse)
    c.psi_ref_deg = 150.0   # setpoints may be changed between steps (turn-away manoeuvre)

``lvs_status`` is one of fuzzygen.fixed.LVS_NO_FRAME, LVS_NO_WALL, LVS_D_ONLY, LVS_D_PSI (the
FZ_LVS_* of fz_step.h: no frame, a frame with nothing in range, d_hat with psi_hat untrusted,
both trusted); a bool is refused (TypeError), since True would read as LVS_NO_WALL.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from . import cbind, codegen, fixed, model, reference, tables
from .model import PwmSpec, System, output_for
from .output import seal, verify_set, write_files

MODES = ("cruise", "avoid", "hold")


def lvs_status_of(lvs_status) -> int:
    """The FZ_LVS_* value (int); a bool is refused, it would silently mean no frame / no wall."""
    if isinstance(lvs_status, (bool, np.bool_)):
        raise TypeError("lvs_status is an FZ_LVS_* value (fuzzygen.fixed.LVS_*), not a bool")
    return int(lvs_status)


@functools.lru_cache(maxsize=1)
def generator_fingerprint() -> str:
    """SHA-256 of the generator's own sources (the package's .py and template files): part of
    the key of generated files cached outside ``firmware/generated``, so that a changed generator
    never reuses files an older one wrote."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".j2") and "__pycache__" not in p.parts):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def generated_sources(system: System, generated_dir: str | Path | None = None) -> Path:
    """The generated ``<name>_tables.c`` for ``system``.

    Uses ``generated_dir`` (default ``firmware/generated``) when its manifest matches the
    controller file's hash (``make test`` checks that those files are what the generator writes);
    otherwise generates into ``build/gen/<sha>-<generator>/`` once and reuses it.
    """
    name = system.name.lower()
    candidates = []
    if generated_dir is not None:
        candidates.append(Path(generated_dir))
    else:
        candidates.append(cbind.firmware_dir() / "generated")
    cache = cbind.cache_root() / "gen" / f"{system.sha256[:16]}-{generator_fingerprint()[:12]}"
    candidates.append(cache)
    for d in candidates:
        # only a whole set: every file the manifest lists has the recorded SHA-256 (a set cut
        # short between two renames, or edited by hand, is regenerated instead)
        man = verify_set(d, f"{name}.json")
        if man is not None and man.get("sha256") == system.sha256 and f"{name}_tables.c" in man["files"]:
            return d / f"{name}_tables.c"
    files = seal(codegen.render(system, tables.tabulate(system)), f"{name}.json")
    write_files(files, cache)
    return cache / f"{name}_tables.c"


class CController:
    """The generated C step function, through cffi."""

    def __init__(self, system: System, fmt: str = "f32", generated_dir: str | Path | None = None,
                 **build_kwargs) -> None:
        if system.vehicle is None:
            from .errors import FuzzygenError
            raise FuzzygenError("the controller file has no 'vehicle' section, so there is no step "
                                "function to run", file=system.source)
        self.system = system
        self.ffi, self.lib = cbind.load(generated_sources(system, generated_dir), fmt, **build_kwargs)
        self.cfg = getattr(self.lib, f"fzpy_fz_{system.name.lower()}_vehicle")()
        self.state = self.ffi.new("fz_state_t *")
        self._in = self.ffi.new("fz_input_t *")
        self._out = self.ffi.new("fz_output_t *")
        self.last: dict = {}
        self.reset()

    @classmethod
    def from_yaml(cls, path: str | Path, fmt: str = "f32", **kw) -> "CController":
        return cls(model.load_system(path), fmt, **kw)

    def reset(self) -> None:
        self.lib.fz_state_init(self.state, self.cfg)

    def forget_obstacle(self) -> None:
        """``fz_forget_obstacle``: lost frames give CRUISE again instead of HOLD."""
        self.lib.fz_forget_obstacle(self.state)

    def set_heading_hold(self, hold_deg: float, heading_deg: float) -> None:
        """Hold ``hold_deg`` from the next step on (the mission's heading, e.g. after a turn-away):
        the heading state as if the hold had been captured at ``hold_deg`` and the last step had
        seen ``heading_deg`` (so the first rate is 0)."""
        st = self.state
        st.heading_hold_deg = hold_deg
        st.heading.prev_e = 2.0 * wrap_deg(heading_deg - hold_deg)
        st.heading.has_prev = 1

    @property
    def psi_ref_deg(self) -> float:
        return self.state.psi_ref_deg

    @psi_ref_deg.setter
    def psi_ref_deg(self, v: float) -> None:
        self.state.psi_ref_deg = v

    @property
    def d_ref_m(self) -> float:
        return self.state.d_ref_m

    @d_ref_m.setter
    def d_ref_m(self, v: float) -> None:
        self.state.d_ref_m = v

    @property
    def cruise_thrust(self) -> float:
        return self.state.cruise_thrust

    @cruise_thrust.setter
    def cruise_thrust(self, v: float) -> None:
        self.state.cruise_thrust = v

    def step(self, d_hat_m: float, psi_hat_deg: float, lvs_status: int, depth_m: float,
             depth_ref_m: float, heading_deg: float | None = None) -> tuple[int, int, int]:
        """One control step; returns the (right, left, vertical) pulses in µs. ``lvs_status``:
        FZ_LVS_* (fixed.LVS_*); ``heading_deg``: the IMU heading (clockwise, deg), None for no
        valid IMU."""
        i = self._in
        i.d_hat_m, i.psi_hat_deg, i.lvs_status = d_hat_m, psi_hat_deg, lvs_status_of(lvs_status) & 0xFF
        i.depth_m, i.depth_ref_m = depth_m, depth_ref_m
        i.heading_deg, i.imu_valid = (0.0, 0) if heading_deg is None else (heading_deg, 1)
        o = self._out
        rc = self.lib.fz_step(self.cfg, self.state, i, o)
        if rc != 0:
            raise RuntimeError(f"fz_step returned {rc}")
        self.last = {"mode": MODES[o.mode], "t_n1": o.t_n1, "t_n2_rm": o.t_n2_rm, "t_n2_lm": o.t_n2_lm,
                     "t_z": o.t_z, "gain": o.gain, "thrust": tuple(o.thrust), "pulse": tuple(o.pulse),
                     "pulse_us": tuple(o.pulse_us)}
        return tuple(o.pulse_us)


class ReferenceController:
    """Python mirror of ``fz_step``, with surfaces from scikit-fuzzy or the table mirrors.

    Arithmetic is float64 (the C is float32); ``surfaces="reference"`` makes this the
    controller the YAML describes, without tables.
    """

    def __init__(self, system: System, surfaces: str = "reference") -> None:
        if system.vehicle is None:
            from .errors import FuzzygenError
            raise FuzzygenError("the controller file has no 'vehicle' section", file=system.source)
        self.system = system
        self.v = system.vehicle
        self.mode_surfaces = surfaces
        self._brake_k = self.v.supervisor.brake_k(system.control_period_s)
        roles = self.v.roles
        self.dist = system.controllers[roles["distance"]]
        self.orient = system.controllers[roles["orientation"]]
        self.depth = system.controllers[roles["depth"]]
        self._systems = {c.name: reference.build(c) for c in (self.dist, self.orient, self.depth)}
        self._tables = {}
        if surfaces in ("f32", "q15"):
            for r in tables.tabulate(system):
                for s in r.surfaces:
                    self._tables[(r.controller.name, s.surface.output.name)] = s
        elif surfaces != "reference":
            raise ValueError("surfaces must be 'reference', 'f32' or 'q15'")
        self.last: dict = {}
        self.reset()

    @classmethod
    def from_yaml(cls, path: str | Path, surfaces: str = "reference") -> "ReferenceController":
        return cls(model.load_system(path), surfaces)

    def reset(self) -> None:
        s = self.v.supervisor
        self.prev = {"distance": None, "orientation": None, "depth": None, "heading": None}
        self.heading_hold_deg = 0.0
        self.dir_n1 = self.dir_n2 = 0
        self.d_ref_m, self.psi_ref_deg, self.cruise_thrust = s.d_ref_m, s.psi_ref_deg, s.cruise_thrust
        self.blind_steps = 0
        self.mode = "cruise"
        self.seen_far = False      # distance has_prev 2 (FZ_SEEN_FAR) rather than 1
        self.wall_heading_deg = 0.0   # heading that faces the far wall last seen
        self.wall_heading_ok = False

    def forget_obstacle(self) -> None:
        """Mirror of ``fz_forget_obstacle``."""
        self.prev["distance"] = self.prev["orientation"] = None

    def set_heading_hold(self, hold_deg: float, heading_deg: float) -> None:
        """Hold ``hold_deg`` from the next step on (the mission's heading, e.g. after a turn-away):
        the heading state as if the hold had been captured at ``hold_deg`` and the last step had
        seen ``heading_deg`` (so the first rate is 0)."""
        self.heading_hold_deg = hold_deg
        self.prev["heading"] = 2.0 * wrap_deg(heading_deg - hold_deg)

    def _surface(self, controller, en: float, den: float) -> dict[str, float]:
        if self.mode_surfaces == "reference":
            if math.isnan(en) or math.isnan(den):
                return {o.name: 0.0 for o in controller.outputs}
            out = reference.evaluate(controller, np.array([en]), np.array([den]),
                                     system=self._systems[controller.name])
            return {k: float(v[0]) for k, v in out.items()}
        def lookup(rep, e, de):
            return rep.lookup_q15(e, de) if self.mode_surfaces == "q15" else rep.lookup_f32(e, de)
        return {o.name: float(lookup(self._tables[(controller.name, o.name)], np.array([en]), np.array([den]))[0])
                for o in controller.outputs}

    def _fpd(self, role: str, controller, e: float, periods: int = 1) -> dict[str, float]:
        """One FPD step; ``role`` names the state (``heading``: the orientation FPD's heading hold)."""
        if not math.isfinite(e):
            self.prev[role] = None
            return {o.name: 0.0 for o in controller.outputs}
        # fz_step: dt = period_s * (gap + 1) in float32 (exact for gap = 0)
        dt = float(np.float32(self.system.control_period_s) * np.float32(periods)) if periods > 1 \
            else self.system.control_period_s
        de = 0.0 if self.prev[role] is None else (e - self.prev[role]) / dt
        self.prev[role] = e
        vals = self._surface(controller, e / controller.error.scale, de / controller.rate.scale)
        return {o.name: o.scale * vals[o.name] for o in controller.outputs}

    def step(self, d_hat_m: float, psi_hat_deg: float, lvs_status: int, depth_m: float,
             depth_ref_m: float, heading_deg: float | None = None) -> tuple[int, int, int]:
        sup = self.v.supervisor
        gap = self.blind_steps
        st = lvs_status_of(lvs_status) & 0xFF
        usable = st in (fixed.LVS_D_ONLY, fixed.LVS_D_PSI) and math.isfinite(d_hat_m)
        psi_ok = st == fixed.LVS_D_PSI and math.isfinite(psi_hat_deg)
        if usable:
            self.blind_steps = 0
            mode = "avoid" if d_hat_m <= sup.detect_range_m else "cruise"
            brake = mode == "cruise" and fixed.brake_entry_f32(self._brake_k, True, gap, d_hat_m, self.d_ref_m,
                                                               self.prev["distance"])
        elif self.prev["distance"] is not None and not self.seen_far:   # a near wall: hold
            self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
            mode = "hold"
        elif self.prev["distance"] is not None and not (
                self.wall_heading_ok and heading_deg is not None and math.isfinite(heading_deg)
                and abs(float(np.float32(wrap_deg(np.float32(heading_deg) - np.float32(self.wall_heading_deg)))))
                >= fixed.WALL_AHEAD_DEG):
            # a far wall lost: HOLD while the frames stay lost, until the heading is turned away from it
            self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
            mode = "hold"
        else:
            if self.prev["distance"] is not None:   # turned away from the far wall: forgotten
                self.prev["distance"] = self.prev["orientation"] = None
            if st == fixed.LVS_NO_WALL:
                mode = "cruise"
            else:   # nothing seen and no frame: HOLD (neutral, heading held), never CRUISE blind
                self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
                mode = "hold"
        gap = min(gap, sup.hold_steps)             # a longer gap is rated over hold_steps + 1
        tn1 = tn2_rm = tn2_lm = 0.0
        if mode == "avoid":
            self.seen_far = False
            tn1 = self._fpd("distance", self.dist, d_hat_m - self.d_ref_m, gap + 1)[self.dist.outputs[0].name]
            if psi_ok:
                o = self._fpd("orientation", self.orient, self.psi_ref_deg - psi_hat_deg, gap + 1)
                tn2_rm, tn2_lm = o[output_for(self.orient, "right").name], o[output_for(self.orient, "left").name]
            else:   # psi_hat untrusted: the heading hold below
                self.prev["orientation"] = None
        elif mode == "cruise":
            if usable:   # a wall beyond detect_range: its errors recorded for the first AVOID rate
                tn1 = self.cruise_thrust
                if brake:   # braking for the speed seen: the distance FPD, at most the cruise thrust
                    tn1 = min(tn1, self._fpd("distance", self.dist, d_hat_m - self.d_ref_m)[self.dist.outputs[0].name])
                self.prev["distance"] = d_hat_m - self.d_ref_m
                self.prev["orientation"] = self.psi_ref_deg - psi_hat_deg if psi_ok else None
                self.seen_far = True
                # the heading that faces it (fz_step: float32 heading + (psi_hat - 90); psi_hat
                # untrusted: the heading, the wall taken as ahead)
                self.wall_heading_ok = heading_deg is not None and math.isfinite(heading_deg)
                if self.wall_heading_ok:
                    self.wall_heading_deg = float(np.float32(np.float32(heading_deg)
                                                             + np.float32(np.float32(psi_hat_deg) - np.float32(90.0)))) \
                        if psi_ok else float(np.float32(heading_deg))
            else:
                self.prev["distance"] = self.prev["orientation"] = None
                tn1 = self.cruise_thrust
        elif self.prev["distance"] is not None and not self.seen_far and self.blind_steps <= sup.hold_steps:
            # hold near the wall, first hold_steps periods: distance table at (e_last, 0), reverse only
            tn1 = min(0.0, self._fpd("distance", self.dist, self.prev["distance"])[self.dist.outputs[0].name])
        # hold: the distance and orientation FPDs keep their last error
        if mode == "avoid":
            hold_heading = not psi_ok
        else:   # CRUISE, HOLD far or with nothing seen, a near HOLD after an untrusted AVOID step
            hold_heading = self.prev["distance"] is None or self.seen_far or self.prev["heading"] is not None
        if hold_heading and heading_deg is not None and math.isfinite(heading_deg):
            # heading hold: the orientation FPD on the heading change since the hold began
            # (captured on the first such step after a trusted AVOID step, a near HOLD, a reset
            # or an IMU outage)
            if self.prev["heading"] is None:
                self.heading_hold_deg = heading_deg
            # twice the heading error: the orientation tables with k_e / 2 and k_de / 2
            o = self._fpd("heading", self.orient, 2.0 * wrap_deg(heading_deg - self.heading_hold_deg))
            tn2_rm, tn2_lm = o[output_for(self.orient, "right").name], o[output_for(self.orient, "left").name]
        else:
            self.prev["heading"] = None    # trusted AVOID, near HOLD or no IMU: captured again afterwards
        # no chatter: T_N1 and T_N2,RM through the hysteresis (LM with RM)
        tn1, self.dir_n1 = fixed.hysteresis(self.dir_n1, tn1, *fixed.HYST_N1)
        tn2_rm, self.dir_n2 = fixed.hysteresis(self.dir_n2, tn2_rm, *fixed.HYST_N2)
        if self.dir_n2 == 0:
            tn2_lm = 0.0
        self.mode = mode
        e_z = depth_ref_m - depth_m
        tz = self._fpd("depth", self.depth, e_z)[self.depth.outputs[0].name]
        if math.isfinite(e_z):
            tz += float(np.float32(self.v.vertical_trim))
        pwm = [self.v.pwm[t] for t in ("right", "left", "vertical")]
        thrust = [tn1 + tn2_rm, tn1 + tn2_lm, tz]
        gain = desaturate(pwm[:2], thrust)
        thrust[2] = min(1.0, max(-1.0, thrust[2]))
        pulse = [pwm_pulse(p, t) for p, t in zip(pwm, thrust)]
        pulse_us = tuple(int(math.floor(p + 0.5)) for p in pulse)
        self.last = {"mode": mode, "t_n1": tn1, "t_n2_rm": tn2_rm, "t_n2_lm": tn2_lm, "t_z": tz, "gain": gain,
                     "thrust": tuple(thrust), "pulse": tuple(pulse), "pulse_us": pulse_us}
        return pulse_us


def wrap_deg(e):
    """fz_step's heading error wrap: 360 deg off above 180 or below -180 (once; numpy arrays too)."""
    return np.where(e > 180.0, e - 360.0, np.where(e < -180.0, e + 360.0, e)) if isinstance(e, np.ndarray) \
        else (e - 360.0 if e > 180.0 else (e + 360.0 if e < -180.0 else e))


def pwm_command(p: PwmSpec, thrust: float) -> float:
    """Mirror of ``fz_pwm_command``."""
    if not math.isfinite(thrust):
        return 0.0
    return thrust * (p.forward_modifier if thrust > 0 else p.reverse_modifier)


def pwm_pulse(p: PwmSpec, thrust: float) -> float:
    """Mirror of ``fz_pwm_pulse``."""
    if not math.isfinite(thrust) or abs(thrust) < p.zero_band:
        return p.neutral_us
    m = min(1.0, max(-1.0, pwm_command(p, thrust)))
    if m > 0:
        return p.neutral_us + p.deadband_us + m * (p.max_us - p.neutral_us - p.deadband_us)
    return p.neutral_us - p.deadband_us + m * (p.neutral_us - p.min_us - p.deadband_us)


def desaturate(pwms: list[PwmSpec], thrust: list[float]) -> float:
    """Mirror of ``fz_mix_desaturate`` (in place on ``thrust``); returns the gain."""
    for i, t in enumerate(thrust[:len(pwms)]):
        if not math.isfinite(t):
            thrust[i] = 0.0
    peak = max([1.0] + [abs(pwm_command(p, t)) for p, t in zip(pwms, thrust)])
    gain = 1.0 / peak
    if peak > 1.0:
        for i in range(len(pwms)):
            thrust[i] *= gain
    return gain
