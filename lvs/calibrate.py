"""Calibration of the camera and laser rig from frames at known distances.

Each frame shows the wall at a known perpendicular distance (and optionally
a known angle psi).  The model predicts both dot centroids from the
parameters ``fx, cx, cy`` and the laser offsets; ``scipy.optimize.least_squares``
fits them to the measured centroids (pixel residuals).  With parallel lasers
the image only fixes the products fx*y_i, so frames at a single angle cannot
separate the focal length from the laser spacing: the spacing d_H is then
held at its configured value and only fitted when the frames cover several
angles.  ``fy/fx`` is held at its configured ratio.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares

from . import fileio, frames as fr
from .config import CALIB_PARAMS, Camera, Rig
from .errors import CalibrationError, LvsError
from .measure import Measurer


@dataclass
class Sample:
    """One calibration frame's observation.

    Attributes
    ----------
    name : str
    distance_m, psi_deg : float
        Known geometry.
    u1, v1, u2, v2 : float
        Measured dot centroids (px).
    """

    name: str
    distance_m: float
    psi_deg: float
    u1: float
    v1: float
    u2: float
    v2: float


@dataclass
class Result:
    """Outcome of :func:`fit`.

    Attributes
    ----------
    config : lvs.config.Config
        The input configuration with the fitted camera and rig.
    rms_px : float
        RMS pixel residual.
    residuals : dict
        Per-frame RMS residual (px).
    fit_spacing : bool
        Whether d_H was fitted.
    skipped : list of tuple
        ``(name, reason)`` of frames not used.
    """

    config: object
    rms_px: float
    residuals: dict
    fit_spacing: bool
    skipped: list = field(default_factory=list)


def read_listing(path):
    """Read a calibration listing CSV: ``file,distance_m[,psi_deg]``.

    A header row is optional; relative file names are resolved against the
    listing's directory; blank lines and lines starting with ``#`` are
    skipped.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of tuple
        ``(Path, distance_m, psi_deg)``.

    Raises
    ------
    LvsError
        If the file is missing or a row is malformed.
    """
    path = Path(path)
    if not path.exists():
        raise LvsError(f"calibration listing not found: {path}")
    rows = []
    with path.open(newline="", encoding="utf-8") as fh:
        for lineno, row in enumerate(csv.reader(fh), 1):
            row = [c.strip() for c in row]
            if not row or not row[0] or row[0].startswith("#"):
                continue
            if lineno == 1 and row[0].lower() in ("file", "path", "image"):
                continue
            if len(row) < 2:
                raise LvsError(f"{path}:{lineno}: expected file,distance_m[,psi_deg]")
            try:
                dist = float(row[1])
                psi = float(row[2]) if len(row) > 2 and row[2] else 90.0
            except ValueError:
                raise LvsError(f"{path}:{lineno}: distance/psi must be numbers") from None
            if not dist > 0 or not 0 < psi < 180:
                raise LvsError(f"{path}:{lineno}: need distance > 0 and 0 < psi < 180")
            f = Path(row[0])
            rows.append((f if f.is_absolute() else path.parent / f, dist, psi))
    if not rows:
        raise LvsError(f"calibration listing {path} has no rows")
    return rows


def observe(listing, config, tolerance_px=40.0):
    """Detect the dot pair in every listed frame.

    The detector runs with the configured (initial) intrinsics and a wide
    line tolerance, since the initial values may be off; each dot's range
    must agree with the frame's known geometry (within -40 %/+60 %).  The
    angle is not checked: a principal point that is a few pixels off makes
    the initial angle meaningless beyond close range.

    Parameters
    ----------
    listing : list of tuple
        From :func:`read_listing`.
    config : lvs.config.Config
        Initial values.
    tolerance_px : float
        Distance allowed between a dot and its laser's predicted image line.

    Returns
    -------
    samples : list of Sample
    skipped : list of tuple
        ``(name, reason)``.
    """
    samples, skipped = [], []
    for path, dist, psi in listing:
        img, fail = fr.read_image(path)
        if fail is not None:
            skipped.append((str(path), f"{fail[0]}: {fail[1]}"))
            continue
        # Wide line tolerance (the initial values may be off) but pairs must
        # agree with the frame's known geometry.
        L_near = dist - 0.5 * config.rig.d_h * abs(math.cos(math.radians(psi)))
        loose = dataclasses.replace(
            config,
            detection=dataclasses.replace(config.detection,
                                          epipolar_tol_px=float(tolerance_px),
                                          line_band_px=max(float(config.detection.line_band_px),
                                                           float(tolerance_px))),
            limits=dataclasses.replace(
                config.limits, psi_min_deg=1.0, psi_max_deg=179.0,
                min_range_m=0.6 * L_near / math.sin(math.radians(psi)),
                max_range_m=1.6 * dist / math.sin(math.radians(psi)) + config.rig.d_h))
        m = Measurer(loose).measure(img, str(path))
        if m.ok:
            samples.append(Sample(str(path), dist, psi, m.s1_x, m.s1_y, m.s2_x, m.s2_y))
            continue
        # The initial principal point or rig may be too far off for the
        # laser lines: look for the pair by its known separation instead.
        pair = pair_without_lines(img, config, dist, psi)
        if pair is None:
            skipped.append((str(path), f"{m.status}: {m.message}"))
            continue
        samples.append(Sample(str(path), dist, psi, *pair))
    return samples, skipped


def pair_without_lines(img, config, dist, psi, max_candidates=24):
    """Dot pair of a calibration frame found without the laser lines.

    Candidates from the paper's colour front end (no geometry), refined;
    the pair is the one whose horizontal separation is within -40 %/+60 %
    of ``fx d_H / L`` for the frame's known distance and angle (initial
    ``fx`` and ``d_H``), whose rows agree within a quarter of that
    separation plus 3 px, both below the initial principal point's row
    less a tenth of the frame; among those, the brightest (largest lesser
    flux).  None when there is no such pair, or when a second pair at
    another place is at least half as bright (ambiguous).

    Returns
    -------
    tuple or None
        ``(u1, v1, u2, v2)``: starboard dot first.
    """
    from .detect import Detector
    if img is None or img.ndim != 3:
        return None
    img = np.ascontiguousarray(img[..., :3])
    paper = dataclasses.replace(config, detection=dataclasses.replace(
        config.detection, front_end="paper", mask_margin_px=int(0.1 * img.shape[0])))
    det = Detector(paper)
    cands = sorted(det.detect(img).candidates, key=lambda c: -c.radius)[:max_candidates]
    blobs = [b for b in (det.refine(img, c) for c in cands) if b is not None]
    if len(blobs) < 2:
        return None
    cam, rig = config.camera, config.rig
    L = dist / max(math.sin(math.radians(psi)), 1e-3)
    sep = cam.fx * rig.d_h / L
    pairs = []
    for a in blobs:
        for b in blobs:
            du = a.u - b.u
            if not (0.6 * sep <= du <= 1.6 * sep) or abs(a.v - b.v) > 0.25 * sep + 3.0:
                continue
            pairs.append((min(a.flux, b.flux), a, b))
    if not pairs:
        return None
    pairs.sort(key=lambda p: -p[0])
    best = pairs[0]
    for other in pairs[1:]:
        far = (math.hypot(other[1].u - best[1].u, other[1].v - best[1].v) > 3.0
               or math.hypot(other[2].u - best[2].u, other[2].v - best[2].v) > 3.0)
        if far and other[0] >= 0.5 * best[0]:
            return None
        if far:
            break
    return best[1].u, best[1].v, best[2].u, best[2].v


def predict(params, samples_arr, aspect, d_h, fit_spacing):
    """Predicted dot centroids for each sample.

    Parameters
    ----------
    params : ndarray
        ``fx, cx, cy, y1, z1, z2`` and, if *fit_spacing*, ``y2``.
    samples_arr : ndarray
        (N, 2) distances and angles (deg).
    aspect : float
        fy / fx.
    d_h : float
        Spacing used when it is not fitted.
    fit_spacing : bool

    Returns
    -------
    ndarray
        (N, 4) predicted u1, v1, u2, v2.
    """
    full = expand(params, d_h, fit_spacing)
    fx, cx, cy, y1, z1, y2, z2 = full
    D, psi = samples_arr[:, 0], np.radians(samples_arr[:, 1])
    ym = 0.5 * (y1 + y2)
    L1 = (D + (y1 - ym) * np.cos(psi)) / np.sin(psi)
    L2 = (D + (y2 - ym) * np.cos(psi)) / np.sin(psi)
    fy = fx * aspect
    return np.stack([cx + fx * y1 / L1, cy + fy * z1 / L1,
                     cx + fx * y2 / L2, cy + fy * z2 / L2], axis=1)


def expand(params, d_h, fit_spacing):
    """Full parameter vector in :data:`lvs.config.CALIB_PARAMS` order."""
    if fit_spacing:
        fx, cx, cy, y1, z1, z2, y2 = params
    else:
        fx, cx, cy, y1, z1, z2 = params
        y2 = y1 - d_h
    return np.array([fx, cx, cy, y1, z1, y2, z2], dtype=float)


#: A fit whose focal length is more uncertain than this (relative, 1 sigma)
#: is refused: it would make every range off by as much.
MAX_REL_SIGMA_FX = 0.02
#: Likewise for the laser offsets (m, 1 sigma).
MAX_SIGMA_OFFSET_M = 0.001


def _consensus(arr, obs, p0, aspect, d_h, do_spacing, trials=40, seed=0):
    """Frames consistent with one camera and rig (RANSAC over frames).

    Fits random minimal sets of frames (enough residuals for the
    parameters, at two or more distances) and keeps the largest set whose
    per-frame RMS residual is within ``max(1 px, 4 x median)`` of the fit;
    all frames when there are too few to choose from.
    """
    n = len(arr)
    n_par = p0.size
    k = max(3, -(-n_par // 4) + 1)
    if n <= k + 1:
        return np.ones(n, bool)
    rng = np.random.default_rng(seed)
    best, best_cost = np.ones(n, bool), np.inf
    for _ in range(trials):
        idx = rng.choice(n, k, replace=False)
        if np.ptp(arr[idx, 0]) < 0.05 * arr[idx, 0].max():
            continue
        try:
            sol = least_squares(lambda p: (predict(p, arr[idx], aspect, d_h, do_spacing)
                                           - obs[idx]).ravel(), p0, x_scale="jac", method="lm")
        except (ValueError, np.linalg.LinAlgError):
            continue
        per = np.sqrt(((predict(sol.x, arr, aspect, d_h, do_spacing) - obs) ** 2).mean(axis=1))
        if not np.all(np.isfinite(per)):
            continue
        thr = max(1.0, 4.0 * float(np.median(per)))
        inl = per <= thr
        cost = -inl.sum() + float(np.mean(np.minimum(per, thr))) / thr
        if cost < best_cost:
            best, best_cost = inl, cost
    return best


def fit(samples, config, fit_spacing="auto", skipped=()):
    """Fit the camera and rig to the observed samples.

    Parameters
    ----------
    samples : list of Sample
    config : lvs.config.Config
        Initial values (and the spacing d_H when it is not fitted).
    fit_spacing : {"auto", "yes", "no"}
        Fit d_H; ``auto`` does so when the angles span more than 10 deg.
    skipped : sequence
        Passed through to the result.

    Returns
    -------
    Result

    Raises
    ------
    CalibrationError
        Too few usable frames or a degenerate set.
    """
    if len(samples) < 3:
        raise CalibrationError(f"only {len(samples)} usable frame(s); calibration "
                               "needs at least 3 (at two or more distances)")
    arr = np.array([[s.distance_m, s.psi_deg] for s in samples])
    obs = np.array([[s.u1, s.v1, s.u2, s.v2] for s in samples])
    if np.ptp(arr[:, 0]) < 0.05 * arr[:, 0].max():
        raise CalibrationError("all frames are at about the same distance: the "
                               "principal point and focal length cannot be separated")
    spread = np.ptp(arr[:, 1])
    if fit_spacing == "auto":
        do_spacing = spread > 10.0
    else:
        do_spacing = fit_spacing == "yes"
        if do_spacing and spread <= 10.0:
            raise CalibrationError("fitting the laser spacing needs frames at several "
                                   "angles (psi spread > 10 deg)")
    cam, rig = config.camera, config.rig
    aspect = cam.fy / cam.fx
    d_h = rig.d_h
    p0 = [cam.fx, cam.cx, cam.cy, rig.right[0], rig.right[1], rig.left[1]]
    if do_spacing:
        p0.append(rig.left[0])
    p0 = np.array(p0, dtype=float)
    keep = _consensus(arr, obs, p0, aspect, d_h, do_spacing)
    if keep.sum() < 3:
        raise CalibrationError("too many frames disagree with the model")
    for _ in range(2):
        def resid(p, a=arr[keep], o=obs[keep]):
            return (predict(p, a, aspect, d_h, do_spacing) - o).ravel()
        sol = least_squares(resid, p0, x_scale="jac", method="lm")
        per = np.sqrt((((predict(sol.x, arr, aspect, d_h, do_spacing) - obs)) ** 2).mean(axis=1))
        rms = float(np.sqrt((per[keep] ** 2).mean()))
        bad = keep & (per > max(1.0, 5.0 * rms))
        if not bad.any():
            break
        keep &= ~bad
        if keep.sum() < 3:
            raise CalibrationError("too many frames disagree with the model")
    n_res, n_par = 4 * int(keep.sum()), sol.x.size
    if n_res <= n_par:
        raise CalibrationError("not enough observations for the parameters fitted")
    J = sol.jac
    s2 = float((sol.fun ** 2).sum() / (n_res - n_par))
    try:
        cov_p = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        raise CalibrationError("the frames do not constrain all parameters "
                               "(singular system)") from None
    # Map to the full 7-parameter covariance.
    eps = 1e-7
    base = expand(sol.x, d_h, do_spacing)
    T = np.zeros((7, n_par))
    for k in range(n_par):
        dp = np.zeros(n_par)
        dp[k] = eps
        T[:, k] = (expand(sol.x + dp, d_h, do_spacing) - base) / eps
    cov = T @ cov_p @ T.T
    fx, cx, cy, y1, z1, y2, z2 = base
    if not (fx > 0 and y1 > y2 and z1 > 0 and z2 > 0):
        raise CalibrationError("fit converged to an unphysical rig "
                               f"(fx={fx:.1f}, y={y1:.4f}/{y2:.4f}, z={z1:.4f}/{z2:.4f})")
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    if not np.all(np.isfinite(sig)) or sig[0] > MAX_REL_SIGMA_FX * fx:
        raise CalibrationError(
            f"the frames leave the focal length uncertain: fx = {fx:.1f} +- {sig[0]:.1f} px "
            f"({100 * sig[0] / fx:.1f} %, limit {100 * MAX_REL_SIGMA_FX:g} %); add frames "
            "at more distances (and angles), nothing written")
    if np.max(sig[3:]) > MAX_SIGMA_OFFSET_M:
        raise CalibrationError(
            f"the frames leave the laser offsets uncertain (+- {1000 * np.max(sig[3:]):.1f} mm, "
            f"limit {1000 * MAX_SIGMA_OFFSET_M:g} mm); add frames at more distances and "
            "angles, nothing written")
    new_cam = Camera(cam.width, cam.height, float(fx), float(fx * aspect), float(cx), float(cy))
    new_rig = Rig((float(y1), float(z1)), (float(y2), float(z2)), rig.colour)
    dropped = [(samples[i].name, f"residual {per[i]:.2f} px, dropped as outlier")
               for i in np.flatnonzero(~keep)]
    meta = {"rms_px": rms, "n_frames": int(keep.sum()), "fit_spacing": bool(do_spacing),
            "sigma": {n: float(math.sqrt(max(cov[i, i], 0))) for i, n in enumerate(CALIB_PARAMS)}}
    new = dataclasses.replace(config, camera=new_cam, rig=new_rig, calib_cov=cov,
                              calibration=meta)
    residuals = {s.name: float(per[i]) for i, s in enumerate(samples)}
    return Result(new, rms, residuals, do_spacing, list(skipped) + dropped)


def write(path, result):
    """Write the calibration file read by ``--calib``.

    Only the ``camera``, ``lasers`` and ``calibration`` sections are written,
    atomically (:mod:`lvs.fileio`): a failed write leaves an existing file
    whole.

    Parameters
    ----------
    path : str or Path
    result : Result
    """
    full = result.config.to_dict()
    out = {"camera": full["camera"], "lasers": full["lasers"],
           "calibration": full.get("calibration", {})}
    text = ("# Written by `lvs calibrate`; pass with --calib.\n"
            + yaml.safe_dump(out, sort_keys=False, default_flow_style=None))
    try:
        fileio.write_text(path, text)
    except OSError as exc:
        raise LvsError(f"cannot write calibration {path}: {exc}") from None
