"""Controller inputs and the ``--control`` path through the fuzzygen bindings."""

import json
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from lvs import control
from lvs.cli import main
from lvs.config import load_config
from lvs.measure import Measurer, failed
from lvs.render import render

CFG = load_config()
ROOT = Path(__file__).resolve().parent.parent
CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"


@pytest.fixture(scope="module")
def near():
    return Measurer(CFG).measure(render(distance_m=0.4, psi_deg=100, seed=1).image)


@pytest.fixture(scope="module")
def far():
    return Measurer(CFG).measure(render(distance_m=1.2, psi_deg=90, seed=2).image)


def test_valid_close_measurement(near):
    assert near.sigma_psi < CFG.control.max_sigma_psi_deg
    inp = control.to_step_inputs(near, CFG)
    assert set(inp) == set(control.STEP_KEYS)
    assert inp == {"d_hat_m": near.d, "psi_hat_deg": near.psi, "lvs_status": control.LVS_D_PSI}
    assert type(inp["lvs_status"]) is int


def test_psi_invalid_when_sigma_psi_too_large(far):
    assert far.status == "ok" and far.sigma_psi > CFG.control.max_sigma_psi_deg
    strict = load_config(overrides={"control": {"psi_policy": "invalidate"}})
    inp = control.to_step_inputs(far, strict)
    assert inp["lvs_status"] == control.LVS_NO_WALL and inp["d_hat_m"] == far.d
    v = control.validity(far, CFG)
    assert v == {"d_valid": v["d_valid"], "psi_valid": False, "d_axis_valid": True}


def test_threshold_comes_from_config(far):
    loose = load_config(overrides={"control": {"max_sigma_psi_deg": 90.0, "psi_policy": "invalidate",
                                               "max_sigma_d_m": 1.0}})
    assert control.to_step_inputs(far, loose)["lvs_status"] == control.LVS_D_PSI


def test_neutral_policy_keeps_distance(far):
    cfg = load_config(overrides={"control": {"psi_policy": "neutral"}})
    inp = control.to_step_inputs(far, cfg)
    assert inp == {"d_hat_m": far.d_axis, "psi_hat_deg": 90.0, "lvs_status": control.LVS_D_ONLY}
    assert CFG.control.psi_policy == "neutral", "the shipped default (matches the simulation's)"
    assert control.to_step_inputs(far, CFG) == inp


def test_failed_measurement_gives_safe_numbers():
    inp = control.to_step_inputs(failed("no_dots", "none"), CFG)
    assert inp == {"d_hat_m": 0.0, "psi_hat_deg": 90.0, "lvs_status": control.LVS_NO_WALL}


def test_record_dict_is_accepted(near):
    rec = json.loads(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v)
                                 for k, v in near.record().items()}))
    assert control.to_step_inputs(rec, CFG) == control.to_step_inputs(near, CFG)


class _FakeController:
    calls = []

    @classmethod
    def from_yaml(cls, path):
        c = cls()
        c.path = path
        return c

    def step(self, d, psi, valid, depth, depth_ref):
        self.calls.append((d, psi, valid, depth, depth_ref))
        return (1500 + int(100 * d), 1500 - int(psi - 90), 1500)


def test_cli_control_path_with_stand_in_bindings(tmp_path, monkeypatch, near):
    fake = types.ModuleType("fuzzygen.sil")
    fake.CController = _FakeController
    monkeypatch.setitem(sys.modules, "fuzzygen.sil", fake)
    render(distance_m=0.4, psi_deg=100, seed=1).save(tmp_path / "f.jpg")
    out = tmp_path / "o.jsonl"
    rc = main(["measure", str(tmp_path / "f.jpg"), "--control", "ctl.yaml",
               "--format", "jsonl", "-o", str(out)])
    assert rc == 0
    rec = json.loads(out.read_text())
    d, psi, valid, depth, depth_ref = _FakeController.calls[-1]
    assert (depth, depth_ref) == (0.0, 0.0) and valid in (control.LVS_D_ONLY, control.LVS_D_PSI)
    assert rec["rm_us"] == 1500 + int(100 * d) and rec["vm_us"] == 1500
    assert rec["d_hat_m"] == pytest.approx(d) and rec["lvs_status"] == valid


def test_cli_control_takes_depth_and_depth_ref(tmp_path, monkeypatch, capsys):
    fake = types.ModuleType("fuzzygen.sil")
    fake.CController = _FakeController
    monkeypatch.setitem(sys.modules, "fuzzygen.sil", fake)
    render(distance_m=0.4, psi_deg=100, seed=1).save(tmp_path / "f.jpg")
    out = tmp_path / "o.jsonl"
    assert main(["measure", str(tmp_path / "f.jpg"), "--control", "ctl.yaml", "--depth", "2.0",
                 "--depth-ref", "2.5", "--format", "jsonl", "-o", str(out)]) == 0
    assert _FakeController.calls[-1][3:] == (2.0, 2.5)
    rec = json.loads(out.read_text())
    assert (rec["depth_m"], rec["depth_ref_m"]) == (2.0, 2.5)
    # --depth alone holds that depth
    assert main(["measure", str(tmp_path / "f.jpg"), "--control", "ctl.yaml", "--depth", "1.2",
                 "-o", str(out)]) == 0
    assert _FakeController.calls[-1][3:] == (1.2, 1.2)
    assert main(["measure", str(tmp_path / "f.jpg"), "--control", "ctl.yaml", "--depth", "nan"]) == 1
    assert "--depth must be a finite number" in capsys.readouterr().err


def test_cli_control_without_bindings_is_a_user_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "fuzzygen.sil", None)      # import fails
    render(distance_m=0.4, psi_deg=100, seed=1).save(tmp_path / "f.jpg")
    rc = main(["measure", str(tmp_path / "f.jpg"), "--control", str(CONTROLLER)])
    err = capsys.readouterr().err
    assert rc == 1 and "lvs: error: --control needs the fuzzygen C bindings" in err
    assert "Traceback" not in err


def test_real_bindings(tmp_path):
    sil = pytest.importorskip("fuzzygen.sil")
    ctl = sil.CController.from_yaml(CONTROLLER)
    frames = [(0.4, 90), (0.4, 105), (1.5, 90)]
    pulses = []
    for i, (D, p) in enumerate(frames):
        m = Measurer(CFG).measure(render(distance_m=D, psi_deg=p, seed=20 + i).image)
        rm, lm, vm = control.step(ctl, control.to_step_inputs(m, CFG))
        assert all(1000 <= v <= 2000 for v in (rm, lm, vm))
        pulses.append((rm, lm, vm))
    # Nose to port (psi > 90): the controller turns right (to starboard),
    # so the port (left) thruster pushes harder than the starboard one.
    assert pulses[1][1] > pulses[1][0]
    render(distance_m=0.4, psi_deg=90, seed=30).save(tmp_path / "f.jpg")
    out = tmp_path / "o.csv"
    assert main(["measure", str(tmp_path / "f.jpg"), "--control", str(CONTROLLER),
                 "-o", str(out)]) == 0
    header, row = out.read_text().splitlines()
    rec = dict(zip(header.split(","), row.split(",")))
    assert all(1000 <= float(rec[k]) <= 2000 for k in ("rm_us", "lm_us", "vm_us"))
    # the depth reaches the C step: 0.5 m too shallow pushes down (pulse above neutral), as
    # CController.step gives for the same inputs
    assert main(["measure", str(tmp_path / "f.jpg"), "--control", str(CONTROLLER), "--depth", "2.0",
                 "--depth-ref", "2.5", "-o", str(out)]) == 0
    header, row = out.read_text().splitlines()
    rec = dict(zip(header.split(","), row.split(",")))
    ctl.reset()
    want = ctl.step(float(rec["d_hat_m"]), float(rec["psi_hat_deg"]), int(rec["lvs_status"]), 2.0, 2.5)
    assert int(float(rec["vm_us"])) == want[2] > 1500


def test_safe_distance_never_exceeds_the_true_distance():
    """min(L1, L2) times the worst sin over psi +- k sigma: below the true d wherever the true psi is in it."""
    rng = np.random.default_rng(3)
    psi = rng.uniform(20.0, 160.0, 2000)
    d = rng.uniform(0.2, 3.0, 2000)
    dh = CFG.rig.d_h
    # laser i at y_i: range L_i = (d - y_i cos psi) / sin psi  (the midpoint at d)
    L1 = (d - 0.5 * dh * np.cos(np.radians(psi))) / np.sin(np.radians(psi))
    L2 = (d + 0.5 * dh * np.cos(np.radians(psi))) / np.sin(np.radians(psi))
    sig = rng.uniform(0.0, 20.0, 2000)
    meas = psi + sig * rng.uniform(-3.0, 3.0, 2000)          # within 3 sigma of the truth
    safe = control.safe_distance(L1, L2, meas, sig, 3.0, (20.0, 160.0))
    assert np.all(safe <= d + 1e-12)
    axial = 0.5 * (L1 + L2)
    at30 = np.abs(psi - 30.0) < 1.0
    assert np.all(axial[at30] > 1.9 * d[at30])               # what the axial distance does at 30 deg
    # exact at a trusted-looking angle (k sigma = 0) and the whole range when psi is unknown
    assert control.safe_distance(1.0, 1.2, 70.0, 0.0, 3.0) == pytest.approx(math.sin(math.radians(70.0)))
    assert control.safe_distance(1.0, 1.2, math.nan, 1.0, 3.0) == pytest.approx(math.sin(math.radians(20.0)))
    assert control.safe_distance(1.0, 1.2, 90.0, 1.0, math.inf) == pytest.approx(math.sin(math.radians(20.0)))


def test_untrusted_options_change_what_is_sent(far):
    assert far.sigma_psi > CFG.control.max_sigma_psi_deg
    safe = load_config(overrides={"control": {"untrusted_distance": "safe", "untrusted_angle": "bound"}})
    inp = control.to_step_inputs(far, safe)
    k = safe.control.untrusted_psi_sigmas
    assert inp["lvs_status"] == control.LVS_D_ONLY
    assert inp["d_hat_m"] == pytest.approx(float(control.safe_distance(far.L1, far.L2, far.psi, far.sigma_psi, k)))
    assert inp["d_hat_m"] < far.d_axis
    assert inp["psi_hat_deg"] == float(control.safe_angle(far.psi, far.sigma_psi, k))
    assert control.safe_angle(60.0, 5.0, 3.0) == 75.0 and control.safe_angle(120.0, 5.0, 3.0) == 105.0
    assert control.safe_angle(85.0, 5.0, 3.0) == 90.0 and control.safe_angle(math.nan, 1.0, 3.0) == 90.0


@pytest.mark.parametrize("key, value", [("untrusted_distance", "closest"), ("untrusted_angle", "x"),
                                        ("untrusted_psi_sigmas", -1.0), ("untrusted_psi_sigmas", "a")])
def test_untrusted_options_are_validated(key, value):
    from lvs.errors import ConfigError
    with pytest.raises(ConfigError, match=key):
        load_config(overrides={"control": {key: value}})


def test_gated_step_inputs_hold_back_an_outlier_frame():
    """lvs measure --control over a sequence: one jumping frame is sent as nothing usable (LVS_NO_WALL)."""
    gate = control.new_gate(CFG)
    recs = []
    for k in range(8):
        d = 0.9 - 0.02 * k
        psi = 150.0 if k == 5 else 88.0          # frame 5: one dot moved, a wild angle
        recs.append({"status": "ok", "d": d, "sigma_d": 0.003, "psi": psi, "sigma_psi": 1.0, "d_axis": d,
                     "sigma_d_axis": 0.002, "L1": d, "L2": d})
    out = [control.gated_step_inputs(r, gate, k, CFG) for k, r in enumerate(recs)]
    # frame 0 has no track to test it against: its distance goes, its angle does not (90 deg)
    DO, DP, NW = control.LVS_D_ONLY, control.LVS_D_PSI, control.LVS_NO_WALL
    assert [o["lvs_status"] for o in out] == [DO, DP, DP, DP, DP, NW, DP, DP]
    assert out[0]["psi_hat_deg"] == 90.0 and out[1]["psi_hat_deg"] == 88.0
    assert out[5]["gate_innovation"] > CFG.tracking.step_gate_sigma
    assert all(control.to_step_inputs(r, CFG)["lvs_status"] == DP for r in recs)   # the frame alone looks fine
    assert control.gated_step_inputs(recs[5], None, 0, CFG)["lvs_status"] == DP
