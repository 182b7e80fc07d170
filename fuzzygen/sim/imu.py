"""The IMU heading the control step gets (``fz_input_t.heading_deg``).

The OpenROV's IMU (the board that also carries the depth sensor) reports the heading: the
simulated one is the true heading plus a constant bias drawn per run, a slow drift and white
noise, in degrees clockwise seen from above (the simulation's heading), wrapped to [0, 360).
The draws come from ``SeedSequence([seed, 0x1A0])``, so the other noise of a seed is unchanged.
With ``enabled: false`` the step gets no valid heading (no heading hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuSensor:
    """Heading = true + bias U(-bias_deg, bias_deg) + drift_deg_s * t + N(0, sigma_deg)."""

    enabled: bool = True
    sigma_deg: float = 0.3       # white heading noise (a fused AHRS heading: a few tenths of a degree)
    bias_deg: float = 5.0        # constant offset bound (magnetic disturbance, mounting)
    drift_deg_s: float = 0.02    # slow drift of the fused heading

    def draws(self, seeds, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-run (bias (n,), noise (n, K)) from each run's seed."""
        bias = np.empty(len(seeds))
        noise = np.empty((len(seeds), n_steps))
        for i, s in enumerate(seeds):
            rng = np.random.default_rng(np.random.SeedSequence([int(s), 0x1A0]))
            bias[i] = rng.uniform(-1.0, 1.0) * self.bias_deg
            noise[i] = rng.standard_normal(n_steps)
        return bias, noise

    def measure(self, heading_rad, t: float, bias, noise):
        """The heading in degrees for the step, or NaN everywhere when the IMU is disabled."""
        h = np.degrees(np.asarray(heading_rad, dtype=float))
        if not self.enabled:
            return np.full(h.shape, np.nan)
        return (h + bias + self.drift_deg_s * t + self.sigma_deg * noise) % 360.0


__all__ = ["ImuSensor"]
