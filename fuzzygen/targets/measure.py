"""Cycles and instructions per control step on the MCU targets, shared by ``make firmware``'s
datasheet (:mod:`fuzzygen.datasheet`) and ``benchmarks/bench_mcu.py``.

Every run first checks that the target's result words equal the Python mirror / host build, so a
count never describes a step that computed something else.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

from ..errors import FuzzygenError
from . import avr, build, cortexm, vectors

#: index of the float step's mode in a result word list (vectors.result_words: 11 fixed words, 3 pulses)
FLOAT_MODE = 14
#: Random extreme steps of the datasheet: 10 seeds x 500 steps (one AVR image holds at most ~620:
#: avr-gcc arrays are limited to 32 KB).
EXTREME_SEEDS = tuple(range(5, 15))
EXTREME_STEPS = 500


@dataclass(frozen=True)
class Stats:
    values: tuple[int, ...]

    @classmethod
    def of(cls, xs) -> "Stats":
        return cls(tuple(xs))

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return statistics.mean(self.values) if self.values else float("nan")

    @property
    def max(self) -> int:
        return max(self.values) if self.values else 0

    def over(self, goal: int) -> int:
        """How many values exceed ``goal``."""
        return sum(v > goal for v in self.values)


def avr_golden(g) -> dict:
    """fz_step_q15 / fz_lookup_q15 cycles on the ATmega2560 over the golden vectors, by mode."""
    run = avr.run(g.generated_c, [v.words() for v in g.vectors], g.probes, g.surfaces)
    if vectors.diff(g.expected_q15, run.results):
        raise FuzzygenError("the ATmega2560 results differ from the Python mirror")
    modes = [r[10] for r in run.results]
    after_hold = [c for k, c in enumerate(run.cycles_q15) if modes[k] == 1 and k > 0 and modes[k - 1] == 2]
    plain = [c for k, c in enumerate(run.cycles_q15) if modes[k] == 1 and not (k > 0 and modes[k - 1] == 2)]
    by_surface = {s: Stats.of(c for (t, _, _), c in zip(g.probes, run.cycles_lookup) if t == k)
                  for k, s in enumerate(g.surfaces)}
    return {"lookup": Stats.of(run.cycles_lookup), "lookup_by": by_surface, "step": Stats.of(run.cycles_q15),
            "avoid": Stats.of(c for c, m in zip(run.cycles_q15, modes) if m == 1),
            "avoid_plain": Stats.of(plain), "avoid_gap": Stats.of(after_hold),
            "cruise": Stats.of(c for c, m in zip(run.cycles_q15, modes) if m == 0),
            "hold": Stats.of(c for c, m in zip(run.cycles_q15, modes) if m == 2),
            "float": Stats.of(run.cycles_float), "elf": run.elf}


def avr_extremes(g, n: int = EXTREME_STEPS, seeds=EXTREME_SEEDS) -> dict:
    """AVOID-step cycles on random extreme inputs (``vectors.random_extremes``), by the dropout gap."""
    by: dict[str, list[int]] = {"plain": [], "gap1": [], "gap2": []}
    for seed in seeds:
        vs = vectors.random_extremes(n, seed)
        fres = vectors.expected_fixed(g.fv, g.q15, vs)
        run = avr.run(g.generated_c, [v.words() for v in vs], g.probes, g.surfaces)
        if [r[:11] for r in run.results] != [vectors.fixed_words(f) for f in fres]:
            raise FuzzygenError(f"the ATmega2560 results differ from the Python mirror (extremes, seed {seed})")
        for c, f in zip(run.cycles_q15, fres):
            if f["mode"] == 1:
                by["plain" if f["gap"] == 0 else "gap1" if f["gap"] == 1 else "gap2"].append(c)
    by["all"] = by["plain"] + by["gap1"] + by["gap2"]
    out = {k: Stats.of(v) for k, v in by.items()}
    out["steps"] = Stats.of([n] * len(seeds))  # .n seeds of .max steps
    return out


def cortex(g, targets=("cortex-m4f", "cortex-m4f-q15", "cortex-m0plus")) -> dict:
    """Instructions per step (both steps where the image has both) and per lookup under Unicorn."""
    out = {}
    for target in targets:
        t = build.TARGETS[target]
        elf = build.build(target, g.generated_c)
        m = cortexm.Machine(elf, "m4" if "m4" in target else "m0", "m4" in target)
        run = cortexm.run_vectors(m, g.vectors, g.prefix, t.has_fixed)
        if vectors.diff(g.expected_q15 if t.has_fixed else g.expected_f32, run.results):
            raise FuzzygenError(f"the {target} results differ from the Python mirror / host build")
        r = {"step_float": Stats.of(run.instr_float), "elf": elf}
        if t.has_fixed:
            res, counts = cortexm.run_lookups_q15(m, g.probes, g.surfaces)
            if res != g.expected_lookup_q15():
                raise FuzzygenError(f"the {target} Q15 lookups differ from the Python mirror")
            r["lookup_q15"] = Stats.of(counts)
            r["step_q15"] = Stats.of(run.instr_q15)
            r["avoid_q15"] = Stats.of(c for c, f in zip(run.instr_q15, g.fixed_results) if f["mode"] == 1)
        else:
            res, counts = cortexm.run_lookups_f32(m, g.float_points(), g.surfaces)
            if res != g.expected_lookup_f32():
                raise FuzzygenError(f"the {target} float32 lookups differ from the host build")
            r["lookup_f32"] = Stats.of(counts)
        r["avoid_float"] = Stats.of(c for c, w in zip(run.instr_float, run.results) if w[FLOAT_MODE] == 1)
        out[target] = r
    return out
