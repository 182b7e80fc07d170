"""Laser-dot detection: the paper's image pipeline with OpenCV.

Steps: keep image quadrants III and IV (the lower half, where the dots of
lasers mounted below the camera fall), Gaussian blur, per-channel RGB
thresholds (``cv2.inRange``) plus a colour-dominance test (laser channel
minus ``dominance_gain`` times the brighter other channel), blob detection
(``cv2.SimpleBlobDetector``), then sub-pixel centroids: intensity-weighted
moments (``cv2.moments``) of the unblurred laser channel above a fitted
background plane, refined by :func:`fine_centroid` (Gaussian-windowed
centroids of the luma and the laser channel, corrected for the wall's albedo
gradient under the dot; see ``docs/lvs.md``, *Centroid precision*).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

#: Threshold on the laser channel used when ``rgb_lower`` is not configured.
DEFAULT_LASER_MIN = 40


@dataclass
class Candidate:
    """A blob found by the detector, before refinement.

    Attributes
    ----------
    u, v : float
        Blob centre in full-image pixels.
    radius : float
        Approximate blob radius (px).
    """

    u: float
    v: float
    radius: float
    side: int = -1
    prominence: float = float("nan")
    snr: float = float("nan")
    cross: float = float("nan")
    lift: float = float("nan")
    range_m: float = float("nan")


@dataclass
class Blob:
    """A refined laser-dot candidate.

    Attributes
    ----------
    u, v : float
        Intensity-weighted centroid (full-image px).
    radius : float
        Blob radius (px) from the detector.
    sigma_px : float
        Centroid standard deviation per coordinate from the background
        noise alone (px).
    flux : float
        Sum of the weights above background (DN px).
    peak : float
        Highest laser-channel value in the window (DN).
    width_px : float
        Fitted Gaussian width (sigma) of the dot (px); NaN when the fine
        centroid was not computed.
    ellipticity : float
        Ellipticity of the dot's windowed second moments (0 = round); NaN
        when the fine centroid was not computed.
    asymmetry_px : float
        Distance between the centroids in a window of one and of two dot
        widths (px): ~0 for a symmetric dot, large when something overlaps
        it; 0 when the fine centroid was not computed.
    asym_du, asym_dv : float
        The asymmetry as a vector: the centroid in a window of two dot
        widths less the one in one width (a spot beside the dot pulls it
        towards the spot).
    albedo_shift_px : float
        Size of the albedo-gradient correction applied to the centroid (px).
    albedo_px : float
        Second-order albedo term ``s_b^4 kappa^2 / R^3`` of the fine
        centroid (px, before scaling; see :class:`FineCentroid`); 0 when the
        fine centroid was not computed.
    """

    u: float
    v: float
    radius: float
    sigma_px: float
    flux: float
    peak: float
    width_px: float = float("nan")
    ellipticity: float = float("nan")
    asymmetry_px: float = 0.0
    albedo_px: float = 0.0
    asym_du: float = 0.0
    asym_dv: float = 0.0
    albedo_shift_px: float = 0.0


class FineCentroid(NamedTuple):
    """Result of :func:`fine_centroid` (window coordinates, px).

    Attributes
    ----------
    u, v : float
        Centroid.
    sigma_noise : float
        Its standard deviation per coordinate from the pixel noise.
    sigma_dot : float
        Fitted Gaussian width of the dot.
    ellipticity : float
        ``|(M_xx - M_yy, 2 M_xy)| / (M_xx + M_yy)`` of the windowed second
        moments (0 for a round dot).
    asymmetry : float
        Distance between the centroids in windows of one and two dot widths
        (~0 for a symmetric dot).
    albedo : float
        ``s_b^4 kappa^2 / R^3``: the scale of the centroid shift that the
        albedo correction leaves, from the second-order term of the
        albedo's log (``s_b^4 g h`` for a log-albedo gradient ``g`` and
        curvature ``h``, each taken as the wall's relative contrast
        ``kappa`` in the ring, std / mean of the ambient-lit wall there,
        over the ring radius ``R`` or its square).  0 without a ring fit.
    """

    u: float
    v: float
    sigma_noise: float
    sigma_dot: float
    ellipticity: float
    asymmetry: float
    albedo: float
    #: The asymmetry as a vector (wide-window centroid minus centroid, px).
    asym_du: float = 0.0
    asym_dv: float = 0.0
    #: Size of the albedo correction applied (px).
    albedo_shift: float = 0.0


@dataclass
class Detection:
    """Output of :meth:`Detector.detect`.

    Attributes
    ----------
    candidates : list of Candidate
    mask : numpy.ndarray
        Binary threshold mask of the searched region (uint8, 0/255).
    row0 : int
        Image row of the first row of ``mask``.
    mean_dn : float
        Mean value of the searched region.
    saturated_fraction : float
        Fraction of the searched region with a channel at 255.
    crowded : list of int
        Lasers (0 starboard, 1 port) on whose line the line search found
        more than ``max_line_dots`` laser-like spots.
    """

    candidates: list
    mask: np.ndarray
    row0: int
    mean_dn: float
    saturated_fraction: float
    crowded: list = dataclasses.field(default_factory=list)
    #: Per laser (0 starboard, 1 port): the line's most prominent peak when
    #: it passed every test but the colour test and is still far from white
    #: (``LineSearch.reserve``), else None.
    reserve: list = dataclasses.field(default_factory=lambda: [None, None])
    #: Per laser: every peak (most prominent first) that passed every test
    #: but the colour test, as (Candidate, lift / white): what the laser
    #: channel's lift is over the lift a white excess would give.
    reserves: list = dataclasses.field(default_factory=lambda: [[], []])


def thresholds(config):
    """Per-channel lower/upper thresholds in BGR order.

    Parameters
    ----------
    config : lvs.config.Config

    Returns
    -------
    tuple of numpy.ndarray
        (lower, upper) as BGR uint8 triples.
    """
    det, ch = config.detection, config.rig.channel
    if det.rgb_lower is None:
        lo = [0, 0, 0]
        lo[ch] = DEFAULT_LASER_MIN
    else:
        lo = [float(v) for v in det.rgb_lower]
    hi = [255, 255, 255] if det.rgb_upper is None else [float(v) for v in det.rgb_upper]
    return (np.array(lo[::-1], np.float64), np.array(hi[::-1], np.float64))


#: Pixels with a channel at or above this (DN) are clipped for the colour test.
_CLIP_DN = 250


class LineSearch:
    """Geometry-driven candidate search (``detection.front_end: line``).

    Each laser's dot can only lie on its image line, from the principal
    point along ``(fx y_i, fy z_i)`` with the inverse range as coordinate.
    The frame is resampled (``cv2.remap``) into one strip per laser: along
    the line from the largest to the smallest configured range, and across
    it over the band ``line_band_px``.  A dot is a peak of the laser
    channel along the strip (:func:`scipy.signal.find_peaks`) that

    * stands out from the wall beside it on the line: prominence at least
      ``min_contrast_dn`` and ``min_snr`` times the strip's pixel-to-pixel
      noise;
    * has the laser's colour: its excess over the local background (on the
      unclipped pixels of the peak) is dominated by the laser channel
      (other channels at most ``max_cross_ratio`` of it), and it lifts the
      laser channel relative to the background at least ``min_lift_ratio``
      times more than any other channel (the wall's own texture lifts all
      channels alike, a white highlight the dimmest background channel
      most);
    * has a plausible size for its range: its width along the line at half
      prominence is at least ``1 / size_tolerance`` of the beam's expected
      image (``beam_fwhm_mm``, ``beam_divergence_mrad``, the optical blur)
      and at most ``size_tolerance`` times that plus the bloom of a
      saturated core.

    No absolute colour threshold is involved: a red wall lifts the red
    channel everywhere, not in a compact peak on the line.
    """

    def __init__(self, config):
        self.config = config
        det, cam, lim = config.detection, config.camera, config.limits
        self.c = 2 - config.rig.channel
        self.others = [i for i in range(3) if i != self.c]
        self.half = int(np.ceil(det.line_band_px))
        self.lines = []
        t = np.arange(-self.half, self.half + 1, dtype=np.float32)
        for ly, lz in (config.rig.right, config.rig.left):
            k = np.array([cam.fx * ly, cam.fy * lz])
            kn = float(np.hypot(*k))
            d = k / kn
            n = np.array([-d[1], d[0]])
            # a little beyond the configured ranges, so that a dot just
            # outside them is reported out_of_range rather than missed
            s_lo = kn / (2.0 * lim.max_range_m)
            s_hi = kn / (0.5 * lim.min_range_m)
            # keep the line inside the frame
            for axis, size, c0 in ((0, cam.width, cam.cx), (1, cam.height, cam.cy)):
                if d[axis] > 1e-9:
                    s_hi = min(s_hi, (size - 1 - self.half - c0) / d[axis])
                elif d[axis] < -1e-9:
                    s_hi = min(s_hi, (self.half - c0) / d[axis])
            if s_hi <= s_lo + 2:
                self.lines.append(None)
                continue
            s = np.arange(np.floor(s_lo), np.ceil(s_hi) + 1, dtype=np.float32)
            mx = (cam.cx + s[None, :] * d[0] + t[:, None] * n[0]).astype(np.float32)
            my = (cam.cy + s[None, :] * d[1] + t[:, None] * n[1]).astype(np.float32)
            self.lines.append((s, mx, my, kn, d, n))
        fwhm, div = float(det.beam_fwhm_mm), float(det.beam_divergence_mrad)
        self.beam = (fwhm, div)

    def expected_sigma_px(self, range_m):
        """Expected Gaussian width (px) of the dot at *range_m*."""
        fwhm, div = self.beam
        sb = (fwhm + div * range_m) * 1e-3 / 2.3548 * self.config.camera.fx / range_m
        return float(np.hypot(sb, self.config.detection.psf_sigma_px))

    def search(self, bgr):
        """Return the candidates of both lasers (each tagged with its side)."""
        from scipy.signal import find_peaks
        det = self.config.detection
        out = []
        self.crowded = []
        self.reserve = [None, None]
        self.reserves = [[], []]
        for side, line in enumerate(self.lines):
            if line is None:
                continue
            s, mx, my, kn, d, n = line
            strip = cv2.remap(bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            lc = strip[..., self.c].astype(np.float32)
            prof = cv2.blur(lc, (3, 1)).max(axis=0)
            if prof.size < 5:
                continue
            dif = np.diff(prof)
            noise = max(1.4826 * float(np.median(np.abs(dif - np.median(dif)))) / np.sqrt(2), 0.5)
            thr = max(float(det.min_contrast_dn), float(det.min_snr) * noise)
            wlen = int(det.line_wlen_px)
            # A plateau (a flat stretch of the profile: a dark, quantised
            # wall) longer than 2 (wlen // 2) - 1 samples has no lower
            # sample on one side within the prominence window centred on
            # it, so its prominence would be 0 (below any threshold, and
            # SciPy warns): such plateaus are not peaks.
            peaks, props = find_peaks(prof, prominence=thr, width=0, rel_height=0.5,
                                      wlen=wlen, plateau_size=(None, max(2 * (wlen // 2) - 1, 1)))
            if peaks.size == 0:
                continue
            order = np.argsort(-props["prominences"])
            top = float(props["prominences"][order[0]])
            kept, n_valid = [], 0
            for j in order:
                pk = int(peaks[j])
                # a lesser peak on the flank or plateau of a stronger one is
                # part of it
                if any(abs(pk - peaks[i]) <= max(props["widths"][i], 3.0) for i in kept):
                    continue
                prom = float(props["prominences"][j])
                # only spots comparable with the line's brightest count as
                # crowding it (the wall's texture and JPEG make faint peaks)
                comparable = prom >= float(det.crowd_fraction) * top
                if comparable and n_valid >= int(det.max_line_dots):
                    self.crowded.append(side)       # more spots than that on the beam
                    break
                if len(kept) >= int(det.max_line_peaks):
                    break
                kept.append(j)
                width = float(props["widths"][j])
                rng = kn / float(s[pk])
                ti = int(np.argmax(lc[:, pk]))
                cu, cv_ = float(mx[ti, pk]), float(my[ti, pk])
                colour = []
                cand = self._photometry(bgr, cu, cv_, prom, width, rng, colour=colour)
                if cand is None:
                    if colour:
                        c_cross, c_lift, c_white = colour
                        rc = Candidate(cu, cv_, max(0.5 * width, 1.0), side, prom,
                                       prom / noise, c_cross, c_lift, rng)
                        self.reserves[side].append((rc, c_lift / max(c_white, 1e-6)))
                        # the line's strongest peak, of the dot's size,
                        # lifting the laser channel well beyond what white
                        # would: the partner of a twin (Measurer)
                        if j == order[0] and c_lift >= float(det.twin_white_margin) * c_white:
                            self.reserve[side] = rc
                    continue
                n_valid += int(comparable)
                out.append(Candidate(cu, cv_, max(0.5 * width, 1.0), side, prom, prom / noise,
                                     cand[0], cand[1], rng))
        # one dot seen on both lines (far away they meet) or a flank of a
        # bright dot (JPEG ringing of a clipped core) is one candidate: keep
        # the most prominent within 1.5 of its radii plus 2 px
        kept = []
        for c in sorted(out, key=lambda c: -c.prominence):
            if all(math.hypot(c.u - k.u, c.v - k.v) > 1.5 * k.radius + 2.0 for k in kept):
                kept.append(c)
        return kept

    def _photometry(self, bgr, u, v, prom, width, rng, why=None, colour=None):
        """Colour and size tests of a peak at (u, v); (cross, lift) or None
        (the reason appended to the list *why*, if given; when only the
        colour test failed, (cross, lift, white) appended to *colour*)."""
        def no(reason):
            if why is not None:
                why.append(reason)
            return None

        det = self.config.detection
        sig = self.expected_sigma_px(rng)
        tol = float(det.size_tolerance)
        fwhm_exp = 2.3548 * sig
        if width < max(fwhm_exp / tol, 1.0):
            return no(f"narrow ({width:.1f} px, expected {fwhm_exp:.1f})")
        # A clipped core is wider at half prominence than the beam: allow
        # the bloom of a peak up to 2^8 times the clipping level.
        if width > tol * fwhm_exp * 2.4 + 4.0:
            return no(f"wide ({width:.1f} px, expected {fwhm_exp:.1f})")
        H, W = bgr.shape[:2]
        # JPEG keeps only the block average of the chroma of a small dot:
        # its colour is tested on its whole excess over a disc of at least
        # one chroma block (8 px radius), and beyond the half-width of a
        # clipped core
        r_in = min(max(int(np.ceil(0.75 * width + 4)), 8), 40)
        r_out = r_in + max(int(np.ceil(0.5 * width)), 4)
        ui, vi = int(round(u)), int(round(v))
        x0, x1, y0, y1 = max(ui - r_out, 0), min(ui + r_out + 1, W), max(vi - r_out, 0), min(vi + r_out + 1, H)
        win = bgr[y0:y1, x0:x1]                     # uint8: float32 only where used
        inner, outer = _disc(y0 - vi, y1 - vi, x0 - ui, x1 - ui, r_in)
        bg = _ring_median(win, outer)
        if bg is None:
            return no("no background")
        clipped_core = bool(np.any(win[..., self.c][inner] >= _CLIP_DN))
        if clipped_core:
            # JPEG smears the white core's chroma over its neighbours
            wmax = cv2.max(cv2.max(win[..., 0], win[..., 1]), win[..., 2])
            clip = cv2.dilate((wmax >= _CLIP_DN).astype(np.uint8), np.ones((3, 3), np.uint8))
            exc_c = win[..., self.c].astype(np.float32) - bg[self.c]
            use = inner & (clip == 0) & (exc_c >= 0.2 * prom)
            if np.count_nonzero(use) < 3:
                # a steep rim (little blur, no noise): its faint outer pixels
                use = inner & (wmax < _CLIP_DN) & (exc_c >= 0.05 * prom)
        else:
            use = inner
        if np.count_nonzero(use) < 3:
            return no("no unclipped pixels")
        # weighted towards the peak (a Gaussian of the dot's half-width, at
        # least 3 px): the wall's texture at the disc's edge would otherwise
        # outweigh a small, dim dot
        sw = max(0.5 * width, 3.0)
        k = -0.5 / (sw * sw)
        # separable: exp(k (x^2 + y^2)) = exp(k y^2) exp(k x^2)
        wgt = np.outer(np.exp(k * np.arange(y0 - vi, y1 - vi) ** 2),
                       np.exp(k * np.arange(x0 - ui, x1 - ui) ** 2))
        wgt[~use] = 0.0
        wgt = wgt.ravel()
        e = wgt @ win.reshape(-1, 3) - bg * wgt.sum()
        ec = float(e[self.c])
        if ec <= 0:
            return no("no excess")
        cross = float(max(e[self.others[0]], e[self.others[1]]) / ec)
        bgp = np.maximum(bg, 1.0)
        rel = e / bgp
        lift = float(rel[self.c] / max(rel[self.others[0]], rel[self.others[1]], 1e-6))
        # what a white (achromatic) excess would lift: a highlight of a lamp
        white = float(min(bgp[self.others[0]], bgp[self.others[1]]) / bgp[self.c])
        need = max(float(det.min_lift_ratio), float(det.white_lift_margin) * white)
        # or: the laser channel dominates the excess far more than it does
        # the wall's own colour (texture) or a white excess
        tex = float(max(bgp[self.others[0]], bgp[self.others[1]]) / bgp[self.c])
        lim = min(float(det.max_cross_ratio if not clipped_core else det.max_cross_ratio_clipped),
                  float(det.cross_margin) * min(tex, 1.0))
        if lift < need and cross > lim:
            if colour is not None:
                colour.extend((cross, lift, white))
            return no(f"colour: lift {lift:.2f} < {need:.2f} (white {white:.2f}) and cross "
                      f"{cross:.2f} > {lim:.2f}{' (clipped)' if clipped_core else ''}")
        return cross, lift


@functools.lru_cache(maxsize=512)
def _disc(ya, yb, xa, xb, r_in):
    """The disc of radius *r_in* about the centre pixel in the window rows
    ya..yb-1 and columns xa..xb-1 (offsets from the centre pixel), and its
    complement (read-only boolean arrays, shared by the line peaks)."""
    yy, xx = np.ogrid[ya:yb, xa:xb]
    inner = xx * xx + yy * yy < r_in * r_in
    outer = ~inner
    for a in (inner, outer):
        a.flags.writeable = False
    return inner, outer


def _ring_median(win, ring):
    """Per-channel median (float32) of the pixels of the uint8 BGR window
    *win* where the boolean *ring* is set, as ``numpy.median(win[ring],
    axis=0)`` (the mean of the two middle values for an even count), from
    histograms; None for fewer than 8 pixels."""
    m = ring.view(np.uint8)
    n = cv2.countNonZero(m)
    if n < 8:
        return None
    out = np.empty(3, np.float32)
    lo_k, hi_k = (n - 1) // 2, n // 2
    for c in range(3):
        cs = np.cumsum(cv2.calcHist([win], [c], m, [256], [0, 256]).ravel())
        lo = int(np.searchsorted(cs, lo_k + 0.5))
        hi = lo if hi_k == lo_k else int(np.searchsorted(cs, hi_k + 0.5))
        out[c] = 0.5 * (lo + hi)
    return out


class Detector:
    """Laser-dot detector configured once, applied to many frames.

    Parameters
    ----------
    config : lvs.config.Config
    """

    def __init__(self, config):
        self.config = config
        det = config.detection
        self.lower, self.upper = thresholds(config)
        self.bgr_channel = 2 - config.rig.channel
        self.others = [c for c in range(3) if c != self.bgr_channel]
        p = cv2.SimpleBlobDetector_Params()
        p.minThreshold = 127
        p.maxThreshold = 255
        p.thresholdStep = 200          # binary input: a single threshold
        p.minRepeatability = 1
        p.minDistBetweenBlobs = 1.0
        p.filterByColor = True
        p.blobColor = 255
        p.filterByArea = True
        p.minArea = float(det.min_area_px)
        p.maxArea = float(det.max_area_px)
        p.filterByCircularity = False
        p.filterByConvexity = False
        p.filterByInertia = det.min_inertia_ratio > 0
        p.minInertiaRatio = float(det.min_inertia_ratio)
        self.blob_detector = cv2.SimpleBlobDetector_create(p)
        self.ksize = int(det.blur_ksize)
        self.dom_gain = float(det.dominance_gain)
        # Least laser-channel value (DN) of a pixel of the mask: the colour
        # threshold, the dominance test (laser - gain * other >= min) or the
        # white test.
        self.min_laser_dn = min(max(int(np.floor(self.lower[self.bgr_channel])),
                                    int(np.floor(det.min_dominance))), 250)
        self.line_search = LineSearch(config) if det.front_end == "line" else None

    def row0(self, height):
        """First image row of the quadrant III/IV region."""
        cy = self.config.camera.cy
        return int(np.clip(np.floor(cy) - self.config.detection.mask_margin_px,
                           0, height - 1))

    def _masks(self, roi):
        """Laser-colour mask (thresholds and dominance) and white mask of
        the blurred *roi* (uint8, 0/255).

        Both are computed only on the rows within half a blur kernel of a
        row whose laser channel reaches ``self.min_laser_dn``: a blurred
        pixel is at most the largest pixel under the kernel, so everywhere
        else both masks are empty.
        """
        mask = np.zeros(roi.shape[:2], np.uint8)
        white = np.zeros_like(mask)
        k = self.ksize // 2
        hot = np.flatnonzero(roi[:, :, self.bgr_channel].max(axis=1) >= self.min_laser_dn)
        if hot.size == 0:
            return mask, white
        # Runs of rows whose kernel reaches a hot row.
        cut = np.flatnonzero(np.diff(hot) > 2 * k + 1)
        starts = np.maximum(hot[np.r_[0, cut + 1]] - k, 0)
        stops = np.minimum(hot[np.r_[cut, hot.size - 1]] + k + 1, roi.shape[0])
        for a, b in zip(starts, stops):
            # The blur reads k rows beyond the run on either side.
            lo, hi = max(a - k, 0), min(b + k, roi.shape[0])
            band = roi[lo:hi]
            if self.ksize > 1:
                band = cv2.GaussianBlur(band, (self.ksize, self.ksize), 0)
            mask[a:b], white[a:b] = self._blurred_masks(band[a - lo:b - lo])
        return mask, white

    def _blurred_masks(self, blur):
        """Laser-colour mask (thresholds and dominance) and white mask of
        the already blurred BGR *blur* (uint8, 0/255)."""
        colour = cv2.inRange(blur, self.lower, self.upper)
        chans = cv2.split(blur)
        other = cv2.max(chans[self.others[0]], chans[self.others[1]])
        if self.dom_gain != 1.0:
            other = cv2.multiply(other, self.dom_gain)
        dom = cv2.subtract(chans[self.bgr_channel], other)
        _, dom_mask = cv2.threshold(dom, float(self.config.detection.min_dominance) - 1, 255,
                                    cv2.THRESH_BINARY)
        return (cv2.bitwise_and(colour, dom_mask),
                cv2.inRange(blur, (250, 250, 250), (255, 255, 255)))

    def detect(self, bgr):
        """Find candidate blobs in the lower half of a BGR frame.

        Parameters
        ----------
        bgr : numpy.ndarray
            H x W x 3 uint8 image.

        Returns
        -------
        Detection
        """
        r0 = self.row0(bgr.shape[0])
        roi = bgr[r0:]
        sub = roi[::4, ::4]
        mean_dn = float(sub.mean())
        sat = float((np.maximum(np.maximum(sub[..., 0], sub[..., 1]), sub[..., 2])
                     == 255).mean())
        if self.line_search is not None:
            cands = self.line_search.search(bgr)
            return Detection(cands, np.zeros((0, roi.shape[1]), np.uint8), r0, mean_dn, sat,
                             list(self.line_search.crowded), list(self.line_search.reserve),
                             [list(r) for r in self.line_search.reserves])
        mask, white = self._masks(roi)
        # Over-exposed laser cores turn white; keep them when they touch a
        # coloured rim (checked per blob below).
        has_white = cv2.countNonZero(white) > 0
        if has_white:
            mask_all = cv2.bitwise_or(mask, white)
        else:
            mask_all = mask
        kps = self.blob_detector.detect(mask_all)
        cands = []
        for kp in kps:
            x, y = kp.pt
            rad = max(kp.size / 2.0, 1.0)
            if has_white:
                r = int(np.ceil(rad)) + 2
                xi, yi = int(round(x)), int(round(y))
                win = mask[max(yi - r, 0):yi + r + 1, max(xi - r, 0):xi + r + 1]
                if cv2.countNonZero(win) == 0:
                    continue                  # white blob without laser colour
            cands.append(Candidate(float(x), float(y) + r0, float(rad)))
        cands = _dedupe(cands)
        return Detection(cands, mask_all, r0, mean_dn, sat)

    def window_half(self, cand, max_half=None):
        """Half-size (px) of :meth:`refine`'s window for *cand*: what the
        refined blob depends on besides the candidate's centre."""
        half = int(np.ceil(self.config.detection.centroid_window * cand.radius)) + 3
        if max_half is not None:
            half = max(min(half, int(max_half)), 3)
        return half

    def refine(self, bgr, cand, max_half=None):
        """Sub-pixel centroid of a candidate.

        Two stages.  A coarse centroid: intensity-weighted moments of the
        unblurred laser channel in a window of ``centroid_window`` blob radii
        (plus the blur) above a background plane fitted to the window's
        border, only pixels two noise sigmas above it weighted, the window
        re-centred once.  Then :func:`fine_centroid` on the luma and on the
        laser channel of the same window (a Gaussian-windowed centroid with
        the shift from the wall's albedo gradient under the dot removed),
        the two combined by inverse variance (``detection.fine_centroid``).

        Parameters
        ----------
        bgr : numpy.ndarray
            The full frame.
        cand : Candidate
        max_half : int, optional
            Upper bound of the window half-size (keeps neighbours out).

        Returns
        -------
        Blob or None
            None when nothing rises above the background.
        """
        H, W = bgr.shape[:2]
        det = self.config.detection
        half = self.window_half(cand, max_half)
        u, v = cand.u, cand.v
        blob = None
        for _ in range(2):
            x0, y0 = int(round(u)) - half, int(round(v)) - half
            x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
            x0c, y0c, x1c, y1c = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
            if x1c - x0c < 3 or y1c - y0c < 3:
                return None
            win = bgr[y0c:y1c, x0c:x1c, self.bgr_channel].astype(np.float32)
            bg, noise = _background(win)
            w = win - bg - 2.0 * noise
            np.maximum(w, 0, out=w)
            m = cv2.moments(w)
            if m["m00"] <= 0:
                return None
            cu, cv_ = m["m10"] / m["m00"], m["m01"] / m["m00"]
            nu, nv = x0c + cu, y0c + cv_
            # Centroid noise from the background noise over weighted pixels.
            ys, xs = np.nonzero(w)
            spread = ((xs - cu) ** 2 + (ys - cv_) ** 2).sum() / 2.0
            sig = float(noise * np.sqrt(spread) / m["m00"])
            blob = Blob(float(nu), float(nv), cand.radius, sig,
                        float(m["m00"]), float(win.max()))
            if abs(nu - u) < 1.0 and abs(nv - v) < 1.0:
                break
            u, v = nu, nv
        if det.fine_centroid:
            sig2 = (m["mu20"] + m["mu02"]) / (2.0 * m["m00"])
            fine = _combined_fine(bgr[y0c:y1c, x0c:x1c], cu, cv_, sig2,
                                  det.psf_sigma_px, det.albedo_correction,
                                  self.bgr_channel)
            # Trust the fine stage only where it stays on the dot.
            if fine is not None and abs(fine.u - cu) < 2.0 and abs(fine.v - cv_) < 2.0:
                blob.u, blob.v = float(x0c + fine.u), float(y0c + fine.v)
                blob.sigma_px = float(fine.sigma_noise)
                blob.width_px = float(fine.sigma_dot)
                blob.ellipticity = float(fine.ellipticity)
                blob.asymmetry_px = float(fine.asymmetry)
                blob.asym_du, blob.asym_dv = float(fine.asym_du), float(fine.asym_dv)
                blob.albedo_shift_px = float(fine.albedo_shift)
                blob.albedo_px = float(fine.albedo)
        return blob


#: Luma weights (B, G, R) of JPEG/JFIF, which stores luma at full resolution.
_LUMA_BGR = np.array([0.114, 0.587, 0.299], np.float32)

#: Pixels with a channel above this (DN) are left out of the width fit: JPEG
#: ringing lowers clipped pixels below 255, which would flatten the profile.
_WIDTH_FIT_MAX_DN = 180


#: Systematic centroid error (px) of the fine centroid on the luma and on
#: the laser channel alone (JPEG chroma subsampling), and the factor from
#: the pixel-noise term to the texture and JPEG noise the background fit
#: leaves; they weight the two estimates (measured on rendered frames).
_FLOOR_LUMA, _FLOOR_LASER, _NOISE_GAIN = 0.02, 0.06, 3.0


def _combined_fine(win, u0, v0, sig2_hint, psf_sigma, albedo, channel):
    """Inverse-variance mean of the fine centroids on the luma and on the
    laser channel.

    The luma is free of the chroma-subsampling bias but carries more of the
    ambient-lit wall texture (its background is ~2.5 times brighter for a
    red laser); the laser channel the reverse.  Close up the dot outshines
    the texture and the luma wins; on a small, dim dot far away the laser
    channel does.  Each estimate's variance is its systematic floor plus its
    scaled pixel-noise term.  Width, ellipticity and albedo term are the
    luma's (they describe the dot and the wall, not the signal).
    """
    lw = np.zeros(3, np.float32)
    lw[channel] = 1.0
    a = fine_centroid(win, u0, v0, sig2_hint, psf_sigma, albedo)
    # the laser channel's shape is not used beside the luma's
    b = fine_centroid(win, u0, v0, sig2_hint, psf_sigma, albedo, weights=lw, shape=a is None)
    if a is None or b is None:
        return a or b
    va = _FLOOR_LUMA ** 2 + (_NOISE_GAIN * a.sigma_noise) ** 2
    vb = _FLOOR_LASER ** 2 + (_NOISE_GAIN * b.sigma_noise) ** 2
    wa = vb / (va + vb)
    # Noise term of the mean (the floors are in the configured sigma floor).
    su = float(np.sqrt(wa ** 2 * a.sigma_noise ** 2 + (1 - wa) ** 2 * b.sigma_noise ** 2))
    return a._replace(u=wa * a.u + (1 - wa) * b.u, v=wa * a.v + (1 - wa) * b.v,
                      sigma_noise=su, asymmetry=wa * a.asymmetry + (1 - wa) * b.asymmetry,
                      asym_du=wa * a.asym_du + (1 - wa) * b.asym_du,
                      asym_dv=wa * a.asym_dv + (1 - wa) * b.asym_dv,
                      albedo_shift=wa * a.albedo_shift + (1 - wa) * b.albedo_shift)


#: Powers of x and y of the monomials of the ring background, a cubic; the
#: first six (up to degree 2) fit the albedo.
_POW_X = np.array([0, 1, 0, 2, 1, 0, 3, 2, 1, 0])
_POW_Y = np.array([0, 0, 1, 0, 1, 2, 0, 1, 2, 3])

#: Channel sum as a matrix product.
_SUM_BGR = np.ones(3, np.float32)


def _ring_fit(px, py, mom, values, n):
    """Least-squares fit of the first *n* ring monomials to *values*.

    The normal equations come from moments of the ring: ``px``, ``py`` are
    the powers 0-6 of the column and row coordinates (w x 7, h x 7), ``mom``
    is ``py.T @ ring @ px`` and *values* is zero off the ring.  Returns the
    coefficients as a 4 x 4 matrix ``C`` (row: power of y, column: power of
    x), so that the surface is ``py[:, :4] @ C @ px[:, :4].T``.
    """
    ix, iy = _POW_X[:n], _POW_Y[:n]
    ata = mom[iy[:, None] + iy, ix[:, None] + ix]
    atb = (py[:, :4].T @ values @ px[:, :4])[iy, ix]
    C = np.zeros((4, 4))
    C[iy, ix] = np.linalg.solve(ata, atb)
    return C


def fine_centroid(win, u0, v0, sig2_hint, psf_sigma=0.0, albedo=True, iters=12,
                  weights=None, shape=True):
    """Precise centroid of a laser dot in a small BGR window.

    * Signal: the luma ``0.299 R + 0.587 G + 0.114 B``.  JPEG keeps luma at
      full resolution and subsamples chroma 2x2 (4:2:0), so the laser channel
      alone inherits a sub-pixel bias that depends on the dot's phase on the
      chroma grid (up to ~0.1 px); the luma does not.
    * Dot width ``sigma``: weighted least-squares fit of a Gaussian (a
      quadratic in log luma) to the pixels well above the background whose
      channels are all unclipped.
    * Background: cubic surface fitted to a ring just outside the dot
      (where the dot has decayed below ~0.3 DN), subtracted.
    * Position: Gaussian-windowed centroid (window sigma = dot sigma),
      iterated to convergence; the window keeps the textured background far
      from the dot out of the estimate.
    * Albedo: the dot is the beam profile times the wall's albedo.  With a
      locally log-linear albedo ``a ~ exp(g . x)`` a Gaussian beam of width
      ``s`` is imaged as the same Gaussian shifted by ``s^2 g`` (exactly, and
      still after the optical blur and any monotonic response or clipping),
      so the centroid is moved back by ``(sigma^2 - psf^2) grad(ln a)``, the
      gradient taken from a quadratic fit to the ambient-lit wall in the
      ring (sum of the three channels).  What that leaves is measured by the
      wall's contrast in the ring (:attr:`FineCentroid.albedo`).

    Parameters
    ----------
    win : numpy.ndarray
        h x w x 3 BGR window (uint8) around the dot.
    u0, v0 : float
        Starting centroid (window coordinates).
    sig2_hint : float
        Fallback squared dot width (px^2) when the width fit fails.
    psf_sigma : float
        Optical blur of the camera (Gaussian sigma, px).
    albedo : bool
        Apply the albedo-gradient correction.
    iters : int
        Maximum iterations of the windowed centroid.
    weights : sequence of 3 float, optional
        (B, G, R) weights of the signal instead of the luma.
    shape : bool
        Compute the ellipticity and the albedo term (NaN otherwise: a
        caller that takes them from another estimate saves the work).

    Returns
    -------
    FineCentroid or None
        None when the window is too small.
    """
    h, w = win.shape[:2]
    if h < 7 or w < 7:
        return None
    f = win.astype(np.float32)
    Y = f @ (_LUMA_BGR if weights is None else np.asarray(weights, np.float32))
    x1, y1 = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    bgY, nY = _background(Y)
    s = Y - bgY
    # --- width: log-quadratic fit on unclipped pixels well above background
    peak = np.maximum(np.maximum(win[..., 0], win[..., 1]), win[..., 2])
    iy, ix = np.nonzero((s > 8.0 * nY) & (peak < _WIDTH_FIT_MAX_DN))
    sig2, amp = None, None
    if iy.size >= 8:
        X, Yv, wt = x1[ix] - u0, y1[iy] - v0, s[iy, ix].astype(np.float64)
        A = np.stack([np.ones_like(X), X, Yv, X * X + Yv * Yv], axis=1) * wt[:, None]
        # SVD: the pixels can lie on one circle (then the minimum-norm
        # solution, as numpy.linalg.lstsq gives).
        c = cv2.solve(A, (np.log(wt) * wt)[:, None], flags=cv2.DECOMP_SVD)[1][:, 0]
        if c[3] < 0:
            sig2 = -0.5 / c[3]
            # Peak of the fitted Gaussian (its centre may be off the fit origin).
            amp = float(np.exp(min(c[0] + 0.5 * sig2 * (c[1] ** 2 + c[2] ** 2), 30.0)))
    if sig2 is None or not (0.09 < sig2 < 4 * max(sig2_hint, 1.0)):
        sig2 = max(float(sig2_hint), 0.25)
        amp = float(max(s.max(), 1.0))
    sig = float(np.sqrt(sig2))
    # --- ring just outside the dot (the dot has decayed below 0.3 DN there)
    r_in = sig * np.sqrt(2.0 * np.log(max(3.0 * amp / 0.3, 2.0)))
    r = np.hypot(x1.astype(np.float32)[None, :] - u0, y1.astype(np.float32)[:, None] - v0)
    r_lim = 0.5 * min(h, w) - 1.0
    r_in = min(r_in, max(r_lim - 3.0, 2.0 * sig))
    ring = (r >= r_in) & (r <= r_in + 6.0)
    if np.count_nonzero(ring) < 24:
        ring = (r >= r_in)
    fit_ring = np.count_nonzero(ring) >= 24
    inside = r <= r_in + 6.0
    if fit_ring:
        # Coordinates in units of the ring's outer radius keep the normal
        # equations well conditioned.
        q = 1.0 / (r_in + 6.0)
        px = (q * (x1 - u0))[:, None] ** np.arange(7)
        py = (q * (y1 - v0))[:, None] ** np.arange(7)
        mom = py.T @ ring @ px
        # Only the pixels inside the ring's outer edge enter the centroid.
        s = Y - py[:, :4] @ _ring_fit(px, py, mom, ring * Y, 10) @ px[:, :4].T
    s_in = s * inside
    # --- Gaussian-windowed centroid
    # The Gaussian window is separable: each windowed sum is (1-D window in
    # y, times 1 or y) . signal . (1-D window in x, times 1 or x).
    u, v = float(u0), float(v0)
    corr = 0.0
    inv = -0.5 / sig2
    bx, by = np.stack([np.ones(w), x1], axis=1), np.stack([np.ones(h), y1])
    # The windowed centroid F(u) is a contraction towards the fixed point
    # (by ~1/2 per step for a Gaussian dot under a window of its width);
    # the steps are lengthened by the secant estimate of the contraction
    # from the last two residuals F(u) - u, which reaches the same fixed
    # point in a few iterations instead of a dozen.
    last = None
    for _ in range(iters):
        gx, gy = np.exp(inv * (x1 - u) ** 2), np.exp(inv * (y1 - v) ** 2)
        (m0, mx), (my, _) = ((by * gy) @ s_in @ (bx * gx[:, None])).tolist()
        if m0 <= 0:
            return None
        ru, rv = mx / m0 - u, my / m0 - v
        if abs(ru) < 1e-4 and abs(rv) < 1e-4:
            u, v = u + ru, v + rv
            break
        step = 1.0
        if last is not None:
            # slope of the residual along the last move: c - 1 for F's
            # contraction c (in (-1, 0) for a contraction)
            (pu, pv, qu, qv) = last
            du, dv = u - pu, v - pv
            dd = du * du + dv * dv
            if dd > 0:
                k = ((ru - qu) * du + (rv - qv) * dv) / dd
                if k < -0.25:
                    step = min(-1.0 / k, 4.0)
        last = (u, v, ru, rv)
        u, v = u + step * ru, v + step * rv
    # Symmetry: a dot's profile is symmetric about its centre, so a window
    # twice as wide must give the same centroid; a bubble or particle
    # overlapping the dot makes them differ.
    gx2, gy2 = np.exp(0.25 * inv * (x1 - u) ** 2), np.exp(0.25 * inv * (y1 - v) ** 2)
    (m2, mx2), (my2, _) = ((by * gy2) @ s_in @ (bx * gx2[:, None])).tolist()
    if m2 > 0:
        adu, adv = mx2 / m2 - u, my2 / m2 - v
        asym = float(np.hypot(adu, adv))
    else:
        adu = adv = 0.0
        asym = float("inf")
    dx, dy = x1 - u, y1 - v
    # Noise: sum of g^2 (x - u)^2 sigma_n^2 over (sum g s)^2 (g the last
    # window, inside the ring), doubled for the window following the data.
    gx_sq, gy_sq = gx * gx, gy * gy
    n_x, n_y = (np.stack([gy_sq, gy_sq * dy * dy]) @ inside
                @ np.stack([gx_sq * dx * dx, gx_sq], axis=1)).diagonal()
    su = float(nY * np.sqrt(n_x + n_y) / m0)
    ell = float("nan")
    if shape:
        # Shape: ellipticity of the windowed second moments (0 for a round dot).
        (_, _, mxx), (_, mxy, _), (myy, _, _) = (
            np.stack([gy, gy * dy, gy * dy * dy]) @ s_in
            @ np.stack([gx, gx * dx, gx * dx * dx], axis=1)).tolist()
        tr = mxx + myy
        ell = float(np.hypot(mxx - myy, 2.0 * mxy) / tr) if tr > 0 else 1.0
    sb2 = max(sig2 - psf_sigma ** 2, 0.0)
    # What the albedo correction leaves (FineCentroid.albedo).
    albedo_term = 0.0 if shape else float("nan")
    if fit_ring:
        S = f @ _SUM_BGR
        ring_u8 = ring.view(np.uint8)
    if fit_ring and shape:
        mean_S, std_S = (float(a[0, 0]) for a in cv2.meanStdDev(S, mask=ring_u8))
        if mean_S > 0:
            kappa = std_S / mean_S
            albedo_term = sb2 * sb2 * kappa * kappa / cv2.mean(r, mask=ring_u8)[0] ** 3
    if albedo and fit_ring:
        cS = _ring_fit(px, py, mom, ring * S, 6)
        du, dv = q * (u - u0), q * (v - v0)
        a0 = (cS[0, 0] + cS[0, 1] * du + cS[1, 0] * dv + cS[0, 2] * du * du
              + cS[1, 1] * du * dv + cS[2, 0] * dv * dv)
        if a0 > 3.0:
            gx = q * (cS[0, 1] + 2 * cS[0, 2] * du + cS[1, 1] * dv) / a0
            gy = q * (cS[1, 0] + cS[1, 1] * du + 2 * cS[2, 0] * dv) / a0
            u -= sb2 * gx
            v -= sb2 * gy
            corr = float(sb2 * np.hypot(gx, gy))
    return FineCentroid(u, v, su, sig, ell, asym, float(albedo_term), float(adu), float(adv), corr)


@functools.lru_cache(maxsize=256)
def _border_fit(h, w):
    """Border-plane fit of an h x w window: the pseudo-inverse and design
    of the plane on the border pixels, and the column and row coordinates."""
    ys = np.concatenate([np.zeros(w), np.full(w, h - 1),
                         np.arange(1, h - 1), np.arange(1, h - 1)])
    xs = np.concatenate([np.arange(w), np.arange(w),
                         np.zeros(h - 2), np.full(h - 2, w - 1)])
    A = np.stack([np.ones_like(xs), xs, ys], axis=1)
    out = (np.linalg.pinv(A), A, np.arange(w, dtype=np.float64)[None, :],
           np.arange(h, dtype=np.float64)[:, None])
    for a in out:
        a.flags.writeable = False
    return out


def _background(win):
    """Fit a plane to the border pixels of *win*; return it and the noise."""
    h, w = win.shape
    pinv, A, xs, ys = _border_fit(h, w)
    border = np.concatenate([win[0], win[-1], win[1:-1, 0], win[1:-1, -1]])
    coef = pinv @ border
    resid = border - A @ coef
    noise = 1.4826 * _median(np.abs(resid - _median(resid)))
    noise = max(noise, 0.5)
    plane = (coef[0] + coef[1] * xs + coef[2] * ys).astype(np.float32)
    return plane, noise


def _median(a):
    """Median of a 1-D array (as numpy.median, by partition)."""
    k = a.size // 2
    if a.size % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2)


def dedupe_blobs(blobs, tol=1.0):
    """Drop refined blobs whose centroids coincide (within *tol* px)."""
    kept = []
    for b in sorted(blobs, key=lambda b: -b.flux):
        if all((b.u - k.u) ** 2 + (b.v - k.v) ** 2 > tol * tol for k in kept):
            kept.append(b)
    return kept


def _dedupe(cands):
    """Merge candidates whose centres fall inside another's radius."""
    cands = sorted(cands, key=lambda c: -c.radius)
    kept = []
    for c in cands:
        if all((c.u - k.u) ** 2 + (c.v - k.v) ** 2 > max(k.radius, 1.0) ** 2
               for k in kept):
            kept.append(c)
    return kept
