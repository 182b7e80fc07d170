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
