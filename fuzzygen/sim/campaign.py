"""Randomised safety campaign: many runs of a scenario with the C controller in the loop.

Each run is defined by one integer seed: its parameters (initial distance and orientation,
current, LVS noise and dropout rate) are drawn from ``SeedSequence([seed, 0xCA])`` and its
sensor noise from ``SeedSequence([seed, 0x5eed])`` (see :func:`fuzzygen.sim.scenario._noise`),
so ``fuzzygen campaign --replay SEED`` reproduces any run exactly, alone.

The runs are simulated in batches (the dynamics vectorised over a batch, one C state per run)
and the batches spread over worker processes. Optionally a subset of the runs is repeated
with the scikit-fuzzy reference in the loop (:class:`fuzzygen.sim.controllers.ReferenceBatch`)
and the two distance trajectories are compared.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .scenario import RunSetup, Scenario, find_scenario, load_system, load_vehicle, simulate

#: per-run metrics kept in a campaign report
KEEP = ("collided", "t_collision_s", "min_distance_m", "min_clearance_m", "t_detect", "settle_s",
        "settle_after_detect_s", "final_error_m", "final_band_m", "min_distance_hold_m")


@dataclass(frozen=True)
class Ranges:
    """Uniform ranges the campaign draws from (low, high)."""

    distance_m: tuple = (1.0, 5.0)
    psi_hat_deg: tuple = (45.0, 135.0)
    current_mps: tuple = (0.0, 0.2)
    current_dir_deg: tuple = (-180.0, 180.0)
    sigma_px: tuple = (0.05, 0.3)
    dropout: tuple = (0.0, 0.1)


def draw(seed: int, base: RunSetup, ranges: Ranges = Ranges()) -> RunSetup:
    """The run of ``seed``: ``base`` with the randomised fields drawn from ``ranges``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xCA]))
    vals = {k: float(rng.uniform(*getattr(ranges, k))) for k in
            ("distance_m", "psi_hat_deg", "current_mps", "current_dir_deg", "sigma_px", "dropout")}
    return replace(base, seed=int(seed), **vals)


def _chunk(args) -> dict:
    """Worker: simulate one batch of seeds with one controller kind."""
    scn_dict, source, seeds, ranges, kind, keep_traj = args
    scn = Scenario.from_dict(scn_dict, source=source)
    setups = [draw(s, scn.run, ranges) for s in seeds]
    res = simulate(scn, setups, kind=kind)
    out = {k: np.asarray(res.metrics[k]) for k in KEEP}
    out["seed"] = np.asarray(seeds)
    if keep_traj:
        out["d_true"] = res.signals["d_true"].astype(np.float32)
    out["elapsed_s"] = res.elapsed_s
    return out


@dataclass
class CampaignResult:
    scenario: Scenario
    ranges: Ranges
    seeds: np.ndarray
    setups: list
    metrics: dict
    elapsed_s: float
    workers: int
    reference: dict = field(default_factory=dict)   # C-vs-reference comparison, if run

    @property
    def collisions(self) -> np.ndarray:
        return self.seeds[self.metrics["collided"].astype(bool)]

    def report(self) -> str:
        m, n = self.metrics, self.seeds.size
        lines = [f"campaign: {n} runs of scenario '{self.scenario.name}' with the C controller, "
                 f"{self.elapsed_s:.1f} s on {self.workers} worker(s) "
                 f"({1e3 * self.elapsed_s / max(n, 1):.1f} ms/run)",
                 "  ranges: " + ", ".join(f"{k} {v[0]:g}..{v[1]:g}" for k, v in asdict(self.ranges).items()),
                 f"  seeds: {int(self.seeds[0])}..{int(self.seeds[-1])}" if n else "  seeds: none"]
        col = self.collisions
        lines.append(f"  collisions: {col.size}" + (f" (seeds {', '.join(str(int(s)) for s in col[:20])}"
                                                     f"{' ...' if col.size > 20 else ''})" if col.size else ""))
        md = m["min_distance_m"]
        q = np.percentile(md, [0, 1, 5, 50, 95]) if n else [math.nan] * 5
        lines.append("  min distance (laser midpoint to wall, m): "
                     f"min {q[0]:.3f}, p1 {q[1]:.3f}, p5 {q[2]:.3f}, median {q[3]:.3f}, p95 {q[4]:.3f}")
        mc = m["min_clearance_m"]
        lines.append(f"  min hull clearance (m): min {np.min(mc):.3f}, p1 {np.percentile(mc, 1):.3f}, "
                     f"median {np.median(mc):.3f}" if n else "")
        st = m["settle_after_detect_s"]
        ok = np.isfinite(st)
        lines.append(f"  settled within +-{self.scenario.settle_band_m * 100:g} cm of d_ref: {ok.sum()} / {n}"
                     + (f"; settling time after detection: median {np.median(st[ok]):.1f} s, "
                        f"p95 {np.percentile(st[ok], 95):.1f} s, max {np.max(st[ok]):.1f} s" if ok.any() else ""))
        fe = m["final_error_m"]
        fin = np.isfinite(fe)
        if fin.any():
            lines.append(f"  final distance error (mean of the last 5 s, m): median {np.median(fe[fin]):+.3f}, "
                         f"p5 {np.percentile(fe[fin], 5):+.3f}, p95 {np.percentile(fe[fin], 95):+.3f}")
        if self.reference:
            r = self.reference
            dd = r["max_abs_diff_m"]
            lines.append(f"  C vs scikit-fuzzy reference in the loop ({dd.size} runs, same seeds): max |d_C - d_ref| "
                         f"median {1e3 * np.median(dd):.2f} mm, p95 {1e3 * np.percentile(dd, 95):.2f} mm, "
                         f"max {1e3 * np.max(dd):.2f} mm (seed {int(r['seeds'][np.argmax(dd)])}); "
                         f"{int(np.sum(dd <= 0.01))} / {dd.size} within 1 cm; "
                         f"collisions with the reference: {int(np.sum(r['collided']))}")
        return "\n".join(x for x in lines if x)

    def failures(self) -> list[str]:
        from pathlib import Path

        from .scenario import scenario_dir
        src = self.scenario.source or "SCENARIO"
        if src != "SCENARIO" and Path(src).resolve().parent == scenario_dir().resolve():
            src = Path(src).stem
        ctrl = f" --controller {self.scenario.controller}" if self.scenario.controller else ""
        return [f"collision in run seed {int(s)}: reproduce with `fuzzygen campaign {src}{ctrl} --replay {int(s)}`"
                for s in self.collisions]


def run_campaign(scn: Scenario, n: int = 1000, base_seed: int = 1, ranges: Ranges = Ranges(),
                 workers: int = 2, batch: int = 250, compare_reference: int = 0,
                 progress=None) -> CampaignResult:
    """Simulate ``n`` runs (seeds base_seed .. base_seed + n - 1) with the C controller.

    ``compare_reference``: repeat the first that many runs with the scikit-fuzzy reference in
    the loop (slow: ~0.1 s of scikit-fuzzy per control period and batch) and compare.
    ``progress(iterable, total)``: wraps the batches as they complete (the CLI's progress bar).
    """
    t0 = time.perf_counter()
    seeds = np.arange(base_seed, base_seed + n, dtype=np.int64)
    d = scn.to_dict()
    chunks = [seeds[i:i + batch] for i in range(0, n, batch)]
    n_cmp = min(int(compare_reference), n)
    jobs = [(d, scn.source, c.tolist(), ranges, "c", False) for c in chunks]
    if n_cmp:
        cmp_seeds = seeds[:n_cmp]
        jobs[0] = (d, scn.source, chunks[0].tolist(), ranges, "c", True)
        # the reference batches: split so that both workers get some
        per = max(1, math.ceil(n_cmp / max(workers, 1)))
        ref_jobs = [(d, scn.source, cmp_seeds[i:i + per].tolist(), ranges, "reference", True)
                    for i in range(0, n_cmp, per)]
        if n_cmp > chunks[0].size:
            raise ValueError("compare_reference must not exceed the batch size")
    else:
        ref_jobs = []
    all_jobs = ref_jobs + jobs          # the slow reference jobs first
    # build (or find) the C library here once: concurrent first builds in the workers would race
    from .controllers import CBatch
    CBatch(load_system(scn), 1)
    if workers > 1 and len(all_jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            outs = list(_progress(ex.map(_chunk, all_jobs), len(all_jobs), progress))
    else:
        outs = [_chunk(j) for j in _progress(all_jobs, len(all_jobs), progress)]
    ref_outs, c_outs = outs[:len(ref_jobs)], outs[len(ref_jobs):]
    metrics = {k: np.concatenate([o[k] for o in c_outs]) for k in KEEP}
    reference = {}
    if n_cmp:
        d_c = c_outs[0]["d_true"][:n_cmp].astype(float)
        d_r = np.concatenate([o["d_true"] for o in ref_outs]).astype(float)
        reference = {"seeds": cmp_seeds, "max_abs_diff_m": np.max(np.abs(d_c - d_r), axis=1),
                     "collided": np.concatenate([o["collided"] for o in ref_outs])}
    setups = [draw(s, scn.run, ranges) for s in seeds]
    return CampaignResult(scenario=scn, ranges=ranges, seeds=seeds, setups=setups, metrics=metrics,
                          elapsed_s=time.perf_counter() - t0, workers=workers if len(all_jobs) > 1 else 1,
                          reference=reference)


def _progress(it, total, progress):
    """``progress(iterable, total)`` (e.g. a tqdm bar) around the batches, if given."""
    return it if progress is None else progress(it, total)


def replay(scn: Scenario, seed: int, ranges: Ranges = Ranges(), kind: str = "c"):
    """The single run of ``seed`` (same parameters and noise as in the campaign)."""
    return simulate(scn, [draw(seed, scn.run, ranges)], kind=kind)


def default_scenario() -> Scenario:
    return Scenario.from_yaml(find_scenario("campaign"))


__all__ = ["Ranges", "draw", "run_campaign", "replay", "CampaignResult", "default_scenario",
           "load_system", "load_vehicle"]
