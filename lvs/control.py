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
STEP_KEYS = ("d_hat_m", "psi_hat_deg", "lvs_status")

#: ``lvs_status`` values: the step's FZ_LVS_* (firmware/include/fz_step.h). lvs always has a
#: frame, so it sends LVS_NO_WALL (nothing usable), LVS_D_ONLY (the distance, the angle not
#: trusted) or LVS_D_PSI (both trusted); LVS_NO_FRAME is for a frame that never arrived.
LVS_NO_FRAME, LVS_NO_WALL, LVS_D_ONLY, LVS_D_PSI = 0, 1, 2, 3

#: Extra record fields written by ``lvs measure --control``.
PULSE_FIELDS = ("d_hat_m", "psi_hat_deg", "lvs_status", "gate_innovation", "depth_m", "depth_ref_m", "rm_us", "lm_us", "vm_us")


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


def safe_distance(L1, L2, psi, sigma_psi, k, psi_range=(20.0, 160.0)):
    """The distance to the wall that is safe when the angle is not trusted (element-wise).

    The wall is at ``L_i sin(psi)`` from laser i; with psi only known to lie within
    ``psi +- k sigma_psi`` (clipped to ``psi_range``, the angles a wall can be seen at; the whole
    range where psi or its sigma is not finite or ``k`` is infinite) the smallest distance it
    can be at is ``min(L1, L2)`` times the smallest ``sin`` over that interval (an endpoint:
    sin is concave on 0..180 deg). Never more than the axial distance ``(L1 + L2) / 2``, which
    at 30 deg is twice the true distance.
    """
    lo_r, hi_r = float(psi_range[0]), float(psi_range[1])
    psi, sig = np.asarray(psi, dtype=float), np.asarray(sigma_psi, dtype=float)
    with np.errstate(invalid="ignore"):
        known = np.isfinite(psi) & np.isfinite(sig) & np.isfinite(k)
        w = np.where(known, k * np.where(known, sig, 0.0), 0.0)
        lo = np.where(known, np.clip(psi - w, lo_r, hi_r), lo_r)
        hi = np.where(known, np.clip(psi + w, lo_r, hi_r), hi_r)
        s_min = np.minimum(np.sin(np.radians(lo)), np.sin(np.radians(hi)))
        return np.fmin(np.asarray(L1, dtype=float), np.asarray(L2, dtype=float)) * s_min


def safe_angle(psi, sigma_psi, k):
    """The angle that is safe to act on when psi is not trusted (element-wise): of the interval
    ``psi +- k sigma_psi`` the end nearest to 90 deg, 90 deg (no yaw action) when the interval
    holds 90 or psi is not finite."""
    psi, sig = np.asarray(psi, dtype=float), np.asarray(sigma_psi, dtype=float)
    with np.errstate(invalid="ignore"):
        w = k * sig
        out = np.where(psi - w > 90.0, psi - w, np.where(psi + w < 90.0, psi + w, 90.0))
        return np.where(np.isfinite(out), out, 90.0)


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
        ``lvs_status`` (uint8: LVS_NO_WALL where not valid, LVS_D_ONLY where the distance is
        sent with the angle untrusted, LVS_D_PSI where both are trusted).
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
        k = float(getattr(control, "untrusted_psi_sigmas", 3.0))
        safe = getattr(control, "untrusted_distance", "axial") == "safe"
        d_far = safe_distance(L1, L2, psi, sigma_psi, k, psi_range) if safe else d_axis
        d_hat = np.where(psi_ok, d, d_far)
        bound = getattr(control, "untrusted_angle", "neutral") == "bound"
        psi_hat = np.where(psi_ok, psi, safe_angle(psi, sigma_psi, k) if bound else 90.0)
    with np.errstate(invalid="ignore"):
        d_hat = np.where(np.isfinite(d_hat), d_hat, 0.0)
        psi_hat = np.where(np.isfinite(psi_hat), psi_hat, 90.0)
    valid = np.asarray(valid, dtype=bool)
    status = np.where(valid, np.where(psi_ok, LVS_D_PSI, LVS_D_ONLY), LVS_NO_WALL).astype(np.uint8)
    return d_hat, psi_hat, status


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

    ``lvs_status`` is the step's FZ_LVS_* (firmware/include/fz_step.h): with
    ``control.psi_policy: invalidate`` it is LVS_D_PSI only when the status is
    ok and both sigma_d and sigma_psi are within their limits, else LVS_NO_WALL
    (a frame arrived, nothing usable). With ``neutral`` (the default), a frame
    whose angle is not trusted but whose axial range is still sends
    ``lvs_status = LVS_D_ONLY`` with
    ``d_hat_m = d_axis`` (``control.untrusted_distance: axial``, the default)
    or the safe distance (``safe``, :func:`safe_distance`: the smaller laser
    range times the worst-case geometry over ``psi +- untrusted_psi_sigmas
    sigma_psi`` within the limits' psi range) and ``psi_hat_deg = 90``
    (``control.untrusted_angle: neutral``, no yaw action) or the end of that
    interval nearest 90 deg (``bound``, :func:`safe_angle`).  Invalid
    values are replaced by 0.0 m and 90.0 deg so the C side never sees NaN.

    Parameters
    ----------
    measurement : lvs.measure.Measurement or dict
    config : lvs.config.Config, optional

    Returns
    -------
    dict
        ``d_hat_m`` (float), ``psi_hat_deg`` (float), ``lvs_status`` (int).
    """
    cfg = config or load_config()
    g = lambda k: _get(measurement, k)  # noqa: E731
    d, psi, status = trust(_status(measurement) == st.OK, g("d"), g("sigma_d"), g("psi"), g("sigma_psi"),
                          g("d_axis"), g("sigma_d_axis"), g("L1"), g("L2"), cfg.control,
                          (cfg.limits.psi_min_deg, cfg.limits.psi_max_deg))
    return {"d_hat_m": float(d), "psi_hat_deg": float(psi), "lvs_status": int(status)}


def new_gate(config=None):
    """The trust policy's outlier gate for one sequence (``lvs.track.Gate``), or None when
    ``tracking.step_gate`` (or ``tracking.enabled``) is off."""
    from .track import Gate

    trk = (config or load_config()).tracking
    return Gate.from_config(1, trk) if trk.enabled and trk.step_gate else None


def gated_step_inputs(measurement, gate, frame=None, config=None):
    """:func:`to_step_inputs` of one frame of a sequence, through the outlier gate.

    ``lvs_status`` is also LVS_NO_WALL while the gate does not trust the frame (a jump against
    the track, until the next frame confirms it); a frame with no track to test it against (the
    first of a sequence or after ``max_gap_frames`` lost ones) keeps its distance and is sent
    with ``psi_hat_deg = 90`` and LVS_D_ONLY. Returns the
    inputs dict with ``gate_innovation`` (NaN where the frame was not tested) added.
    """
    inputs = to_step_inputs(measurement, config)
    if gate is None:
        return {**inputs, "gate_innovation": float("nan")}
    g = lambda k: _get(measurement, k)  # noqa: E731
    trusted, nu = gate.update(_status(measurement) == st.OK, g("d"), g("d_axis"), g("psi"), g("sigma_d"),
                              g("sigma_d_axis"), g("sigma_psi"), frame)
    usable = inputs["lvs_status"] in (LVS_D_ONLY, LVS_D_PSI)
    if gate.fresh[0]:      # no track to test it against: the distance is sent, the angle is not
        inputs["psi_hat_deg"] = 90.0
        if usable:
            inputs["lvs_status"] = LVS_D_ONLY
    elif usable and not trusted[0]:
        inputs["lvs_status"] = LVS_NO_WALL
    return {**inputs, "gate_innovation": float(nu[0])}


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
                                    int(inputs["lvs_status"]), float(depth_m),
                                    float(depth_ref_m)))
    except Exception as exc:  # the bindings' own errors, reported to the user
        raise ControlError(f"controller step failed: {exc}") from exc
    if len(out) != 3:
        raise ControlError(f"controller step returned {len(out)} values, expected 3")
    return out
