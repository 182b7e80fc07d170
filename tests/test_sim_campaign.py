"""The randomised campaign: seeds, reproducibility, reporting (small N; the 1000-run campaign is
benchmarks/bench_campaign.py)."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzygen.cli import main
from fuzzygen.sim import campaign as cp


@pytest.fixture(scope="module")
def scn():
    return cp.default_scenario().with_(duration_s=30.0)


@pytest.fixture(scope="module")
def result(scn):
    return cp.run_campaign(scn, n=12, base_seed=100, workers=1, batch=6, compare_reference=0)


def test_draws_are_in_range_and_reproducible(scn):
    r = cp.Ranges()
    runs = [cp.draw(s, scn.run, r) for s in range(200)]
    for key in ("distance_m", "psi_hat_deg", "current_mps", "current_dir_deg", "sigma_px", "dropout"):
        v = np.array([getattr(x, key) for x in runs])
        lo, hi = getattr(r, key)
        assert v.min() >= lo and v.max() <= hi
        assert v.max() - v.min() > 0.8 * (hi - lo)          # 200 uniform draws cover the range
    assert cp.draw(17, scn.run, r) == cp.draw(17, scn.run, r)
    assert cp.draw(17, scn.run, r) != cp.draw(18, scn.run, r)


def test_campaign_records_seeds_and_replay_reproduces_a_run(scn, result):
    assert result.seeds.tolist() == list(range(100, 112))
    assert result.metrics["min_distance_m"].shape == (12,)
    i = 7
    one = cp.replay(scn, int(result.seeds[i]))
    # a run alone gives exactly what it gave inside its batch (same draws, same noise)
    assert one.metric("min_distance_m") == pytest.approx(result.metrics["min_distance_m"][i], abs=1e-9)
    assert bool(one.metric("collided")) == bool(result.metrics["collided"][i])
    rep = result.report()
    assert "collisions:" in rep and "min distance" in rep
    for line, seed in zip(result.failures(), result.collisions):
        assert f"--replay {int(seed)}" in line


@pytest.mark.slow
def test_campaign_compares_c_with_the_reference(scn):
    res = cp.run_campaign(scn.with_(duration_s=8.0), n=2, base_seed=5, workers=1, batch=2, compare_reference=2)
    dd = res.reference["max_abs_diff_m"]
    assert dd.shape == (2,) and np.all(np.isfinite(dd))
    assert "C vs scikit-fuzzy reference" in res.report()


def test_cli_campaign(tmp_path, capsys):
    rc = main(["campaign", "-n", "3", "--seed", "40", "--workers", "1", "--plot", str(tmp_path)])
    out = capsys.readouterr().out
    assert "campaign: 3 runs" in out
    assert rc == (1 if "collision in run seed" in out else 0)
    assert (tmp_path / "campaign_campaign.png").stat().st_size < 300_000
    rc = main(["campaign", "--replay", "41"])
    assert "run seed 41" in capsys.readouterr().out


# --- the stress campaign ------------------------------------------------------------------------

from fuzzygen.sim import stress as st  # noqa: E402


def test_stress_conditions_pair_with_the_baseline_seeds(scn):
    """A condition changes only its own fields: the baseline parameters of a seed are kept."""
    base = st.stress_setup(None, 123, scn.run)
    assert base == cp.draw(123, scn.run)
    for c in st.CONDITIONS:
        s = st.stress_setup(c, 123, scn.run)
        assert s == st.stress_setup(c, 123, scn.run)            # reproducible
        assert s.seed == 123
        changed = {k for k in base.__dataclass_fields__ if getattr(base, k) != getattr(s, k)}
        allowed = set(c.ranges) | set(c.fixed) | {d[0] for d in c.drawn}
        if any(d[0] == "thrust_mismatch" for d in c.drawn):
            allowed |= {"thrust_gain"}
        assert changed and changed <= allowed, (c.name, changed)
    assert st.stress_setup(st.BY_NAME["current"], 5, scn.run).current_mps == 0.2


def test_stress_perturbations_act_on_the_run(scn):
    """Each kind of perturbation changes the trajectory of the same seed, and a no-op setup
    changes nothing (the stressed integration path gives the baseline's result)."""
    from dataclasses import replace

    from fuzzygen.sim.scenario import simulate
    short = scn.with_(duration_s=8.0)
    base = cp.draw(7, short.run)
    ref = simulate(short, [base, base]).signals["d_true"][0]
    same = simulate(short, [replace(base, thrust_gain=(1.0, 1.0, 1.0), delay_s=0.0)] * 2).signals["d_true"][0]
    assert np.array_equal(ref, same)
    for kw in ({"mass_factor": 1.4}, {"drag_factor": 0.6}, {"thrust_gain": (1.1, 0.9, 1.0)}, {"munk_factor": 0.0},
               {"lag_s": 0.3}, {"reverse_ratio": 0.35}, {"esc_exponent": 2.0}, {"burst_rate": 0.2, "burst_max": 5},
               {"outlier_rate": 0.3}, {"period_jitter": 0.5}, {"delay_s": 0.1}):
        got = simulate(short, [replace(base, **kw)] * 2).signals
        assert not np.allclose(got["d_true"][0], ref), kw
        assert np.array_equal(got["d_true"][0], got["d_true"][1]), kw       # per-run draws are per seed
    bursts = simulate(short, [replace(base, burst_rate=0.2, burst_max=5)] * 2).signals["valid"][0]
    assert bursts.mean() < simulate(short, [base] * 2).signals["valid"][0].mean()


def test_cli_stress_check_exits_3_on_a_collision(tmp_path, capsys):
    """--check fails on a collision (exit status 3, goal not met): a sensor that sees the wall only at 0.15 m cannot brake in time."""
    p = tmp_path / "blind.yaml"
    p.write_text("name: blind\nduration_s: 20.0\nsensor:\n  max_range_m: 0.15\nrun:\n  depth_m: 1.0\n")
    rc = main(["campaign", str(p), "--stress", "--condition", "delay", "-n", "4", "--seed", "30001",
               "--workers", "1", "--check"])
    out = capsys.readouterr().out
    assert rc == 3 and "collisions in baseline" in out and "delay" in out
    rc = main(["campaign", "--stress", "--condition", "lag", "-n", "2", "--seed", "30001", "--workers", "1",
               "--check"])
    out = capsys.readouterr().out
    assert "stress campaign: 2 runs per condition (seeds 30001..30002)" in out
    assert rc == (3 if "collision in" in out else 0)
    rc = main(["campaign", "--stress", "--condition", "nosuch"])
    assert rc == 1 and "unknown stress condition 'nosuch'" in capsys.readouterr().err


def test_stress_replay_reproduces_the_batch_run(scn):
    """``--stress --condition C --replay SEED`` gives exactly the run of SEED inside its batch."""
    from fuzzygen.sim.scenario import simulate
    short = scn.with_(duration_s=10.0)
    for c in ("model40", "jitter", "outliers"):
        ss = [st.stress_setup(st.BY_NAME[c], s, short.run) for s in (30072, 30073, 30074)]
        batch = simulate(short, ss).signals["d_true"][1]
        alone = st.replay(short, 30073, c).signals["d_true"][0]
        assert np.array_equal(batch, alone), c
