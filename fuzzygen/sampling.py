"""Sampling the reference into tables, and measuring how far a table is from the reference.

Tables are uniform grids over the normalised input universes, row-major with rows along the
rate input and columns along the error input (the layout of the paper's Tables 1-2):
``table[iy, ix] = surface(x_ix, y_iy)``. This module also holds the Python mirrors of the
C lookups (:func:`lookup_f32`, :func:`lookup_q15`) that the tests compare the C against, and
the deterministic check set the generator's recorded error bound is measured on.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .model import Controller, System, Variable, output_for

Q15_ONE = 32768


# ----------------------------------------------------------------------------------------
# Grids and tables
# ----------------------------------------------------------------------------------------

def axis(var: Variable, points: int) -> np.ndarray:
    """Grid coordinates of one table axis (the variable's universe, ``points`` values)."""
    return np.linspace(var.universe.min, var.universe.max, points)


def grid(controller: Controller) -> tuple[np.ndarray, np.ndarray]:
    """Meshgrid (error, rate) of the controller's table, each shaped (ny, nx)."""
    nx, ny = controller.table.points
    return np.meshgrid(axis(controller.error, nx), axis(controller.rate, ny))


def output_span(var: Variable) -> float:
    """The value a Q15 full scale stands for: max |universe edge| of the output."""
    return max(abs(var.universe.min), abs(var.universe.max))


def to_q15(values: np.ndarray, span: float) -> np.ndarray:
    """Quantise ``values / span`` to Q15: round half up, saturate to [-32768, 32767]."""
    q = np.floor(np.asarray(values, dtype=float) / span * Q15_ONE + 0.5)
    return np.clip(q, -Q15_ONE, Q15_ONE - 1).astype(np.int16)


def input_to_q15(x: np.ndarray, var: Variable) -> np.ndarray:
    """Map a normalised input onto the Q15 table axis [-1, 1) exactly as the C core does.

    Mirrors ``fz_input_q15``: clamp to the universe, ``q = floor((x - min) * 65536 / (max - min)
    + 0.5) - 32768``, saturated to [-32768, 32767]. NaN maps to the centre of the axis.
    """
    x = np.asarray(x, dtype=np.float32)
    lo, hi = np.float32(var.universe.min), np.float32(var.universe.max)
    scale = q15_input_scale(var)
    with np.errstate(invalid="ignore"):
        xc = np.clip(x, lo, hi)
        q = np.floor((xc - lo) * scale + np.float32(0.5)).astype(np.float64) - Q15_ONE
    q = np.where(np.isnan(x), 0.0, q)
    return np.clip(q, -Q15_ONE, Q15_ONE - 1).astype(np.int64)


def q15_input_scale(var: Variable) -> np.float32:
    """Q15 counts per normalised input unit, as the float32 the generated C stores."""
    return np.float32(65536.0 / (var.universe.max - var.universe.min))


@dataclass(frozen=True)
class Surface:
    """One sampled output surface of a controller."""

    controller: Controller
    output: Variable
    values: np.ndarray          # float64, shape (ny, nx): the reference on the grid

    @property
    def f32(self) -> np.ndarray:
        return self.values.astype(np.float32)

    @property
    def span(self) -> float:
        return output_span(self.output)

    @property
    def q15(self) -> np.ndarray:
        return to_q15(self.values, self.span)

    @property
    def c_name(self) -> str:
        return f"{self.controller.name}_{self.output.name}".lower()


# ----------------------------------------------------------------------------------------
# Python mirrors of the C lookups
# ----------------------------------------------------------------------------------------

def lookup_f32(table: np.ndarray, x_axis: tuple[float, float], y_axis: tuple[float, float],
               x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear lookup in float64 with the C core's edge semantics.

    Inputs are clamped to the table edges (±Inf clamps); NaN in either input gives 0.0, the
    documented neutral fail-safe of ``fz_lookup_f32``.
    """
    t = np.asarray(table, dtype=np.float64)
    ny, nx = t.shape
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    bad = np.isnan(x) | np.isnan(y)
    fx = (np.clip(np.nan_to_num(x), *x_axis) - x_axis[0]) * ((nx - 1) / (x_axis[1] - x_axis[0]))
    fy = (np.clip(np.nan_to_num(y), *y_axis) - y_axis[0]) * ((ny - 1) / (y_axis[1] - y_axis[0]))
    ix = np.minimum(fx.astype(np.int64), nx - 2)
    iy = np.minimum(fy.astype(np.int64), ny - 2)
    tx, ty = fx - ix, fy - iy
    a, b = t[iy, ix], t[iy, ix + 1]
    c, d = t[iy + 1, ix], t[iy + 1, ix + 1]
    v = (1 - ty) * ((1 - tx) * a + tx * b) + ty * ((1 - tx) * c + tx * d)
    return np.where(bad, 0.0, v)


def f32_axis_scale(lo: float, hi: float) -> float:
    """``x_scale`` / ``y_scale`` of a float32 table on the axis [lo, hi]: 2^32 / (hi - lo) in float32.

    ``fz_lookup_f32`` maps x to ``(x - lo) * scale`` in float32 and saturates that at 2^32 - 1,
    so x = hi gives the last column exactly only if ``(hi - lo) * scale`` is >= 2^32 in float32
    arithmetic: the nearest float32 is raised by an ulp until it is. The result is within
    2 float32 roundoffs (2^-23) of 2^32 / (hi - lo) computed in float32.
    """
    lo32, hi32 = np.float32(lo), np.float32(hi)
    span = np.float32(hi32 - lo32)  # what the C computes for x = hi
    if not (np.isfinite(span) and span > 0):
        raise ValueError(f"axis [{lo}, {hi}] has no positive float32 span")
    scale = np.float32(2.0 ** 32 / float(span))
    top = np.float32(2.0 ** 32)
    with np.errstate(over="ignore"):
        while np.float32(span * scale) < top:
            scale = np.nextafter(scale, np.float32(np.inf))
    if not (np.isfinite(scale) and abs(float(scale) * float(span) / 2.0 ** 32 - 1.0) < 2.0 ** -23):
        raise ValueError(f"axis [{lo}, {hi}] cannot be scaled onto 32-bit fixed point in float32")
    return float(scale)


def lookup_f32_bits(table: np.ndarray, x_axis: tuple[float, float], y_axis: tuple[float, float],
                    x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bit-exact mirror of ``fz_lookup_f32`` (float32 results), the arithmetic of fz_table.h:
    ``U = sat_u32((x - x_min) * x_scale)`` in float32, cell and Q0.32 fraction from
    ``U * (nx - 1)``, the fraction rounded to float32, then the bilinear blend in float32 with
    one rounding per operation. :func:`lookup_f32` is the exact (float64) bilinear value."""
    t = np.asarray(table, dtype=np.float32)
    ny, nx = t.shape
    x = np.asarray(x, dtype=np.float32)
    y = np.asarray(y, dtype=np.float32)
    bad = np.isnan(x) | np.isnan(y)

    def axis(v, lo, hi, cells):
        with np.errstate(over="ignore", invalid="ignore"):
            u = (np.where(np.isnan(v), np.float32(0.0), v) - np.float32(lo)) * np.float32(f32_axis_scale(lo, hi))
        u = u.astype(np.float64)  # exact
        w = np.where(u >= 2.0 ** 32, 2.0 ** 32 - 1, np.floor(np.maximum(u, 0.0)))  # VCVT.U32.F32
        p = w.astype(np.uint64) * np.uint64(cells)
        frac = (p & np.uint64(0xFFFFFFFF)).astype(np.float64).astype(np.float32) * np.float32(2.0 ** -32)
        return (p >> np.uint64(32)).astype(np.int64), frac

    ix, tx = axis(x, *x_axis, nx - 1)
    iy, ty = axis(y, *y_axis, ny - 1)
    one = np.float32(1.0)
    ux, uy = one - tx, one - ty
    top = ux * t[iy, ix] + tx * t[iy, ix + 1]
    bot = ux * t[iy + 1, ix] + tx * t[iy + 1, ix + 1]
    return np.where(bad, np.float32(0.0), uy * top + ty * bot).astype(np.float32)


def q15_shift(points: int) -> int:
    """Bits of fraction per cell of a Q15 axis with ``points`` = 2^k + 1: 16 - k."""
    k = (points - 1).bit_length() - 1
    return 16 - k


def lookup_q15(table: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Integer mirror of ``fz_lookup_q15`` (bit-exact).

    ``qx``, ``qy`` are Q15 inputs on [-1, 1). With biased values ``u = q + 32768`` the cell is
    ``u >> s`` and the fraction ``u & (2^s - 1)``; both interpolation stages work on biased
    (non-negative) values and round half up, so the result is within 1 LSB of the exact
    bilinear value of the Q15 table.
    """
    t = np.asarray(table, dtype=np.int64) + Q15_ONE
    ny, nx = t.shape
    sx, sy = q15_shift(nx), q15_shift(ny)
    ux = np.asarray(qx, dtype=np.int64) + Q15_ONE
    uy = np.asarray(qy, dtype=np.int64) + Q15_ONE
    ix, fx = ux >> sx, ux & ((1 << sx) - 1)
    iy, fy = uy >> sy, uy & ((1 << sy) - 1)
    hx, hy = 1 << (sx - 1), 1 << (sy - 1)
    top = (t[iy, ix] * ((1 << sx) - fx) + t[iy, ix + 1] * fx + hx) >> sx
    bot = (t[iy + 1, ix] * ((1 << sx) - fx) + t[iy + 1, ix + 1] * fx + hx) >> sx
    v = (top * ((1 << sy) - fy) + bot * fy + hy) >> sy
    return v - Q15_ONE


# ----------------------------------------------------------------------------------------
# Check set and error measurement
# ----------------------------------------------------------------------------------------

def check_seed(controller: Controller) -> int:
    """Seed of the controller's check set: fixed by its name, so runs are reproducible."""
    return int.from_bytes(hashlib.sha256(f"fuzzygen-check:{controller.name}".encode()).digest()[:8], "little")


def check_set(controller: Controller) -> tuple[np.ndarray, np.ndarray]:
    """The points a table's recorded error is measured on (normalised inputs).

    ``table.check_points`` uniform random points, every table cell centre and edge midpoint,
    points on and just beside every membership-function breakpoint of both inputs, and the
    corners and edges of the domain. Deterministic for a given controller.
    """
    rng = np.random.default_rng(check_seed(controller))
    ex, rx = controller.error.universe, controller.rate.universe
    nx, ny = controller.table.points
    pts_e, pts_d = [], []
    n = controller.table.check_points
    pts_e.append(rng.uniform(ex.min, ex.max, n))
    pts_d.append(rng.uniform(rx.min, rx.max, n))
    gx, gy = axis(controller.error, nx), axis(controller.rate, ny)
    cx, cy = (gx[:-1] + gx[1:]) / 2, (gy[:-1] + gy[1:]) / 2
    for xs, ys in ((cx, cy), (cx, gy), (gx, cy)):
        mx, my = np.meshgrid(xs, ys)
        pts_e.append(mx.ravel())
        pts_d.append(my.ravel())
    eps = 1e-6
    for var, other, is_x in ((controller.error, controller.rate, True), (controller.rate, controller.error, False)):
        bps = sorted({b for t in var.terms for b in t.mf.breakpoints()
                      if var.universe.min <= b <= var.universe.max})
        lines = np.array([b + d for b in bps for d in (-eps, 0.0, eps)])
        lines = np.clip(lines, var.universe.min, var.universe.max)
        along = rng.uniform(other.universe.min, other.universe.max, (lines.size, 32))
        fixed = np.repeat(lines[:, None], 32, axis=1)
        if is_x:
            pts_e.append(fixed.ravel())
            pts_d.append(along.ravel())
        else:
            pts_e.append(along.ravel())
            pts_d.append(fixed.ravel())
    edge = np.linspace(0, 1, 65)
    for t in edge:
        for (a, b) in ((ex.min + t * (ex.max - ex.min), rx.min), (ex.min + t * (ex.max - ex.min), rx.max),
                       (ex.min, rx.min + t * (rx.max - rx.min)), (ex.max, rx.min + t * (rx.max - rx.min))):
            pts_e.append(np.array([a]))
            pts_d.append(np.array([b]))
    return np.concatenate(pts_e), np.concatenate(pts_d)


@dataclass(frozen=True)
class ErrorStats:
    """Error of a table against the reference, normalised output units."""

    max: float
    rms: float
    p999: float
    points: int

    @classmethod
    def of(cls, diff: np.ndarray) -> "ErrorStats":
        a = np.abs(diff)
        return cls(float(a.max()), float(np.sqrt(np.mean(a * a))), float(np.quantile(a, 0.999)), int(a.size))


def drives_thrusters(system: System, output: Variable) -> bool:
    """Whether errors of ``output`` are worth µs: it drives a thruster through the vehicle's ESC map."""
    return system.vehicle is not None and bool(output.thrusters)


def percent_of_range(output: Variable, value: float) -> float:
    """A normalised output error as % of the output universe's range."""
    return 100.0 * value / (output.universe.max - output.universe.min)


def us_per_unit(system: System, controller: Controller, output: Variable) -> float:
    """Microseconds of ESC pulse per unit of normalised output, at the steepest PWM slope.

    A normalised output ``v`` becomes thrust ``k_tau * v``; one unit of thrust moves the pulse
    by ``modifier * (span - deadband)`` µs. Without a vehicle section, the OpenROV defaults
    (reverse modifier 2, 450 µs past the dead-zone) are used.
    """
    from .model import PwmSpec

    pwms = [system.vehicle.pwm[t] for t in output.thrusters] if system.vehicle and output.thrusters else [PwmSpec()]
    slope = 0.0
    for p in pwms:
        slope = max(slope, p.forward_modifier * (p.max_us - p.neutral_us - p.deadband_us),
                    p.reverse_modifier * (p.neutral_us - p.min_us - p.deadband_us))
    return output.scale * slope


__all__ = ["Surface", "ErrorStats", "grid", "axis", "check_set", "lookup_f32", "lookup_q15",
           "to_q15", "input_to_q15", "q15_shift", "us_per_unit", "output_for", "Q15_ONE",
           "drives_thrusters", "percent_of_range"]
