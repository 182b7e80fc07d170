"""Closed-loop scenarios: the issue-4 acceptance, C vs reference in the loop, the turn-away."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fuzzygen.cli import main
from fuzzygen.sim import scenario as sc


@pytest.fixture(scope="module")
def fig14():
    return sc.Scenario.from_yaml(sc.find_scenario("fig14"))


@pytest.fixture(scope="module")
def fig14_c(fig14):
    return sc.simulate(fig14, kind="c")


def test_settling_time_definition():
    t = np.arange(10.0)
    assert sc.settling_time(t, np.array([5, 4, 3, 0.01, -0.01, 0.0, 0, 0, 0, 0]), 0.02) == 3.0
    assert sc.settling_time(t, np.array([5, 0, 0, 0, 0.5, 0, 0, 0, 0, 0]), 0.02) == 5.0
    assert np.isnan(sc.settling_time(t, np.r_[np.zeros(9), 1.0], 0.02))
    assert sc.settling_time(t, np.zeros(10), 0.02) == 0.0


def test_fig14_follows_the_papers_sequence(fig14_c):
    m = fig14_c.summary()
    # cruise (0.3 of full thrust ~ 0.5 m/s) from 3.0 m until the supervisor detects the wall at
    # d_hat <= 1 m: 2 m at <= 0.505 m/s takes >= 4 s
    assert fig14_c.signals["mode"][0, 0] == 0
    assert 4.0 <= m["t_detect"] <= 5.5
    u = fig14_c.signals["u"][0]
    assert np.max(u) == pytest.approx(0.505, abs=0.005)


def test_fig14_acceptance_with_the_c_controller(fig14_c):
    m = fig14_c.summary()
    from conftest import FIGURES

    FIGURES.append(f"sim fig14 (C in the loop): settling {m['settle_s']:.1f} s, final error "
                   f"{1000 * m['final_error_m']:+.1f} mm, last-5-s band {1000 * m['final_band_m']:.1f} mm, "
                   f"min distance {m['min_distance_m']:.3f} m")
    assert not m["collided"]
    assert np.isfinite(m["settle_s"])
    assert m["final_band_m"] <= 0.02           # settles at 0.5 m +- 2 cm
    assert m["min_distance_m"] >= 0.4          # never closer than 0.4 m


@pytest.mark.slow
def test_fig14_c_tables_vs_scikit_fuzzy_in_the_loop(fig14, fig14_c):
    # the same scenario (same noise) with sil.ReferenceController (scikit-fuzzy surfaces, float64)
    ref = sc.simulate(fig14, kind="reference-scalar")
    diff = np.abs(fig14_c.signals["d_true"][0] - ref.signals["d_true"][0])
    assert np.max(diff) <= 0.01
    # and the runs really are the same manoeuvre: same detection time
    assert ref.metric("t_detect") == fig14_c.metric("t_detect")


def test_turn_away_sequence():
    # noise-free, hold band widened so that the shipped controller (which stops ~10 cm short of
    # d_ref) qualifies: hold -> psi_ref ramp -> LVS loses the wall -> C holds -> the scenario calls
    # fz_forget_obstacle() after hold_steps periods -> C cruises
    scn = sc.Scenario.from_yaml(sc.find_scenario("fig15"))
    scn = scn.with_(run=replace(scn.run, sigma_px=0.0), turn_away=replace(scn.turn_away, band_m=0.15),
                    duration_s=30.0)
    res = sc.simulate(scn)
    m = res.summary()
    ta = scn.turn_away
    assert m["t_detect"] < m["t_turn_s"] < m["t_lost_s"] < m["t_resume_s"]
    t, psi_ref, mode = res.t, res.signals["psi_ref"][0], res.signals["mode"][0]
    k_turn = int(round(m["t_turn_s"] / (t[1] - t[0])))
    assert np.all(psi_ref[:k_turn] == 90.0)
    # ramp at rate_deg_s per second, capped at psi_ref_max_deg
    steps = np.diff(psi_ref[k_turn:int(round(m["t_resume_s"] / (t[1] - t[0])))])
    assert np.all((np.abs(steps - ta.rate_deg_s * (t[1] - t[0])) < 1e-9) | (steps == 0.0))
    assert psi_ref[k_turn:].max() <= ta.psi_ref_max_deg
    # the C goes HOLD when the wall is lost, CRUISE after hold_steps periods (fz_forget_obstacle)
    k_lost = int(round(m["t_lost_s"] / (t[1] - t[0])))
    assert mode[k_lost - 1] == 2 and mode[k_lost - 2] == 1
    k_res = int(round(m["t_resume_s"] / (t[1] - t[0])))
    assert mode[k_res - 1] == 0 and np.all(mode[k_lost - 1:k_res - 1] == 2)
    # psi_ref stays turned while cruising away, and goes back after reset_after_s of cruising
    assert psi_ref[k_res] == psi_ref[k_res - 1] > 90.0
    back = np.flatnonzero(psi_ref[k_res:] == ta.resume_psi_ref_deg)
    assert back.size, "psi_ref never went back"
    k_back = k_res + int(back[0])
    assert np.all(mode[k_res - 1:k_back - 1] == 0)
    assert (k_back - k_res + 1) * (t[1] - t[0]) == pytest.approx(ta.reset_after_s)


def test_depth_hold_with_the_vertical_trim():
    """The depth step 0.3 -> 1.5 m ends within 2 cm of the reference with the shipped trim, and
    the same vehicle without it sits far above (the PD needs a steady error for the buoyancy)."""
    import tempfile
    from pathlib import Path

    from fuzzygen.sim.controllers import default_controller_path

    scn = sc.Scenario.from_yaml(sc.find_scenario("depth"))
    with_trim = sc.simulate(scn).summary()
    assert abs(with_trim["depth_error_m"]) <= 0.02, with_trim["depth_error_m"]
    text = Path(default_controller_path()).read_text()
    assert "  vertical_trim: 0.112\n" in text
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "no_trim.yaml"
        p.write_text(text.replace("  vertical_trim: 0.112\n", ""))
        without = sc.simulate(scn.with_(controller=str(p))).summary()
    assert without["depth_error_m"] < -0.25, without["depth_error_m"]


def test_cli_simulate_and_plot(tmp_path, capsys):
    rc = main(["simulate", "fig14", "--duration", "12", "--plot", str(tmp_path), "--json",
               str(tmp_path / "m.json")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "t_detect" in out and ("[FAIL]" in out or "[PASS]" in out)
    for name in ("fig14_waveforms.png", "fig14_trajectory.png"):
        p = tmp_path / name
        assert p.stat().st_size < 300_000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # --check fails on a failed acceptance check: after 2 s the vehicle is still cruising at 2 m
    assert main(["simulate", "fig14", "--duration", "2", "--check"]) == 3          # goal not met
    # a scenario without the wall in view prints its depth figures, not NaN distances
    capsys.readouterr()
    assert main(["simulate", "depth", "--duration", "25"]) == 0
    out = capsys.readouterr().out
    assert "depth_rise_s" in out and "depth_error_m" in out and "settle_after_detect_s" not in out
    rise = float(next(line.split()[1] for line in out.splitlines() if line.split()[:1] == ["depth_rise_s"]))
    assert 5.0 < rise < 25.0
