"""Per-frame measurement: checks, dot pairing, triangulation, uncertainty.

:class:`Measurer` turns one decoded frame into one :class:`Measurement`,
whatever the frame holds: a frame that cannot be measured gets a status from
:mod:`lvs.status` and a message, never an exception.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from . import geometry, status as st
from .errors import ConfigError
from .detect import Detector, dedupe_blobs

_NAN = float("nan")

#: Record fields, in output order.
FIELDS = ("source", "frame", "status", "message",
          "s1_x", "s1_y", "s2_x", "s2_y", "L1", "L2", "psi", "d", "d_min",
          "d_axis", "x", "y", "z", "sigma_px1", "sigma_px2", "sigma_L1", "sigma_L2",
          "sigma_psi", "sigma_d", "sigma_d_min", "sigma_d_axis", "sigma_x", "sigma_y",
          "sigma_z", "psi_raw", "sigma_psi_raw", "n_blobs", "innovation")


@dataclass
class Measurement:
    """One frame's result.

    Attributes
    ----------
    source : str
        File name or stream description.
    frame : int
        Frame index within the source.
    status : str
        A value from :mod:`lvs.status`.
    message : str
        Human-readable explanation (empty when ok).
    s1_x, s1_y, s2_x, s2_y : float
        Centroids of the starboard (L1) and port (L2) dots (px).
    L1, L2 : float
        Laser ranges (m).
    psi : float
        Wall angle (deg, 90 = perpendicular).
    d, d_min : float
        Perpendicular distance from the laser midpoint, and the paper's
        ``min(L1, L2) sin psi`` (m).
    d_axis : float
        Mean range along the vehicle axis, ``(L1 + L2) / 2`` (m): equal to
        ``d`` for a perpendicular wall and, unlike ``d``, independent of the
        angle (which two close lasers resolve only up close).
    x, y, z : float
        Wall point of dot 1 in the wall frame (m), see :mod:`lvs.geometry`.
    sigma_* : float
        Standard deviations of the quantities above; ``sigma_px1/2`` are the
        centroid uncertainties used.
    psi_raw, sigma_psi_raw : float
        Data-only angle ``atan2(d_H, L1 - L2)`` and its linearised standard
        deviation; ``psi`` itself is the posterior mean (see
        :func:`lvs.geometry.psi_posterior`).
    n_blobs : int
        Candidate blobs found.
    """

    source: str = ""
    frame: int = 0
    status: str = st.OK
    message: str = ""
    s1_x: float = _NAN
    s1_y: float = _NAN
    s2_x: float = _NAN
    s2_y: float = _NAN
    L1: float = _NAN
    L2: float = _NAN
    psi: float = _NAN
    d: float = _NAN
    d_min: float = _NAN
    d_axis: float = _NAN
    x: float = _NAN
    y: float = _NAN
    z: float = _NAN
    sigma_px1: float = _NAN
    sigma_px2: float = _NAN
    sigma_L1: float = _NAN
    sigma_L2: float = _NAN
    sigma_psi: float = _NAN
    sigma_d: float = _NAN
    sigma_d_min: float = _NAN
    sigma_d_axis: float = _NAN
    sigma_x: float = _NAN
    sigma_y: float = _NAN
    sigma_z: float = _NAN
    psi_raw: float = _NAN
    sigma_psi_raw: float = _NAN
    n_blobs: int = 0
    extra: dict = field(default_factory=dict, repr=False)

    @property
    def ok(self):
        """True when the status is ``ok``."""
        return self.status == st.OK

    @property
    def hard_failure(self):
        """True when the frame itself could not be processed."""
        return st.is_hard(self.status)

    def record(self):
        """Return the measurement as an ordered dict of :data:`FIELDS`
        followed by any extra fields (e.g. controller outputs)."""
        out = {k: getattr(self, k) for k in FIELDS if k != "innovation"}
        out["innovation"] = self.extra.get("innovation", _NAN)
        out.update(self.extra)
        return out


def failed(status, message, source="", frame=0, n_blobs=0):
    """Build a measurement carrying only a status and a message."""
    return Measurement(source=source, frame=frame, status=status,
                       message=message, n_blobs=n_blobs)


def _outward_skew(cfg, blob, side):
    """Component of a dot's asymmetry vector outwards along its laser's
    image line (away from the principal point, towards nearer ranges), px."""
    cam = cfg.camera
    ly, lz = (cfg.rig.right, cfg.rig.left)[side]
    kx, ky = cam.fx * ly, cam.fy * lz
    return (blob.asym_du * kx + blob.asym_dv * ky) / math.hypot(kx, ky)


def _expected_width(cfg, range_m):
    """Expected Gaussian width (px) of a lone dot at *range_m* (the beam of
    ``detection.beam_fwhm_mm`` / ``beam_divergence_mrad`` and the optical
    blur; as :meth:`lvs.detect.LineSearch.expected_sigma_px`)."""
    det = cfg.detection
    sb = ((det.beam_fwhm_mm + det.beam_divergence_mrad * range_m) * 1e-3 / 2.3548
          * cfg.camera.fx / max(range_m, 1e-6))
    return math.hypot(sb, det.psf_sigma_px)


def _dot_width(blob):
    """The dot's fitted Gaussian width (px), or its detector radius taken as
    a half width at half maximum when the fine centroid gave none."""
    w = blob.width_px
    return float(w) if math.isfinite(w) and w > 0 else float(blob.radius) / 1.1774


def _range_of(cfg, blob, side):
    cam = cfg.camera
    ly, lz = (cfg.rig.right, cfg.rig.left)[side]
    w, _ = geometry.inverse_range(blob.u - cam.cx, blob.v - cam.cy, cam.fx, cam.fy, ly, lz)
    return 1.0 / float(w) if float(w) > 0 else math.inf


def _width_ratio(cfg, b1, b2):
    """Fitted width of dot 1 over dot 2, each relative to the width a lone
    dot has at its range (the nearer dot of an oblique wall is larger)."""
    e1, e2 = _expected_width(cfg, _range_of(cfg, b1, 0)), _expected_width(cfg, _range_of(cfg, b2, 1))
    return (b1.width_px / e1) / (b2.width_px / e2), e1 / e2


def _fmt_side(i):
    return "starboard (L1)" if i == 0 else "port (L2)"


class Measurer:
    """Measure frames with one configuration.

    Parameters
    ----------
    config : lvs.config.Config
    rescale : bool
        Accept frames of another size with the same aspect ratio by scaling
        the intrinsics; otherwise such frames get status ``bad_size``.
    """

    def __init__(self, config, rescale=False):
        self.config = config
        self.rescale = rescale
        self._by_size = {(config.camera.width, config.camera.height):
                         (config, Detector(config))}
        self.last_detection = None
        self.last_blobs = []

    def _for_size(self, width, height):
        key = (width, height)
        if key not in self._by_size:
            if not self.rescale:
                return None
            try:
                cfg = self.config.with_camera(self.config.camera.scaled(width, height))
            except ConfigError:
                return None
            self._by_size[key] = (cfg, Detector(cfg))
        return self._by_size[key]

    def check(self, image):
        """Check a decoded image; return (image, None) or (None, Measurement).

        Parameters
        ----------
        image : numpy.ndarray or None

        Returns
        -------
        tuple
            A usable BGR uint8 image, or a failed measurement.
        """
        if image is None or not isinstance(image, np.ndarray) or image.size == 0:
            return None, failed(st.UNREADABLE, "no image data")
        if image.dtype == np.uint16:
            image = (image >> 8).astype(np.uint8)
        elif image.dtype != np.uint8:
            return None, failed(st.UNREADABLE, f"unsupported pixel type {image.dtype}")
        if image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 1):
            return None, failed(st.GREY, "grey (single-channel) image: the laser "
                                "dots are found by colour, an RGB frame is needed")
        if image.ndim != 3 or image.shape[2] not in (3, 4):
            return None, failed(st.UNREADABLE, f"unsupported image shape {image.shape}")
        if image.shape[2] == 4:
            image = np.ascontiguousarray(image[..., :3])
        sub = image[::7, ::7]
        # A uniformly dark or clipped frame (lens cap, lamp in the lens) is
        # dark / saturated, whatever its channels: the check comes before
        # the grey test, which would call an all-black frame grey.
        det = self.config.detection
        lo, hi = int(image.min()), int(image.max())
        if hi < det.dark_mean_dn:
            return None, failed(st.DARK, f"frame is dark (every pixel below "
                                f"{det.dark_mean_dn:g} DN): no dot can be visible")
        if lo >= 250:
            return None, failed(st.SATURATED, "frame is saturated (every pixel at "
                                f"{lo} DN or more): reduce exposure")
        if np.array_equal(sub[..., 0], sub[..., 1]) and np.array_equal(sub[..., 1], sub[..., 2]):
            return None, failed(st.GREY, "grey image (all three channels equal): "
                                "the laser dots are found by colour")
        return image, None

    def measure(self, image, source="", frame=0):
        """Measure one frame.

        Parameters
        ----------
        image : numpy.ndarray or None
            Decoded frame (BGR as OpenCV reads it).
        source : str
            Name recorded in the measurement.
        frame : int
            Index recorded in the measurement.

        Returns
        -------
        Measurement
        """
        self.last_detection, self.last_blobs = None, []
        image, bad = self.check(image)
        if bad is not None:
            bad.source, bad.frame = source, frame
            return bad
        h, w = image.shape[:2]
        sized = self._for_size(w, h)
        cam = self.config.camera
        if sized is None:
            hint = ("; pass --rescale to scale the intrinsics"
                    if not self.rescale and abs(w / h - cam.width / cam.height) < 1e-3
                    else "")
            return failed(st.BAD_SIZE, f"frame is {w}x{h} but the calibration is "
                          f"for {cam.width}x{cam.height}{hint}", source, frame)
        cfg, detector = sized
        return self._measure(image, cfg, detector, source, frame)

    # ------------------------------------------------------------------
    def _measure(self, image, cfg, detector, source, frame):
        det_cfg, lim, cam, rig = cfg.detection, cfg.limits, cfg.camera, cfg.rig
        det = detector.detect(image)
        self.last_detection = det
        n = len(det.candidates)
        if det.saturated_fraction > det_cfg.saturated_fraction:
            return failed(st.SATURATED, f"{100 * det.saturated_fraction:.0f} % of the "
                          f"searched region is saturated (limit "
                          f"{100 * det_cfg.saturated_fraction:.0f} %): reduce exposure",
                          source, frame, n)
        if det.crowded:
            side = _fmt_side(det.crowded[0])
            return failed(st.AMBIGUOUS, f"more than {det_cfg.max_line_dots} laser-like spots "
                          f"on the {side} laser's line (bubbles, lights): cannot pick its dot",
                          source, frame, n)
        # refined blobs of this frame by (candidate, window bound): the twin
        # pass refines the same candidates again
        refined = {}
        m = self._from_candidates(image, cfg, detector, det, list(det.candidates), source, frame,
                                  refined)
        if m.status == st.ONE_DOT and det_cfg.twin_rescue:
            twin = self._twin(m, det, cfg)
            if twin is not None:
                blobs = self.last_blobs
                m2 = self._from_candidates(image, cfg, detector, det,
                                           list(det.candidates) + [twin], source, frame, refined)
                if m2.status == st.OK:
                    return m2
                self.last_blobs = blobs
        return m

    @staticmethod
    def _twin(m, det, cfg):
        """The other laser's reserve peak (``Detection.reserve``) when it can
        be the twin of the one dot found: as prominent within
        ``detection.twin_prominence_ratio`` and not the same spot.  None
        otherwise."""
        side = 0 if math.isfinite(m.L1) else 1
        u, v = (m.s1_x, m.s1_y) if side == 0 else (m.s2_x, m.s2_y)
        mine = [c for c in det.candidates if c.side == side]
        if not mine:
            return None
        a = min(mine, key=lambda c: (c.u - u) ** 2 + (c.v - v) ** 2)
        q = float(cfg.detection.twin_prominence_ratio)

        def usable(r):
            return (a.prominence / q <= r.prominence <= a.prominence * q
                    and not any(math.hypot(c.u - r.u, c.v - r.v) <= 1.5 * c.radius + 2.0
                                for c in det.candidates))

        r = det.reserve[1 - side] if det.reserve else None
        if r is not None and usable(r):
            return r
        k = float(cfg.detection.twin_window_margin)
        if k <= 0 or not det.reserves:
            return None
        # any peak of the other line that only the colour test refused, far
        # from white, at a range one wall with an angle inside the limits
        # allows (the pair checks and limits then apply)
        L = m.L1 if side == 0 else m.L2
        lim = cfg.limits
        cot = max(abs(1.0 / math.tan(math.radians(lim.psi_min_deg))),
                  abs(1.0 / math.tan(math.radians(lim.psi_max_deg))))
        win = 1.2 * cfg.rig.d_h * cot + 0.05 * L
        for rc, ratio in det.reserves[1 - side]:
            if ratio >= k and abs(rc.range_m - L) <= win and usable(rc):
                return rc
        return None

    def _from_candidates(self, image, cfg, detector, det, cands, source, frame, refined=None):
        """Refine, pair and check the candidates *cands* of detection *det*
        (*refined*: a dict of this frame's refined blobs to reuse and fill,
        keyed by the candidate's centre and the refining window's size)."""
        det_cfg, lim, cam, rig = cfg.detection, cfg.limits, cfg.camera, cfg.rig
        n = len(cands)
        if n == 0:
            if det.mean_dn < det_cfg.dark_mean_dn:
                return failed(st.DARK, f"frame is dark (mean {det.mean_dn:.1f} DN, "
                              f"limit {det_cfg.dark_mean_dn:g}) and no dot is visible",
                              source, frame, 0)
            return failed(st.NO_DOTS, "no laser-coloured blob in the lower half of "
                          "the frame", source, frame, 0)

        lasers = (rig.right, rig.left)
        tol = float(det_cfg.epipolar_tol_px)
        # Coarse gate on the detector's blob centres before refining.
        cu = np.array([c.u for c in cands])
        cv_ = np.array([c.v for c in cands])
        rad = np.array([c.radius for c in cands])
        near = np.zeros(n, bool)
        for ly, lz in lasers:
            wv, e = geometry.inverse_range(cu - cam.cx, cv_ - cam.cy, cam.fx, cam.fy, ly, lz)
            near |= (np.abs(e) <= tol + rad) & (wv > 0)
        idx = np.flatnonzero(near)
        if idx.size > det_cfg.max_blobs:
            return failed(st.AMBIGUOUS, f"{idx.size} candidate blobs near the laser "
                          f"lines (limit {det_cfg.max_blobs}): cannot pick the dots",
                          source, frame, n)
        blobs = []
        for i in idx:
            others = np.hypot(cu - cu[i], cv_ - cv_[i])
            others[i] = np.inf
            nearest = others.min() if n > 1 else np.inf
            bound = None if not np.isfinite(nearest) else 0.5 * nearest
            c = cands[i]
            key = (c.u, c.v, c.radius, detector.window_half(c, bound))   # all refine() reads
            if refined is not None and key in refined:
                b = refined[key]
            else:
                b = detector.refine(image, c, bound)
                if refined is not None:
                    refined[key] = b
            if b is not None:
                blobs.append(dataclasses.replace(b))
        blobs = dedupe_blobs(blobs)
        self.last_blobs = blobs
        if not blobs:
            return failed(st.NO_DOTS, f"{n} blob(s) found but none lies on a laser's "
                          f"image line (tolerance {tol:g} px)", source, frame, n)

        bu = np.array([b.u for b in blobs])
        bv = np.array([b.v for b in blobs])
        flux = np.array([b.flux for b in blobs])
        per_laser = []      # for each laser: list of (blob index, range, resid)
        out_range = []
        for ly, lz in lasers:
            wv, e = geometry.inverse_range(bu - cam.cx, bv - cam.cy, cam.fx, cam.fy, ly, lz)
            on_line = (np.abs(e) <= tol) & (wv > 0)
            with np.errstate(divide="ignore"):
                rng = np.where(wv > 0, 1.0 / wv, np.inf)
            ok = on_line & (rng >= lim.min_range_m) & (rng <= lim.max_range_m)
            out_range.extend(float(r) for r in rng[on_line & ~ok])
            per_laser.append([(int(j), float(rng[j]), float(e[j])) for j in np.flatnonzero(ok)])

        # Candidate pairs with their scores.
        sig_e = max(tol / 3.0, 0.5)
        penalty = float(det_cfg.ambiguous_score_margin) + 1.0
        pairs = []
        beyond = []
        rejected_psi = []
        sig_floor = max(self._sigma(cfg, None), 0.05)   # lower bound for the gate
        k_las = [math.hypot(cam.fx * ly, cam.fy * lz) for ly, lz in lasers]
        delta_lo = rig.d_h / math.tan(math.radians(lim.psi_max_deg))
        delta_hi = rig.d_h / math.tan(math.radians(lim.psi_min_deg))
        for j, r1, e1 in per_laser[0]:
            far1 = sum(1 for k, r, _ in per_laser[0]
                       if k != j and r > r1 and flux[k] >= flux[j] / 4.0)
            for k, r2, e2 in per_laser[1]:
                if k == j:
                    continue
                far2 = sum(1 for m, r, _ in per_laser[1]
                           if m != k and r > r2 and flux[m] >= flux[k] / 4.0)
                psi = math.degrees(math.atan2(rig.d_h, r1 - r2))
                d = 0.5 * (r1 + r2) * math.sin(math.radians(psi))
                # The angle limits apply to what the pair can be, given its
                # noise: far away the ranges no longer resolve psi.
                sig_delta = 3.0 * math.hypot(
                    max(self._sigma(cfg, blobs[j]), sig_floor) * r1 * r1 / k_las[0],
                    max(self._sigma(cfg, blobs[k]), sig_floor) * r2 * r2 / k_las[1])
                if not (delta_lo - sig_delta <= r1 - r2 <= delta_hi + sig_delta):
                    rejected_psi.append(psi)
                    continue
                if det_cfg.beam_stops_at_wall and far1 + far2:
                    # a beam stops at the wall: a laser-like spot farther
                    # along it means this one is nearer than the wall
                    beyond.append((j, k))
                    continue
                score = (e1 ** 2 + e2 ** 2) / sig_e ** 2 + penalty * (far1 + far2)
                pairs.append((score, j, k, psi, d))

        if not pairs and beyond:
            j, k = beyond[0]
            return failed(st.AMBIGUOUS, "every dot pair that fits the laser geometry has a "
                          "laser-like spot farther along a beam than its dot (a lit bubble or "
                          "particle in the beam, the wall's dot not paired): cannot pick the dots",
                          source, frame, n)
        if not pairs:
            found = [i for i in (0, 1) if per_laser[i]]
            if rejected_psi:
                return failed(st.OUT_OF_RANGE, "the dots found imply psi = "
                              f"{rejected_psi[0]:.1f} deg, outside "
                              f"[{lim.psi_min_deg:g}, {lim.psi_max_deg:g}] deg even "
                              "allowing for their noise", source, frame, n)
            if len(found) == 1 or (len(found) == 2 and
                                   {j for j, *_ in per_laser[0]} == {k for k, *_ in per_laser[1]}):
                side = found[0]
                j, r, _ = max(per_laser[side], key=lambda t: flux[t[0]])
                return self._one_dot(blobs[j], side, r, cfg, source, frame, n)
            if out_range:
                return failed(st.OUT_OF_RANGE, f"dot range {out_range[0]:.2f} m outside "
                              f"[{lim.min_range_m:g}, {lim.max_range_m:g}] m", source, frame, n)
            return failed(st.NO_DOTS, f"{n} blob(s) found but none lies on a laser's "
                          f"image line (tolerance {tol:g} px)", source, frame, n)

        pairs.sort(key=lambda p: p[0])
        best = pairs[0]
        for other in pairs[1:]:
            if other[0] > best[0] + det_cfg.ambiguous_score_margin:
                break
            if (abs(other[4] - best[4]) > det_cfg.ambiguous_d_fraction * best[4]
                    or abs(other[3] - best[3]) > det_cfg.ambiguous_psi_deg):
                return failed(st.AMBIGUOUS, "two dot pairs fit the laser geometry "
                              f"equally well (d = {best[4]:.3f} m, psi = {best[3]:.1f} deg "
                              f"vs d = {other[4]:.3f} m, psi = {other[3]:.1f} deg)",
                              source, frame, n)
        _, j, k, _, _ = best
        why = self._beyond_reserve(det, (blobs[j], blobs[k]), cfg) or \
            self._shape_check(blobs[j], blobs[k], cfg)
        if why:
            return failed(st.AMBIGUOUS, why, source, frame, n)
        return self._pair(blobs[j], blobs[k], cfg, source, frame, n)

    @staticmethod
    def _beyond_reserve(det, pair, cfg):
        """Why a chosen dot may be nearer than the wall (empty when not): a
        peak of its line that only the colour test refused (a dot whose
        colour JPEG washed out), far from white (``twin_window_margin``), at
        least ``beyond_reserve_fraction`` of the dot's prominence, lies
        farther along the beam.  A beam stops at the wall."""
        det_cfg, cam = cfg.detection, cfg.camera
        q = float(det_cfg.beyond_reserve_fraction)
        if q <= 0 or not getattr(det, "reserves", None):
            return ""
        for side, b in enumerate(pair):
            mine = [c for c in det.candidates if c.side == side]
            if not mine:
                continue
            a = min(mine, key=lambda c: (c.u - b.u) ** 2 + (c.v - b.v) ** 2)
            ly, lz = (cfg.rig.right, cfg.rig.left)[side]
            kn = math.hypot(cam.fx * ly, cam.fy * lz)
            L = _range_of(cfg, b, side)
            for rc, ratio in det.reserves[side]:
                if not (ratio >= det_cfg.twin_window_margin and rc.prominence >= q * a.prominence):
                    continue
                # farther along the beam: nearer the principal point on the line
                gap = kn / L - kn / rc.range_m
                if gap > 1.5 * rc.radius + 2.0:
                    return (f"a laser-like peak (prominence {rc.prominence:.0f} DN against the "
                            f"{_fmt_side(side)} dot's {a.prominence:.0f}, colour washed out) lies "
                            f"farther along that beam, at {rc.range_m:.2f} m against "
                            f"{L:.2f} m: the dot may be a lit bubble before the wall")
        if det_cfg.beyond_reserve_pair:
            return Measurer._beyond_reserve_pair(det, pair, cfg)
        return ""

    @staticmethod
    def _beyond_reserve_pair(det, pair, cfg):
        """Why the chosen pair may be nearer than the wall (empty when not):
        on each line a peak that only the colour test refused (any colour
        lift: a clipped core turns white), at least
        ``beyond_reserve_fraction`` of that line's dot's prominence, lies
        farther along the beam, and the two peaks' ranges fit one wall at
        an angle inside the limits (5 % of the range allowed for noise).
        Two lights placing themselves so by chance are rare; the wall's two
        dots with their colour washed out behind two lit bubbles are not."""
        det_cfg, cam, rig, lim = cfg.detection, cfg.camera, cfg.rig, cfg.limits
        q = float(det_cfg.beyond_reserve_fraction)
        behind = []
        for side, b in enumerate(pair):
            mine = [c for c in det.candidates if c.side == side]
            if not mine:
                return ""
            a = min(mine, key=lambda c: (c.u - b.u) ** 2 + (c.v - b.v) ** 2)
            ly, lz = (rig.right, rig.left)[side]
            kn = math.hypot(cam.fx * ly, cam.fy * lz)
            L = _range_of(cfg, b, side)
            behind.append([(rc, L) for rc, _ in det.reserves[side]
                           if rc.prominence >= q * a.prominence
                           and kn / L - kn / rc.range_m > 1.5 * rc.radius + 2.0])
        delta_lo = rig.d_h / math.tan(math.radians(lim.psi_max_deg))
        delta_hi = rig.d_h / math.tan(math.radians(lim.psi_min_deg))
        for r1, L1 in behind[0]:
            for r2, L2 in behind[1]:
                if math.hypot(r1.u - r2.u, r1.v - r2.v) <= 1.5 * max(r1.radius, r2.radius) + 2.0:
                    continue            # one spot where the lines meet
                slack = 0.05 * 0.5 * (r1.range_m + r2.range_m)
                if delta_lo - slack <= r1.range_m - r2.range_m <= delta_hi + slack:
                    return (f"a pair of laser-like peaks with their colour washed out lies farther "
                            f"along both beams (at {r1.range_m:.2f} / {r2.range_m:.2f} m against "
                            f"{L1:.2f} / {L2:.2f} m), where one wall fits them: the dots may be "
                            "lit bubbles before the wall")
        return ""

    @staticmethod
    def _shape_check(b1, b2, cfg):
        """Why the chosen dots cannot both be lone images of the two beams
        (empty when they can).  A lit bubble or particle in a beam just
        before the wall overlaps its dot in the image and moves it along
        its line, outwards (nearer ranges lie farther from the principal
        point), which changes the range without moving the dot off its
        line.  It shows as (1) a profile skewed outwards along the line:
        the centroid in a window of two dot widths lies outwards of the
        one in one width; (2) a dot wider than the other one (the two beams
        are alike and hit one wall at nearly the same range); (3) an
        asymmetric profile in any direction."""
        det_cfg = cfg.detection
        if det_cfg.fine_centroid:
            for i, b in enumerate((b1, b2)):
                if not math.isfinite(b.width_px):
                    # the fine centroid left the coarse one by 2 px or more
                    # (or had no window): two spots, or not a beam's dot
                    return (f"the {_fmt_side(i)} dot's fine centroid did not settle on it "
                            "(a spot overlaps it, or it is not a laser dot)")
        for i, b in enumerate((b1, b2)):
            out = _outward_skew(cfg, b, i)
            if out > det_cfg.max_outward_skew_px:
                return (f"the {_fmt_side(i)} dot's profile is skewed outwards along its line "
                        f"({out:.2f} px, limit {det_cfg.max_outward_skew_px:g}): a spot in the "
                        "beam just before the wall overlaps it")
        w1, w2 = b1.width_px, b2.width_px
        if math.isfinite(w1) and math.isfinite(w2) and min(w1, w2) > 0:
            r12, _ = _width_ratio(cfg, b1, b2)
            ratio = max(r12, 1.0 / r12)
            if ratio > det_cfg.max_width_ratio:
                wide = _fmt_side(0 if r12 > 1 else 1)
                return (f"the {wide} dot is {ratio:.2f} times as wide as the other for its range "
                        f"({w1:.2f} vs {w2:.2f} px, limit "
                        f"{det_cfg.max_width_ratio:g}): a spot overlaps it")
        for i, b in enumerate((b1, b2)):
            if b.asymmetry_px > det_cfg.max_asymmetry_px:
                return (f"the {_fmt_side(i)} dot's profile is asymmetric ({b.asymmetry_px:.2f} px, "
                        f"limit {det_cfg.max_asymmetry_px:g}): a spot overlaps it")
        if det_cfg.max_symmetric_offline_px > 0:
            # A beam's dot lies on its line; what overlaps it and pulls it
            # off the line makes its profile asymmetric by a good part of
            # the pull.  A compact, symmetric spot well off the line while
            # the other dot is on its own is a light near the line, not the
            # beam's dot (both off: the rig is not what the configuration
            # says, which the off-line sigma term reports).
            cam = cfg.camera
            tol = det_cfg.max_symmetric_offline_px + 2.0 * float(cfg.calibration.get("rms_px", 0.0) or 0.0)
            es = []
            for i, b in enumerate((b1, b2)):
                ly, lz = (cfg.rig.right, cfg.rig.left)[i]
                _, e = geometry.inverse_range(b.u - cam.cx, b.v - cam.cy, cam.fx, cam.fy, ly, lz)
                es.append(abs(float(e)))
            for i, b in enumerate((b1, b2)):
                e = es[i]
                if e > tol and e > det_cfg.offline_asymmetry_ratio * b.asymmetry_px and es[1 - i] <= tol:
                    return (f"the {_fmt_side(i)} dot lies {e:.2f} px off its laser's line (limit "
                            f"{tol:g} px) with a symmetric profile (asymmetry {b.asymmetry_px:.3f} px): "
                            "a light near the line, not the beam's dot")
        return ""

    def _sigma(self, cfg, blob, side=None):
        """Centroid sigma: configured, or floor, noise, albedo, asymmetry and
        off-line terms (blob None: the floor alone; side: the laser whose dot
        the blob is, 0 right, 1 left, for the off-line term)."""
        unc = cfg.uncertainty
        if unc.sigma_px is not None:
            return float(unc.sigma_px)
        if blob is None:
            return float(unc.sigma_px_floor)
        lone2 = unc.scale ** 2 * (unc.sigma_px_floor ** 2 + (unc.noise_scale * blob.sigma_px) ** 2
                                  + (unc.albedo_scale * blob.albedo_px) ** 2
                                  + (unc.size_scale * _dot_width(blob)) ** 2)
        # The albedo correction removes the gradient of the ambient-lit wall;
        # where the light, not the wall, makes that gradient it is wrong.
        lone2 += (unc.shift_scale * blob.albedo_shift_px) ** 2
        # A wide dot (a long lens close up): its centroid errs more than the
        # linear size term says (uncertainty.wide_scale x width^3).  Not part
        # of the off-line tolerance below: widening it there would shrink the
        # off-line term of a wide dot that a merged spot pulls off its line.
        wide2 = (unc.wide_scale * _dot_width(blob) ** 3) ** 2
        # An asymmetric profile (something overlapping the dot) makes the
        # centroid uncertain by about the asymmetry beyond what texture and
        # noise give a lone dot.
        extra = max(blob.asymmetry_px - unc.asymmetry_tol_px, 0.0)
        line = 0.0
        if side is not None and unc.line_scale > 0:
            # A dot off its laser's image line by more than the lone-dot model
            # allows is biased (an overlapping bubble) or the rig is off.
            cam = cfg.camera
            ly, lz = (cfg.rig.right, cfg.rig.left)[side]
            _, e = geometry.inverse_range(blob.u - cam.cx, blob.v - cam.cy, cam.fx, cam.fy, ly, lz)
            tol = unc.line_tol_px + 2.0 * float(cfg.calibration.get("rms_px", 0.0) or 0.0)
            line = unc.line_scale * max(abs(float(e)) - 3.0 * math.sqrt(lone2) - tol, 0.0)
        skew = 0.0
        if side is not None and unc.skew_scale > 0:
            # A profile skewed outwards along the line: the dot is pulled
            # outwards (a spot in the beam just before the wall).
            skew = unc.skew_scale * max(_outward_skew(cfg, blob, side) - unc.skew_tol_px, 0.0)
        return float(math.sqrt(lone2 + wide2 + extra ** 2 + line ** 2 + skew ** 2))

    def _pair(self, b1, b2, cfg, source, frame, n):
        cam, rig, unc = cfg.camera, cfg.rig, cfg.uncertainty
        s1, s2 = self._sigma(cfg, b1, 0), self._sigma(cfg, b2, 1)
        if unc.sigma_px is None and unc.width_scale > 0 and math.isfinite(b1.width_px) \
                and math.isfinite(b2.width_px) and min(b1.width_px, b2.width_px) > 0:
            # a dot wider than the other one (the beams are alike; widths
            # compared for the ranges) has a spot merged with it, which
            # moves it by about the excess width
            _, k12 = _width_ratio(cfg, b1, b2)
            s1 = math.hypot(s1, unc.width_scale * max(b1.width_px - unc.width_tol * k12 * b2.width_px, 0.0))
            s2 = math.hypot(s2, unc.width_scale * max(b2.width_px - unc.width_tol / k12 * b1.width_px, 0.0))
        vals, sig, cov = geometry.propagate(b1.u, b1.v, b2.u, b2.v, s1, s2, cam, rig,
                                            cfg.calib_cov)
        c11, c22, c12 = cov[0, 0], cov[1, 1], cov[0, 1]
        L1, L2 = vals["L1"], vals["L2"]
        sig_delta = math.sqrt(max(c11 + c22 - 2 * c12, 0.0))
        mid, var_mid = 0.5 * (L1 + L2), max(c11 + c22 + 2 * c12, 0.0) / 4
        post = geometry.psi_posterior(L1 - L2, sig_delta, rig.d_h,
                                      90.0, unc.psi_prior_sigma_deg)
        sm, sv = post["sin_mean"], post["sin_var"]
        d = mid * sm
        sigma_d = math.sqrt(mid * mid * sv + (sm * sm + sv) * var_mid)
        lo = min(L1, L2)
        var_lo = c11 if L1 <= L2 else c22
        d_min = lo * sm
        sigma_d_min = math.sqrt(lo * lo * sv + (sm * sm + sv) * var_lo)
        # Wall point of dot 1: linear propagation over (u1, v1, d, psi).
        y_mid = rig.mid[0]
        base = np.array([b1.u, b1.v, d, post["psi"]])
        steps = np.array([1e-3, 1e-3, 1e-5, 1e-4])
        pts = np.vstack([base, base + np.diag(steps), base - np.diag(steps)])
        xs, ys, zs = geometry.wall_point(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3],
                                         cam.fx, cam.fy, cam.cx, cam.cy, y_mid)
        outv = np.stack([xs, ys, zs], axis=1)
        jac = (outv[1:5] - outv[5:9]).T / (2 * steps)
        cin = np.diag([s1 ** 2, s1 ** 2, sigma_d ** 2, post["sigma_psi"] ** 2])
        sxyz = np.sqrt(np.clip(np.diag(jac @ cin @ jac.T), 0, None))
        lim = cfg.limits
        # Every configured limit holds before a frame is ok: the ranges and
        # the reported angle itself (the pair selection allowed for noise).
        bad = None
        if not (lim.min_range_m <= min(L1, L2) and max(L1, L2) <= lim.max_range_m):
            bad = (f"laser ranges {L1:.3f} / {L2:.3f} m outside [{lim.min_range_m:g}, "
                   f"{lim.max_range_m:g}] m")
        elif not (lim.psi_min_deg <= post["psi"] <= lim.psi_max_deg):
            bad = (f"psi = {post['psi']:.1f} deg outside [{lim.psi_min_deg:g}, "
                   f"{lim.psi_max_deg:g}] deg")
        elif not (lim.psi_min_deg + lim.psi_margin_sigma * post["sigma_psi"] <= post["psi"]
                  <= lim.psi_max_deg - lim.psi_margin_sigma * post["sigma_psi"]):
            bad = (f"psi = {post['psi']:.1f} +- {post['sigma_psi']:.1f} deg reaches the limits "
                   f"[{lim.psi_min_deg:g}, {lim.psi_max_deg:g}] deg within "
                   f"{lim.psi_margin_sigma:g} sigma: not shown to be inside them (a spot paired "
                   "with a dot gives an angle near the limits)")
        elif not all(math.isfinite(v) for v in (d, post["psi"], post["sigma_psi"], sigma_d)):
            bad = "the dots give no finite distance or angle"
        if bad is not None:
            return failed(st.OUT_OF_RANGE, bad, source, frame, n)
        return Measurement(
            source=source, frame=frame, status=st.OK, message="",
            s1_x=b1.u, s1_y=b1.v, s2_x=b2.u, s2_y=b2.v, L1=L1, L2=L2,
            psi=post["psi"], d=d, d_min=d_min, d_axis=mid,
            x=float(xs[0]), y=float(ys[0]), z=float(zs[0]),
            sigma_px1=s1, sigma_px2=s2, sigma_L1=sig["L1"], sigma_L2=sig["L2"],
            sigma_psi=post["sigma_psi"], sigma_d=sigma_d, sigma_d_min=sigma_d_min,
            sigma_d_axis=math.sqrt(var_mid),
            sigma_x=float(sxyz[0]), sigma_y=float(sxyz[1]), sigma_z=float(sxyz[2]),
            psi_raw=vals["psi"], sigma_psi_raw=sig["psi"], n_blobs=n)

    def _one_dot(self, blob, side, rng, cfg, source, frame, n):
        cam, rig = cfg.camera, cfg.rig
        s = self._sigma(cfg, blob, side)
        ly, lz = (rig.right, rig.left)[side]
        k = math.hypot(cam.fx * ly, cam.fy * lz)
        m = Measurement(source=source, frame=frame, status=st.ONE_DOT, n_blobs=n,
                        message=f"only the {_fmt_side(side)} dot was found "
                                f"(range {rng:.3f} m); psi and d need both")
        if side == 0:
            m.s1_x, m.s1_y, m.L1, m.sigma_L1, m.sigma_px1 = blob.u, blob.v, rng, rng * rng * s / k, s
        else:
            m.s2_x, m.s2_y, m.L2, m.sigma_L2, m.sigma_px2 = blob.u, blob.v, rng, rng * rng * s / k, s
        return m
