"""The fixed-point control step (``fz_step_q15``): its generated configuration and its Python mirror.

:func:`derive` turns a validated :class:`~fuzzygen.model.System` into the integer constants of
``fz_vehicle_q15_t`` (the generator renders them into ``<name>_q15.c``); :class:`FixedStep` is a
bit-exact mirror of ``fz_step_q15`` in Python integers, so every target can be held to it with
zero tolerance. :func:`pulse_bound_us` is the derived bound between the fixed-point step and the
float path (``fz_step`` with float32 tables); docs/targets.md gives the derivation.

Input units: lengths in mm, angles in 0.01 degree (``FZ_Q15_UNITS_PER_M``, ``..._PER_DEG``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from . import sampling
from .model import Controller, PwmSpec, System, Variable, output_for
from .symmetry import antisymmetric_outputs

UNITS_PER_M = 1000
UNITS_PER_DEG = 100
#: Input units per physical unit of each role's error.
ROLE_UNITS = {"distance": UNITS_PER_M, "orientation": UNITS_PER_DEG, "depth": UNITS_PER_M}
THRUSTERS = ("right", "left", "vertical")
MODES = ("cruise", "avoid", "hold")
#: fz_input_q15_t.lvs_status (FZ_LVS_* of fz_step.h): no frame, a frame with nothing in range,
#: d_hat valid with psi_hat untrusted, d_hat and psi_hat trusted
LVS_NO_FRAME, LVS_NO_WALL, LVS_D_ONLY, LVS_D_PSI = 0, 1, 2, 3
LVS_STATUS = ("no_frame", "no_wall", "d_only", "d_psi")

Q15_ONE = 32768
Q28_ONE = 1 << 28
THRUST_MAX = 65535   # |horizontal thrust| saturation before the modifier, Q15
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1


class NotRepresentable(ValueError):
    """The configuration does not fit the fixed-point formats (the message says which part;
    ``field``, when set, is the dotted path of the controller file's field at fault)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


# ----------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Scale:
    """``fz_q15_scale``: ``w = clamp(v, lo, hi) * pre``, ``q = sat16(w + floor((w * mul + add) / 2^16))``.

    The multiplier is 1 + mul / 2^16 (17 bits) times ``pre = 2^p``. ``slope`` and ``offset`` are
    the exact map it approximates: ``q = floor(v * slope + offset)``.
    """

    lo: int
    hi: int
    pre: int
    mul: int
    add: int
    slope: float = field(compare=False)
    offset: float = field(compare=False)

    def __call__(self, v: int) -> int:
        w = min(max(int(v), self.lo), self.hi) * self.pre
        return min(max(w + ((w * self.mul + self.add) >> 16), -32768), 32767)

    def unsaturated(self, v: int) -> int:
        w = int(v) * self.pre
        return w + ((w * self.mul + self.add) >> 16)

    def ideal(self, v: float) -> float:
        """The exact pre-floor value the integer map approximates (not saturated)."""
        return v * self.slope + self.offset


def derive_scale(slope: float, offset: float, what: str) -> Scale:
    """Integer constants for ``q = floor(v * slope + offset)`` on 16-bit arithmetic.

    ``pre = 2^p`` with ``pre <= slope < 2 pre`` and ``mul = round((slope / pre - 1) * 2^16)``;
    ``[lo, hi]`` are the inputs where q first saturates; ``lo * pre`` and ``hi * pre`` must fit
    int16 and the accumulator int32.
    """
    if not (math.isfinite(slope) and slope >= 1.0):
        raise NotRepresentable(
            f"{what}: {slope:.6g} Q15 counts per input unit; the fixed-point step needs at least 1 "
            "(the saturation point must lie within 32767 input units)")
    add = int(math.floor(offset * 65536 + 0.5))
    p = int(math.floor(math.log2(slope)))
    while (1 << p) > slope:
        p -= 1
    while (1 << (p + 1)) <= slope:
        p += 1
    mul = int(math.floor((slope / (1 << p) - 1) * 65536 + 0.5))
    if mul > 65535:
        p, mul = p + 1, 0
    pre = 1 << p
    if pre > 32767:
        raise NotRepresentable(f"{what}: {slope:.6g} Q15 counts per input unit is too steep for int16 inputs")
    probe = Scale(0, 0, pre, mul, add, slope, offset)
    hi = max(0, math.ceil((32767 - offset) / slope) - 2)
    while probe.unsaturated(hi) < 32767:
        hi += 1
    lo = min(0, math.floor((-32768 - offset) / slope) + 2)
    while probe.unsaturated(lo) > -32768:
        lo -= 1
    if not (-32768 <= lo * pre and hi * pre <= 32767):
        raise NotRepresentable(f"{what}: the saturation points {lo}, {hi} do not fit int16 after the x{pre} scaling")
    acc = [lo * pre * mul + add, hi * pre * mul + add]
    if min(acc) < INT32_MIN or max(acc) > INT32_MAX:
        raise NotRepresentable(f"{what}: the input offset is too large for the 32-bit accumulator")
    return Scale(lo, hi, pre, mul, add, slope, offset)


@dataclass(frozen=True)
class GapScale:
    """``fz_q15_gap_scale_t``: the rate map of the first AVOID step after n lost periods,
    ``q = map(floor(d / 2^shift))`` with d = e - e_last over the n + 1 periods."""

    map: Scale
    shift: int

    def __call__(self, d: int) -> int:
        return self.map(d >> self.shift)


#: Longest LVS dropout (hold_steps) the fixed-point step keeps a rate map for.
MAX_GAP_MAPS = 64


def derive_gap_scales(de: Scale, n_max: int, what: str) -> tuple[GapScale, ...]:
    """The rate maps for gaps of n = 1 .. n_max lost periods: ``de``'s exact map with the slope
    divided by n + 1, on d shifted right by the fewest bits that keep 1 count per input unit."""
    out = []
    for n in range(1, n_max + 1):
        shift = 0
        while de.slope * (1 << shift) / (n + 1) < 1.0:
            shift += 1
        out.append(GapScale(derive_scale(de.slope * (1 << shift) / (n + 1), de.offset, f"{what} over {n + 1} periods"),
                            shift))
    return tuple(out)


@dataclass(frozen=True)
class Fpd:
    """One FPD controller (``fz_fpd_q15_config_t``)."""

    role: str
    controller: str
    e: Scale
    de: Scale
    k_tau: tuple[int, ...]      # Q14 of k_tau * span
    surfaces: tuple[str, ...]   # C symbols of the tables, e.g. fz_openrov_distance_t_n1
    outputs: tuple[str, ...]    # output names
    #: the second output is the first's negation by construction (symmetry.antisymmetric_outputs):
    #: fz_step_q15 reads only the first table and negates its lookup (FZ_FPD_Q15_MIRROR)
    mirror: bool = False
    #: rate maps after 1 .. hold_steps lost periods (distance and orientation; empty for depth)
    gap_de: tuple[GapScale, ...] = ()


@dataclass(frozen=True)
class Pwm:
    """One ESC map (``fz_pwm_q15_t``); index 0 forward (T > 0), 1 reverse."""

    modifier: tuple[int, int]   # Q13
    zero_band: tuple[int, int]  # Q15 of r
    base: tuple[int, int]       # Q19 us
    span: tuple[int, int]       # Q4 us
    neutral: int                # Q19 us
    spec: PwmSpec = field(compare=False)

    @property
    def limits_us(self) -> tuple[int, int]:
        """The whole-us pulse range the integer map can produce."""
        lo = self.base[1] - Q15_ONE * self.span[1]
        hi = self.base[0] + Q15_ONE * self.span[0]
        return (lo + (1 << 18)) >> 19, (hi + (1 << 18)) >> 19


@dataclass(frozen=True)
class FixedVehicle:
    """``fz_vehicle_q15_t`` of a system."""

    name: str
    distance: Fpd
    orientation: Fpd
    depth: Fpd
    pwm: tuple[Pwm, Pwm, Pwm]
    detect_range: int           # mm
    d_ref: int                  # mm
    psi_ref: int                # 0.01 deg
    cruise_thrust: int          # Q15
    hold_steps: int
    period_s: float
    vertical_trim: int = 0      # Q15
    brake_k: int = 0            # Q16 mm per (mm per period)^2: the speed entry's stopping distance (0: off)

    @property
    def fpds(self) -> tuple[Fpd, Fpd, Fpd]:
        return (self.distance, self.orientation, self.depth)


def _axis_map(var: Variable, scale: float, units: float) -> tuple[float, float]:
    """(slope, offset) of ``q = floor(v * slope + offset)`` for an input of ``units`` per physical unit."""
    lo, hi = var.universe.min, var.universe.max
    q = 65536.0 / (hi - lo)
    return q / (scale * units), 0.5 - lo * q - 32768.0


def _round(x: float) -> int:
    return int(math.floor(x + 0.5))


def _fpd(system: System, role: str, mirror: bool = True) -> Fpd:
    c: Controller = system.controllers[system.vehicle.roles[role]]
    units = ROLE_UNITS[role]
    outs = [output_for(c, "right"), output_for(c, "left")] if role == "orientation" else list(c.outputs)
    if "q15" not in c.table.dtypes:
        raise NotRepresentable(f"controller '{c.name}' has no Q15 table (table.dtype)")
    for pts, name in zip(c.table.points, ("columns", "rows")):
        if pts < 3 or (pts - 1) & (pts - 2):
            raise NotRepresentable(f"controller '{c.name}': Q15 tables need 2^k + 1 {name}, got {pts}")
    e = derive_scale(*_axis_map(c.error, c.error.scale, units), f"{c.name}.{c.error.name}")
    de = derive_scale(*_axis_map(c.rate, c.rate.scale * system.control_period_s, units), f"{c.name}.{c.rate.name}")
    k_tau = []
    for o in outs:
        k = _round(o.scale * sampling.output_span(o) * 16384)
        if not 1 <= k <= 16384:
            raise NotRepresentable(f"{c.name}.{o.name}: k_tau * span = {o.scale * sampling.output_span(o):g} "
                                   "must be in (0, 1] (one controller commands at most full thrust)")
        k_tau.append(k)
    prefix = system.name.lower()
    mirror = mirror and len(outs) == 2 and antisymmetric_outputs(c, outs[0].name, outs[1].name)
    gaps = ()
    if role != "depth":
        hold = system.vehicle.supervisor.hold_steps
        if hold > MAX_GAP_MAPS:
            raise NotRepresentable(f"vehicle.supervisor.hold_steps = {hold}: the fixed-point step keeps one rate "
                                   f"map per dropout length, at most {MAX_GAP_MAPS}",
                                   field="vehicle.supervisor.hold_steps")
        gaps = derive_gap_scales(de, hold, f"{c.name}.{c.rate.name}")
    return Fpd(role, c.name, e, de, tuple(k_tau), tuple(f"fz_{prefix}_{c.name}_{o.name}".lower() for o in outs),
               tuple(o.name for o in outs), mirror, gaps)


def _pwm(p: PwmSpec, thruster: str) -> Pwm:
    mods = (p.forward_modifier, p.reverse_modifier)
    if not all(0 < m < 4 for m in mods):
        raise NotRepresentable(f"{thruster}: modifiers must be below 4 for the Q13 command")
    if not (0 <= p.min_us and p.max_us < 4095):
        raise NotRepresentable(f"{thruster}: pulses must lie in [0, 4095) us for the Q19 pulse")
    span = (_round((p.max_us - p.neutral_us - p.deadband_us) * 16),
            _round((p.neutral_us - p.min_us - p.deadband_us) * 16))
    base = (_round((p.neutral_us + p.deadband_us) * 524288), _round((p.neutral_us - p.deadband_us) * 524288))
    if base[1] - Q15_ONE * span[1] < 0:
        raise NotRepresentable(f"{thruster}: min_us below 0 after rounding")
    return Pwm(modifier=tuple(_round(m * 8192) for m in mods),
               zero_band=tuple(min(65535, _round(p.zero_band * m * 32768)) for m in mods),
               base=base, span=span, neutral=_round(p.neutral_us * 524288), spec=p)


def _detect_mm(detect_m: float) -> int:
    """Largest k with float32(k / 1000) <= float32(detect_m): the float path's decision on mm inputs."""
    lim = np.float32(detect_m)
    k = int(math.floor(detect_m * UNITS_PER_M)) + 2
    while np.float32(k) / np.float32(UNITS_PER_M) > lim:
        k -= 1
    return k


def derive(system: System, mirror: bool = True) -> FixedVehicle:
    """The fixed-point configuration of ``system``; :class:`NotRepresentable` says what does not fit.

    ``mirror=False`` keeps an antisymmetric output pair as two tables (what a controller without
    the antisymmetry costs; the benchmark measures it)."""
    if system.vehicle is None:
        raise NotRepresentable("the controller file has no 'vehicle' section")
    v = system.vehicle
    s = v.supervisor
    return FixedVehicle(
        name=system.name.lower(),
        distance=_fpd(system, "distance"), orientation=_fpd(system, "orientation", mirror), depth=_fpd(system, "depth"),
        pwm=tuple(_pwm(v.pwm[t], t) for t in THRUSTERS),
        detect_range=_detect_mm(s.detect_range_m), d_ref=_round(s.d_ref_m * UNITS_PER_M),
        psi_ref=_round(s.psi_ref_deg * UNITS_PER_DEG),
        cruise_thrust=min(32767, max(-32768, _round(s.cruise_thrust * Q15_ONE))),
        hold_steps=s.hold_steps, period_s=system.control_period_s,
        vertical_trim=min(32767, max(-32768, _round(v.vertical_trim * Q15_ONE))),
        brake_k=s.brake_k(system.control_period_s))


# ----------------------------------------------------------------------------------------
# Rendering (the generator's view of <name>_q15.{h,c})
# ----------------------------------------------------------------------------------------

def _scale_c(s: Scale) -> str:  # noqa: D103
    return f"{{ {s.lo}, {s.hi}, {s.pre}u, {s.mul}u, {s.add}L }}"


def view(system: System, mirror: bool = True) -> dict:
    """Template context of ``q15.h.j2`` / ``q15.c.j2``: ``error`` is set when nothing can be generated."""
    prefix = system.name.lower()
    ctx = {"symbol": f"fz_{prefix}_vehicle_q15", "tables_header": f"{prefix}_tables.h",
           "guard": f"FZ_GEN_{prefix.upper()}_Q15_H", "error": None}
    try:
        fv = derive(system, mirror)
    except NotRepresentable as exc:
        ctx["error"] = str(exc).replace('"', "'")
        return ctx
    fpds = []
    for f in fv.fpds:
        k = list(f.k_tau) + [0] * (2 - len(f.k_tau))
        surf = [f"&{s}" for s in f.surfaces] + ["0"] * (2 - len(f.surfaces))
        n_out = f"{len(f.surfaces)}u"
        if f.mirror:   # the second table is not read: a step-only build leaves it out
            surf[1] = "0"
            n_out = f"{n_out} | FZ_FPD_Q15_MIRROR, /* {f.outputs[1]} = -{f.outputs[0]} (rule base antisymmetric) */"
        else:
            n_out += ","
        fpds.append({"comment": f"{f.role}: {f.controller} ({', '.join(f.outputs)})", "e": _scale_c(f.e),
                     "de": _scale_c(f.de), "n_out": n_out, "k_tau": ", ".join(f"{x}u" for x in k),
                     "surfaces": ", ".join(surf)})
    pwm = [{"comment": t, "text": f"{{ {{ {p.modifier[0]}u, {p.modifier[1]}u }}, {{ {p.zero_band[0]}u, "
                                  f"{p.zero_band[1]}u }}, {{ {p.base[0]}L, {p.base[1]}L }}, "
                                  f"{{ {p.span[0]}u, {p.span[1]}u }}, {p.neutral}L }}"}
           for t, p in zip(THRUSTERS, fv.pwm)]
    gaps = []
    for f in (fv.distance, fv.orientation):
        sym = f"fz_{prefix}_{f.role}_gap_de"
        rows = [f"{{ {_scale_c(g.map)}, {g.shift}u }}, /* {n} lost */" for n, g in enumerate(f.gap_de, start=1)]
        gaps.append({"symbol": sym if rows else "0", "rows": rows, "role": f.role})
    avr = []   # <name>_q15_avr.inc: (symbol, value) of the scales fz_step_q15_avr.S takes as immediates
    for f, key in zip(fv.fpds, ("d", "o", "z")):
        for name, sc in (("e", f.e), ("de", f.de)):
            p = sc.pre.bit_length() - 1
            avr += [(f"fzq_{key}_{name}_{field}", val) for field, val in
                    (("lo", sc.lo), ("hi", sc.hi), ("pre", sc.pre), ("p", p), ("mul", sc.mul), ("add", sc.add))]
        avr += [(f"fzq_{key}_k{i}", k) for i, k in enumerate(f.k_tau)]
        avr.append((f"fzq_{key}_n_out", len(f.surfaces) | (0x80 if f.mirror else 0)))
    avr.append(("fzq_trim", fv.vertical_trim))
    avr.append(("fzq_brake_k", fv.brake_k))
    for t, pw in enumerate(fv.pwm):
        avr += [(f"fzq_pwm{t}_{f}", v) for f, v in (
            ("mod0", pw.modifier[0]), ("mod1", pw.modifier[1]), ("zb0", pw.zero_band[0]), ("zb1", pw.zero_band[1]),
            ("base0", pw.base[0]), ("base1", pw.base[1]), ("span0", pw.span[0]), ("span1", pw.span[1]),
            ("neutral", pw.neutral))]
    ctx["avr"] = avr
    ctx["avr_surfaces"] = [(f"fzq_{key}_s{i}", sym) for f, key in zip(fv.fpds, ("d", "o", "z"))
                           for i, sym in enumerate(f.surfaces[:1 if f.mirror else 2])]
    ctx.update({"fpds": fpds, "pwm": pwm, "gaps": gaps, "detect_range": fv.detect_range, "d_ref": fv.d_ref,
                "psi_ref": fv.psi_ref, "cruise": fv.cruise_thrust, "hold_steps": fv.hold_steps,
                "vertical_trim": fv.vertical_trim, "brake_k": fv.brake_k})
    return ctx


def render(system: System, env, base: dict, mirror: bool = True) -> dict[str, str]:
    """``{<name>_q15.h: text, <name>_q15.c: text}`` (called by :func:`fuzzygen.codegen.render`)."""
    prefix = system.name.lower()
    ctx = dict(base)
    ctx.update(view(system, mirror))
    files = {}
    for name, template in ((f"{prefix}_q15.h", "q15.h.j2"), (f"{prefix}_q15.c", "q15.c.j2"),
                           (f"{prefix}_q15_avr.inc", "q15_avr.inc.j2")):
        ctx["file"] = name
        files[name] = env.get_template(template).render(q15_header=f"{prefix}_q15.h",
                                                        avr_inc=f"{prefix}_q15_avr.inc", **ctx)
    return files


# ----------------------------------------------------------------------------------------
# The bit-exact mirror of fz_step_q15
# ----------------------------------------------------------------------------------------

def lookup_q15(table, x: int, y: int) -> int:
    """Scalar ``fz_lookup_q15`` (the same numbers as :func:`fuzzygen.sampling.lookup_q15`, and as
    :meth:`fuzzygen.sizing.MeshTableQ15.lookup` for a table of the scheme "mesh")."""
    if not isinstance(table, np.ndarray):
        return int(table.lookup(np.array([x]), np.array([y]))[0])
    ny, nx = table.shape
    px = ((x + 32768) & 0xFFFF) * (nx - 1)
    py = ((y + 32768) & 0xFFFF) * (ny - 1)
    ix, fx, iy, fy = px >> 16, px & 0xFFFF, py >> 16, py & 0xFFFF
    a, b = int(table[iy, ix]), int(table[iy, ix + 1])
    c, d = int(table[iy + 1, ix]), int(table[iy + 1, ix + 1])
    top = a + (((b - a) * fx + 32768) >> 16)
    bot = c + (((d - c) * fx + 32768) >> 16)
    return top + (((bot - top) * fy + 32768) >> 16)


def _sub_sat(a: int, b: int) -> int:
    return min(max(a - b, INT32_MIN), INT32_MAX)


#: ``fz_recip_q15``: floor((2^31 - 1) / x) at the 257 knots x = 2^15 + 128 j (C: fz_step_q15.c).
RECIP_Q15 = tuple(((1 << 31) - 1) // ((1 << 15) + 128 * j) for j in range(257))


def _recip_q15(dh: int) -> int:
    """~2^31 / dh for dh in [2^15, 2^16): the knots' linear interpolation (their differences are < 256)."""
    i, f = (dh - (1 << 15)) >> 7, dh & 127
    return RECIP_Q15[i] - (((RECIP_Q15[i] - RECIP_Q15[i + 1]) * f) >> 7)


def _recip_err() -> float:
    dh = np.arange(1 << 15, 1 << 16, dtype=np.int64)
    knots = np.array(RECIP_Q15, dtype=np.int64)
    i = (dh - (1 << 15)) >> 7
    v = knots[i] - (((knots[i] - knots[i + 1]) * (dh & 127)) >> 7)
    return float(np.max(np.abs(v - (1 << 31) / dh)))


#: max |_recip_q15(dh) - 2^31 / dh| over every dh (exhaustive).
RECIP_ERR = _recip_err()
#: Bound on |_ratio_q15(n, d) - 2^15 n / d| in Q15 LSB: the 16-bit operands (n and d truncated
#: after the common normalisation: 1), the reciprocal (RECIP_ERR times nh / 2^16 < 1), the rounding (0.5).
RATIO_ERR_LSB = 1.5 + RECIP_ERR


def _ratio_q15(n: int, d: int) -> int:
    """Q15 of n / d for n < d, d > 2^28: d normalised to [2^31, 2^32), both cut to their top 16 bits,
    nh times the reciprocal of dh (:func:`_recip_q15`), rounded half up, at most 32768."""
    s = 0
    while (d << s) < 1 << 31:
        s += 1
    nh, dh = (n << s) >> 16, (d << s) >> 16
    return min((nh * _recip_q15(dh) + 32768) >> 16, Q15_ONE)


#: fz_step.h FZ_HYST_N1_ON / _OFF, FZ_HYST_N2_ON / _OFF (thrust fractions) and their Q15
#: (fz_step_q15.h FZ_HYST_*_Q15 = round(x * 32768)): the no-chatter hysteresis of T_N1 and T_N2,RM.
HYST_N1 = (0.007, 0.0035)
HYST_N2 = (0.08, 0.04)
#: A far wall lost is forgotten once the heading is this far from the one that faces it
#: (FZ_WALL_AHEAD_DEG of fz_step.c; FZ_WALL_AHEAD, 0.01 deg, of fz_step_q15.c): it no longer lies ahead.
WALL_AHEAD_DEG = 90.0
WALL_AHEAD = 9000
HYST_N1_Q15 = tuple(int(math.floor(x * 32768 + 0.5)) for x in HYST_N1)
HYST_N2_Q15 = tuple(int(math.floor(x * 32768 + 0.5)) for x in HYST_N2)


#: fz_step.h: the speed entry's margin (mm), the closing step it saturates at (mm per period) and
#: the range (m) within which the float step rounds its operands to whole mm
BRAKE_MARGIN_MM, BRAKE_STEP_MAX_MM, BRAKE_DOMAIN_M = 500, 255, 1000.0


def brake_entry_f32(brake_k: int, seen: bool, gap: int, d_hat: float, d_ref: float, e_last: float | None) -> bool:
    """fz_step's speed entry (float32 inputs; the decision in whole mm, as fz_step_q15)."""
    f = np.float32
    if not (seen and e_last is not None and gap == 0 and brake_k):
        return False
    d, r, p = f(d_hat), f(d_ref), f(e_last)
    lim = f(BRAKE_DOMAIN_M)
    if not (d < lim and -lim < r < lim and -lim < p < lim):
        return False

    def mm(x):
        x = f(f(x) * f(1000.0))
        return int(f(x + f(0.5))) if x >= 0 else -int(f(f(0.5) - x))
    dh, dr, el = mm(d), mm(r), mm(p)
    if not (dh <= 65535 and 0 <= dr <= 65535 and 0 <= el <= 65535):
        return False
    e = dh - dr
    st = el - e
    if st <= 0:
        return False
    st = min(st, BRAKE_STEP_MAX_MM)
    return e <= st + ((st * st * brake_k) >> 16) + BRAKE_MARGIN_MM


def hysteresis(direction: int, v, on, off):
    """(output, new direction): v passes from |v| >= on, then while its sign stays and |v| >= off."""
    sg = (v > 0) - (v < 0)
    if not (abs(v) >= on) and not (sg == direction and sg != 0 and abs(v) >= off):
        return (0 if isinstance(v, int) else 0.0), 0
    return v, sg


def _dbl_sat(e: int) -> int:
    """2 e saturated to int32 (the heading hold's error counts twice)."""
    return max(-(1 << 31), min((1 << 31) - 1, 2 * e))


def wrap_heading(e: int) -> int:
    """fz_step_q15's heading error wrap: one turn (36000) off above 18000 or below -18000."""
    return e - 36000 if e > 18000 else (e + 36000 if e < -18000 else e)


def command_q28(p: Pwm, t: int) -> int:
    return min(t, THRUST_MAX) * p.modifier[0] if t > 0 else min(-t, THRUST_MAX) * p.modifier[1]


def command_q15(m: int) -> int:
    return Q15_ONE if m >= Q28_ONE else (m + 4096) >> 13


def pulse_q19(p: Pwm, t: int, r: int) -> int:
    k = 0 if t > 0 else 1
    if r < p.zero_band[k]:
        return p.neutral
    return p.base[0] + r * p.span[0] if k == 0 else p.base[1] - r * p.span[1]


class FixedStep:
    """Python mirror of ``fz_step_q15`` (Python integers, exact).

    ``tables`` maps the C table symbols (``fz_<name>_<controller>_<output>``) to Q15 arrays
    shaped (ny, nx). :meth:`step` returns the ``fz_output_q15_t`` fields plus the unrounded
    ``pulse_q19`` and the thrust ``t`` of each thruster, and ``gap``, the periods without a usable
    LVS measurement before this step.
    """

    def __init__(self, vehicle: FixedVehicle, tables: Mapping[str, np.ndarray]) -> None:
        self.v = vehicle
        self.tables = {k: np.asarray(a, dtype=np.int64) if isinstance(a, np.ndarray) else a for k, a in tables.items()}
        self.reset()

    def reset(self) -> None:
        self.prev: dict[str, int | None] = {"distance": None, "orientation": None, "depth": None, "heading": None}
        self.heading_hold = 0
        self.dir_n1 = self.dir_n2 = 0
        self.d_ref, self.psi_ref, self.cruise_thrust = self.v.d_ref, self.v.psi_ref, self.v.cruise_thrust
        self.blind_steps = 0
        self.mode = 0
        self.seen_far = False      # distance has_prev 2 (FZ_SEEN_FAR) rather than 1
        self.wall_heading = 0      # heading that faces the far wall last seen (0.01 deg)
        self.wall_heading_ok = False

    def _fpd(self, f: Fpd, e: int, gap: int = 0, key: str | None = None) -> list[int]:
        key = key or f.role
        prev = self.prev[key]
        de = 0 if prev is None else _sub_sat(e, prev)
        self.prev[key] = e
        gap = min(gap, len(f.gap_de))
        # after a dropout the change over the whole gap goes through that gap's rate map
        qx, qy = f.e(e), (f.gap_de[gap - 1](de) if gap and prev is not None else f.de(de))
        if f.mirror:   # FZ_FPD_Q15_MIRROR: the second lookup is the first's negation, saturated
            y = lookup_q15(self.tables[f.surfaces[0]], qx, qy)
            return [(y * f.k_tau[0]) >> 14, (min(-y, 32767) * f.k_tau[1]) >> 14]
        return [(lookup_q15(self.tables[s], qx, qy) * k) >> 14 for s, k in zip(f.surfaces, f.k_tau)]

    def _brake_entry(self, d_hat: int, gap: int) -> bool:
        """Brake for the speed seen: right after a usable frame, a frame beyond detect_range within
        the stopping distance of the closing step st = e_last - e (fz_step.h)."""
        prev = self.prev["distance"]
        if not (prev is not None and gap == 0 and self.v.brake_k and d_hat <= 65535
                and 0 <= self.d_ref <= 65535 and 0 <= prev <= 65535):
            return False
        e = d_hat - self.d_ref
        st = prev - e
        if st <= 0:
            return False
        st = min(st, BRAKE_STEP_MAX_MM)
        return e <= st + ((st * st * self.v.brake_k) >> 16) + BRAKE_MARGIN_MM

    def step(self, d_hat: int, psi_hat: int, depth: int, depth_ref: int, lvs_status: int = LVS_D_PSI,
             depth_valid: bool = True, imu_valid: bool = False, heading: int = 0) -> dict:
        v = self.v
        gap = self.blind_steps
        usable = lvs_status in (LVS_D_ONLY, LVS_D_PSI)
        psi_ok = lvs_status == LVS_D_PSI
        if usable:
            self.blind_steps = 0
            mode = 1 if d_hat <= v.detect_range else 0
            brake = mode == 0 and self._brake_entry(d_hat, gap)
        elif self.prev["distance"] is not None and not self.seen_far:   # a near wall: hold
            self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
            mode = 2
        elif self.prev["distance"] is not None and not (self.wall_heading_ok and imu_valid and abs(
                wrap_heading(_sub_sat(heading, self.wall_heading))) >= WALL_AHEAD):
            # a far wall lost: HOLD while the frames stay lost, until the heading is turned away from it
            self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
            mode = 2
        else:
            if self.prev["distance"] is not None:   # turned away from the far wall: forgotten
                self.prev["distance"] = self.prev["orientation"] = None
            if lvs_status == LVS_NO_WALL:
                mode = 0
            else:   # nothing seen and no frame: HOLD, never CRUISE blind
                self.blind_steps = min(self.blind_steps + 1, 0xFFFF)
                mode = 2
        tn1, tn2 = [0, 0], [0, 0]
        hold_fpd = False
        brake = usable and brake
        e_heading = None
        if mode == 1:
            self.seen_far = False
            tn1 = self._fpd(v.distance, _sub_sat(d_hat, self.d_ref), gap) + [0]
            if psi_ok:
                tn2 = self._fpd(v.orientation, _sub_sat(self.psi_ref, psi_hat), gap)
            else:   # psi_hat untrusted: the heading hold below
                self.prev["orientation"] = None
        elif mode == 0:
            if usable:   # a wall beyond detect_range: its errors recorded for the rate
                tn1 = [self.cruise_thrust, 0]
                if brake:   # braking for the speed seen: the distance FPD, at most the cruise thrust
                    tn1 = [min(self.cruise_thrust, self._fpd(v.distance, _sub_sat(d_hat, self.d_ref))[0]), 0]
                self.prev["distance"] = _sub_sat(d_hat, self.d_ref)
                self.prev["orientation"] = _sub_sat(self.psi_ref, psi_hat) if psi_ok else None
                self.seen_far = True
                self.wall_heading = _sub_sat(heading, _sub_sat(9000, psi_hat)) if psi_ok else heading
                self.wall_heading_ok = bool(imu_valid)
            else:
                self.prev["distance"] = self.prev["orientation"] = None
                tn1 = [self.cruise_thrust, 0]
        elif self.prev["distance"] is not None and not self.seen_far and self.blind_steps <= v.hold_steps:
            # HOLD near: (e_last, 0), reverse only
            hold_fpd = True
            tn1 = [min(0, self._fpd(v.distance, self.prev["distance"])[0]), 0]
        if mode == 1:
            hold_heading = not psi_ok
        else:   # CRUISE, HOLD far or with nothing seen, a near HOLD after an untrusted AVOID step
            hold_heading = self.prev["distance"] is None or self.seen_far or self.prev["heading"] is not None
        if hold_heading and imu_valid:
            # heading hold: the orientation FPD on the heading change since the hold began
            if self.prev["heading"] is None:
                self.heading_hold = heading
            e_heading = _dbl_sat(wrap_heading(_sub_sat(heading, self.heading_hold)))
            tn2 = self._fpd(v.orientation, e_heading, key="heading")
        else:
            self.prev["heading"] = None    # trusted AVOID, near HOLD or no IMU: captured again afterwards
        raw_n1, raw_n2 = tn1[0], tn2[0]
        tn1[0], self.dir_n1 = hysteresis(self.dir_n1, tn1[0], *HYST_N1_Q15)
        _, self.dir_n2 = hysteresis(self.dir_n2, tn2[0], *HYST_N2_Q15)
        if self.dir_n2 == 0:
            tn2 = [0, 0]    # LM follows RM's band
        self.mode = mode
        if depth_valid:
            tz = [max(-32768, min(32767, self._fpd(v.depth, _sub_sat(depth_ref, depth))[0] + v.vertical_trim))]
        else:
            self.prev["depth"] = None
            tz = [0]
        t = [tn1[0] + tn2[0], tn1[0] + tn2[1], tz[0]]
        m = [command_q28(p, x) for p, x in zip(v.pwm, t)]
        r = [command_q15(x) for x in m]
        peak = max(m[0], m[1])
        if peak > Q28_ONE:
            r[:2] = [Q15_ONE if x == peak else _ratio_q15(x, peak) for x in m[:2]]
        pq = [pulse_q19(p, x, y) for p, x, y in zip(v.pwm, t, r)]
        return {"pulse_us": tuple((x + (1 << 18)) >> 19 for x in pq), "command": tuple(r), "t_n1": tn1[0],
                "t_n2_rm": tn2[0], "t_n2_lm": tn2[1], "t_z": tz[0], "mode": mode, "pulse_q19": tuple(pq),
                "t": tuple(t), "m": tuple(m), "gap": gap, "hold_fpd": hold_fpd, "e_heading": e_heading,
                "heading_hold": self.heading_hold, "raw_n1": raw_n1, "raw_n2": raw_n2, "brake": brake}


__all__ = ["Scale", "GapScale", "MAX_GAP_MAPS", "derive_gap_scales", "Fpd", "Pwm", "FixedVehicle", "FixedStep", "NotRepresentable", "derive", "derive_scale",
           "LVS_NO_FRAME", "LVS_NO_WALL", "LVS_D_ONLY", "LVS_D_PSI", "LVS_STATUS",
           "view", "render", "lookup_q15", "UNITS_PER_M", "UNITS_PER_DEG", "ROLE_UNITS"]


# ----------------------------------------------------------------------------------------
# The derived bound between fz_step_q15 and the float path (docs/targets.md, "The bound")
# ----------------------------------------------------------------------------------------

U32 = 2.0 ** -24            #: float32 unit roundoff
F32_LOOKUP_TOL = 1e-6       #: |float32 C lookup - exact bilinear| (fuzzygen.tables.F32_LOOKUP_TOL)
LOOKUP_Q15_LSB = 1.5        #: Q15 table entries (0.5 LSB) + fz_lookup_q15 rounding (1 LSB)


def _ulp_err(*values: float) -> float:
    """Sum of half-ulps of float32 roundings of values of these magnitudes."""
    tot = 0.0
    for v in values:
        a = abs(v)
        if a > 0 and math.isfinite(a):
            tot += 2.0 ** (math.floor(math.log2(a)) - 24)
    return tot


@dataclass(frozen=True)
class SurfaceSlope:
    """Largest change of a float32 table per Q15 input count along x (error) and y (rate)."""

    gx: float
    gy: float
    span: float

    @classmethod
    def of(cls, table_f32, span: float) -> "SurfaceSlope":
        if not isinstance(table_f32, np.ndarray):   # a mesh (sizing.MeshTableF32)
            gx, gy = table_f32.slopes_per_count()
            return cls(gx, gy, span)
        t = np.asarray(table_f32, dtype=np.float64)
        ny, nx = t.shape
        gx = float(np.abs(np.diff(t, axis=1)).max()) * (nx - 1) / 65536.0
        gy = float(np.abs(np.diff(t, axis=0)).max()) * (ny - 1) / 65536.0
        return cls(gx, gy, span)


def lookup_error(table_f32, span: float) -> float:
    """|Q15 lookup - float32 lookup| of one surface at the same input position, output units.

    Uniform tables: the Q15 entries (0.5 LSB) and fz_lookup_q15's rounding (1 LSB), plus the
    float32 lookup's tolerance. A mesh (both builds hold the same nodes): the entries (0.5 LSB)
    and the barycentric sum's rounding (0.5 LSB); the Q15 fraction within 2 counts of 32768,
    which moves the value by 2 / 32768 of the largest neighbour difference per axis
    (:func:`fuzzygen.sizing.q15_interp_slack`); the float32 lookup's roundings
    (:func:`fuzzygen.sizing.f32_slack`, on the float32 values) and the float32 values' own rounding.
    """
    if isinstance(table_f32, np.ndarray):
        return LOOKUP_Q15_LSB * span / 32768 + F32_LOOKUP_TOL
    v = table_f32.data.astype(np.float64)
    ddx = float(np.max(np.abs(np.diff(v, axis=1))))
    ddy = float(np.max(np.abs(np.diff(v, axis=0))))
    m = float(np.max(np.abs(v)))
    f32 = 2.0 ** -24 * (6 * max(ddx, ddy) + 8 * m + 4 * 2 * max(ddx, ddy)) + 2.0 ** -24 * m
    return span / 32768 + 2.0 * (ddx + ddy) / 32768 + f32


@dataclass
class StepBound:
    """Per-thruster bound of one step: |pulse_fixed - pulse_float| <= us (before rounding)."""

    us: tuple[float, float, float]
    thrust: tuple[float, float, float]     # bound on |thrust_fixed - thrust_float| after desaturation
    discontinuous: tuple[bool, bool, bool]  # within the bound of the zero band or of T = 0
    gap: int = 0                            # HOLD periods before this AVOID step (de spans them)


class BoundTracker:
    """Follows a vector sequence and bounds |fz_step_q15 - fz_step| for each step (float32 tables).

    The bound adds, per FPD output: the table input positions (fixed map within 0.75 count of
    the exact one, float path within the float32 roundings of its inputs, differences and
    divisions), times the largest table slope per count; the Q15 table and lookup rounding
    (1.5 LSB) and the float lookup tolerance; the Q14 output scale. Then the Q13 modifier,
    the Q15 command rounding (and the desaturation ratio, which adds the other thruster's
    error and RATIO_ERR_LSB + 0.5 LSB), times the pulse span, plus 0.01 us for the float pulse arithmetic.
    ``tables_f32`` maps the surface symbols to the float32 tables.
    """

    def __init__(self, system: System, fv: FixedVehicle, tables_f32: Mapping[str, np.ndarray]) -> None:
        self.v = fv
        self.slopes: dict[str, SurfaceSlope] = {}
        self.ks: dict[str, float] = {}
        self.lookup_err: dict[str, float] = {}
        for f in fv.fpds:
            c = system.controllers[f.controller]
            for sym, name in zip(f.surfaces, f.outputs):
                o = c.output(name)
                span = sampling.output_span(o)
                self.slopes[sym] = SurfaceSlope.of(tables_f32[sym], span)
                self.ks[sym] = o.scale * span
                self.lookup_err[sym] = lookup_error(tables_f32[sym], span)
        # a mirrored output is the first's lookup negated: add how far the float tables are from
        # negations of each other, and the saturation of -(-32768) to 32767 (1 LSB)
        self.mirror_dev: dict[str, float] = {}
        for f in fv.fpds:
            if f.mirror:
                a, b = (np.asarray(getattr(tables_f32[x], "data", tables_f32[x]), dtype=np.float64)
                        for x in f.surfaces)   # meshes of a mirrored pair share their nodes
                self.mirror_dev[f.surfaces[1]] = float(np.abs(a + b).max()) + self.slopes[f.surfaces[0]].span / 32768
        self.cruise_f = float(np.float32(system.vehicle.supervisor.cruise_thrust))
        self.trim_f = float(np.float32(system.vehicle.vertical_trim))
        self.reset()

    def reset(self) -> None:
        self.prev: dict[str, float | None] = {"distance": None, "orientation": None, "depth": None, "heading": None}

    def _fpd(self, f: Fpd, e_units: float, inputs: tuple[float, ...], gap: int = 0,
             key: str | None = None) -> list[float]:
        key = key or f.role
        units = ROLE_UNITS[f.role]
        phys = [abs(x) / units for x in inputs]
        e = e_units / units
        err_e = _ulp_err(*phys, e)                      # float32 inputs and the subtraction
        prev = self.prev[key]
        if prev is None:
            err_de = 0.0
        else:
            pe = prev / units
            err_de = err_e + _ulp_err(*phys, pe) + _ulp_err(e - pe) + 4 * U32 * abs(e - pe)
        pos_gap = 0.0
        if f.gap_de:
            gap = min(gap, len(f.gap_de))     # a longer gap is rated over hold_steps + 1 periods
        if gap and prev is not None:
            # over a gap of n periods: the float rate (e - e_last) / (T (n + 1)) has one more
            # rounding (the product T (n + 1)); the fixed step maps e - e_last through the gap's
            # map, within 0.75 count like the others, after dropping `shift` low bits
            g = f.gap_de[min(gap, len(f.gap_de)) - 1]
            err_de = err_de / (gap + 1) + 2 * U32 * abs(e - pe) / (gap + 1)
            pos_gap = ((1 << g.shift) - 1) * f.de.slope / (gap + 1)
        self.prev[key] = e_units
        pos_e = 0.75 + 0.05 + f.e.slope * units * err_e * (1 + 4 * U32)
        pos_de = 0.75 + 0.05 + pos_gap + f.de.slope * units * err_de * (1 + 4 * U32)
        out = []
        for sym, k in zip(f.surfaces, f.k_tau):
            sl, ks = self.slopes[sym], self.ks[sym]
            dv = sl.gx * pos_e + sl.gy * pos_de + self.lookup_err[sym] + self.mirror_dev.get(sym, 0.0)
            out.append(ks / sl.span * dv + abs(k / 16384.0 - ks) + 1 / 32768 + U32)
        return out

    def step(self, vec, fixed_res: dict, float_thrust: tuple[float, float, float]) -> StepBound:
        """``vec``: the Vector; ``fixed_res``: FixedStep.step() result; ``float_thrust``: fz_output_t.thrust."""
        v = self.v
        mode = fixed_res["mode"]
        tn1, tn2 = [0.0], [0.0, 0.0]
        if vec.reset:
            self.reset()
        # periods without a usable measurement before this step, when the rate spans them
        gap = fixed_res["gap"] if self.prev["distance"] is not None else 0
        psi_ok = vec.lvs_status == LVS_D_PSI
        if fixed_res.get("e_heading") is None:   # no heading hold this step: captured again afterwards
            self.prev["heading"] = None
        if mode == 1:
            tn1 = self._fpd(v.distance, vec.d_hat - vec.d_ref, (vec.d_hat, vec.d_ref), gap)
            if psi_ok:
                tn2 = self._fpd(v.orientation, vec.psi_ref - vec.psi_hat, (vec.psi_ref, vec.psi_hat), gap)
            else:   # psi_hat untrusted: the heading hold below, orientation FPD reset
                self.prev["orientation"] = None
        elif mode == 0:
            tn1 = [abs(v.cruise_thrust / 32768 - self.cruise_f) + U32]
            if fixed_res.get("brake"):
                # braking for the speed seen: the distance FPD (rate over one period), at most the
                # cruise thrust on both sides (the min widens the difference by neither)
                tn1 = [max(tn1[0], self._fpd(v.distance, vec.d_hat - vec.d_ref, (vec.d_hat, vec.d_ref), 0)[0])]
            if vec.lvs_status in (LVS_D_ONLY, LVS_D_PSI):   # fz_step records the errors of a wall beyond detect_range
                self.prev["distance"] = vec.d_hat - vec.d_ref
                self.prev["orientation"] = vec.psi_ref - vec.psi_hat if psi_ok else None
            else:
                self.prev["distance"] = self.prev["orientation"] = None
        elif fixed_res.get("hold_fpd"):
            # HOLD within hold_steps: the distance FPD at e_last with de = 0 on both sides (min(0, .)
            # does not widen the difference)
            pe = self.prev["distance"]
            tn1 = self._fpd(v.distance, pe, (pe + vec.d_ref, vec.d_ref), 0)
        if fixed_res.get("e_heading") is not None:
            # heading hold (CRUISE, HOLD): e = heading - hold (one more rounding when wrapped by 360 deg)
            e_h, hold = fixed_res["e_heading"], fixed_res["heading_hold"]
            wrapped = e_h != 2 * (vec.heading - hold)
            tn2 = self._fpd(v.orientation, e_h, (2 * vec.heading, 2 * hold, 72000 if wrapped else 0), key="heading")
        if vec.depth_valid:
            tz = self._fpd(v.depth, vec.depth_ref - vec.depth, (vec.depth_ref, vec.depth))
            if v.vertical_trim or self.trim_f:
                # the trim's Q15 rounding, the float sum's rounding, and the saturation at +1
                # (float clamps to 1.0, the fixed sum to 32767 / 32768)
                tz = [tz[0] + abs(v.vertical_trim / 32768 - self.trim_f) + 2 * U32 + 1 / 32768]
        else:
            self.prev["depth"] = None
            tz = [0.0]
        dT = [tn1[0] + tn2[0], tn1[0] + tn2[1], tz[0]]
        t = fixed_res["t"]
        dm = []
        for p, x, d in zip(v.pwm, t, dT):
            k = 0 if x > 0 else 1
            mod = (p.spec.forward_modifier, p.spec.reverse_modifier)[k]
            dm.append(mod * (d + 1 / 32768) + abs(x) / 32768 * abs(p.modifier[k] / 8192 - mod) + 2 * U32)
        m_fixed = [x / Q28_ONE for x in fixed_res["m"]]
        dr = [d + 0.5 / 32768 for d in dm]
        if max(m_fixed[:2]) > 1 - max(dm[:2]):           # either path may desaturate RM / LM
            dr[0] = dr[1] = dm[0] + dm[1] + (RATIO_ERR_LSB + 0.5) / 32768
        us, dthr, disc = [], [], []
        for i, (p, x) in enumerate(zip(v.pwm, t)):
            k = 0 if x > 0 else 1
            mod = (p.spec.forward_modifier, p.spec.reverse_modifier)[k]
            span = (p.spec.max_us - p.spec.neutral_us - p.spec.deadband_us,
                    p.spec.neutral_us - p.spec.min_us - p.spec.deadband_us)[k]
            us.append(span * dr[i] + 0.01)
            dthr.append(dr[i] / min(p.spec.forward_modifier, p.spec.reverse_modifier) + dT[i])
            ft = abs(float_thrust[i])
            zb = p.spec.zero_band
            disc.append(bool(abs(ft - zb) <= dthr[i] or ft <= dthr[i]))
        return StepBound(tuple(us), tuple(dthr), tuple(disc), gap if mode == 1 else 0)
