"""Sensors of the simulated ROV: the laser vision system (LVS) looking at a wall, and depth.

The wall is a vertical plane. The LVS has two lasers parallel to the camera axis (body x):
L1 the right (starboard) laser at body (x_c, +d_H/2), L2 the left (port) one at (x_c, -d_H/2)
(plus a common height z_l below the camera, which does not change the range to a vertical
wall). Each laser's range to the wall is the ray-plane intersection; the dot is imaged by a
pinhole camera at ``u - cx = fx y_i / L_i``, ``v - cy = fy z_i / L_i``, the centroid gets
Gaussian noise of ``sigma_px`` pixels per coordinate, and the ranges, psi_hat and d_hat are
recovered from the noisy centroids by the LVS geometry:

    psi_hat = atan2(d_H, L1 - L2)  (deg; 90 = perpendicular, > 90 = nose turned to port)
    d_hat   = (L1 + L2) / 2 * sin(psi_hat)

(``lvs.geometry.solve`` when the ``lvs`` package of this tree is present, otherwise
:func:`_solve` below, which implements the same formulas). Range noise therefore grows as
L^2 like the real triangulation (sigma_L = L^2 sigma_px / (fx |(y_i, z_i)|)).

Each frame gets the step's ``lvs_status`` (FZ_LVS_*, fuzzygen.fixed.LVS_*): a random dropout
frame (and a stress burst) never arrived, LVS_NO_FRAME; a frame that arrived with nothing
usable is LVS_NO_WALL; a usable one LVS_D_PSI, or LVS_D_ONLY when the trust policy sends the
distance without a trusted angle. A dot is missing -- LVS_NO_WALL, d_hat and psi_hat NaN -- when its range is outside
[min_range_m, max_range_m], when the laser hits the wall at more than max_incidence_deg from
the normal (grazing dots are too faint and smeared; 70 deg matches the LVS plausibility window
psi 20..160 deg) or when the vehicle faces away from the wall.
Like the LVS, the measurement is also rejected when the *measured* ranges or psi_hat fall
outside those limits (far away the noisy ranges no longer resolve psi, and a wild psi_hat
would make d_hat = L sin(psi_hat) look close).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..fixed import LVS_D_ONLY, LVS_D_PSI, LVS_NO_FRAME, LVS_NO_WALL

# --- the LVS geometry: the package's own code when it is available ----------------------------


def _load_lvs_geometry():
    try:
        from lvs import geometry  # type: ignore[import-not-found]
        return geometry, "lvs.geometry"
    except ImportError:
        pass
    path = Path(__file__).resolve().parents[2] / "lvs" / "geometry.py"
    if path.is_file():
        try:
            spec = importlib.util.spec_from_file_location("_fuzzygen_sim_lvs_geometry", path)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)  # type: ignore[union-attr]
            if hasattr(mod, "solve"):
                return mod, f"lvs/geometry.py ({path})"
        except Exception:  # noqa: BLE001 - any failure: use the local formulas
            pass
    return None, "fuzzygen.sim.sensors (local copy of the LVS formulas)"


_LVS, GEOMETRY_SOURCE = _load_lvs_geometry()


def _solve(u1, v1, u2, v2, fx, cx, cy, right_y, right_z, left_y, left_z):
    """Ranges, psi (deg) and d from the two dot centroids (the LVS formulas, see module doc)."""
    def inv_range(du, dv, y, z):
        ku, kv = fx * y, fx * z
        return (ku * du + kv * dv) / (ku * ku + kv * kv)

    w1 = inv_range(u1 - cx, v1 - cy, right_y, right_z)
    w2 = inv_range(u2 - cx, v2 - cy, left_y, left_z)
    with np.errstate(divide="ignore", invalid="ignore"):
        L1 = np.where(w1 > 0, 1.0 / w1, np.nan)
        L2 = np.where(w2 > 0, 1.0 / w2, np.nan)
        psi = np.arctan2(right_y - left_y, L1 - L2)
        d = 0.5 * (L1 + L2) * np.sin(psi)
    return {"L1": L1, "L2": L2, "psi": np.degrees(psi), "d": d}


def solve_centroids(u1, v1, u2, v2, fx, cx, cy, right_y, right_z, left_y, left_z) -> dict:
    """The LVS geometry on dot centroids: dict with L1, L2, psi (deg), d."""
    if _LVS is not None:
        out = _LVS.solve(u1, v1, u2, v2, fx, cx, cy, right_y, right_z, left_y, left_z)
        return {k: np.asarray(out[k], dtype=float) for k in ("L1", "L2", "psi", "d")}
    return _solve(u1, v1, u2, v2, fx, cx, cy, right_y, right_z, left_y, left_z)


# --- the scene ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Wall:
    """A vertical plane: points p (north, east) with n . p = offset_m, n at heading normal_deg.

    The vehicle is on the side n . p < offset_m; n points from the vehicle into the wall, so
    a vehicle with heading normal_deg faces the wall squarely (psi_hat = 90 deg).
    """

    normal_deg: float = 0.0
    offset_m: float = 0.0

    @property
    def normal(self) -> tuple[float, float]:
        a = math.radians(self.normal_deg)
        return (math.cos(a), math.sin(a))

    def distance(self, x, y):
        """Signed distance of (x, y) to the wall, positive on the vehicle's side."""
        n = self.normal
        return self.offset_m - (n[0] * x + n[1] * y)

    def heading_for(self, psi_hat_deg: float) -> float:
        """NED heading (rad) at which the LVS would read psi_hat_deg (noise-free)."""
        return math.radians(self.normal_deg + 90.0 - psi_hat_deg)

    def psi_hat_of(self, heading_rad):
        """Noise-free psi_hat (deg) of a heading: 90 deg minus the heading off the normal."""
        rel = np.degrees(heading_rad) - self.normal_deg
        rel = (rel + 180.0) % 360.0 - 180.0
        return 90.0 - rel


@dataclass(frozen=True)
class LaserSensor:
    """The LVS as a sensor: noise, range limits and dropouts (defaults: lvs/config/default.yaml)."""

    camera_x_m: float = 0.12        # body x of the camera / laser exits (from the vehicle file)
    right_y_m: float = 0.025        # L1 (starboard)
    left_y_m: float = -0.025        # L2 (port)
    laser_z_m: float = 0.030        # both lasers below the camera
    fx_px: float = 945.0            # focal length (1920 x 1080 frame)
    sigma_px: float = 0.1           # centroid noise per coordinate
    min_range_m: float = 0.1
    max_range_m: float = 3.0        # the dots are not seen beyond ~3 m
    max_incidence_deg: float = 70.0
    psi_min_deg: float = 20.0       # LVS plausibility window on the measured psi_hat
    psi_max_deg: float = 160.0
    dropout: float = 0.0            # probability that a frame has a dot missing
    # The LVS tool's own trust policy, applied by its own code (lvs.control.trust): None = off
    # (raw geometry); "invalidate" = LVS_NO_WALL when sigma_psi > max_sigma_psi_deg or
    # sigma_d > max_sigma_d_m; "neutral" (default, as the lvs tool's default config) = an
    # untrusted angle sends LVS_D_ONLY, psi_hat = 90 and d_hat = (L1 + L2) / 2 instead (untrusted_distance
    # "safe": min(L1, L2) times the worst-case sin(psi) over psi_hat +- untrusted_psi_sigmas
    # sigma_psi within psi_min_deg..psi_max_deg; untrusted_angle "bound": the end of that
    # interval nearest 90 deg).
    # The thresholds default to lvs/config/default.yaml's (control section; a test checks).
    # sigma_psi, sigma_d: first-order propagation of sigma_px (no angle prior) -- the sensor
    # model is the simulation's, the decision taken on it is lvs's.
    lvs_policy: str | None = "neutral"
    max_sigma_psi_deg: float = 2.0
    max_sigma_d_m: float = 0.05
    untrusted_distance: str = "axial"   # neutral, psi untrusted: "axial" or "safe" (lvs config)
    untrusted_angle: str = "neutral"    # neutral, psi untrusted: "neutral" (90) or "bound"
    untrusted_psi_sigmas: float = 3.0   # the psi interval of "safe" / "bound", in sigma_psi
    # The outlier gate on (d, psi) of the trust policy (lvs.track.Gate, lvs config "tracking"):
    # a frame that jumps against the run's track is not trusted until the next frame confirms it.
    step_gate: bool = True
    step_gate_sigma: float = 3.0
    d_step_m: float = 0.035
    axis_step_m: float = 0.06
    psi_step_deg: float = 9.0
    d_rate_m: float = 0.2
    axis_rate_m: float = 0.45
    psi_rate_deg: float = 11.0
    max_gap_frames: int = 10

    @property
    def d_h(self) -> float:
        return self.right_y_m - self.left_y_m

    def ranges(self, x, y, psi, wall: Wall):
        """Noise-free ranges (L1, L2) of the two lasers and the cosine of the incidence angle."""
        n0, n1 = wall.normal
        c, s = np.cos(psi), np.sin(psi)
        cos_inc = n0 * c + n1 * s                      # laser direction . wall normal
        out = []
        for yl in (self.right_y_m, self.left_y_m):
            px = x + self.camera_x_m * c - yl * s
            py = y + self.camera_x_m * s + yl * c
            gap = wall.offset_m - (n0 * px + n1 * py)
            with np.errstate(divide="ignore", invalid="ignore"):
                out.append(np.where(cos_inc > 1e-9, gap / cos_inc, np.inf))
        return out[0], out[1], cos_inc

    def true_distance(self, x, y, psi, wall: Wall):
        """Perpendicular distance of the laser midpoint (camera) to the wall."""
        return wall.distance(x + self.camera_x_m * np.cos(psi), y + self.camera_x_m * np.sin(psi))

    def new_gate(self, n: int):
        """The outlier gate of n runs (``lvs.track.Gate``), or None when ``step_gate`` is off."""
        if not self.step_gate or self.lvs_policy is None:
            return None
        from lvs.track import Gate
        return Gate(n, self.step_gate_sigma, self.d_step_m, self.axis_step_m, self.psi_step_deg, self.max_gap_frames,
                    self.d_rate_m, self.axis_rate_m, self.psi_rate_deg)

    def measure(self, x, y, psi, wall: Wall, noise, drop, sigma_px=None, dropout=None, outlier_px=None,
                gate=None):
        """One LVS frame for arrays of vehicle poses.

        ``noise`` (n, 4) standard normals for (u1, v1, u2, v2), ``drop`` (n,) uniforms in
        [0, 1); ``sigma_px``/``dropout`` optional per-run arrays overriding the sensor's;
        ``outlier_px`` (n, 4) optional centroid displacements (outlier frames, stress campaign);
        ``gate``: the runs' outlier gate (:meth:`new_gate`, one call per frame in order).
        Returns ``d_hat``, ``psi_hat`` (NaN where not usable), ``status`` (uint8 lvs_status:
        LVS_NO_FRAME for a dropped frame, LVS_NO_WALL, LVS_D_ONLY, LVS_D_PSI) and the true L1, L2.
        """
        sig = self.sigma_px if sigma_px is None else np.asarray(sigma_px)
        pdrop = self.dropout if dropout is None else np.asarray(dropout)
        L1, L2, cos_inc = self.ranges(x, y, psi, wall)
        cos_max = math.cos(math.radians(self.max_incidence_deg))
        arrived = drop >= pdrop
        seen = (cos_inc >= cos_max) & arrived
        for L in (L1, L2):
            seen &= (L >= self.min_range_m) & (L <= self.max_range_m)
        # image the dots (where a range is not finite, use a placeholder; they are invalid)
        L1s = np.where(seen, L1, 1.0)
        L2s = np.where(seen, L2, 1.0)
        f = self.fx_px
        u1 = f * self.right_y_m / L1s + sig * noise[:, 0]
        v1 = f * self.laser_z_m / L1s + sig * noise[:, 1]
        u2 = f * self.left_y_m / L2s + sig * noise[:, 2]
        v2 = f * self.laser_z_m / L2s + sig * noise[:, 3]
        if outlier_px is not None:
            u1, v1 = u1 + outlier_px[:, 0], v1 + outlier_px[:, 1]
            u2, v2 = u2 + outlier_px[:, 2], v2 + outlier_px[:, 3]
        out = solve_centroids(u1, v1, u2, v2, f, 0.0, 0.0, self.right_y_m, self.laser_z_m,
                              self.left_y_m, self.laser_z_m)
        with np.errstate(invalid="ignore"):
            # what the LVS itself rejects: measured ranges and angle outside its limits
            plausible = ((out["L1"] >= self.min_range_m) & (out["L1"] <= self.max_range_m)
                         & (out["L2"] >= self.min_range_m) & (out["L2"] <= self.max_range_m)
                         & (out["psi"] >= self.psi_min_deg) & (out["psi"] <= self.psi_max_deg))
        valid = seen & plausible & np.isfinite(out["d"]) & np.isfinite(out["psi"])
        d_est, psi_est = out["d"], out["psi"]
        psi_ok = np.ones(np.shape(valid), dtype=bool)
        if self.lvs_policy is not None:
            d_est, psi_est, st = self._policy(out, sig)
            trusted = st >= LVS_D_ONLY
            psi_ok = st == LVS_D_PSI
            if gate is not None:
                f = self.fields(out, sig)
                confirmed, _ = gate.update(valid, f["d"], f["d_axis"], f["psi"], f["sigma_d"], f["sigma_d_axis"],
                                           f["sigma_psi"])
                # a frame with no track yet: its distance is sent, its angle is not (90 deg)
                psi_est = np.where(gate.fresh, 90.0, psi_est)
                psi_ok = psi_ok & ~gate.fresh
                trusted = trusted & (confirmed | gate.fresh)
            valid &= trusted
        d_hat = np.where(valid, d_est, np.nan)
        psi_hat = np.where(valid, psi_est, np.nan)
        status = np.where(valid, np.where(psi_ok, LVS_D_PSI, LVS_D_ONLY),
                          np.where(arrived, LVS_NO_WALL, LVS_NO_FRAME)).astype(np.uint8)
        return d_hat, psi_hat, status, L1, L2

    def fields(self, out, sig) -> dict:
        """The LVS record fields of frames (arrays): L1, L2, d, psi and the sensor model's sigmas.

        ``sigma_psi`` (deg), ``sigma_d`` and ``sigma_d_axis`` (m) are the first-order
        propagation of ``sig`` px per centroid coordinate (no angle prior); ``d_axis`` is
        (L1 + L2) / 2. Keys as in ``lvs.measure.Measurement``.
        """
        L1, L2 = out["L1"], out["L2"]
        k1 = self.fx_px * math.hypot(self.right_y_m, self.laser_z_m)
        k2 = self.fx_px * math.hypot(self.left_y_m, self.laser_z_m)
        s_delta = sig * np.sqrt((L1 * L1 / k1) ** 2 + (L2 * L2 / k2) ** 2)
        delta = L1 - L2
        dh = self.d_h
        s_psi = dh * s_delta / (dh * dh + delta * delta)            # rad
        psi = np.radians(out["psi"])
        mid = 0.5 * (L1 + L2)
        s_mid = 0.5 * s_delta
        var_sin = (np.cos(psi) * s_psi) ** 2 + 0.5 * (np.sin(psi) * s_psi ** 2) ** 2
        s_d = np.sqrt(mid * mid * var_sin + np.sin(psi) ** 2 * s_mid ** 2)
        return {"L1": L1, "L2": L2, "d": out["d"], "sigma_d": s_d, "psi": out["psi"],
                "sigma_psi": np.degrees(s_psi), "d_axis": mid, "sigma_d_axis": s_mid}

    def _policy(self, out, sig):
        """The LVS control policy on one frame (see the ``lvs_policy`` field): lvs.control.trust."""
        if self.lvs_policy not in ("invalidate", "neutral"):
            raise ValueError("lvs_policy must be None, 'invalidate' or 'neutral'")
        from types import SimpleNamespace

        from lvs import control
        f = self.fields(out, sig)
        ctl = SimpleNamespace(max_sigma_psi_deg=self.max_sigma_psi_deg, max_sigma_d_m=self.max_sigma_d_m,
                              psi_policy=self.lvs_policy, untrusted_psi_sigmas=self.untrusted_psi_sigmas,
                              untrusted_distance=self.untrusted_distance, untrusted_angle=self.untrusted_angle)
        ok = np.ones(np.shape(f["L1"]), dtype=bool)
        return control.trust(ok, f["d"], f["sigma_d"], f["psi"], f["sigma_psi"], f["d_axis"], f["sigma_d_axis"],
                             f["L1"], f["L2"], ctl, (self.psi_min_deg, self.psi_max_deg))

    def with_(self, **kw) -> "LaserSensor":
        from dataclasses import replace
        return replace(self, **kw)


@dataclass(frozen=True)
class DepthSensor:
    """Pressure depth sensor: depth + Gaussian noise (MS5803-14BA class: ~2-5 mm)."""

    sigma_m: float = 0.005

    def measure(self, z, noise):
        return z + self.sigma_m * noise
