"""C code generation: validated model + measured tables -> view-model -> Jinja2 templates.

:func:`render` is pure: it returns ``{filename: text}`` and writes nothing (the CLI writes).
Output is reproducible byte for byte: no timestamps, stable ordering, float literals that
round-trip (``%.9g`` of the float32 value plus ``f``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import jinja2
import numpy as np

from . import TABLE_ABI, __version__, limits, sampling
from .model import System, output_for
from .tables import ControllerReport, SurfaceReport, f32_axis_scale


def c_float(value: float) -> str:
    """A C float literal that round-trips the float32 value of ``value``."""
    text = "%.9g" % float(np.float32(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"non-finite value {value} cannot be written as a C literal")
    if "." not in text and "e" not in text:
        text += ".0"
    return text + "f"


def _env() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("fuzzygen", "templates"),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )


def _rows(items: list[str], per_line: int) -> list[str]:
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return [line + ("," if i < len(lines) - 1 else "") for i, line in enumerate(lines)]


def _err(value: float, rep: SurfaceReport) -> str:
    if not rep.thrusters:
        return f"{value:.3g} ({rep.pct(value):.3g} % of range)"
    return f"{value:.3g} ({rep.us(value):.3g} us)"


def _surface_view(prefix: str, rep: SurfaceReport) -> dict:
    surf = rep.surface
    c = surf.controller
    ny, nx = surf.values.shape
    ex, rx = c.error.universe, c.rate.universe
    view = {
        "title": f"{c.name}.{surf.output.name}",
        "symbol": f"fz_{prefix}_{surf.c_name}",
        "macro": f"FZ_{prefix.upper()}_{surf.c_name.upper()}",
        "nx": nx, "ny": ny, "count": nx * ny,
        "x_name": c.error.name, "y_name": c.rate.name,
        "x_range": f"{ex.min:g}, {ex.max:g}", "y_range": f"{rx.min:g}, {rx.max:g}",
        "x_min": c_float(ex.min), "x_max": c_float(ex.max),
        "y_min": c_float(rx.min), "y_max": c_float(rx.max),
        "x_cells": nx - 1, "y_cells": ny - 1,
        "x_scale": c_float(f32_axis_scale(ex.min, ex.max)), "y_scale": c_float(f32_axis_scale(rx.min, rx.max)),
        "qscale_x": c_float(sampling.q15_input_scale(c.error)),
        "qscale_y": c_float(sampling.q15_input_scale(c.rate)),
        "shift_x": sampling.q15_shift(nx) if "q15" in c.table.dtypes else 0,
        "shift_y": sampling.q15_shift(ny) if "q15" in c.table.dtypes else 0,
        "span": f"{surf.span:g}", "lsb": c_float(surf.span / sampling.Q15_ONE),
        "bytes_f32": 4 * nx * ny, "bytes_q15": 2 * nx * ny,
        "err_f32": _err(rep.claim_f32, rep), "err_q15": _err(rep.claim_q15, rep),
        "max_f32": c_float(_up6(rep.claim_f32)), "max_q15": c_float(_up6(rep.claim_q15)),
        "data_f32": _rows([c_float(v) for v in surf.f32.ravel()], 8),
        "data_q15": _rows([str(int(v)) for v in surf.q15.ravel()], 12),
        "has_q15": "q15" in c.table.dtypes, "has_f32": "float32" in c.table.dtypes,
        "scheme": rep.scheme, "mesh": _mesh_views(prefix, rep),
    }
    if rep.mesh is not None:
        nx, ny = rep.shape
        view.update({"nx": nx, "ny": ny, "count": nx * ny, "x_cells": nx - 1, "y_cells": ny - 1,
                     "bytes_f32": rep.bytes("float32"), "bytes_q15": rep.bytes("q15"), "shift_x": 0, "shift_y": 0})
    return view


def _mesh_views(prefix: str, rep: SurfaceReport) -> dict | None:
    """The mesh arrays of a surface of the table scheme "mesh" (``{"q15": view, "f32": view}``,
    :func:`fuzzygen.meshgen._surface_view`), or None."""
    if rep.mesh is None:
        return None
    from . import meshgen

    return {"q15": meshgen._surface_view(prefix, rep.mesh, "q15"), "f32": meshgen._surface_view(prefix, rep.mesh, "float32")}


#: fz_fpd_config_t holds up to this many outputs (FZ_FPD_MAX_OUT in fz_step.h)
FPD_MAX_OUT = 2


def _controllers_view(system: System, prefix: str) -> list[dict]:
    """Per controller: its scales (macros in every header) and, for a system without a vehicle
    section, its ``fz_fpd_config_t`` (outputs in YAML order) for ``fz_fpd_step``."""
    out = []
    for c in system.controllers.values():
        macro = f"FZ_{prefix.upper()}_{c.name.upper()}"
        outs = list(c.outputs)
        fits = len(outs) <= FPD_MAX_OUT
        out.append({
            "name": c.name, "macro": macro, "symbol": f"fz_{prefix}_{c.name}_fpd".lower(),
            "k_e": c_float(c.error.scale), "k_de": c_float(c.rate.scale),
            "e_unit": c.error.unit or "1", "de_unit": c.rate.unit or "1",
            "outputs": [{"name": o.name, "macro": f"{macro}_{o.name.upper()}_K_TAU", "k_tau": c_float(o.scale),
                         "unit": o.unit or "1"} for o in outs],
            "fpd": fits and system.vehicle is None, "n_out": len(outs),
            "k_tau": [c_float(o.scale) for o in outs] + ["0.0f"] * (FPD_MAX_OUT - len(outs)) if fits else [],
            "surfaces": ([f"&fz_{prefix}_{c.name}_{o.name}".lower() for o in outs]
                         + ["0"] * (FPD_MAX_OUT - len(outs))) if fits else [],
            "too_many": not fits,
        })
    return out


def _vehicle_view(system: System, prefix: str) -> dict | None:
    v = system.vehicle
    if v is None:
        return None
    fpds = []
    for role in ("distance", "orientation", "depth"):
        c = system.controllers[v.roles[role]]
        if role == "orientation":
            outs = [output_for(c, "right"), output_for(c, "left")]
        else:
            outs = list(c.outputs)
        k_tau = [c_float(o.scale) for o in outs] + ["0.0f"] * (2 - len(outs))
        surfaces = [f"&fz_{prefix}_{c.name}_{o.name}".lower() for o in outs] + ["0"] * (2 - len(outs))
        fpds.append({"comment": f"{role}: {c.name} ({', '.join(o.name for o in outs)})",
                     "k_e": c_float(c.error.scale), "k_de": c_float(c.rate.scale), "n_out": len(outs),
                     "k_tau": k_tau, "surfaces": surfaces})
    pwm = []
    for t in ("right", "left", "vertical"):
        p = v.pwm[t]
        pwm.append({"comment": t, "vals": [c_float(x) for x in (
            p.min_us, p.max_us, p.neutral_us, p.deadband_us, p.forward_modifier, p.reverse_modifier, p.zero_band)]})
    s = v.supervisor
    return {"fpds": fpds, "pwm": pwm, "detect_range": c_float(s.detect_range_m), "d_ref": c_float(s.d_ref_m),
            "psi_ref": c_float(s.psi_ref_deg), "cruise": c_float(s.cruise_thrust), "hold_steps": s.hold_steps,
            "vertical_trim": c_float(v.vertical_trim), "brake_k": s.brake_k(system.control_period_s)}


def _check_description(reports: list[ControllerReport]) -> str:
    n = ", ".join(f"{r.controller.name} {r.check_points}" for r in reports)
    return ("random points, cell centres and edge midpoints, MF breakpoints and domain edges:\n"
            f" * {n} points")


def _error_table(reports: list[ControllerReport]) -> list[str]:
    head = f"{'surface':<22} {'grid':>7}  {'float32 bound':<20} {'Q15 bound':<20} {'Q15 check max'}"
    lines = [head, "-" * len(head)]
    for r in reports:
        for s in r.surfaces:
            nx, ny = s.shape
            grid = f"{nx}x{ny}" + (" mesh" if s.mesh is not None else "")
            lines.append(f"{r.controller.name + '.' + s.surface.output.name:<22} {grid:>7}  "
                         f"{_err(s.claim_f32, s):<20} {_err(s.claim_q15, s):<20} {_err(s.q15.max, s):<20}".rstrip())
    return lines


def _up6(x: float) -> float:
    """``x`` rounded up to 6 significant digits: a bound stays a bound, and the last bits of
    float64 sums (which vary between CPUs) do not reach the committed file."""
    if x <= 0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(x)) - 5
    mantissa = math.ceil(x / 10.0 ** e)
    while float(f"{mantissa}e{e}") < x:   # guard the float division above
        mantissa += 1
    return float(f"{mantissa}e{e}")   # the float nearest a decimal >= x is >= x


def _stats(st) -> dict:
    return {k: (_up6(v) if isinstance(v, float) else v) for k, v in asdict(st).items()}


def _bound(b) -> dict:
    d = b.as_dict()
    d["value"], d["found"], d["rho"] = _up6(b.value), _up6(b.found), _up6(b.rho)
    d["where"] = [round(w, 6) for w in b.where]
    return d


def manifest(system: System, reports: list[ControllerReport]) -> dict:
    """Machine-readable record of what was generated (read by tests and tools)."""
    surfaces = {}
    for r in reports:
        for s in r.surfaces:
            nx, ny = s.shape
            surfaces[s.name] = {
                "controller": r.controller.name, "output": s.surface.output.name, "scheme": s.scheme,
                "nx": nx, "ny": ny, "span": s.surface.span, "us_per_unit": s.us_per_unit,
                "check_points": r.check_points if s.mesh is None else s.mesh.designs["q15"].check_points,
                "error_f32": _stats(s.f32), "error_q15": _stats(s.q15),
                **({"bound_f32": _bound(s.bound_f32)} if s.bound_f32 else {}),
                **({"bound_q15": _bound(s.bound_q15)} if s.bound_q15 else {}),
                "bytes_f32": s.bytes("float32"), "bytes_q15": s.bytes("q15"),
                **({"tolerance": _up6(s.mesh.tolerance)} if s.mesh is not None else {}),
            }
    return {"generator": f"fuzzygen {__version__}", "table_abi": TABLE_ABI, "source": system.basename,
            "sha256": system.sha256, "system": system.name, "surfaces": surfaces}


def render(system: System, reports: list[ControllerReport], q15_mirror: bool = True) -> dict[str, str]:
    """Render the generated files of ``system`` (pure: returns ``{filename: text}``); ``q15_mirror``:
    see :func:`fuzzygen.fixed.derive`."""
    prefix = system.name.lower()
    header = f"{prefix}_tables.h"
    surfaces = [_surface_view(prefix, s) for r in reports for s in r.surfaces]
    base = {
        "version": __version__, "source": limits.safe_text(system.basename), "sha256": system.sha256, "abi": TABLE_ABI,
        "check_desc": _check_description(reports), "error_table": _error_table(reports),
        "prefix": f"FZ_{prefix.upper()}", "surfaces": surfaces, "header": header, "mesh_source": f"{prefix}_mesh.c",
        "vehicle": _vehicle_view(system, prefix), "vehicle_symbol": f"fz_{prefix}_vehicle",
        "period": c_float(system.control_period_s) if system.control_period_s is not None else None, "guard": f"FZ_GEN_{prefix.upper()}_TABLES_H",
        "controllers": _controllers_view(system, prefix), "tables_c": f"{prefix}_tables.c",
        "has_q15_step": system.vehicle is not None,
    }
    env = _env()
    files = {}
    for name, template in ((header, "tables.h.j2"), (f"{prefix}_tables.c", "tables.c.j2")):
        files[name] = env.get_template(template).render(file=name, **base)
    if system.vehicle is not None:  # fixed-point configuration of fz_step_q15 (<name>_q15.h/.c)
        from . import fixed
        files.update(fixed.render(system, env, base, q15_mirror))
    files[f"{prefix}.json"] = json.dumps(manifest(system, reports), indent=2, sort_keys=True) + "\n"
    return files
