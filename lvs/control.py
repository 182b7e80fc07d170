"""Controller interface: measurement -> inputs of the C step function.

The controller core is provided by the ``fuzzygen`` package (a C core wrapped
with cffi).  It is imported lazily, only when a controller is actually used,
so the rest of the tool works without it.
"""

from __future__ import annotations

import math

from . import status as st
from .config import load_config
from .errors import ControlError

#: Keys of the dict returned by :func:`to_step_inputs`.
STEP_KEYS = ("d_hat_m", "psi_hat_deg", "lvs_valid")

#: Extra record fields written by ``lvs measure --control``.
PULSE_FIELDS = ("d_hat_m", "psi_hat_deg", "lvs_valid", "depth_m", "depth_ref_m", "rm_us", "lm_us", "vm_us")


def _get(m, key):
    v = m.get(key) if isinstance(m, dict) else getattr(m, key, None)
    if v is None:
        return float("nan")
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _status(m):
    return m.get("status") if isinstance(m, dict) else getattr(m, "status", None)


def validity(measurement, config=None):
    """Decide which parts of a measurement the controller may trust.

    Parameters
    ----------
    measurement : lvs.measure.Measurement or dict
        A measurement or its record.
    config : lvs.config.Config, optional
        Thresholds (``control`` section); default: packaged configuration.

    Returns
    -------
    dict
        ``d_valid``, ``psi_valid``, ``d_axis_valid`` (bool).
    """
    cfg = (config or load_config()).control
    ok = _status(measurement) == st.OK

    def good(val, sig, limit):
        v, s = _get(measurement, val), _get(measurement, sig)
        return ok and math.isfinite(v) and math.isfinite(s) and s <= limit

    return {"d_valid": good("d", "sigma_d", cfg.max_sigma_d_m),
            "psi_valid": good("psi", "sigma_psi", cfg.max_sigma_psi_deg),
            "d_axis_valid": good("d_axis", "sigma_d_axis", cfg.max_sigma_d_m)}


def to_step_inputs(measurement, config=None):
    """Turn a measurement into the inputs of the controller's step function.

    With ``control.psi_policy: invalidate`` ``lvs_valid`` is True only when
    the status is ok and both sigma_d and sigma_psi are within their limits.
    With ``neutral`` (the default), a frame whose angle is not trusted but
    whose axial range is still sends ``d_hat_m = d_axis``,
    ``psi_hat_deg = 90`` and ``lvs_valid = True`` (treat the wall as
    perpendicular: no yaw action, distance still regulated).  Invalid
    values are replaced by 0.0 m and 90.0 deg so the C side never sees NaN.

    Parameters
    ----------
    measurement : lvs.measure.Measurement or dict
    config : lvs.config.Config, optional

    Returns
    -------
    dict
        ``d_hat_m`` (float), ``psi_hat_deg`` (float), ``lvs_valid`` (bool).
    """
    cfg = config or load_config()
    val = validity(measurement, cfg)
    d, psi = _get(measurement, "d"), _get(measurement, "psi")
    if val["psi_valid"] or cfg.control.psi_policy == "invalidate":
        valid = val["d_valid"] and val["psi_valid"]
    else:
        d, psi = _get(measurement, "d_axis"), 90.0
        valid = val["d_axis_valid"]
    return {"d_hat_m": d if math.isfinite(d) else 0.0,
            "psi_hat_deg": psi if math.isfinite(psi) else 90.0,
            "lvs_valid": bool(valid)}


def load_controller(path):
    """Load a controller through ``fuzzygen.sil.CController.from_yaml``.

    Parameters
    ----------
    path : str or Path
        Controller YAML (e.g. ``firmware/controllers/openrov.yaml``).

    Returns
    -------
    object
        The controller, with a ``step`` method.

    Raises
    ------
    ControlError
        If ``fuzzygen.sil`` cannot be imported or the controller not loaded.
    """
    try:
        from fuzzygen.sil import CController
    except ImportError as exc:
        raise ControlError("--control needs the fuzzygen C bindings "
                           f"(fuzzygen.sil), which cannot be imported: {exc}") from None
    try:
        return CController.from_yaml(str(path))
    except Exception as exc:  # the bindings' own errors, reported to the user
        raise ControlError(f"cannot load controller {path}: {exc}") from exc


def step(controller, inputs, depth_m=0.0, depth_ref_m=0.0):
    """Run one controller step on :func:`to_step_inputs` output.

    Parameters
    ----------
    controller : object
        From :func:`load_controller`.
    inputs : dict
        From :func:`to_step_inputs`.
    depth_m, depth_ref_m : float
        Depth inputs (the LVS provides none: 0.0 / 0.0).

    Returns
    -------
    tuple
        ``(rm_us, lm_us, vm_us)`` pulse widths (microseconds), as the
        bindings return them.
    """
    try:
        out = tuple(controller.step(float(inputs["d_hat_m"]), float(inputs["psi_hat_deg"]),
                                    bool(inputs["lvs_valid"]), float(depth_m),
                                    float(depth_ref_m)))
    except Exception as exc:  # the bindings' own errors, reported to the user
        raise ControlError(f"controller step failed: {exc}") from exc
    if len(out) != 3:
        raise ControlError(f"controller step returned {len(out)} values, expected 3")
    return out
