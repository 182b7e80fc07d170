"""Configuration: camera intrinsics, laser rig, detection and control settings.

The defaults ship as package data (``lvs/config/default.yaml``).  A user
configuration (``--config``) and a calibration (``--calib``, written by
``lvs calibrate``) are merged over them, key by key.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from .errors import ConfigError

COLOURS = {"red": 0, "green": 1, "blue": 2}

#: Names of the calibrated parameters, in the order of the covariance matrix.
CALIB_PARAMS = ("fx", "cx", "cy", "right_y", "right_z", "left_y", "left_z")


@dataclass(frozen=True)
class Camera:
    """Pinhole camera intrinsics.

    Attributes
    ----------
    width, height : int
        Image size in pixels the intrinsics refer to.
    fx, fy : float
        Focal lengths in pixels (the paper's a_x, a_y).
    cx, cy : float
        Principal point in pixels (the paper's x0, y0).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def scaled(self, width, height):
        """Return the intrinsics for the same camera at another resolution.

        Parameters
        ----------
        width, height : int
            New image size; must have the same aspect ratio.

        Returns
        -------
        Camera

        Raises
        ------
        ConfigError
            If the aspect ratio differs.
        """
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise ConfigError(
                f"cannot rescale {self.width}x{self.height} intrinsics to "
                f"{width}x{height}: aspect ratio differs")
        return Camera(width, height, self.fx * sx, self.fy * sy,
                      (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)


@dataclass(frozen=True)
class Rig:
    """Two lasers parallel to the optical axis.

    Attributes
    ----------
    right : tuple of float
        (y, z) body-frame offset of the starboard laser (L1), metres.
    left : tuple of float
        (y, z) body-frame offset of the port laser (L2), metres.
    colour : str
        ``red``, ``green`` or ``blue``.
    """

    right: tuple
    left: tuple
    colour: str = "red"

    @property
    def d_h(self):
        """Lateral laser spacing d_H = y_right - y_left (m)."""
        return self.right[0] - self.left[0]

    @property
    def mid(self):
        """(y, z) of the midpoint between the two lasers (m)."""
        return ((self.right[0] + self.left[0]) / 2,
                (self.right[1] + self.left[1]) / 2)

    @property
    def channel(self):
        """Index of the laser colour in an RGB triple."""
        return COLOURS[self.colour]


@dataclass(frozen=True)
class Detection:
    """Image-processing settings (see ``default.yaml`` for meanings)."""

    blur_ksize: int = 5
    rgb_lower: tuple | None = None
    rgb_upper: tuple | None = None
    min_dominance: float = 25
    dominance_gain: float = 0.5
    min_area_px: float = 1
    max_area_px: float = 40000
    min_inertia_ratio: float = 0.05
    max_blobs: int = 32
    epipolar_tol_px: float = 6.0
    mask_margin_px: int = 2
    dark_mean_dn: float = 6.0
    saturated_fraction: float = 0.25
    centroid_window: float = 2.5
    fine_centroid: bool = True
    albedo_correction: bool = True
    psf_sigma_px: float = 0.8
    ambiguous_d_fraction: float = 0.03
    ambiguous_psi_deg: float = 5.0
    ambiguous_score_margin: float = 4.0
    front_end: str = "line"
    line_band_px: float = 6.0
    line_wlen_px: int = 101
    max_line_peaks: int = 6
    max_line_dots: int = 3
    crowd_fraction: float = 0.25
    min_contrast_dn: float = 12.0
    min_snr: float = 6.0
    max_cross_ratio: float = 0.85
    max_cross_ratio_clipped: float = 0.85
    min_lift_ratio: float = 1.3
    white_lift_margin: float = 1.5
    cross_margin: float = 0.6
    beam_fwhm_mm: float = 2.0
    beam_divergence_mrad: float = 1.0
    size_tolerance: float = 2.5
    max_width_ratio: float = 2.0
    max_asymmetry_px: float = 0.3
    max_outward_skew_px: float = 0.25
    beam_stops_at_wall: bool = True
    twin_rescue: bool = True
    twin_white_margin: float = 3.0
    twin_prominence_ratio: float = 2.0
    twin_window_margin: float = 1.2
    max_symmetric_offline_px: float = 1.0
    offline_asymmetry_ratio: float = 30.0
    beyond_reserve_fraction: float = 0.25
    beyond_reserve_pair: bool = True


@dataclass(frozen=True)
class Limits:
    """Plausibility limits for a dot pair."""

    min_range_m: float = 0.1
    max_range_m: float = 10.0
    psi_min_deg: float = 20.0
    psi_max_deg: float = 160.0
    #: psi must lie this many sigma_psi inside [psi_min_deg, psi_max_deg].
    psi_margin_sigma: float = 1.0


@dataclass(frozen=True)
class Uncertainty:
    """Centroid uncertainty model."""

    sigma_px_floor: float = 0.014
    scale: float = 1.54
    noise_scale: float = 4.6
    albedo_scale: float = 14.0
    size_scale: float = 0.004
    wide_scale: float = 0.0003
    asymmetry_tol_px: float = 0.2
    line_scale: float = 3.0
    line_tol_px: float = 0.05
    skew_scale: float = 5.0
    skew_tol_px: float = 0.05
    shift_scale: float = 0.2
    width_scale: float = 1.0
    width_tol: float = 1.35
    sigma_px: float | None = None
    psi_prior_sigma_deg: float | None = 30.0


@dataclass(frozen=True)
class Control:
    """Validity thresholds for the controller inputs."""

    max_sigma_psi_deg: float = 2.0
    max_sigma_d_m: float = 0.05
    psi_policy: str = "neutral"
    untrusted_distance: str = "axial"
    untrusted_angle: str = "neutral"
    untrusted_psi_sigmas: float = 3.0


@dataclass(frozen=True)
class Tracking:
    """Innovation gate over a sequence (see :mod:`lvs.track`)."""

    enabled: bool = True
    gate_sigma: float = 6.0
    max_step_fraction: float = 0.05
    reacquire_frames: int = 3
    max_gap_frames: int = 10
    step_gate: bool = True
    step_gate_sigma: float = 3.0
    d_step_m: float = 0.035
    axis_step_m: float = 0.06
    psi_step_deg: float = 9.0
    d_rate_m: float = 0.2
    axis_rate_m: float = 0.45
    psi_rate_deg: float = 11.0


@dataclass(frozen=True)
class Config:
    """The full configuration.

    Attributes
    ----------
    camera : Camera
    rig : Rig
    detection : Detection
    limits : Limits
    uncertainty : Uncertainty
    control : Control
    calib_cov : numpy.ndarray or None
        Covariance of the calibrated parameters :data:`CALIB_PARAMS`
        (7x7), or None when the camera is not calibrated.
    calibration : dict
        Metadata written by ``lvs calibrate`` (residuals, frame count...).
    """

    camera: Camera
    rig: Rig
    detection: Detection = field(default_factory=Detection)
    limits: Limits = field(default_factory=Limits)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    control: Control = field(default_factory=Control)
    calib_cov: np.ndarray | None = None
    calibration: dict = field(default_factory=dict)
    tracking: Tracking = field(default_factory=Tracking)

    def with_camera(self, camera):
        """Return a copy with another camera (e.g. rescaled)."""
        return dataclasses.replace(self, camera=camera)

    def to_dict(self):
        """Return the configuration as plain data (YAML-serialisable)."""
        cam = dataclasses.asdict(self.camera)
        out = {
            "camera": cam,
            "lasers": {"right": {"y": self.rig.right[0], "z": self.rig.right[1]},
                       "left": {"y": self.rig.left[0], "z": self.rig.left[1]},
                       "colour": self.rig.colour},
            "detection": _plain(dataclasses.asdict(self.detection)),
            "limits": dataclasses.asdict(self.limits),
            "uncertainty": dataclasses.asdict(self.uncertainty),
            "control": dataclasses.asdict(self.control),
            "tracking": dataclasses.asdict(self.tracking),
        }
        if self.calib_cov is not None or self.calibration:
            cal = dict(self.calibration)
            if self.calib_cov is not None:
                cal["params"] = list(CALIB_PARAMS)
                cal["covariance"] = [[float(v) for v in row]
                                     for row in self.calib_cov]
            out["calibration"] = cal
        return out


def _plain(d):
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def default_config_path():
    """Return the path of the packaged default configuration."""
    return resources.files("lvs").joinpath("config/default.yaml")


def _read_yaml(path, what):
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{what} file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read {what} file {path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} file {path} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{what} file {path} must contain a mapping")
    return data


def merge(base, over):
    """Deep-merge mapping *over* into a copy of *base*.

    Parameters
    ----------
    base, over : dict

    Returns
    -------
    dict
    """
    out = copy.deepcopy(base)
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def load_config(path=None, calib=None, overrides=None):
    """Load the configuration.

    Parameters
    ----------
    path : str or Path, optional
        User configuration merged over the packaged defaults.
    calib : str or Path, optional
        Calibration file (from ``lvs calibrate``) merged last.
    overrides : dict, optional
        Plain mapping merged after everything else (for library use).

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        If a file is missing or malformed or a value is invalid.
    """
    with resources.as_file(default_config_path()) as p:
        data = _read_yaml(p, "default configuration")
    if path is not None:
        data = merge(data, _read_yaml(path, "configuration"))
    if calib is not None:
        cal = _read_yaml(calib, "calibration")
        if "camera" not in cal or "lasers" not in cal:
            raise ConfigError(
                f"calibration file {calib} has no 'camera'/'lasers' section; "
                "write one with `lvs calibrate`")
        data = merge(data, cal)
    if overrides:
        data = merge(data, overrides)
    return from_dict(data)


def _section(data, name, cls):
    raw = data.get(name, {}) or {}
    if not isinstance(raw, dict):
        raise ConfigError(f"config section '{name}' must be a mapping")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(raw) - names
    if unknown:
        raise ConfigError(f"unknown key(s) in '{name}': {', '.join(sorted(unknown))}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in raw:
            continue
        val = raw[f.name]
        if isinstance(val, list):
            val = tuple(val)
        kwargs[f.name] = val
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"config section '{name}': {exc}") from None


def _num(value, where, positive=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{where} must be a {'positive ' if positive else ''}"
                          f"finite number, got {value!r}")
    return v


def from_dict(data):
    """Build and validate a :class:`Config` from plain data.

    Parameters
    ----------
    data : dict
        Mapping with the sections of ``default.yaml``.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        If a value is missing or invalid.
    """
    known = {"camera", "lasers", "detection", "limits", "uncertainty",
             "control", "calibration", "tracking"}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"unknown config section(s): {', '.join(sorted(unknown))}")
    cam = data.get("camera") or {}
    try:
        camera = Camera(int(cam["width"]), int(cam["height"]),
                        _num(cam["fx"], "camera.fx", True),
                        _num(cam.get("fy", cam["fx"]), "camera.fy", True),
                        _num(cam["cx"], "camera.cx"), _num(cam["cy"], "camera.cy"))
    except KeyError as exc:
        raise ConfigError(f"camera.{exc.args[0]} is missing") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"camera section invalid: {exc}") from None
    if camera.width < 16 or camera.height < 16:
        raise ConfigError("camera.width/height must be at least 16 px")

    las = data.get("lasers") or {}
    try:
        right = (_num(las["right"]["y"], "lasers.right.y"),
                 _num(las["right"]["z"], "lasers.right.z"))
        left = (_num(las["left"]["y"], "lasers.left.y"),
                _num(las["left"]["z"], "lasers.left.z"))
    except (KeyError, TypeError):
        raise ConfigError("lasers.right and lasers.left need 'y' and 'z' (m)") from None
    colour = str(las.get("colour", "red")).lower()
    if colour not in COLOURS:
        raise ConfigError(f"lasers.colour must be one of {', '.join(COLOURS)}, got {colour!r}")
    if right[0] <= left[0]:
        raise ConfigError("lasers.right.y must be greater than lasers.left.y "
                          "(y is starboard)")
    if right[1] <= 0 or left[1] <= 0:
        raise ConfigError("lasers must be below the camera (z > 0): the "
                          "detector only searches image quadrants III and IV")
    rig = Rig(right, left, colour)

    det = _section(data, "detection", Detection)
    if int(det.blur_ksize) < 1 or int(det.blur_ksize) % 2 == 0:
        raise ConfigError("detection.blur_ksize must be a positive odd integer")
    for name in ("rgb_lower", "rgb_upper"):
        val = getattr(det, name)
        if val is not None and (len(val) != 3 or not all(0 <= float(v) <= 255 for v in val)):
            raise ConfigError(f"detection.{name} must be null or three values in 0..255")
    _num(det.psf_sigma_px, "detection.psf_sigma_px")
    if det.front_end not in ("line", "paper"):
        raise ConfigError("detection.front_end must be 'line' or 'paper'")
    for name in ("line_band_px", "line_wlen_px", "max_line_peaks", "max_line_dots", "crowd_fraction", "min_contrast_dn", "min_snr",
                 "max_cross_ratio", "max_cross_ratio_clipped", "min_lift_ratio", "white_lift_margin", "cross_margin", "beam_fwhm_mm", "size_tolerance",
                 "max_width_ratio", "max_asymmetry_px", "max_outward_skew_px"):
        _num(getattr(det, name), f"detection.{name}", True)
    _num(det.beam_divergence_mrad, "detection.beam_divergence_mrad")
    if not det.max_width_ratio >= 1.0:
        raise ConfigError("detection.max_width_ratio must be at least 1")
    if not isinstance(det.beam_stops_at_wall, bool):
        raise ConfigError("detection.beam_stops_at_wall must be true or false")
    if not isinstance(det.twin_rescue, bool):
        raise ConfigError("detection.twin_rescue must be true or false")
    _num(det.twin_white_margin, "detection.twin_white_margin", True)
    if _num(det.twin_window_margin, "detection.twin_window_margin") < 0:
        raise ConfigError("detection.twin_window_margin must be 0 (off) or more, got "
                          f"{det.twin_window_margin!r}")
    for key in ("max_symmetric_offline_px", "offline_asymmetry_ratio", "beyond_reserve_fraction"):
        if _num(getattr(det, key), f"detection.{key}") < 0:
            raise ConfigError(f"detection.{key} must be 0 (off) or more, got {getattr(det, key)!r}")
    if not isinstance(det.beyond_reserve_pair, bool):
        raise ConfigError("detection.beyond_reserve_pair must be true or false")
    if not det.twin_prominence_ratio >= 1.0:
        raise ConfigError("detection.twin_prominence_ratio must be at least 1")
    lim = _section(data, "limits", Limits)
    if not 0 < lim.min_range_m < lim.max_range_m:
        raise ConfigError("limits: need 0 < min_range_m < max_range_m")
    if not 0 < lim.psi_min_deg < 90 < lim.psi_max_deg < 180:
        raise ConfigError("limits: need 0 < psi_min_deg < 90 < psi_max_deg < 180")
    if _num(lim.psi_margin_sigma, "limits.psi_margin_sigma") < 0:
        raise ConfigError(f"limits.psi_margin_sigma must be 0 (off) or more, got {lim.psi_margin_sigma!r}")
    unc = _section(data, "uncertainty", Uncertainty)
    if unc.sigma_px is not None:
        _num(unc.sigma_px, "uncertainty.sigma_px", True)
    _num(unc.sigma_px_floor, "uncertainty.sigma_px_floor")
    _num(unc.scale, "uncertainty.scale", True)
    _num(unc.noise_scale, "uncertainty.noise_scale")
    _num(unc.albedo_scale, "uncertainty.albedo_scale")
    _num(unc.size_scale, "uncertainty.size_scale")
    if _num(unc.wide_scale, "uncertainty.wide_scale") < 0:
        raise ConfigError(f"uncertainty.wide_scale must be 0 (off) or more, got {unc.wide_scale!r}")
    _num(unc.asymmetry_tol_px, "uncertainty.asymmetry_tol_px")
    _num(unc.line_scale, "uncertainty.line_scale")
    _num(unc.line_tol_px, "uncertainty.line_tol_px")
    _num(unc.skew_scale, "uncertainty.skew_scale")
    _num(unc.skew_tol_px, "uncertainty.skew_tol_px")
    _num(unc.shift_scale, "uncertainty.shift_scale")
    _num(unc.width_scale, "uncertainty.width_scale")
    if not unc.width_tol >= 1.0:
        raise ConfigError("uncertainty.width_tol must be at least 1")
    if unc.psi_prior_sigma_deg is not None:
        _num(unc.psi_prior_sigma_deg, "uncertainty.psi_prior_sigma_deg", True)
    ctl = _section(data, "control", Control)
    if ctl.psi_policy not in ("invalidate", "neutral"):
        raise ConfigError("control.psi_policy must be 'invalidate' or 'neutral'")
    _num(ctl.max_sigma_psi_deg, "control.max_sigma_psi_deg", True)
    _num(ctl.max_sigma_d_m, "control.max_sigma_d_m", True)
    if ctl.untrusted_distance not in ("axial", "safe"):
        raise ConfigError("control.untrusted_distance must be 'axial' or 'safe'")
    if ctl.untrusted_angle not in ("neutral", "bound"):
        raise ConfigError("control.untrusted_angle must be 'neutral' or 'bound'")
    try:
        k = float(ctl.untrusted_psi_sigmas)
    except (TypeError, ValueError):
        k = math.nan
    if not k >= 0:
        raise ConfigError("control.untrusted_psi_sigmas must be a number >= 0 (.inf: the whole "
                          f"psi range), got {ctl.untrusted_psi_sigmas!r}")

    trk = _section(data, "tracking", Tracking)
    _num(trk.gate_sigma, "tracking.gate_sigma", True)
    _num(trk.max_step_fraction, "tracking.max_step_fraction", True)
    if not isinstance(trk.step_gate, bool):
        raise ConfigError("tracking.step_gate must be true or false")
    for name in ("step_gate_sigma", "d_step_m", "axis_step_m", "psi_step_deg", "d_rate_m", "axis_rate_m",
                 "psi_rate_deg"):
        _num(getattr(trk, name), f"tracking.{name}", True)
    for name in ("reacquire_frames", "max_gap_frames"):
        if not isinstance(getattr(trk, name), int) or getattr(trk, name) < 1:
            raise ConfigError(f"tracking.{name} must be a positive integer")
    cal = dict(data.get("calibration") or {})
    cov = None
    if "covariance" in cal:
        try:
            cov = np.asarray(cal.pop("covariance"), dtype=float)
        except (TypeError, ValueError):
            raise ConfigError("calibration.covariance must be a 7x7 matrix") from None
        params = tuple(cal.pop("params", CALIB_PARAMS))
        if cov.shape != (7, 7) or params != CALIB_PARAMS or not np.all(np.isfinite(cov)):
            raise ConfigError("calibration.covariance must be a finite 7x7 matrix "
                              f"over {', '.join(CALIB_PARAMS)}")
    return Config(camera, rig, det, lim, unc, ctl, cov, cal, trk)
