"""Golden vectors: measurement sequences with the results every target must reproduce.

A :class:`Vector` is one control period (``fzt_vector_t`` in firmware/targets/common/fzt_harness.h):
integer measurements for ``fz_step_q15`` (mm, 0.01 deg), the same measurements as float32 for
``fz_step`` (m, deg; NaN where a measurement is invalid), the setpoints, and whether the states
are reset first. :func:`golden_vectors` builds a deterministic set of episodes (approach, turn-away,
LVS dropouts with hold, invalid depth, saturation and desaturation, the zero band, extreme and
saturating inputs, random walks). Results are 22 32-bit words (``fzt_result_t``): words 0-10 from
the fixed-point step (computed by the bit-exact mirror :class:`fuzzygen.fixed.FixedStep`),
words 11-21 from the float step (computed by the host C build of the same sources).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace

import numpy as np

from .. import fixed

RESET, DEPTH_VALID, IMU_VALID = 1, 4, 8
LVS_SHIFT = 4   # flags bits 4-7: lvs_status (fzt_harness.h FZT_LVS_SHIFT)
RESULT_WORDS = 22
INT32 = (1 << 31) - 1


def f32(x: float) -> float:
    return float(np.float32(x))


def f32_bits(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def bits_f32(w: int) -> float:
    return struct.unpack("<f", struct.pack("<I", w & 0xFFFFFFFF))[0]


@dataclass(frozen=True)
class Vector:
    """One control period for both steps."""

    reset: bool
    d_hat: int          # mm
    psi_hat: int        # 0.01 deg
    depth: int          # mm
    depth_ref: int      # mm
    lvs_status: int     # fixed.LVS_NO_FRAME .. LVS_D_PSI (any byte: others are missing frames)
    depth_valid: bool
    d_ref: int          # mm
    psi_ref: int        # 0.01 deg
    nan_lvs: bool = False   # the float inputs carry NaN for d_hat and psi_hat (lvs_status is then not usable)
    imu_valid: bool = False
    heading: int = 0        # 0.01 deg (IMU heading, clockwise)

    def __post_init__(self) -> None:
        if isinstance(self.lvs_status, (bool, np.bool_)):
            raise TypeError("Vector.lvs_status is an FZ_LVS_* value (fixed.LVS_*), not a bool")

    @property
    def flags(self) -> int:
        return (RESET if self.reset else 0) | ((self.lvs_status & 0xFF) << LVS_SHIFT) | \
            (DEPTH_VALID if self.depth_valid else 0) | (IMU_VALID if self.imu_valid else 0)

    @property
    def usable(self) -> bool:
        """d_hat is usable (FZ_LVS_D_ONLY or FZ_LVS_D_PSI)."""
        return self.lvs_status in (fixed.LVS_D_ONLY, fixed.LVS_D_PSI)

    @property
    def f_heading(self) -> float:
        """The heading as the float step gets it (float32 deg)."""
        return float(np.float32(self.heading) / np.float32(fixed.UNITS_PER_DEG))

    def floats(self) -> tuple[float, ...]:
        """(d_hat m, psi_hat deg, depth m, depth_ref m, d_ref m, psi_ref deg) as float32 values."""
        um, ud = np.float32(fixed.UNITS_PER_M), np.float32(fixed.UNITS_PER_DEG)
        vals = [np.float32(self.d_hat) / um, np.float32(self.psi_hat) / ud, np.float32(self.depth) / um,
                np.float32(self.depth_ref) / um, np.float32(self.d_ref) / um, np.float32(self.psi_ref) / ud]
        out = [float(v) for v in vals]
        if self.nan_lvs:
            out[0] = out[1] = math.nan
        if not self.depth_valid:
            out[2] = math.nan
        return tuple(out)

    def words(self) -> list[int]:
        ints = [self.d_hat, self.psi_hat, self.depth, self.depth_ref, self.d_ref, self.psi_ref]
        return [self.flags] + [v & 0xFFFFFFFF for v in ints] + [f32_bits(f) for f in self.floats()] + \
            [self.heading & 0xFFFFFFFF, f32_bits(self.f_heading)]


def _clip32(v: float) -> int:
    return int(max(-(1 << 31), min(INT32, round(v))))


def random_extremes(n: int = 400, seed: int = 5) -> list[Vector]:
    """Random steps with extreme measurements and setpoints (int32 limits, beyond the saturation
    points) and LVS dropouts of 1 to 12 periods: the rate over the gap with saturating
    differences, HOLD expiring into CRUISE, depth dropouts, occasional resets."""
    rng = np.random.default_rng(seed)
    big = [INT32, -INT32 - 1, 1 << 30, -(1 << 30), 40000, -40000, 2401, -2401, 121, -121, 0, 1, -1]
    out = []
    for k in range(n):
        def pick(near, spread):
            return int(rng.choice(big)) if rng.random() < 0.3 else int(near + rng.integers(-spread, spread + 1))
        lvs = not (k % 17 < 1 + (k // 17) % 12) if k % 5 else bool(rng.random() > 0.3)
        out.append(Vector(k % 97 == 0, pick(600, 700), pick(9000, 9000), pick(2000, 3000),
                          pick(2000, 3000), int(lvs), bool(rng.random() > 0.1),
                          pick(500, 0) if k % 23 == 0 else 500, pick(9000, 0) if k % 29 == 0 else 9000))
    # the IMU heading, from its own generator (the draws above are unchanged)
    rng_h = np.random.default_rng([seed, 0x1311])
    for k, v in enumerate(out):
        h = int(rng_h.choice(big)) if rng_h.random() < 0.2 else int(rng_h.integers(-18000, 36000))
        out[k] = replace(v, imu_valid=bool(rng_h.random() > 0.15), heading=h)
    # lvs_status, from its own generator: a usable frame is d_hat only (psi_hat untrusted) one
    # time in three; a lost one is no frame, a frame with nothing in range, or an unknown byte
    rng_s = np.random.default_rng([seed, 0x15])
    for k, v in enumerate(out):
        r = rng_s.random()
        if v.lvs_status:
            st = fixed.LVS_D_ONLY if r < 1 / 3 else fixed.LVS_D_PSI
        else:
            st = fixed.LVS_NO_FRAME if r < 0.45 else (fixed.LVS_NO_WALL if r < 0.9 else int(rng_s.integers(4, 256)))
        out[k] = replace(v, lvs_status=st)
    return out


def lvs_status_of(lvs, nan: bool) -> int:
    """A vector's lvs_status: an lvs_status as given, or a boolean (Python's or numpy's): true is
    d_hat and psi_hat trusted, false a lost frame (no frame when the float side has NaN, else a
    frame with nothing in range)."""
    if isinstance(lvs, (bool, np.bool_)):
        return fixed.LVS_D_PSI if lvs else (fixed.LVS_NO_FRAME if nan else fixed.LVS_NO_WALL)
    return int(lvs)


def golden_vectors(fv: fixed.FixedVehicle, seed: int = 20240611, random_episodes: int = 6) -> list[Vector]:
    """The deterministic golden vector set (a few hundred control periods). The lvs_status
    episodes took two random walks' place (486 vectors, 29 KB in the AVR test images: an AVR
    object stays below 32 KB)."""
    rng = np.random.default_rng(seed)
    out: list[Vector] = []

    def add(d, psi, z, zr, lvs=True, dv=True, d_ref=fv.d_ref, psi_ref=fv.psi_ref, nan=False, reset=False,
            imu=False, heading=0):
        st = lvs_status_of(lvs, nan)
        usable = st in (fixed.LVS_D_ONLY, fixed.LVS_D_PSI)
        out.append(Vector(reset, _clip32(d), _clip32(psi), _clip32(z), _clip32(zr), st, dv, _clip32(d_ref),
                          _clip32(psi_ref), nan and not usable, imu, _clip32(heading)))

    # approach a wall from beyond the detection range, yawing, while diving to the setpoint depth
    for k in range(48):
        add(2600 - 50 * k, 9000 + 1800 * math.sin(k / 5), 800 + 60 * k, 2000, reset=(k == 0))
    # turn-away manoeuvre: new heading setpoint near the wall, then back
    for k in range(16):
        add(450 + 10 * k, 9000 + 400 * k, 2000, 2000, psi_ref=15000 if k < 10 else 9000)
    # LVS dead next to the wall: HOLD for as long as the frames stay lost (three times hold_steps),
    # then the first step back rates the change over hold_steps + 1 periods; NaN on the float side
    for k in range(3 * fv.hold_steps + 4):
        add(500, 9000, 2100, 2000, lvs=False, nan=(k % 2 == 0))
    for k in range(6):
        add(700 - 20 * k, 8000, 2100, 2000)
    # a wall seen beyond detect_range and lost: HOLD for as long as the frames stay lost (no IMU);
    # seen again, lost briefly, then within range: the first AVOID step has the rate from the CRUISE
    # sightings over the gap; without any sighting (reset) an invalid frame cruises
    add(fv.detect_range + 300, 8800, 2000, 2000, reset=True)
    for k in range(fv.hold_steps + 3):
        add(fv.detect_range + 100, 9100, 2000, 2000, lvs=False, nan=(k % 2 == 0))
    add(fv.detect_range + 200, 9100, 2000, 2000)
    add(fv.detect_range + 100, 9100, 2000, 2000, lvs=False, nan=True)
    add(fv.detect_range + 100, 9100, 2000, 2000, lvs=False)
    add(fv.detect_range + 40, 9300, 2000, 2000)
    add(fv.detect_range - 60, 9200, 2000, 2000)
    add(fv.detect_range - 150, 9000, 2000, 2000, lvs=False, reset=True)
    add(fv.detect_range - 150, 9000, 2000, 2000)
    # dropouts while braking: the first step back after 1, 2 and 3 lost frames rates de over the gap
    for lost in (1, 2, 3):
        add(640 - 40 * lost, 8500 + 300 * lost, 2050, 2000)
        for k in range(lost):
            add(600, 9000, 2050, 2000, lvs=False, nan=(k % 2 == 1))
        add(560 - 40 * lost - 7, 9400 - 300 * lost, 2050, 2000)
    # invalid depth (NaN on the float side): T_z = 0, FPD reset, then back
    for k in range(8):
        add(800, 9500, 2500 + 100 * k, 2000, dv=(k < 2 or k > 5))
    # saturation: large heading errors far from the wall -> RM/LM desaturation
    for k, psi in enumerate((0, 500, 1500, 17000, 18000, -9000, 27000, 36000, 9000, 4000)):
        add(990, psi, 2000, 2000, reset=(k == 0))
    # the zero band: tiny errors around the setpoints
    for k in range(20):
        add(fv.d_ref + (k % 5) - 2, fv.psi_ref + (k % 3) - 1, 2000 + (k % 4) - 2, 2000, reset=(k == 0))
    # extremes: saturating and overflowing inputs, large jumps (de saturation), setpoint extremes
    big = [INT32, -INT32 - 1, 40000, -40000, 2400, -2400, 120, -120, 0, 1, -1]
    for k in range(30):
        add(int(rng.choice(big)) if k % 3 else 900, int(rng.choice(big + [9000, 18000])),
            int(rng.choice(big + [2000])), int(rng.choice(big + [2000])), lvs=bool(k % 7), dv=bool(k % 5),
            d_ref=int(rng.choice([fv.d_ref, 0, INT32, -INT32 - 1])) if k % 4 == 0 else fv.d_ref,
            psi_ref=int(rng.choice([fv.psi_ref, 0, 18000, -INT32 - 1])) if k % 6 == 0 else fv.psi_ref,
            reset=(k == 0))
    # random walks
    for ep in range(random_episodes):
        d = rng.uniform(300, 1500)
        psi = rng.uniform(3000, 15000)
        z = rng.uniform(0, 8000)
        zr = rng.uniform(0, 8000)
        for k in range(24):
            d += rng.normal(0, 60)
            psi += rng.normal(0, 600)
            z += rng.normal(0, 120)
            lvs = rng.random() > 0.08
            add(d, psi, z, zr, lvs=lvs, dv=rng.random() > 0.05, nan=rng.random() < 0.5, reset=(k == 0))
    # heading hold in CRUISE (IMU valid): a far wall seen while the heading drifts across 0 / 360 deg
    # (the error wrapped), an IMU outage (captured again), AVOID and back (captured again), nothing
    # seen with the heading across +-180 deg, large errors (desaturation with the cruise thrust)
    far = fv.detect_range + 400
    for k, h in enumerate((35800, 35850, 35950, 20, 150, 400, 700, 650, 500, 35990, 35700, 35500)):
        add(far - 10 * k, 9000 + 50 * k, 2000, 2000, imu=True, heading=h, reset=(k == 0))
    for k in range(4):
        add(far, 9000, 2000, 2000, imu=(k % 3 != 1), heading=1000 + 300 * k)
    add(fv.detect_range - 100, 9000, 2000, 2000, imu=True, heading=2000)
    add(fv.detect_range - 80, 9100, 2000, 2000, imu=True, heading=2100)
    for k in range(6):
        add(far, 9100, 2000, 2000, imu=True, heading=2100 + 250 * k)
    for k, h in enumerate((-17900, -17990, 17950, 17800, -17950, -17000, 0, 9000, 18000, -18000, 27000, 4500)):
        add(far, 9000, 2000, 2000, lvs=False, imu=True, heading=h, reset=(k == 0), nan=(k % 2 == 0))
    for k, h in enumerate((INT32, -INT32 - 1, 0, INT32, 36000, -36000, 1 << 30, 100)):
        add(far, 9000, 2000, 2000, lvs=(k % 2 == 0), imu=True, heading=h, reset=(k == 0))
    # a far wall lost with the IMU valid: HOLD while the heading stays within 90 deg of the one that
    # faced it (heading - (9000 - psi_hat)), then forgotten (CRUISE); across 0 / 36000 and +-18000,
    # an IMU outage (kept), and saturating extremes
    for seq in (((far, 9500, 35500), (35500, 0, 4000, 8999, 9000, 9100, 0)),
                ((far + 200, 8000, 1000), (-8000, -8999, 27001, 27000, 26000)),
                ((far, 12000, -17000), (-17000, 17500, -5001, -5000, 12000)),
                ((far, -INT32 - 1, INT32), (-INT32 - 1, 0, INT32)),
                ((far, 9000, -INT32 - 1), (-INT32 - 1, -INT32 - 1 + 8000, 30000, 20000))):
        (d0, psi0, h0), hs_ = seq
        add(d0, psi0, 2000, 2000, imu=True, heading=h0, reset=True)
        for k, h in enumerate(hs_):
            add(far, 9000, 2000, 2000, lvs=False, imu=(k != 1), heading=h, nan=(k % 2 == 0))
    # lvs_status: no frame from the start (HOLD, neutral, heading held), a frame with nothing in
    # range (CRUISE), no frame again (HOLD), an unknown status byte (a missing frame); then AVOID
    # with psi_hat untrusted (the heading of the first such step held), the near HOLD after it
    # (still held), trusted again (the orientation FPD, de = 0), untrusted far sightings (the wall
    # taken as ahead) and without the IMU
    NF, NW, DO, DP = fixed.LVS_NO_FRAME, fixed.LVS_NO_WALL, fixed.LVS_D_ONLY, fixed.LVS_D_PSI
    for k, (st, h) in enumerate(((NF, 1000), (NF, 1300), (NF, 700), (NW, 900), (NW, 1500), (NF, 1500),
                                 (NF, 2500), (200, 2600), (NW, 2600))):
        add(far, 9000, 2000, 2000, lvs=st, imu=True, heading=h, reset=(k == 0), nan=(k % 2 == 0))
    for k, (d, psi, st, h, imu) in enumerate((
            (far, 9000, DO, 3000, True), (fv.detect_range - 50, 9000, DO, 3100, True),
            (fv.detect_range - 120, 9000, DO, 3600, True), (fv.detect_range - 200, 12000, DO, 2400, True),
            (fv.detect_range - 240, 9000, NF, 1800, True), (fv.detect_range - 240, 9000, NW, 1500, True),
            (fv.detect_range - 260, 9400, DP, 1500, True), (fv.detect_range - 280, 9000, DO, 1700, True),
            (fv.detect_range - 300, 9000, DO, 900, False), (fv.detect_range - 300, 9000, NF, 900, True),
            (fv.detect_range - 310, 8800, DP, 1000, True), (fv.detect_range - 320, 9000, NF, 1200, True),
            (far, 9000, DO, 1200, True), (far, 9000, NF, 9000, True), (far, 9000, NF, 12000, True))):
        add(d, psi, 2000, 2000, lvs=st, imu=imu, heading=h, reset=(k == 0), nan=(st == NF))
    hs = rng.uniform(0, 36000)
    for k in range(40):
        hs = (hs + rng.normal(0, 300)) % 36000
        add(far + rng.normal(0, 100), 9000, 2000, 2000, lvs=rng.random() > 0.3, imu=rng.random() > 0.1,
            heading=hs, reset=(k == 0))
    # brake for the speed seen: a wall closing in beyond detect_range enters AVOID within the
    # stopping distance of the closing step (fast: entered, saturated step; slow: cruise; after a
    # lost frame: no entry; receding; beyond the float step's exact domain; an extreme setpoint)
    dr = fv.detect_range
    for seq in ((dr + 700, dr + 450, dr + 300), (dr + 2000, dr + 1400, dr + 700), (dr + 300, dr + 290, dr + 200),
                (dr + 900, None, dr + 500, dr + 350), (dr + 200, dr + 400, dr + 350),
                (10 ** 6, 99990, 99800), (dr + 600, dr + 350, None, dr + 250)):
        for k, d in enumerate(seq):
            add(d or 0, 9000 + 100 * k, 2000, 2000, lvs=d is not None, reset=(k == 0), imu=True, heading=1000)
    add(dr + 500, 9000, 2000, 2000, reset=True, d_ref=INT32)
    add(dr + 400, 9000, 2000, 2000, d_ref=INT32)
    add(dr + 500, 9000, 2000, 2000, d_ref=-INT32 - 1)
    add(dr + 300, 9000, 2000, 2000, d_ref=-INT32 - 1)
    for k in range(6):   # a random far approach at 0-1.5 m/s (the AVR harness holds at most 546 vectors)
        d = dr + rng.uniform(600, 1500) if k == 0 else d - rng.uniform(0, 300)
        add(d, 9000, 2000, 2000, lvs=bool(rng.random() > 0.15), reset=(k == 0))
    return out


def probes(tables: list[np.ndarray], n: int = 64, seed: int = 7) -> list[tuple[int, int, int]]:
    """Lookup probes (table index, Q15 x, Q15 y): corners, edges, cell boundaries and random points."""
    rng = np.random.default_rng(seed)
    pts = [(-32768, -32768), (32767, 32767), (-32768, 32767), (32767, -32768), (0, 0), (-1, 1), (1023, -1024)]
    out = []
    for i in range(n):
        x, y = pts[i] if i < len(pts) else (int(rng.integers(-32768, 32768)), int(rng.integers(-32768, 32768)))
        out.append((i % len(tables), x, y))
    return out


# ----------------------------------------------------------------------------------------
# Expected results
# ----------------------------------------------------------------------------------------

def _u32(v: int) -> int:
    return v & 0xFFFFFFFF


def fixed_words(r: dict) -> list[int]:
    """Words 0-10 of ``fzt_result_t`` from a fixed-point step result."""
    return [*r["pulse_us"], *r["command"], _u32(r["t_n1"]), _u32(r["t_n2_rm"]), _u32(r["t_n2_lm"]),
            _u32(r["t_z"]), r["mode"]]


def expected_fixed(fv: fixed.FixedVehicle, tables: dict, vectors: list[Vector]) -> list[dict]:
    """The mirror's results, one dict per vector (with the unrounded pulse_q19 and thrusts)."""
    step = fixed.FixedStep(fv, tables)
    res = []
    for v in vectors:
        if v.reset:
            step.reset()
        step.d_ref, step.psi_ref = v.d_ref, v.psi_ref
        res.append(step.step(v.d_hat, v.psi_hat, v.depth, v.depth_ref, v.lvs_status, v.depth_valid, v.imu_valid,
                             v.heading))
    return res


class HostFloat:
    """``fz_step`` of a host build (``fuzzygen.cbind`` / ``fuzzygen.targets.host``) run the way the harness does."""

    def __init__(self, ffi, lib, vehicle_symbol: str) -> None:
        self.ffi, self.lib = ffi, lib
        self.cfg = getattr(lib, f"fzpy_{vehicle_symbol}")()
        self.state = ffi.new("fz_state_t *")
        self.inp = ffi.new("fz_input_t *")
        self.out = ffi.new("fz_output_t *")
        lib.fz_state_init(self.state, self.cfg)

    def run(self, vectors: list[Vector]) -> list[list[int]]:
        """Words 11-21 of ``fzt_result_t`` for each vector."""
        res = []
        s, i, o = self.state, self.inp, self.out
        for v in vectors:
            if v.reset:
                self.lib.fz_state_init(s, self.cfg)
            fd, fp, fz, fzr, fdr, fpr = v.floats()
            s.d_ref_m, s.psi_ref_deg = fdr, fpr
            i.d_hat_m, i.psi_hat_deg, i.lvs_status, i.depth_m, i.depth_ref_m = fd, fp, v.lvs_status & 0xFF, fz, fzr
            i.heading_deg, i.imu_valid = v.f_heading, int(v.imu_valid)
            if self.lib.fz_step(self.cfg, s, i, o) != 0:
                raise RuntimeError("fz_step failed")
            res.append([*o.pulse_us, o.mode, *(f32_bits(p) for p in o.pulse), f32_bits(o.t_n1),
                        f32_bits(o.t_n2_rm), f32_bits(o.t_n2_lm), f32_bits(o.t_z)])
        return res


def result_words(fixed_results: list[dict] | None, float_words: list[list[int]]) -> list[list[int]]:
    """Full 22-word results (fixed words zero for float32 builds)."""
    out = []
    for k, fw in enumerate(float_words):
        q = fixed_words(fixed_results[k]) if fixed_results is not None else [0] * 11
        out.append(q + fw)
    return out


FIELD_NAMES = (["q.pulse_us[R]", "q.pulse_us[L]", "q.pulse_us[V]", "q.command[R]", "q.command[L]", "q.command[V]",
                "q.t_n1", "q.t_n2_rm", "q.t_n2_lm", "q.t_z", "q.mode", "f.pulse_us[R]", "f.pulse_us[L]",
                "f.pulse_us[V]", "f.mode", "f.pulse[R]", "f.pulse[L]", "f.pulse[V]", "f.t_n1", "f.t_n2_rm",
                "f.t_n2_lm", "f.t_z"])


def diff(expected: list[list[int]], got: list[list[int]], words: range = range(RESULT_WORDS)) -> list[str]:
    """Human-readable mismatches (vector index, field, expected, got)."""
    msgs = []
    for k, (e, g) in enumerate(zip(expected, got)):
        for w in words:
            if e[w] != g[w]:
                msgs.append(f"vector {k}: {FIELD_NAMES[w]} expected {e[w]:#x}, got {g[w]:#x}")
    if len(expected) != len(got):
        msgs.append(f"{len(expected)} vectors expected, {len(got)} results")
    return msgs
