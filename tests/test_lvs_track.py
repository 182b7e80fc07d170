"""Tracking over a sequence: the innovation gate and the jump status."""

import dataclasses

import pytest

from lvs import status as st
from lvs.config import Tracking
from lvs.measure import Measurement
from lvs.track import Tracker


def _m(i, L1, L2, s=0.002):
    return Measurement(frame=i, status=st.OK, L1=L1, L2=L2, sigma_L1=s, sigma_L2=s)


def test_smooth_approach_passes_and_records_the_innovation():
    tr = Tracker(Tracking())
    out = [tr.update(_m(i, 1.0 - 0.01 * i, 1.02 - 0.01 * i)) for i in range(20)]
    assert all(m.status == st.OK for m in out)
    assert all("innovation" in m.extra for m in out[1:])
    assert max(m.extra["innovation"] for m in out[2:]) < 1e-6   # constant rate predicted


def test_a_lone_jump_is_flagged_and_not_valid():
    tr = Tracker(Tracking())
    seq = [_m(i, 1.0, 1.0) for i in range(5)] + [_m(5, 0.12, 0.13)] + [_m(i, 1.0, 1.0) for i in range(6, 9)]
    out = [tr.update(m) for m in seq]
    assert out[5].status == st.JUMP and "jump" in out[5].message
    assert out[5].extra["innovation"] > Tracking().gate_sigma
    assert all(m.status == st.OK for m in out[6:])


def test_a_new_wall_is_accepted_after_agreeing_frames():
    cfg = Tracking()
    tr = Tracker(cfg)
    seq = [_m(i, 2.0, 2.0) for i in range(5)] + [_m(i, 0.6, 0.61) for i in range(5, 10)]
    out = [tr.update(m) for m in seq]
    statuses = [m.status for m in out[5:]]
    assert statuses[:cfg.reacquire_frames - 1] == [st.JUMP] * (cfg.reacquire_frames - 1)
    assert all(s == st.OK for s in statuses[cfg.reacquire_frames - 1:])


def test_a_long_gap_drops_the_track():
    tr = Tracker(Tracking(max_gap_frames=5))
    assert tr.update(_m(0, 2.0, 2.0)).status == st.OK
    assert tr.update(_m(20, 0.5, 0.5)).status == st.OK


def test_disabled_and_non_ok_frames_pass_untouched():
    tr = Tracker(dataclasses.replace(Tracking(), enabled=False))
    tr.update(_m(0, 2.0, 2.0))
    assert tr.update(_m(1, 0.3, 0.3)).status == st.OK
    tr = Tracker(Tracking())
    tr.update(_m(0, 2.0, 2.0))
    bad = Measurement(frame=1, status=st.NO_DOTS)
    assert tr.update(bad).status == st.NO_DOTS


@pytest.mark.parametrize("field,value", [("gate_sigma", -1), ("reacquire_frames", 0)])
def test_bad_tracking_config_is_refused(field, value):
    from lvs.config import load_config
    from lvs.errors import ConfigError
    with pytest.raises(ConfigError, match=field):
        load_config(overrides={"tracking": {field: value}})


# --- the trust policy's outlier gate on (d, d_axis, psi): lvs.track.Gate -------------------------

import math  # noqa: E402

import numpy as np  # noqa: E402

from lvs.track import Gate  # noqa: E402


def _seq(n=30, d0=1.0, rate=-0.02, psi=80.0, sd=0.002, sp=0.7):
    """A smooth approach: d falling by 2 cm per frame, psi constant (values, sigmas)."""
    d = d0 + rate * np.arange(n)
    return d, d / math.sin(math.radians(psi)), np.full(n, psi), sd, sd, sp


def _run(gate, d, da, ps, sd, sda, sp, ok=None, fresh=None):
    out = []
    for k in range(d.size):
        t, nu = gate.update(True if ok is None else ok[k], d[k], da[k], ps[k], sd, sda, sp)
        out.append(bool(t[0]))
        if fresh is not None:
            fresh.append(bool(gate.fresh[0]))
    return np.array(out)


def test_gate_trusts_a_smooth_track_after_its_first_frame():
    fresh = []
    t = _run(Gate(1), *_seq(), fresh=fresh)
    assert not t[0] and t[1:].all()
    assert fresh[0] and not any(fresh[1:])                   # the first: no track to test it against


def test_gate_never_trusts_a_single_outlier():
    d, da, ps, sd, sda, sp = _seq()
    # beyond the allowance (d_step 0.035 m, psi_step 9 deg) plus 3 sigma of the innovation
    for k, (dd, dp) in {10: (0.0, 20.0), 15: (-0.06, 0.0), 20: (0.0, -16.0), 25: (0.08, 0.0)}.items():
        ps = ps.copy()
        d, da = d.copy(), da.copy()
        d[k] += dd
        da[k] += dd
        ps[k] += dp
    t = _run(Gate(1), d, da, ps, sd, sda, sp)
    assert not t[[10, 15, 20, 25]].any()
    assert t[[11, 16, 21, 26]].all() and t[1:10].all()      # the track goes on


def test_gate_accepts_a_new_wall_once_confirmed():
    d, da, ps, sd, sda, sp = _seq()
    d[12:] += 0.5
    da[12:] += 0.5
    t = _run(Gate(1), d, da, ps, sd, sda, sp)
    assert not t[12] and t[13:].all()


def test_gate_drops_a_stale_track_and_waits_for_confirmation():
    d, da, ps, sd, sda, sp = _seq(40)
    ok = np.ones(40, dtype=bool)
    ok[10:22] = False                                         # 12 lost frames > max_gap_frames 10
    g = Gate(1, max_gap_frames=10)
    fresh = []
    t = _run(g, d, da, ps, sd, sda, sp, ok, fresh)
    assert not t[10:23].any() and t[23:].all()
    assert fresh[22] and not any(fresh[1:22]) and not any(fresh[23:])
    ok[10:22], ok[10:15] = True, False                        # 5 lost frames: the track holds
    t = _run(Gate(1, max_gap_frames=10), d, da, ps, sd, sda, sp, ok)
    assert t[15] and t[16:].all()


def test_gate_is_vectorised_over_independent_sequences():
    rng = np.random.default_rng(2)
    n, K = 5, 60
    d = 1.5 - 0.02 * np.arange(K)[None, :] + 0.003 * rng.standard_normal((n, K))
    ps = 90.0 + 3.0 * rng.standard_normal((n, K))
    hit = rng.random((n, K)) < 0.1
    ps = np.where(hit, ps + rng.uniform(-40, 40, (n, K)), ps)
    ok = rng.random((n, K)) > 0.1
    g = Gate(n)
    together = np.array([g.update(ok[:, k], d[:, k], d[:, k], ps[:, k], 0.003, 0.003, 3.0)[0] for k in range(K)]).T
    for i in range(n):
        gi = Gate(1)
        alone = np.array([gi.update(ok[i, k], d[i, k], d[i, k], ps[i, k], 0.003, 0.003, 3.0)[0][0] for k in range(K)])
        assert np.array_equal(together[i], alone)
    assert together.any() and not together[hit].all()


def test_step_gate_config_is_validated():
    from lvs.config import load_config
    from lvs.errors import ConfigError
    assert load_config().tracking.step_gate is True
    for key, value in (("step_gate", "yes"), ("psi_step_deg", 0), ("step_gate_sigma", -1)):
        with pytest.raises(ConfigError, match=key):
            load_config(overrides={"tracking": {key: value}})


def test_gate_trusts_noise_free_values_within_the_allowance():
    d, da, ps, _, _, _ = _seq()
    t = _run(Gate(1), d, da, ps, 0.0, 0.0, 0.0)
    assert not t[0] and t[1:].all()
    ps = ps.copy()
    ps[9] += 10.0                                            # beyond psi_step_deg with sigma 0
    assert not _run(Gate(1), d, da, ps, 0.0, 0.0, 0.0)[9]
