"""Synthetic frame generator: a textured wall lit by two parallel lasers.

The scene is rendered physically: every pixel's ray is intersected with the
wall plane, the laser footprints are computed on the wall (a Gaussian beam
whose width grows with range, elongated by the wall's inclination) and the
result is seen through the same pinhole camera that :mod:`lvs.geometry`
inverts.  Optical blur, photon and read noise, 8-bit quantisation and JPEG
compression follow.  The ground truth (laser ranges, angle, distance,
projected hit points and the noiseless dot centroids) comes with each frame.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import fileio
from .config import Camera, Rig, load_config
from .errors import LvsError

#: Laser colours as relative RGB responses of the sensor.
LASER_RGB = {"red": (1.0, 0.06, 0.04), "green": (0.10, 1.0, 0.25),
             "blue": (0.05, 0.20, 1.0)}

#: Least contrast (DN over the wall, brightest channel) of a dot counted as
#: visible in the ground truth.
VISIBLE_CONTRAST_DN = 40.0

_FWHM_TO_SIGMA = 1.0 / (2.0 * np.sqrt(2.0 * np.log(2.0)))


@dataclass(frozen=True)
class Spot:
    """An extra blob drawn in image space (a reflection or a lit bubble).

    Attributes
    ----------
    u, v : float
        Centre (px).
    sigma_px : float
        Gaussian radius (px).
    rgb : tuple of float
        Relative colour.
    peak_dn : float
        Peak signal (DN) before saturation.
    """

    u: float
    v: float
    sigma_px: float = 2.0
    rgb: tuple = (1.0, 0.06, 0.04)
    peak_dn: float = 400.0


@dataclass(frozen=True)
class Scene:
    """Everything that defines a rendered frame.

    Attributes
    ----------
    distance_m : float
        Perpendicular distance from the laser midpoint to the wall.
    psi_deg : float
        Wall angle, project convention (90 = perpendicular, > 90 when the
        nose is turned to port).
    camera : Camera, optional
        Intrinsics (default: the packaged configuration).
    rig : Rig, optional
        Laser offsets (default: the packaged configuration).
    laser_rgb : tuple of float or str
        Relative sensor response to the laser, or a colour name.
    spot_mm : float
        Beam FWHM at the lasers (mm).
    divergence_mrad : float
        Full-angle growth of the beam FWHM (mrad, i.e. mm per metre).
    brightness : float
        Peak laser signal on a perpendicular wall at zero range, in units of
        255 DN (values > 1 saturate close up).
    attenuation_per_m : float
        Beam attenuation coefficient of the water (1/m), applied over the
        laser-to-wall-to-camera path.
    blur_px : float
        Gaussian optical blur (sigma, px).
    ambient_rgb : tuple of float
        Ambient light on a wall of albedo 1 (DN per channel).
    texture_contrast : float
        Relative albedo variation of the wall texture.
    texture_mm : float
        Size of the texture's features on the wall (mm).
    read_noise_dn : float
        Read noise (sigma, DN).
    shot_gain : float
        Photon-noise variance per DN of signal.
    jpeg_quality : int or None
        JPEG quality (1-100); None keeps the frame lossless.
    seed : int
        Random seed for texture and noise.
    extras : tuple of Spot
        Extra blobs (reflections, bubbles).
    supersample : int
        Sub-samples per pixel axis for the laser footprints.
    wall_rgb : tuple of float
        Colour of the wall's albedo (relative reflectance per channel; it
        multiplies both the ambient light and the laser).
    haze_rgb : tuple of float
        Veiling light of turbid water (DN per channel, added to every
        pixel before the optics), growing by ``haze_gradient`` from the top
        to the bottom of the frame.
    haze_gradient : float
        Relative growth of the haze from the top to the bottom row.
    vignetting : float
        Relative fall-off of the light at the frame's corners
        (``1 - vignetting r^2``, ``r = 1`` at a corner).
    light_gradient : tuple of float
        Relative linear change of the ambient light across the frame
        (horizontal, vertical; +-1 = doubles at one edge).
    laser_gain : tuple of float
        Relative power of the starboard and port lasers (0 = blocked).
    """

    distance_m: float = 1.0
    psi_deg: float = 90.0
    camera: Camera | None = None
    rig: Rig | None = None
    laser_rgb: tuple | str = "red"
    spot_mm: float = 2.0
    divergence_mrad: float = 1.0
    brightness: float = 40.0
    attenuation_per_m: float = 0.1
    blur_px: float = 0.8
    ambient_rgb: tuple = (10.0, 32.0, 30.0)
    texture_contrast: float = 0.3
    texture_mm: float = 4.0
    read_noise_dn: float = 1.5
    shot_gain: float = 0.05
    jpeg_quality: int | None = 90
    seed: int = 0
    extras: tuple = field(default_factory=tuple)
    supersample: int = 4
    wall_rgb: tuple = (1.0, 1.0, 1.0)
    haze_rgb: tuple = (0.0, 0.0, 0.0)
    haze_gradient: float = 0.0
    vignetting: float = 0.0
    light_gradient: tuple = (0.0, 0.0)
    laser_gain: tuple = (1.0, 1.0)

    def resolved(self):
        """Return a copy with camera, rig and colour filled in."""
        cfg = None
        if self.camera is None or self.rig is None:
            cfg = load_config()
        cam = self.camera or cfg.camera
        rig = self.rig or cfg.rig
        rgb = self.laser_rgb
        if isinstance(rgb, str):
            if rgb not in LASER_RGB:
                raise LvsError(f"unknown laser colour {rgb!r}; use one of "
                               f"{', '.join(LASER_RGB)} or R,G,B")
            rgb = LASER_RGB[rgb]
        return dataclasses.replace(self, camera=cam, rig=rig,
                                   laser_rgb=tuple(float(c) for c in rgb))


@dataclass
class Frame:
    """A rendered frame.

    Attributes
    ----------
    image : numpy.ndarray
        BGR uint8 image as a reader would decode it (after JPEG if any).
    encoded : bytes or None
        The JPEG bytes, when ``jpeg_quality`` is set.
    truth : dict
        Ground truth (JSON-serialisable).
    """

    image: np.ndarray
    encoded: bytes | None
    truth: dict

    def save(self, path):
        """Write the image to *path* and the truth to *path* with ``.json``.

        A ``.jpg`` path gets the exact JPEG bytes rendered; another
        extension is encoded losslessly by OpenCV.  Both files are written
        atomically (:mod:`lvs.fileio`): a failed write leaves existing files
        whole.

        Parameters
        ----------
        path : str or Path

        Returns
        -------
        pathlib.Path
            Path of the JSON file.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if self.encoded is not None and path.suffix.lower() in (".jpg", ".jpeg"):
            data = self.encoded
        else:
            try:
                ok, buf = cv2.imencode(path.suffix, self.image)
            except cv2.error:
                ok = False
            if not ok:
                raise LvsError(f"cannot encode image {path} (unknown extension?)")
            data = buf.tobytes()
        jpath = path.with_suffix(".json")
        try:
            fileio.write_bytes(path, data)
            fileio.write_text(jpath, json.dumps(self.truth, indent=2) + "\n")
        except OSError as exc:
            raise LvsError(f"cannot write {exc.filename or path}: {exc.strerror}") from None
        return jpath


def hit_ranges(distance_m, psi_deg, rig):
    """Ranges of both lasers to a wall at (*distance_m*, *psi_deg*).

    Parameters
    ----------
    distance_m : float
        Perpendicular distance from the laser midpoint (m).
    psi_deg : float
        Wall angle (deg).
    rig : Rig

    Returns
    -------
    tuple of float
        (L1, L2) in metres: ``L_i = (D + (y_i - y_mid) cos psi) / sin psi``.
    """
    psi = np.radians(psi_deg)
    y_mid = rig.mid[0]
    L1 = (distance_m + (rig.right[0] - y_mid) * np.cos(psi)) / np.sin(psi)
    L2 = (distance_m + (rig.left[0] - y_mid) * np.cos(psi)) / np.sin(psi)
    return float(L1), float(L2)


def _texture(seed, size=512):
    """Periodic, smooth, zero-mean unit-variance noise tile."""
    rng = np.random.default_rng(seed + 7919)
    noise = rng.standard_normal((size, size))
    k = np.fft.fftfreq(size)
    gain = np.exp(-0.5 * (k[:, None] ** 2 + k[None, :] ** 2) * (2 * np.pi * 2.0) ** 2)
    tex = np.real(np.fft.ifft2(np.fft.fft2(noise) * gain)).astype(np.float32)
    tex -= tex.mean()
    tex /= tex.std() + 1e-12
    return tex


def _vignette(strength, W, H):
    """Vignetting factor ``1 - strength r^2`` (r = 1 at the corners)."""
    x = np.linspace(-1.0, 1.0, W, dtype=np.float32)[None, :]
    y = np.linspace(-1.0, 1.0, H, dtype=np.float32)[:, None]
    return np.clip(1.0 - strength * 0.5 * (x * x + y * y), 0.0, None)


def _vignette_at(strength, u, v, W, H):
    x, y = 2.0 * u / max(W - 1, 1) - 1.0, 2.0 * v / max(H - 1, 1) - 1.0
    return max(1.0 - strength * 0.5 * (x * x + y * y), 0.0)


def _wall_depth(p, q, sc, x_cam):
    """Depth t of the wall point on the ray (1, p, q); NaN if missed."""
    s, c = sc
    den = s - p * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > 1e-6, x_cam / den, np.nan)
    return t


def render(scene=None, **kwargs):
    """Render one synthetic frame.

    Parameters
    ----------
    scene : Scene, optional
        Scene description; keyword arguments override its fields (or build
        one from the defaults).
    **kwargs
        Fields of :class:`Scene`.

    Returns
    -------
    Frame
    """
    scene = dataclasses.replace(scene or Scene(), **kwargs).resolved()
    cam, rig = scene.camera, scene.rig
    if not (0.0 < scene.psi_deg < 180.0) or scene.distance_m <= 0:
        raise LvsError("render needs distance > 0 and 0 < psi < 180 deg")
    rng = np.random.default_rng(scene.seed)
    W, H = cam.width, cam.height
    psi = np.radians(scene.psi_deg)
    sc = (np.sin(psi), np.cos(psi))
    y_mid, z_mid = rig.mid
    x_cam = scene.distance_m - y_mid * sc[1]

    # --- wall albedo via ray casting (texture fixed to the wall) ----------
    p = ((np.arange(W, dtype=np.float32) - cam.cx) / cam.fx)[None, :]
    q = ((np.arange(H, dtype=np.float32) - cam.cy) / cam.fy)[:, None]
    t = _wall_depth(p, np.float32(0), (np.float32(sc[0]), np.float32(sc[1])),
                    np.float32(x_cam))                      # (1, W)
    hit = np.isfinite(t)
    t = np.where(hit, t, 0).astype(np.float32)
    yw = (t * (sc[1] + p * sc[0])).astype(np.float32)        # along the wall
    zw = t * q                                               # (H, W)
    tex = _texture(scene.seed)
    n = tex.shape[0]
    texel = scene.texture_mm / 1000.0
    mapx = np.broadcast_to(np.mod(yw / texel, n), (H, W)).astype(np.float32)
    mapy = np.mod(zw / texel, n).astype(np.float32)
    albedo = cv2.remap(tex, mapx, mapy, cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REFLECT)
    albedo = np.clip(1.0 + scene.texture_contrast * albedo, 0.0, None)
    albedo *= hit.astype(np.float32)                         # water where missed
    amb = np.asarray(scene.ambient_rgb, np.float32)
    wall = np.asarray(scene.wall_rgb, np.float32)
    gx, gy = (float(g) for g in scene.light_gradient)
    if gx or gy:
        ramp = np.clip(1.0 + gx * np.linspace(-0.5, 0.5, W, dtype=np.float32)[None, :]
                       + gy * np.linspace(-0.5, 0.5, H, dtype=np.float32)[:, None], 0.0, None)
        img = (albedo * ramp)[..., None] * (amb * wall)[None, None, :]
    else:
        img = albedo[..., None] * (amb * wall)[None, None, :]
    img += (~hit).astype(np.float32)[..., None] * (0.3 * amb)[None, None, :]

    # --- laser footprints --------------------------------------------------
    L = hit_ranges(scene.distance_m, scene.psi_deg, rig)
    lasers = (rig.right, rig.left)
    ss = max(1, int(scene.supersample))
    truth_dots = []
    rgb = np.asarray(scene.laser_rgb, np.float32)
    sig0 = scene.spot_mm * 1e-3 * _FWHM_TO_SIGMA
    for (ly, lz), Li, gain in zip(lasers, L, scene.laser_gain):
        dot = {"L": Li, "visible": False}
        if Li <= 1e-6:             # the beam never reaches the wall
            dot["u_hit"] = dot["v_hit"] = None
            truth_dots.append(dot)
            continue
        u_hit = cam.cx + cam.fx * ly / Li
        v_hit = cam.cy + cam.fy * lz / Li
        dot["u_hit"], dot["v_hit"] = float(u_hit), float(v_hit)
        sig = (scene.spot_mm + scene.divergence_mrad * Li) * 1e-3 * _FWHM_TO_SIGMA
        path = Li + float(np.sqrt(Li ** 2 + ly ** 2 + lz ** 2))
        peak = (255.0 * scene.brightness * (sig0 / sig) ** 2 * sc[0]
                * np.exp(-scene.attenuation_per_m * path)) * float(gain)
        dot["peak_dn"] = float(peak)
        # Extent of the footprint in the image (elongated by 1/sin psi).
        ext = 4.0 * sig
        corners = []
        for s_along in (-ext / sc[0], ext / sc[0]):
            for dz in (-ext, ext):
                P = np.array([Li + s_along * sc[1], ly + s_along * sc[0], lz + dz])
                if P[0] > 1e-6:
                    corners.append((cam.cx + cam.fx * P[1] / P[0],
                                    cam.cy + cam.fy * P[2] / P[0]))
        corners = np.array(corners)
        if corners.size == 0:
            truth_dots.append(dot)
            continue
        margin = 3.0 * scene.blur_px + 2
        u0 = int(np.floor(corners[:, 0].min() - margin))
        u1 = int(np.ceil(corners[:, 0].max() + margin)) + 1
        v0 = int(np.floor(corners[:, 1].min() - margin))
        v1 = int(np.ceil(corners[:, 1].max() + margin)) + 1
        u0c, u1c, v0c, v1c = max(u0, 0), min(u1, W), max(v0, 0), min(v1, H)
        if u0c >= u1c or v0c >= v1c:
            truth_dots.append(dot)
            continue
        off = (np.arange(ss) + 0.5) / ss - 0.5
        uu = (np.arange(u0c, u1c)[:, None] + off[None, :]).ravel()
        vv = (np.arange(v0c, v1c)[:, None] + off[None, :]).ravel()
        pp = ((uu - cam.cx) / cam.fx)[None, :]
        qq = ((vv - cam.cy) / cam.fy)[:, None]
        tt = _wall_depth(pp, 0.0, sc, x_cam)
        r2 = (tt * pp - ly) ** 2 + (tt * qq - lz) ** 2
        inten = np.exp(-0.5 * np.nan_to_num(r2, nan=np.inf) / sig ** 2)
        inten = inten.reshape(v1c - v0c, ss, u1c - u0c, ss).mean(axis=(1, 3))
        inten = (peak * inten).astype(np.float32)
        sub = img[v0c:v1c, u0c:u1c]
        sub += (albedo[v0c:v1c, u0c:u1c] * inten)[..., None] * (rgb * wall)[None, None, :]
        # Contrast of the dot over the wall (DN, brightest channel, before
        # vignetting): what makes it visible at all.
        ui, vi = int(round(u_hit)), int(round(v_hit))
        a_hit = float(albedo[vi, ui]) if (0 <= ui < W and 0 <= vi < H) else 0.0
        dot["contrast_dn"] = float(peak * a_hit * np.max(rgb * wall) * _vignette_at(
            scene.vignetting, u_hit, v_hit, W, H))
        m = inten.sum()
        if m > 0 and u0 >= 0 and v0 >= 0 and u1 <= W and v1 <= H:
            ys, xs = np.mgrid[v0c:v1c, u0c:u1c]
            dot["u_true"] = float((inten * xs).sum() / m)
            dot["v_true"] = float((inten * ys).sum() / m)
            dot["visible"] = True
        elif m > 0:
            dot["visible"] = bool(0 <= u_hit < W and 0 <= v_hit < H)
        truth_dots.append(dot)

    for sp in scene.extras:
        r = int(np.ceil(4 * sp.sigma_px)) + 1
        cu, cv = int(round(sp.u)), int(round(sp.v))
        a0, a1 = max(cu - r, 0), min(cu + r + 1, W)
        b0, b1 = max(cv - r, 0), min(cv + r + 1, H)
        if a0 >= a1 or b0 >= b1:
            continue
        ys, xs = np.mgrid[b0:b1, a0:a1]
        g = sp.peak_dn * np.exp(-0.5 * ((xs - sp.u) ** 2 + (ys - sp.v) ** 2)
                                / sp.sigma_px ** 2)
        img[b0:b1, a0:a1] += g[..., None].astype(np.float32) * \
            np.asarray(sp.rgb, np.float32)[None, None, :]

    # --- water and lens ----------------------------------------------------
    if any(scene.haze_rgb):
        hz = np.asarray(scene.haze_rgb, np.float32)
        prof = 1.0 + float(scene.haze_gradient) * np.linspace(0.0, 1.0, H, dtype=np.float32)
        img += prof[:, None, None] * hz[None, None, :]
    if scene.vignetting:
        img *= _vignette(scene.vignetting, W, H)[..., None]

    # --- optics and sensor -------------------------------------------------
    if scene.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), scene.blur_px)
    var = scene.read_noise_dn ** 2 + scene.shot_gain * np.clip(img, 0, None)
    img = img + np.sqrt(var) * rng.standard_normal(img.shape, dtype=np.float32)
    rgb8 = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    bgr = np.ascontiguousarray(rgb8[..., ::-1])
    encoded = None
    if scene.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", bgr,
                               [cv2.IMWRITE_JPEG_QUALITY, int(scene.jpeg_quality)])
        if not ok:
            raise LvsError("JPEG encoding failed")
        encoded = buf.tobytes()
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)

    psi_t = float(scene.psi_deg)
    s, c = sc
    truth = {
        "distance_m": float(scene.distance_m),
        "psi_deg": psi_t,
        "L1": L[0], "L2": L[1],
        "d": float(scene.distance_m),
        "d_min": float(min(L) * s),
        "dots": truth_dots,
        "camera": dataclasses.asdict(cam),
        "lasers": {"right": list(rig.right), "left": list(rig.left),
                   "colour_rgb": list(scene.laser_rgb)},
        "scene": {k: v for k, v in dataclasses.asdict(scene).items()
                  if k not in ("camera", "rig")},
    }
    # Wall point of the dot-1 hit, in the wall frame of lvs.geometry.
    ly, lz = rig.right
    truth["x"] = float(x_cam)
    truth["y"] = float(L[0] * c + (ly) * s)
    truth["z"] = float(lz)
    for d in truth_dots:
        # Visible: inside the frame and standing out of the wall by at least
        # VISIBLE_CONTRAST_DN.
        d["visible"] = bool(d["visible"] and d.get("contrast_dn", 0.0) >= VISIBLE_CONTRAST_DN)
    truth["expected_status"] = ("ok" if all(d["visible"] for d in truth_dots)
                                else ("one_dot" if any(d["visible"] for d in truth_dots)
                                      else "no_dots"))
    return Frame(bgr, encoded, truth)
