"""Stress campaign: the randomised campaign under conditions outside the ones it was tuned on.

Each condition changes one thing about the packaged campaign (the vehicle model, the thrusters,
the sensor, the timing, the start or the wall) and is run on the same seeds as the baseline
(the packaged campaign itself): a seed's baseline parameters and sensor noise are the same in
both, the condition's own random draws (a run's model factors, dropout bursts, outlier frames,
interval jitter) come from ``SeedSequence([seed, 0x57E5])`` and
``SeedSequence([seed, 0x57E6, condition index])``. ``fuzzygen campaign --stress`` prints one
table (each condition next to its baseline); ``--check`` exits with status 3 (goal not met) on any collision.

Seeds (docs/simulation.md): changes to the supervisor are tuned on seeds 30001-31000
(TUNING_SEEDS) and reported on the held-out seeds 50001-51000 (HELD_OUT_SEEDS), never tuned on.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from .campaign import Ranges, draw
from .scenario import RunSetup, Scenario, simulate

TUNING_SEEDS = (30001, 1000)      # first seed, runs
HELD_OUT_SEEDS = (50001, 1000)

KEEP = ("collided", "min_clearance_m", "min_distance_m", "in_band_5cm_20s", "crossings_per_min", "t_detect")


@dataclass(frozen=True)
class Condition:
    name: str
    description: str
    ranges: dict = field(default_factory=dict)     # Ranges fields replaced (same uniforms, new range)
    fixed: dict = field(default_factory=dict)      # RunSetup fields set for every run
    drawn: tuple = ()                              # (field, low, high) drawn per run, uniform


def _gains(lo, hi):
    return ("thrust_gain", lo, hi)


CONDITIONS: tuple[Condition, ...] = (
    Condition("model20", "mass, added mass, drag and each thruster's gain each x U(0.8, 1.2)",
              drawn=(("mass_factor", 0.8, 1.2), ("added_mass_factor", 0.8, 1.2), ("drag_factor", 0.8, 1.2),
                     _gains(0.8, 1.2))),
    Condition("model40", "mass, added mass, drag and each thruster's gain each x U(0.6, 1.4)",
              drawn=(("mass_factor", 0.6, 1.4), ("added_mass_factor", 0.6, 1.4), ("drag_factor", 0.6, 1.4),
                     _gains(0.6, 1.4))),
    Condition("mismatch10", "right / left thrust mismatch m ~ U(-10 %, +10 %): gains 1 + m/2, 1 - m/2",
              drawn=(("thrust_mismatch", -0.10, 0.10),)),
    Condition("munk", "Munk moment factor U(0, 1) (the vehicle file: 1)", drawn=(("munk_factor", 0.0, 1.0),)),
    Condition("current", "current 0.2 m/s in any direction (baseline: 0-0.2 m/s)",
              ranges={"current_mps": (0.2, 0.2)}),
    Condition("noise5", "LVS centroid noise x5 (0.25-1.5 px)", ranges={"sigma_px": (0.25, 1.5)}),
    Condition("bursts", "dropout bursts of 1-20 frames, 3 % of frames start one (plus the baseline's dropouts)",
              fixed={"burst_rate": 0.03, "burst_max": 20}),
    Condition("outliers", "5 % outlier frames: one dot moved 2-40 px in a random direction",
              fixed={"outlier_rate": 0.05, "outlier_px": (2.0, 40.0)}),
    Condition("jitter", "control interval T (1 + U(-0.5, 0.5)) per period (the step still assumes T)",
              fixed={"period_jitter": 0.5}),
    Condition("delay", "0.1 s transport delay of the pulses", fixed={"delay_s": 0.1}),
    Condition("lag", "thruster lag 0.3 s (vehicle file: 0.1 s)", fixed={"lag_s": 0.3}),
    Condition("reverse", "reverse thrust ratio 0.35 (the controller compensates 0.5)", fixed={"reverse_ratio": 0.35}),
    Condition("quadratic", "quadratic ESC map (thrust ~ pulse beyond the dead band squared)",
              fixed={"esc_exponent": 2.0}),
    Condition("fast", "start 0.6-6 m from the wall at 0-1 m/s (top speed)",
              ranges={"distance_m": (0.6, 6.0)}, drawn=(("speed_mps", 0.0, 1.0),)),
    Condition("oblique", "walls met at psi_hat 30-150 deg (baseline 45-135)", ranges={"psi_hat_deg": (30.0, 150.0)}),
    Condition("combined", "noise x2, bursts, outliers, mismatch 5 %",
              ranges={"sigma_px": (0.1, 0.6)}, fixed={"burst_rate": 0.03, "burst_max": 10, "outlier_rate": 0.05},
              drawn=(("thrust_mismatch", -0.05, 0.05),)),
)

BY_NAME = {c.name: c for c in CONDITIONS}


def stress_setup(cond: Condition | None, seed: int, base: RunSetup, ranges: Ranges = Ranges()) -> RunSetup:
    """The run of ``seed`` under ``cond`` (None: the baseline run of the packaged campaign)."""
    if cond is None:
        return draw(seed, base, ranges)
    s = draw(seed, base, replace(ranges, **cond.ranges))
    kw = dict(cond.fixed)
    idx = [c.name for c in CONDITIONS].index(cond.name) if cond.name in BY_NAME else 0
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x57E6, idx]))
    for name, lo, hi in cond.drawn:
        if name == "thrust_gain":
            kw[name] = tuple(float(g) for g in rng.uniform(lo, hi, 3))
        elif name == "thrust_mismatch":
            m = float(rng.uniform(lo, hi))
            kw["thrust_gain"] = (1.0 + m / 2, 1.0 - m / 2, 1.0)
        else:
            kw[name] = float(rng.uniform(lo, hi))
    return replace(s, **kw)


def _chunk(args) -> dict:
    scn_dict, source, seeds, cond_name, kind = args
    scn = Scenario.from_dict(scn_dict, source=source)
    cond = BY_NAME.get(cond_name) if cond_name else None
    setups = [stress_setup(cond, s, scn.run) for s in seeds]
    res = simulate(scn, setups, kind=kind)
    out = {k: np.asarray(res.metrics[k]) for k in KEEP}
    out["seed"] = np.asarray(seeds)
    return out


@dataclass
class StressResult:
    scenario: Scenario
    seeds: np.ndarray
    metrics: dict            # condition name ('baseline' first) -> metric -> (n,)
    elapsed_s: float
    kind: str = "c"

    def collisions(self, name: str) -> np.ndarray:
        return self.seeds[self.metrics[name]["collided"].astype(bool)]

    def rows(self) -> list[dict]:
        out = []
        for name, m in self.metrics.items():
            n = m["collided"].size
            col = int(np.sum(m["collided"]))
            cpm = m["crossings_per_min"]
            cpm = cpm[np.isfinite(cpm)]
            out.append({"condition": name, "runs": n, "collisions": col,
                        "min_clearance_m": float(np.min(m["min_clearance_m"])),
                        "p1_clearance_m": float(np.percentile(m["min_clearance_m"], 1)),
                        "in_band": float(np.mean(m["in_band_5cm_20s"])),
                        "detected": float(np.mean(np.isfinite(m["t_detect"]))),
                        "crossings_median": float(np.median(cpm)) if cpm.size else math.nan,
                        "crossings_p95": float(np.percentile(cpm, 95)) if cpm.size else math.nan})
        return out

    def report(self) -> str:
        n = self.seeds.size
        lines = [f"stress campaign: {n} runs per condition (seeds {int(self.seeds[0])}..{int(self.seeds[-1])}), "
                 f"controller '{self.kind}', {self.elapsed_s:.1f} s",
                 "  every condition runs on the same seeds as the baseline (the packaged campaign);",
                 "  clearance: hull to wall (min over runs, p1); in band: within +-5 cm of d_ref from 20 s "
                 "after detection; crossings: forward/reverse changes per minute of the busier horizontal "
                 "ESC after detection (median, p95)",
                 f"  {'condition':11s} {'collisions':>12s} {'min clear m':>11s} {'p1 clear m':>10s} "
                 f"{'in band':>8s} {'detected':>8s} {'cross/min':>13s}"]
        base = None
        for r in self.rows():
            c = f"{r['collisions']} / {r['runs']}"
            lines.append(f"  {r['condition']:11s} {c:>12s} {r['min_clearance_m']:11.3f} {r['p1_clearance_m']:10.3f} "
                         f"{100 * r['in_band']:7.1f}% {100 * r['detected']:7.1f}% "
                         f"{r['crossings_median']:6.1f} {r['crossings_p95']:6.1f}")
            if base is None:
                base = r
        lines.append("  conditions:")
        for c in CONDITIONS:
            if c.name in self.metrics:
                lines.append(f"    {c.name:11s} {c.description}")
        bad = [(name, self.collisions(name)) for name in self.metrics]
        for name, seeds in bad:
            if seeds.size:
                lines.append(f"  collisions in {name}: seeds {', '.join(str(int(s)) for s in seeds[:15])}"
                             f"{' ...' if seeds.size > 15 else ''}")
        return "\n".join(lines)

    def failures(self) -> list[str]:
        out = []
        for name in self.metrics:
            for s in self.collisions(name):
                arg = "" if name == "baseline" else f" --condition {name}"
                out.append(f"collision in {name} run seed {int(s)}: reproduce with "
                           f"`fuzzygen campaign --stress{arg} --replay {int(s)}`")
        return out

    @property
    def n_collisions(self) -> int:
        return int(sum(np.sum(m["collided"]) for m in self.metrics.values()))


def run_stress(scn: Scenario, conditions: list[str] | None = None, n: int = 1000, base_seed: int = HELD_OUT_SEEDS[0],
               workers: int = 2, batch: int = 250, kind: str = "c", baseline: bool = True) -> StressResult:
    """Each condition (default: all) and the baseline on seeds base_seed .. base_seed + n - 1."""
    t0 = time.perf_counter()
    names = list(conditions) if conditions else [c.name for c in CONDITIONS]
    unknown = [x for x in names if x not in BY_NAME]
    if unknown:
        raise ValueError(f"unknown stress condition(s) {', '.join(unknown)} (one of {', '.join(BY_NAME)})")
    seeds = np.arange(base_seed, base_seed + n, dtype=np.int64)
    d = scn.to_dict()
    order = (["baseline"] if baseline else []) + names
    jobs, owner = [], []
    for name in order:
        for i in range(0, n, batch):
            jobs.append((d, scn.source, seeds[i:i + batch].tolist(), None if name == "baseline" else name, kind))
            owner.append(name)
    if kind.startswith("c"):
        from .controllers import make
        from .scenario import load_system
        make(kind, load_system(scn), 1)    # build the library once, before the workers
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            outs = list(ex.map(_chunk, jobs))
    else:
        outs = [_chunk(j) for j in jobs]
    metrics = {}
    for name in order:
        parts = [o for o, w in zip(outs, owner) if w == name]
        metrics[name] = {k: np.concatenate([p[k] for p in parts]) for k in KEEP}
    return StressResult(scenario=scn, seeds=seeds, metrics=metrics, elapsed_s=time.perf_counter() - t0, kind=kind)


def replay(scn: Scenario, seed: int, condition: str | None = None, kind: str = "c"):
    """The single run of ``seed`` under ``condition`` (None: baseline), as in the stress campaign."""
    cond = BY_NAME[condition] if condition else None
    return simulate(scn, [stress_setup(cond, seed, scn.run)], kind=kind)


__all__ = ["CONDITIONS", "BY_NAME", "Condition", "StressResult", "run_stress", "stress_setup", "replay",
           "TUNING_SEEDS", "HELD_OUT_SEEDS"]
