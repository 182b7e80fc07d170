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
