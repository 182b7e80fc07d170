"""Scenario files through the controller loader: every field checked, errors with file and line.

A scenario file is read with :func:`fuzzygen.yamlio.load` (the same size, nesting, alias and
character limits as a controller file), every key is checked against the scenario's dataclasses
(unknown keys named with a spelling hint), every value against its field's type and range, and
the result is a :class:`~fuzzygen.sim.scenario.Scenario`. ``name`` becomes part of output file
names (``<name>_waveforms.png``), so it is a plain file-name stem.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from pathlib import Path

from .. import limits, yamlio
from ..errors import FuzzygenError
from ..yamlio import Node

#: Scenario names: a file-name stem (letters, digits, '_', '-', '.'; not starting with '.').
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\Z")
#: Bounds of the run length: simulated time and integration steps.
MAX_DURATION_S = 600.0
INTEGRATION_STEP_S = (1e-4, 0.2)
MAX_STEPS = 60_000
#: Magnitude of any other number in a scenario (m, s, deg, px).
MAX_MAGNITUDE = 1e6

#: Per-field ranges (inclusive) beyond "finite, |x| <= MAX_MAGNITUDE".
RANGES = {
    "duration_s": (1e-3, MAX_DURATION_S), "integration_step_s": INTEGRATION_STEP_S,
    "distance_m": (1e-3, 1000.0), "depth_m": (-1000.0, 1000.0), "sigma_px": (0.0, 100.0),
    "dropout": (0.0, 1.0), "seed": (0, 2 ** 32 - 1), "psi_hat_deg": (0.0, 180.0),
    "speed_mps": (-10.0, 10.0), "current_mps": (-10.0, 10.0), "settle_band_m": (0.0, 100.0),
    "cruise_thrust": (-1.0, 1.0), "depth_ref_m": (-1000.0, 1000.0), "max_range_m": (0.0, 1000.0),
    "min_range_m": (0.0, 1000.0), "fx_px": (1.0, 1e5), "sigma_m": (0.0, 100.0),
    "hold_s": (0.0, MAX_DURATION_S), "rate_deg_s": (1e-3, 1e4), "reset_after_s": (0.0, MAX_DURATION_S),
}


def _kind(cls, f: dataclasses.Field) -> str:
    hints = typing.get_type_hints(cls)
    t = hints.get(f.name, f.type)
    text = str(t)
    if t is float or text in ("float", "typing.Optional[float]", "float | None"):
        return "float" if "None" not in text else "float?"
    if t is int:
        return "int"
    if t is bool:
        return "bool"
    if t is str:
        return "str"
    if t is dict:
        return "dict"
    args = typing.get_args(t)
    if float in args:
        return "float?"
    if str in args:
        return "str?"
    return "sub"


def _number(node: Node, key: str, integer: bool = False) -> float:
    v = node.as_int() if integer else node.as_number()
    lo, hi = RANGES.get(key, (-MAX_MAGNITUDE, MAX_MAGNITUDE))
    if not lo <= v <= hi:
        raise node.error(f"{key} must be in [{lo:g}, {hi:g}], got {v:g}")
    return v


def _section(node: Node, cls, skip: frozenset = frozenset(), check: bool = True) -> dict:
    node.expect_map(f"a mapping of {cls.__name__} fields")
    flds = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    if check:
        node.check_keys(set(flds))
    out = {}
    for key, sub in node.value.items():
        if key not in flds:
            continue
        kind = _kind(cls, flds[key])
        if sub.value is None and kind.endswith("?"):
            out[key] = None
        elif kind.startswith("float"):
            out[key] = _number(sub, key)
        elif kind == "int":
            out[key] = int(_number(sub, key, integer=True))
        elif kind == "bool":
            out[key] = sub.as_bool()
        elif kind.startswith("str"):
            out[key] = sub.as_str()
        elif kind == "dict":
            out[key] = _plain_numbers(sub)
        else:
            raise sub.error("unexpected field")
    return out


def _plain_numbers(node: Node) -> dict:
    """A mapping of name -> number (``vehicle_overrides``, ``acceptance``)."""
    out = {}
    for k, v in node.expect_map("a mapping of name -> number").items():
        out[k] = _number(v, k)
    return out


def load(path: str | Path):
    """Read and check a scenario file (see the module docstring)."""
    from . import scenario as sc
    from .sensors import DepthSensor, LaserSensor, Wall
    from .vehicle import Vehicle

    root = yamlio.load(path)
    root.expect_map("a mapping of scenario fields (name, duration_s, run, ...)")
    limits.check_document(root)
    subs = {"wall": Wall, "sensor": LaserSensor, "depth_sensor": DepthSensor, "run": sc.RunSetup,
            "turn_away": sc.TurnAway}
    top = {f.name for f in dataclasses.fields(sc.Scenario)} - {"source"}
    root.check_keys(top)
    data = _section(root, sc.Scenario, skip=frozenset(subs) | {"source"}, check=False)
    for key, cls in subs.items():
        node = root.get(key)
        if node is None:
            continue
        if node.value is None and key == "turn_away":
            data[key] = None
            continue
        data[key] = cls(**_section(node, cls))
    name_node = root.get("name")
    if name_node is not None and not NAME_RE.match(data.get("name", "")):
        raise name_node.error("a scenario name is a file-name stem (letters, digits, '_', '-', '.', at most 64, "
                              f"not starting with '.'); got {data.get('name')!r}")
    if "." in data.get("name", "") and ".." in data["name"]:
        raise name_node.error(f"a scenario name may not contain '..'; got {data['name']!r}")
    base = Path(path).parent
    for key in ("controller", "vehicle"):
        p = data.get(key)
        if p is not None:
            q = Path(p) if Path(p).is_absolute() else (base / p)
            if not q.is_file():
                raise root.require(key).error(f"no such file: {q}")
            data[key] = str(q.resolve())
    if "vehicle_overrides" in data:
        known = {f.name for f in dataclasses.fields(Vehicle)}
        for k in data["vehicle_overrides"]:
            if k not in known:
                n = root.require("vehicle_overrides")
                raise FuzzygenError(f"unknown vehicle field '{k}'", file=n.file, line=n.key_lines.get(k, n.line),
                                    field=f"vehicle_overrides.{k}")
    kind = data.get("controller_kind")
    if kind is not None and kind not in ("c", "c-q15", "reference", "reference-scalar"):
        raise root.require("controller_kind").error(f"unknown controller_kind '{kind}'")
    acc = data.get("acceptance") or {}
    if "settle_band_m" in acc and "settle_band_m" not in data:
        data["settle_band_m"] = float(acc["settle_band_m"])
    scn = sc.Scenario(source=str(path), **data)
    check_run_length(scn, root)
    return scn


def check_run_length(scn, root: Node | None = None) -> None:
    """The run length (duration / integration step) is bounded (also after ``--duration``)."""
    steps = scn.duration_s / scn.integration_step_s
    if not (math.isfinite(steps) and 0 < scn.duration_s <= MAX_DURATION_S and steps <= MAX_STEPS):
        where = root.get("duration_s") if root is not None else None
        msg = (f"duration_s {scn.duration_s:g} s at integration_step_s {scn.integration_step_s:g} s is "
               f"{steps:.3g} integration steps; the limits are {MAX_DURATION_S:g} s and {MAX_STEPS:,} steps")
        if where is not None:
            raise where.error(msg)
        raise FuzzygenError(msg, file=scn.source or None, field="duration_s")
