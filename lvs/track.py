"""Tracking of the two laser ranges over a sequence of frames.

A wall does not jump: between two frames each laser's range changes by
little.  :class:`Tracker` predicts both ranges from the last accepted
frames (constant rate from the last two, or constant from one), and tests
each new ``ok`` frame against the prediction: the innovation
``(L_i - L_pred,i) / sqrt(sigma_i^2 + sigma_pred,i^2 + (q L_pred,i)^2 gap)``
(``q`` the relative change allowed per frame, ``gap`` the frames since the
last accepted one).  Its largest absolute value over the two lasers is
recorded (``innovation``); above ``tracking.gate_sigma`` the frame is not
passed on as valid but gets status ``jump``.  A new wall (the vehicle turned,
or the track was wrong) is accepted once ``reacquire_frames`` consecutive
jumping frames agree with each other; after ``max_gap_frames`` frames
without an accepted one the track is dropped and the next ok frame starts a
new one.
"""

from __future__ import annotations

import math

from . import status as st


class Tracker:
    """Innovation gate over the ``ok`` frames of one sequence.

    Parameters
    ----------
    tracking : lvs.config.Tracking
    """

    def __init__(self, tracking):
        self.cfg = tracking
        self.hist = []          # accepted (frame, L1, L2, s1, s2), last two
        self.pending = []       # consecutive jumping frames
        self.last_frame = None

    def _predict(self, frame):
        (f1, a1, b1, sa1, sb1) = self.hist[-1]
        if len(self.hist) >= 2:
            (f0, a0, b0, sa0, sb0) = self.hist[-2]
            k = (frame - f1) / max(f1 - f0, 1)
            pa, pb = a1 + k * (a1 - a0), b1 + k * (b1 - b0)
            spa = math.hypot(sa1 * (1 + k), sa0 * k)
            spb = math.hypot(sb1 * (1 + k), sb0 * k)
        else:
            pa, pb, spa, spb = a1, b1, sa1, sb1
        return pa, pb, spa, spb, frame - f1

    def _innovation(self, m, pred):
        pa, pb, spa, spb, gap = pred
        q = float(self.cfg.max_step_fraction)
        g = max(gap, 1)
        na = (m.L1 - pa) / math.sqrt(m.sigma_L1 ** 2 + spa ** 2 + (q * pa) ** 2 * g)
        nb = (m.L2 - pb) / math.sqrt(m.sigma_L2 ** 2 + spb ** 2 + (q * pb) ** 2 * g)
        return max(abs(na), abs(nb))

    def update(self, m, index=None):
        """Gate one measurement in place (frame order); return it.

        *index* is the frame's position in the sequence (default
        ``m.frame``).

        Sets ``m.extra["innovation"]`` on every ``ok`` frame tested against a
        track, and turns a frame that jumps against the track into ``jump``.
        """
        if not self.cfg.enabled or m.status != st.OK:
            return m
        frame = m.frame if index is None else int(index)
        rec = (frame, m.L1, m.L2, m.sigma_L1, m.sigma_L2)
        if self.hist and frame - self.hist[-1][0] > int(self.cfg.max_gap_frames):
            self.hist, self.pending = [], []
        if not self.hist:
            self.hist = [rec]
            return m
        nu = self._innovation(m, self._predict(frame))
        m.extra["innovation"] = nu
        if nu <= float(self.cfg.gate_sigma):
            self.hist = (self.hist + [rec])[-2:]
            self.pending = []
            return m
        # against the track: accepted only when the last jumping frames agree
        # with each other (a new wall), else flagged
        if self.pending:
            prev = self.pending[-1]
            saved = self.hist
            self.hist = [prev]
            agree = self._innovation(m, self._predict(frame)) <= float(self.cfg.gate_sigma)
            self.hist = saved
            if not agree:
                self.pending = []
        self.pending.append(rec)
        if len(self.pending) >= int(self.cfg.reacquire_frames):
            self.hist = self.pending[-2:]
            self.pending = []
            m.extra["innovation"] = nu
            return m
        m.status = st.JUMP
        m.message = (f"ranges {m.L1:.3f} / {m.L2:.3f} m jump against the track "
                     f"(innovation {nu:.1f} sigma, gate {float(self.cfg.gate_sigma):g}); "
                     "not passed on until confirmed")
        return m


class Gate:
    """Innovation gate on the controller's inputs (d, psi) for ``n`` independent sequences.

    The trust policy's outlier stage: a frame is passed on to the step (``trusted``) only when
    its distance and angle agree with the recent track, or when the next frame confirms it.
    Used by :class:`Tracker` (``lvs measure``, n = 1) and by the simulation's sensor model
    (``fuzzygen.sim.sensors.LaserSensor``, one sequence per run), vectorised over the runs.

    Each sequence is in one of three states (README "Trust policy"):

    * ``NONE`` -- no track. A usable frame becomes the *candidate* and is not trusted
      (``fresh``).
    * ``CANDIDATE`` (no track yet) -- a usable frame that agrees with the candidate starts the
      track from both and is trusted; one that does not replaces the candidate.
    * ``TRACK`` -- predicted from the last two accepted frames (constant rate; constant from
      one), each usable frame is tested: the innovation of channel x (d in m, psi in deg) is
      ``|x - x_pred| / sqrt(sigma_x^2 + sigma_pred^2 + (step_x g^2)^2)`` (``g`` frames since
      the last accepted one, ``step_x`` the change of rate allowed per frame), the largest of
      the three is recorded (d_axis, whose sigma stays small where psi is not resolved, is
      what catches one moved dot at long range). Within ``gate_sigma`` the frame is accepted and trusted. Beyond it
      the frame is not trusted; it becomes the candidate, and the next frame that agrees with
      the candidate (and not the track) starts a new track from both (a new wall). After
      ``max_gap_frames`` frames without an accepted one the track is dropped (``NONE``).

    So a single outlier frame against a track is never trusted. A frame with no track to test
    it against (``NONE`` or ``CANDIDATE`` before it; :attr:`fresh` after :meth:`update`) is not
    trusted either, but the trust policy passes its distance on with psi = 90 deg (a wall first
    seen close must not wait a frame to be braked for; its angle waits for confirmation).

    Parameters
    ----------
    n : int
        Number of sequences.
    gate_sigma, d_step_m, psi_step_deg : float
    max_gap_frames : int
    """

    NONE, CANDIDATE, TRACK = 0, 1, 2

    def __init__(self, n, gate_sigma=3.0, d_step_m=0.035, axis_step_m=0.06, psi_step_deg=9.0, max_gap_frames=10,
                 d_rate_m=0.2, axis_rate_m=0.45, psi_rate_deg=11.0):
        import numpy as np

        self.n = int(n)
        self.gate = float(gate_sigma)
        self.step = np.array([float(d_step_m), float(axis_step_m), float(psi_step_deg)])
        self.rate = np.array([float(d_rate_m), float(axis_rate_m), float(psi_rate_deg)])
        self.max_gap = int(max_gap_frames)
        nan = np.full((self.n, 3), np.nan)
        self.x1, self.s1, self.x0, self.s0 = nan.copy(), nan.copy(), nan.copy(), nan.copy()
        self.f1 = np.full(self.n, -10 ** 9)
        self.f0 = np.full(self.n, -10 ** 9)
        self.cx, self.cs = nan.copy(), nan.copy()
        self.cf = np.full(self.n, -10 ** 9)
        self.state = np.zeros(self.n, dtype=np.int8)
        self.fresh = np.zeros(self.n, dtype=bool)
        self.frame = -1

    @classmethod
    def from_config(cls, n, tracking):
        """A gate with the ``tracking`` section's parameters (``lvs.config.Tracking``)."""
        return cls(n, tracking.step_gate_sigma, tracking.d_step_m, tracking.axis_step_m, tracking.psi_step_deg,
                   tracking.max_gap_frames, tracking.d_rate_m, tracking.axis_rate_m, tracking.psi_rate_deg)

    @staticmethod
    def _axis_slope(x):
        """|d(d_axis)/d(psi)| per radian at the (d, ., psi) rows of ``x`` (0 where unknown)."""
        import numpy as np

        with np.errstate(invalid="ignore"):
            r = np.radians(x[:, 2])
            sin = np.maximum(np.abs(np.sin(r)), 0.1)
            slope = np.abs(x[:, 0] * np.cos(r)) / (sin * sin)
        return np.where(np.isfinite(slope), slope, 0.0)

    def _innov(self, x, s, px, ps, allow):
        import numpy as np

        with np.errstate(invalid="ignore", divide="ignore"):
            excess = np.maximum(np.abs(x - px) - allow, 0.0)
            # within the allowance: 0 (also for noise-free values, sigma 0)
            nu = np.where(excess > 0, excess / np.sqrt(s * s + ps * ps), 0.0)
        return np.max(np.where(np.isfinite(nu), nu, np.inf), axis=1)

    def update(self, ok, d, d_axis, psi, sigma_d, sigma_d_axis, sigma_psi, frame=None):
        """Gate one frame of every sequence; return ``(trusted, innovation)`` (arrays of n).

        ``ok``: the frame is usable (both dots, within the limits); ``d``, ``d_axis`` (m) and
        ``psi`` (deg) with their sigmas: scalars or arrays of n; ``frame``: its index
        (default: one more than the last call's). A frame that is not ok leaves the state as
        it is (the gap grows) and is not trusted; ``innovation`` is NaN where not tested.
        """
        import numpy as np

        self.frame = self.frame + 1 if frame is None else int(frame)
        f = self.frame
        col = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (self.n,))  # noqa: E731
        x = np.stack([col(d), col(d_axis), col(psi)], axis=1)
        s = np.stack([col(sigma_d), col(sigma_d_axis), col(sigma_psi)], axis=1)
        ok = np.broadcast_to(np.asarray(ok, dtype=bool), (self.n,)) & np.all(np.isfinite(x) & np.isfinite(s), axis=1)
        # a track (or candidate) older than max_gap frames is dropped
        stale = (self.state == self.TRACK) & (f - self.f1 > self.max_gap)
        self.state = np.where(stale, self.NONE, self.state)
        old_c = np.isfinite(self.cx[:, 0]) & (f - self.cf > self.max_gap)
        self.cx[old_c] = np.nan
        self.state = np.where((self.state == self.CANDIDATE) & old_c, self.NONE, self.state)
        # the track's prediction
        two = np.isfinite(self.x0[:, 0])[:, None]
        k = ((f - self.f1) / np.maximum(self.f1 - self.f0, 1))[:, None]
        px = np.where(two, self.x1 + k * (self.x1 - self.x0), self.x1)
        ps = np.where(two, np.hypot(self.s1 * (1 + k), self.s0 * k), self.s1)
        g_t = (f - self.f1).astype(float)[:, None]
        g_c = (f - self.cf).astype(float)[:, None]
        # against the track: the change of rate allowed over g frames (step g^2); against a lone
        # candidate (no rate known): the rate allowed (rate g)
        allow_t = np.where(two, self.step * g_t * g_t, self.rate * g_t)
        allow_c = self.rate * g_c
        # d_axis = d / sin(psi) follows psi: a change of psi within its allowance moves it by up
        # to |d cos(psi) / sin(psi)^2| per radian (0 at a perpendicular wall, where d_axis is
        # what catches one moved dot; about 1.5 d at psi = 140 deg)
        allow_t = allow_t.copy()
        allow_c = allow_c.copy()
        allow_t[:, 1] += self._axis_slope(px) * np.radians(allow_t[:, 2])
        allow_c[:, 1] += self._axis_slope(self.cx) * np.radians(allow_c[:, 2])
        nu_t = self._innov(x, s, px, ps, allow_t)
        nu_c = self._innov(x, s, self.cx, self.cs, allow_c)
        track = self.state == self.TRACK
        has_c = np.isfinite(self.cx[:, 0])
        accept = ok & track & (nu_t <= self.gate)
        restart = ok & ~accept & has_c & (nu_c <= self.gate)        # confirmed candidate: a new track
        become_c = ok & ~accept & ~restart
        trusted = accept | restart
        # accepted frames shift the history; a restart starts it from the candidate
        a, r = accept[:, None], restart[:, None]
        self.x0 = np.where(a, self.x1, np.where(r, self.cx, self.x0))
        self.s0 = np.where(a, self.s1, np.where(r, self.cs, self.s0))
        self.f0 = np.where(accept, self.f1, np.where(restart, self.cf, self.f0))
        self.x1 = np.where(a | r, x, self.x1)
        self.s1 = np.where(a | r, s, self.s1)
        self.f1 = np.where(trusted, f, self.f1)
        self.cx = np.where(trusted[:, None], np.nan, np.where(become_c[:, None], x, self.cx))
        self.cs = np.where(trusted[:, None], np.nan, np.where(become_c[:, None], s, self.cs))
        self.cf = np.where(become_c, f, self.cf)
        self.state = np.where(trusted, self.TRACK, np.where(become_c & ~track, self.CANDIDATE, self.state))
        innovation = np.where(ok & track, nu_t, np.where(ok & has_c, nu_c, np.nan))
        # a usable frame with no track to test it against (the first sighting, or the first
        # after max_gap_frames lost ones): its distance is passed on, its angle not (fresh)
        self.fresh = become_c & ~track
        return trusted, innovation
