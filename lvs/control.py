"""Controller interface: measurement -> inputs of the C step function.

The controller core is provided by the ``fuzzygen`` package (a C core wrapped
with cffi).  It is imported lazily, only when a controller is actually used,
so the rest of the tool works without it.
"""

from __future__ import annotations

import math

import numpy as np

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


def _trusted(val, sig, limit, ok=True):
    """Element-wise: value and sigma finite and sigma within limit (and ok)."""
    val, sig = np.asarray(val, dtype=float), np.asarray(sig, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.asarray(ok, dtype=bool) & np.isfinite(val) & np.isfinite(sig) & (sig <= limit)


def trust(ok, d, sigma_d, psi, sigma_psi, d_axis, sigma_d_axis, L1, L2, control, psi_range=(20.0, 160.0)):
    """The trust policy: what the controller's step receives (element-wise over arrays).

    This one function is used by :func:`to_step_inputs` (``lvs measure --control``) and by the
    simulation's sensor model (``fuzzygen.sim.sensors.LaserSensor``), so the campaigns measure
    the policy the tool ships.

    Parameters
    ----------
    ok : bool or ndarray
        The frame has both dots and passed the plausibility limits (status ok).
    d, sigma_d, psi, sigma_psi, d_axis, sigma_d_axis, L1, L2 : float or ndarray
        Distance (m), angle (deg), axial distance (m), laser ranges (m) and their sigmas.
    control : object
        With ``max_sigma_psi_deg``, ``max_sigma_d_m`` and ``psi_policy`` (``lvs.config.Control``).
    psi_range : (float, float)
        The angles a wall can be seen at (``limits.psi_min_deg``, ``limits.psi_max_deg``).

    Returns
    -------
    tuple of ndarray
        ``d_hat_m``, ``psi_hat_deg`` (finite: 0.0 m and 90.0 deg where not valid) and
        ``lvs_valid`` (bool).
    """
    psi_ok = _trusted(psi, sigma_psi, control.max_sigma_psi_deg, ok)
    d_ok = _trusted(d, sigma_d, control.max_sigma_d_m, ok)
    axis_ok = _trusted(d_axis, sigma_d_axis, control.max_sigma_d_m, ok)
    d, psi, d_axis = (np.asarray(x, dtype=float) for x in (d, psi, d_axis))
    if control.psi_policy == "invalidate":
        valid = d_ok & psi_ok
        d_hat, psi_hat = d, psi
    else:
        valid = np.where(psi_ok, d_ok, axis_ok)
        d_hat = np.where(psi_ok, d, d_axis)
        psi_hat = np.where(psi_ok, psi, 90.0)
    with np.errstate(invalid="ignore"):
        d_hat = np.where(np.isfinite(d_hat), d_hat, 0.0)
        psi_hat = np.where(np.isfinite(psi_hat), psi_hat, 90.0)
    return d_hat, psi_hat, np.asarray(valid, dtype=bool)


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
        return bool(_trusted(_get(measurement, val), _get(measurement, sig), limit, ok))

    return {"d_valid": good("d", "sigma_d", cfg.max_sigma_d_m),
            "psi_valid": good("psi", "sigma_psi", cfg.max_sigma_psi_deg),
            "d_axis_valid": good("d_axis", "sigma_d_axis", cfg.max_sigma_d_m)}


def to_step_inputs(measurement, config=None):
    """Turn a measurement into the inputs of the controller's step function (:func:`trust`).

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
    g = lambda k: _get(measurement, k)  # noqa: E731
    d, psi, valid = trust(_status(measurement) == st.OK, g("d"), g("sigma_d"), g("psi"), g("sigma_psi"),
                          g("d_axis"), g("sigma_d_axis"), g("L1"), g("L2"), cfg.control,
                          (cfg.limits.psi_min_deg, cfg.limits.psi_max_deg))
    return {"d_hat_m": float(d), "psi_hat_deg": float(psi), "lvs_valid": bool(valid)}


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
