"""The simulated LVS and depth sensor: geometry, conventions, noise, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzygen.sim import sensors
from fuzzygen.sim.sensors import LaserSensor, Wall


def _pose(wall: Wall, sensor: LaserSensor, d: float, psi_hat: float, lateral: float = 0.0):
    """CG position and heading whose camera is d from the wall at orientation psi_hat."""
    h = wall.heading_for(psi_hat)
    n0, n1 = wall.normal
    cam = (wall.offset_m * n0 - d * n0 - lateral * n1, wall.offset_m * n1 - d * n1 + lateral * n0)
    return (np.array([cam[0] - sensor.camera_x_m * math.cos(h)]),
            np.array([cam[1] - sensor.camera_x_m * math.sin(h)]), np.array([h]))


def _measure(sensor, wall, x, y, psi, n=1, seed=0):
    rng = np.random.default_rng(seed)
    return sensor.measure(np.repeat(x, n), np.repeat(y, n), np.repeat(psi, n), wall,
                          rng.standard_normal((n, 4)), rng.random(n))


@pytest.mark.parametrize("normal_deg", [0.0, 37.0, -120.0])
@pytest.mark.parametrize("psi_hat", [45.0, 80.0, 90.0, 100.0, 135.0])
def test_noise_free_measurement_is_the_true_geometry(normal_deg, psi_hat):
    wall = Wall(normal_deg=normal_deg, offset_m=1.3)
    s = LaserSensor(sigma_px=0.0)
    x, y, h = _pose(wall, s, 0.8, psi_hat, lateral=0.4)
    d_hat, p_hat, valid, L1, L2 = _measure(s, wall, x, y, h)
    valid = valid >= 2   # lvs_status: d_hat usable
    assert valid[0]
    assert d_hat[0] == pytest.approx(0.8, abs=1e-9)
    assert p_hat[0] == pytest.approx(psi_hat, abs=1e-7)
    assert s.true_distance(x, y, h, wall)[0] == pytest.approx(0.8, abs=1e-12)
    assert wall.psi_hat_of(h)[0] == pytest.approx(psi_hat, abs=1e-9)
    # convention: nose turned to port (psi_hat > 90) -> the right (starboard) laser L1 is shorter
    if psi_hat > 90:
        assert L1[0] < L2[0]
    elif psi_hat < 90:
        assert L1[0] > L2[0]


def test_formulas_match_the_lvs_package_when_present():
    geometry = sensors._LVS
    if geometry is None:
        pytest.skip("lvs/geometry.py not present: the sensor uses its local copy of the formulas")
    rng = np.random.default_rng(1)
    L1, L2 = rng.uniform(0.2, 3.0, 200), rng.uniform(0.2, 3.0, 200)
    psi = np.degrees(geometry.psi_from_ranges(L1, L2, 0.05))
    # the local fallback and the package agree on the same centroids
    f, y, z = 945.0, 0.025, 0.03
    loc = sensors._solve(f * y / L1, f * z / L1, -f * y / L2, f * z / L2, f, 0.0, 0.0, y, z, -y, z)
    assert np.allclose(loc["psi"], psi, atol=1e-9)
    assert np.allclose(loc["d"], 0.5 * (L1 + L2) * np.sin(np.radians(psi)), atol=1e-12)


def test_range_noise_grows_with_the_square_of_the_range():
    # sigma_L = L^2 sigma_px / (fx |(y, z)|): the triangulation law of the LVS
    wall = Wall()
    s = LaserSensor(sigma_px=0.2)
    k = s.fx_px * math.hypot(s.right_y_m, s.laser_z_m)
    for d in (0.5, 1.5):
        x, y, h = _pose(wall, s, d, 90.0)
        n = 20000
        _, _, valid, _, _ = _measure(s, wall, x, y, h, n=n, seed=3)
        valid = valid >= 2   # lvs_status: d_hat usable
        rng = np.random.default_rng(3)
        noise = rng.standard_normal((n, 4))
        out = sensors.solve_centroids(s.fx_px * s.right_y_m / d + s.sigma_px * noise[:, 0],
                                      s.fx_px * s.laser_z_m / d + s.sigma_px * noise[:, 1],
                                      s.fx_px * s.left_y_m / d + s.sigma_px * noise[:, 2],
                                      s.fx_px * s.laser_z_m / d + s.sigma_px * noise[:, 3],
                                      s.fx_px, 0.0, 0.0, s.right_y_m, s.laser_z_m, s.left_y_m, s.laser_z_m)
        # the standard deviation of a 20000-sample estimate is good to ~1/sqrt(2n) = 0.5 %
        assert np.std(out["L1"]) == pytest.approx(d * d * s.sigma_px / k, rel=0.03)
        assert valid.mean() > 0.99


def test_limits_and_dropouts_invalidate():
    wall = Wall()
    s = LaserSensor(sigma_px=0.0)
    x, y, h = _pose(wall, s, 3.2, 90.0)             # beyond max_range_m
    assert not _measure(s, wall, x, y, h)[2][0] >= 2
    x, y, h = _pose(wall, s, 0.5, 90.0 + 75.0)      # incidence 75 deg > 70 deg
    assert _measure(s, wall, x, y, h)[2][0] == 1     # the frame arrived, nothing usable: LVS_NO_WALL
    x, y, h = _pose(wall, s, 0.5, 90.0)
    d_hat, p_hat, valid, _, _ = s.with_(dropout=1.0).measure(x, y, h, wall, np.zeros((1, 4)), np.array([0.5]))
    assert valid[0] == 0 and np.isnan(d_hat[0]) and np.isnan(p_hat[0])   # a dropped frame: LVS_NO_FRAME
    # facing away from the wall
    x, y, h = _pose(wall, s, 0.5, 90.0)
    assert not s.measure(x, y, h + math.pi, wall, np.zeros((1, 4)), np.ones(1))[2][0] >= 2


def test_lvs_policy_invalidates_far_noisy_angles():
    wall = Wall()
    base = LaserSensor(sigma_px=0.1)
    # first-order sigma_psi = d_H sigma_delta / (d_H^2 + delta^2), sigma_delta = sqrt(2) L^2 sigma / k
    k = base.fx_px * math.hypot(base.right_y_m, base.laser_z_m)
    l_max = math.sqrt(math.radians(2.0) * base.d_h * k / (math.sqrt(2) * base.sigma_px))
    s = base.with_(lvs_policy="invalidate", sigma_px=0.0)     # noise-free values, the policy's sigma
    near, far = 0.95 * l_max, 1.05 * l_max
    for d, expect in ((near, True), (far, False)):
        x, y, h = _pose(wall, s, d, 90.0)
        v = s.measure(x, y, h, wall, np.zeros((1, 4)), np.ones(1), sigma_px=np.array([0.1]))[2][0] >= 2
        assert v == expect, d
    s = s.with_(lvs_policy="neutral")
    x, y, h = _pose(wall, s, far, 100.0)
    d_hat, p_hat, valid, L1, L2 = s.measure(x, y, h, wall, np.zeros((1, 4)), np.ones(1), sigma_px=np.array([0.1]))
    valid = valid >= 2   # lvs_status: d_hat usable
    assert valid[0] and p_hat[0] == 90.0 and d_hat[0] == pytest.approx(0.5 * (L1[0] + L2[0]), rel=1e-9)


def test_lvs_policy_is_the_lvs_tools_own(monkeypatch):
    """The simulation takes its trust decision with lvs.control.trust, with lvs's default thresholds."""
    from lvs import control
    from lvs.config import load_config

    ctl = load_config().control
    s = LaserSensor()
    keys = ("max_sigma_psi_deg", "max_sigma_d_m", "untrusted_distance", "untrusted_angle", "untrusted_psi_sigmas")
    assert [getattr(s, k) for k in keys] == [getattr(ctl, k) for k in keys]
    assert s.lvs_policy == ctl.psi_policy
    lim = load_config().limits
    assert (s.psi_min_deg, s.psi_max_deg) == (lim.psi_min_deg, lim.psi_max_deg)
    calls = []
    real = control.trust

    def spy(*a, **kw):
        calls.append(a)
        return real(*a, **kw)

    monkeypatch.setattr(control, "trust", spy)
    wall = Wall()
    x, y, h = _pose(wall, s, 0.8, 95.0)
    _measure(s, wall, x, y, h, n=7)
    assert len(calls) == 1 and np.shape(calls[0][1]) == (7,)       # one vectorised call per frame


def test_lvs_policy_matches_to_step_inputs_frame_by_frame():
    """The sensor's (d_hat, psi_hat, valid) are what lvs.control.to_step_inputs gives on the same numbers."""
    from lvs import control
    from lvs.config import load_config

    cfg = load_config()
    s = LaserSensor(sigma_px=0.2)
    wall = Wall()
    rng = np.random.default_rng(5)
    n = 400
    d = rng.uniform(0.3, 2.5, n)
    ph = rng.uniform(30.0, 150.0, n)
    poses = [_pose(wall, s, a, b) for a, b in zip(d, ph)]
    x, y, h = (np.concatenate([p[i] for p in poses]) for i in range(3))
    noise = rng.standard_normal((n, 4))
    d_hat, p_hat, valid, _, _ = s.measure(x, y, h, wall, noise, np.ones(n))
    raw = s.with_(lvs_policy=None).measure(x, y, h, wall, noise, np.ones(n))
    # valid: the lvs_status of each frame (every frame arrived: no LVS_NO_FRAME)
    assert set(np.unique(valid)) == {1, 2, 3} and np.all((valid == 2) == ((p_hat == 90.0) & (valid >= 2)))
    # each frame as an lvs record (status ok) of the sensor model's fields, through the scalar path
    out = sensors.solve_centroids(*_centroids(s, x, y, h, wall, noise), s.fx_px, 0.0, 0.0, s.right_y_m,
                                  s.laser_z_m, s.left_y_m, s.laser_z_m)
    f = s.fields(out, s.sigma_px)
    checked = 0
    for i in np.flatnonzero(raw[2] >= 2):
        rec = {"status": "ok", **{k: float(v[i]) for k, v in f.items()}}
        inp = control.to_step_inputs(rec, cfg)
        assert inp["lvs_status"] == int(valid[i]), i
        if valid[i] >= 2:
            assert inp["d_hat_m"] == d_hat[i] and inp["psi_hat_deg"] == p_hat[i], i
        checked += 1
    assert checked > 300


def _centroids(s, x, y, h, wall, noise):
    L1, L2, _ = s.ranges(x, y, h, wall)
    f, sig = s.fx_px, s.sigma_px
    return (f * s.right_y_m / L1 + sig * noise[:, 0], f * s.laser_z_m / L1 + sig * noise[:, 1],
            f * s.left_y_m / L2 + sig * noise[:, 2], f * s.laser_z_m / L2 + sig * noise[:, 3])


def test_sensor_gate_holds_back_one_moved_dot():
    """The simulated LVS with its outlier gate: a frame with one dot moved 5 px is not valid."""
    from lvs.config import load_config

    trk = load_config().tracking
    s = LaserSensor(sigma_px=0.1)
    keys = ("step_gate", "step_gate_sigma", "d_step_m", "axis_step_m", "psi_step_deg", "max_gap_frames",
            "d_rate_m", "axis_rate_m", "psi_rate_deg")
    assert [getattr(s, k) for k in keys] == [getattr(trk, k) for k in keys]
    wall = Wall()
    rng = np.random.default_rng(4)
    n = 50
    gate = s.new_gate(n)
    x, y, h = _pose(wall, s, 0.6, 95.0)
    X, Y, H = (np.repeat(v, n) for v in (x, y, h))
    for k in range(12):
        moved = np.zeros((n, 4))
        if k == 6:
            # along the right laser's image line (the direction that changes its range), either way
            sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
            r = math.hypot(s.right_y_m, s.laser_z_m)
            moved[:, 0], moved[:, 1] = 5.0 * sign * s.right_y_m / r, 5.0 * sign * s.laser_z_m / r
        d_hat, p_hat, valid, _, _ = s.measure(X, Y, H, wall, rng.standard_normal((n, 4)), np.ones(n),
                                              outlier_px=moved, gate=gate)
        assert np.all((valid == 2) == (p_hat == 90.0))   # psi_hat untrusted: LVS_D_ONLY
        valid = valid >= 2
        raw = s.measure(X, Y, H, wall, rng.standard_normal((n, 4)), np.ones(n), outlier_px=moved)[2] >= 2
        if k == 0:                                     # no track yet: distance sent, angle not
            assert valid.all() and raw.all() and np.all(p_hat == 90.0)
        elif k == 6:
            assert not valid.any() and raw.all()       # plausible alone, held back by the gate
        else:
            assert valid.all(), k
