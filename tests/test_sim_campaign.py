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
