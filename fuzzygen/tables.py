"""Sample a system's controllers into tables and measure each table against the reference.

:func:`tabulate` is the numeric heart of ``fuzzygen generate``: for every controller output it
samples the reference (through the exact fast evaluator,
:func:`fuzzygen.reference.evaluate_fast`) on the table grid and records the max / RMS / 99.9th-percentile error of
the float32 and Q15 tables (through the Python mirrors of the C lookups) on the controller's
deterministic check set (:func:`fuzzygen.sampling.check_set`). The figures go into the
generated banner and manifest, and the cffi tests hold the C to them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import bound, reference, sampling
from .bound import Bound
from .model import Controller, System, Variable
from .sampling import ErrorStats, Surface, f32_axis_scale

#: The issue-level target for |C float32 lookup - Python float64 lookup| on generated tables.
F32_LOOKUP_TOL = 1e-6


def f32_lookup_bound(table: np.ndarray) -> float:
    """Worst-case |float32 C lookup - float64 Python lookup| of the same float32 table.

    With u = 2^-24 the float32 unit roundoff, N = n - 1 cells along the longer axis, D the
    largest neighbour difference of the table and M = max |table|:

    * cell position, per axis: ``(x - x_min) * x_scale`` is four relative errors of a value
      <= 2^32 (the subtraction, the float32 span the scale was derived from, the scale, <= 2u,
      and the product), <= 5 N u cells; truncation to 32-bit fixed point and the saturation
      at 2^32 - 1 lose < 1 unit, N 2^-32 = N u / 256 cells; converting the fraction to float32
      is one more rounding of a value <= 1, <= u / 2. With the second-order terms (~ 10 N u^2)
      one axis is off by <= (5.01 N + 0.5) u cells, and the interpolant moves by at most D
      per cell of position error along each axis: 2 (5.01 N + 0.5) u D for both axes;
    * the interpolation itself: 8 float32 operations on values <= M = max |table|, each
      <= u relative, <= 8 M u (plus u for the final product: 9 M u).

    Returns ``u * ((10.02 N + 1) D + 9 M)``.
    """
    t = np.asarray(table, dtype=np.float64)
    d = max(float(np.max(np.abs(np.diff(t, axis=a)))) if t.shape[a] > 1 else 0.0 for a in (0, 1))
    n = max(t.shape)
    return 2.0 ** -24 * ((10.02 * (n - 1) + 1.0) * d + 9 * float(np.max(np.abs(t))))


def f32_table_fields(nx: int, ny: int, x_axis: tuple[float, float], y_axis: tuple[float, float]) -> dict:
    """The scalar fields of ``fz_table_f32_t`` (everything but ``data``) for an nx x ny table."""
    return {"x_cells": nx - 1, "y_cells": ny - 1, "nx": nx, "ny": ny,
            "x_min": float(np.float32(x_axis[0])), "x_max": float(np.float32(x_axis[1])),
            "y_min": float(np.float32(y_axis[0])), "y_max": float(np.float32(y_axis[1])),
            "x_scale": f32_axis_scale(*x_axis), "y_scale": f32_axis_scale(*y_axis)}

Evaluate = Callable[[Controller, np.ndarray, np.ndarray], dict[str, np.ndarray]]


@dataclass(frozen=True)
class SurfaceReport:
    """A sampled surface with its measured errors (normalised units unless noted)."""

    surface: Surface
    f32: ErrorStats
    q15: ErrorStats
    us_per_unit: float
    bound_f32: Bound | None = None   # sup |C float32 lookup - reference| over the domain
    bound_q15: Bound | None = None   # sup |C Q15 lookup - reference| over the domain

    @property
    def claim_f32(self) -> float:
        """The maximum error the generated files state: the bound (the check-set max without one)."""
        return self.bound_f32.value if self.bound_f32 else self.f32.max

    @property
    def claim_q15(self) -> float:
        return self.bound_q15.value if self.bound_q15 else self.q15.max
    #: the output drives a thruster through the vehicle's ESC map: errors are also worth µs
    thrusters: bool = True
    #: table scheme "mesh": the sized mesh (meshgen.SurfaceSizing; designs "q15" and "float32" on
    #: one node set) that the generated tables hold instead of the uniform grid of ``surface``
    mesh: object | None = None

    @property
    def scheme(self) -> str:
        return "mesh" if self.mesh is not None else "uniform"

    @property
    def shape(self) -> tuple[int, int]:
        """(nx, ny): grid points, or mesh nodes, along the error and the rate."""
        if self.mesh is not None:
            nx, ny = self.mesh.designs["q15"].mesh.shape
            return nx, ny
        ny, nx = self.surface.values.shape
        return nx, ny

    def lookup_f32(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """The float32 C lookup of this surface's table (mirror; float64 arithmetic for a mesh)."""
        if self.mesh is not None:
            return sizing_mesh().mesh_lookup_f32(self.mesh.designs["float32"].mesh, e, de)
        return lookup_f32(self.surface, e, de)

    def lookup_q15(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """The Q15 C path of this surface's table (bit-exact mirror)."""
        if self.mesh is not None:
            return sizing_mesh().mesh_eval_q15(self.mesh.designs["q15"].mesh, self.surface.controller, e, de)
        return lookup_q15(self.surface, e, de)

    def slopes(self) -> tuple[float, float]:
        """Max |d table / d e| and |d table / d de| per normalised input unit."""
        c = self.surface.controller
        if self.mesh is not None:
            m = self.mesh.designs["float32"].mesh
            v = m.values
            return (float(np.max(np.abs(np.diff(v, axis=1)) / np.diff(m.xb)[None, :])),
                    float(np.max(np.abs(np.diff(v, axis=0)) / np.diff(m.yb)[:, None])))
        t = self.surface.values
        ny, nx = t.shape
        return (float(np.max(np.abs(np.diff(t, axis=1))) * (nx - 1) / (c.error.universe.max - c.error.universe.min)),
                float(np.max(np.abs(np.diff(t, axis=0))) * (ny - 1) / (c.rate.universe.max - c.rate.universe.min)))

    def f32_lookup_err(self) -> float:
        """Bound of |float32 C lookup - exact interpolation of the float32 table values|."""
        if self.mesh is not None:
            return sizing_mesh().f32_slack(self.mesh.designs["float32"].mesh)
        return f32_lookup_bound(self.surface.values)

    def bytes(self, dtype: str) -> int:
        """Flash / memory bytes of the generated table of ``dtype`` ("q15" or "float32")."""
        if self.mesh is not None:
            return self.mesh.designs[dtype].bytes
        nx, ny = self.shape
        return (2 if dtype == "q15" else 4) * nx * ny

    @property
    def name(self) -> str:
        return self.surface.c_name

    def pct(self, value: float) -> float:
        """Normalised output error -> % of the output range."""
        return sampling.percent_of_range(self.surface.output, value)

    def describe(self, value: float) -> str:
        """``value`` in output units with % of range, and µs for a thruster output."""
        us = f", {self.us(value):.3g} us" if self.thrusters else ""
        return f"{value:.3g} ({self.pct(value):.3g} % of range{us})"

    def us(self, value: float) -> float:
        """Normalised output error -> µs of ESC pulse (steepest slope of the PWM map)."""
        return value * self.us_per_unit


@dataclass(frozen=True)
class ControllerReport:
    controller: Controller
    surfaces: tuple[SurfaceReport, ...]
    check_points: int
    seconds: float
    #: (output, words for the grid points where no rule fires and the table holds its default)
    defaults: tuple[tuple[Variable, str], ...] = ()


def sizing_mesh():
    """:mod:`fuzzygen.sizing` (imported when a table of the scheme "mesh" is used)."""
    from . import sizing

    return sizing


def sample_uniform(controller: Controller, out: Variable, evaluate: Evaluate | None = None) -> np.ndarray:
    """The uniform table of ``out`` on the controller's ``table.points`` grid (any scheme)."""
    ge, gd = sampling.grid(controller)
    return snap_zero((evaluate or _reference_eval)(controller, ge, gd)[out.name])


def _reference_eval(controller: Controller, e: np.ndarray, de: np.ndarray) -> dict[str, np.ndarray]:
    return reference.evaluate_fast(controller, e, de)


def surface_bounds(controller: Controller, surfaces: list[Surface], evaluate: Evaluate = _reference_eval
                   ) -> tuple[dict[str, Bound], dict[str, Bound]]:
    """(float32, Q15) error bounds of the uniform tables of ``controller`` (:mod:`fuzzygen.bound`)."""
    xr, yr = _range(controller.error), _range(controller.rate)
    f32, q15, rho32, rho15 = {}, {}, {}, {}
    for s in surfaces:
        name = s.output.name
        v32 = s.f32.astype(np.float64)
        v15 = s.q15.astype(np.float64) * (s.span / sampling.Q15_ONE)
        f32[name] = (lambda v: lambda x, y: bound.bilinear(v, xr, yr, x, y))(v32)
        q15[name] = (lambda v: lambda x, y: bound.bilinear(v, xr, yr, x, y))(v15)
        rho32[name] = f32_lookup_bound(s.f32)
        rho15[name] = bound.q15_rho(v15, s.span, xr, yr)
    nodes = controller.table.points
    truth = evaluate(controller, *bound.dense_grid(controller, nodes))
    b32 = (bound.search(controller, f32, evaluate, nodes, rho=rho32, truth=truth)
           if "float32" in controller.table.dtypes else {})
    b15 = (bound.search(controller, q15, evaluate, nodes, rho=rho15, truth=truth)
           if "q15" in controller.table.dtypes else {})
    return b32, b15


def tabulate(system: System, evaluate: Evaluate = _reference_eval,
             progress: Callable[[str], None] | None = None, bounds: bool = True) -> list[ControllerReport]:
    """Sample and measure every controller of ``system`` (in file order); ``bounds``: also bound
    each table's error over the whole domain (:func:`surface_bounds`), which the generated files
    state as its maximum error."""
    reports = []
    for controller in system.controllers.values():
        if controller.dims != 2:
            continue          # N-D tables: fuzzygen.ndtable
        t0 = time.perf_counter()
        if progress:
            progress(f"sampling {controller.name} ({controller.table.points[0]}x{controller.table.points[1]} grid)")
        ge, gd = sampling.grid(controller)
        on_grid = evaluate(controller, ge, gd)
        ce, cd = sampling.check_set(controller)
        if progress:
            progress(f"measuring {controller.name} on {ce.size} check points")
        truth = evaluate(controller, ce, cd)
        surfs = [Surface(controller, out, snap_zero(on_grid[out.name])) for out in controller.outputs]
        b32, b15 = {}, {}
        meshes = {}
        if controller.table.scheme != "uniform":
            from . import meshgen   # the table scheme "mesh": sized meshes replace the uniform grids

            if progress:
                progress(f"sizing the meshes of {controller.name} (table.scheme: {controller.table.scheme})")
            meshes = meshgen.size_tables(system, controller)
            b32 = {n: m.bounds["float32"] for n, m in meshes.items()}
            b15 = {n: m.bounds["q15"] for n, m in meshes.items()}
        elif bounds:
            if progress:
                progress(f"bounding the error of {controller.name} over its domain")
            b32, b15 = surface_bounds(controller, surfs, evaluate)
        surfaces = []
        for surf in surfs:
            out = surf.output
            if out.name in meshes:
                m = meshes[out.name]
                surfaces.append(SurfaceReport(
                    surface=surf, f32=m.designs["float32"].stats, q15=m.designs["q15"].stats,
                    us_per_unit=sampling.us_per_unit(system, controller, out),
                    thrusters=sampling.drives_thrusters(system, out),
                    bound_f32=b32[out.name], bound_q15=b15[out.name], mesh=m))
                continue
            surfaces.append(SurfaceReport(
                surface=surf,
                f32=ErrorStats.of(lookup_f32(surf, ce, cd) - truth[out.name]),
                q15=ErrorStats.of(lookup_q15(surf, ce, cd) - truth[out.name]),
                us_per_unit=sampling.us_per_unit(system, controller, out),
                thrusters=sampling.drives_thrusters(system, out),
                bound_f32=b32.get(out.name), bound_q15=b15.get(out.name)))
        defaults = []
        if any(o.default is not None for o in controller.outputs):
            for name, mask in reference.empty_masks(controller, ge, gd).items():
                if mask.any():
                    defaults.append((controller.output(name), reference.region(
                        controller, {controller.error.name: ge, controller.rate.name: gd}, mask)))
        reports.append(ControllerReport(controller, tuple(surfaces), int(ce.size), time.perf_counter() - t0,
                                        tuple(defaults)))
    return reports


#: Table values closer to 0 than this are written as exactly 0: they are rounding residue of the
#: centroid sums (e.g. 3e-18 where the surface is 0 by symmetry), whose last bits depend on
#: how numpy sums on a given CPU, and would make regenerated files differ between machines.
ZERO_SNAP = 1e-12


def snap_zero(values: np.ndarray) -> np.ndarray:
    """``values`` with |v| < :data:`ZERO_SNAP` set to 0.0."""
    v = np.array(values, dtype=np.float64)
    v[np.abs(v) < ZERO_SNAP] = 0.0
    return v


def lookup_f32(surf: Surface, e: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Python mirror of the float32 C lookup of ``surf`` (normalised in, normalised out)."""
    c = surf.controller
    return sampling.lookup_f32(surf.f32, _range(c.error), _range(c.rate), e, de)


def lookup_q15(surf: Surface, e: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Bit-exact mirror of the Q15 C path of ``surf`` (``fz_surface_eval`` in a Q15 build)."""
    c = surf.controller
    q = sampling.lookup_q15(surf.q15, sampling.input_to_q15(e, c.error), sampling.input_to_q15(de, c.rate))
    lsb = np.float32(surf.span / sampling.Q15_ONE)
    out = (q.astype(np.float32) * lsb).astype(np.float64)
    return np.where(np.isnan(e) | np.isnan(de), 0.0, out)


def _range(var: Variable) -> tuple[float, float]:
    return (var.universe.min, var.universe.max)
