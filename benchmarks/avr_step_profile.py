"""Where the ATmega2560's AVOID step spends its cycles: fz_step_q15 cut at its stages.

    .venv/bin/python benchmarks/avr_step_profile.py [--seeds 5-14] [--worst 10]

Builds the golden-vector firmware with -DFZT_PROFILE, under which the FZ_MARK points of
firmware/src/fz_step_q15_avr.S store Timer1 (12 cycles each, subtracted here), runs the random
extreme steps (fuzzygen.targets.vectors.random_extremes, 500 per seed) under simavr, checks every
result word against the Python mirror, and prints per stage the mean and max over the AVOID
steps (a stage whose mark the step does not pass, the depth FPD's without depth, counts 0 and
its time goes to the next), then the worst steps stage by stage (with their dropout gap). The
profiled image is not the shipped one: its stages are the step's own, their sums within a few
cycles of the unprofiled step's (the marks' 12 cycles each are subtracted).
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess

from fuzzygen.targets import avr, build, golden, vectors
from fuzzygen import cbind

STAGES = ("entry, saves, supervisor, e_d", "distance FZ_AXES", "distance lookup", "output scale, e_psi",
          "orientation FZ_AXES", "orientation lookup, -RM", "output scales", "hysteresis",
          "depth FZ_AXES", "depth lookup", "depth output scale, trim", "FZ_PWM_STAGE", "restores, ret")
MARK = 12
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def seeds_arg(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def profile(g, seed: int, n: int = 500):
    vs = vectors.random_extremes(n, seed)
    fres = vectors.expected_fixed(g.fv, g.q15, vs)
    work = cbind.cache_root() / "targets" / "avr-profile"
    work.mkdir(parents=True, exist_ok=True)
    header = work / "fzt_data.h"
    build.write_avr_data(header, g.prefix, [v.words() for v in vs], g.probes, g.surfaces)
    elf = build.build("atmega2560", g.generated_c, data_header=header, extra_flags=("-DFZT_PROFILE",), tag="prof")
    proc = subprocess.run([avr.SIMAVR, "-m", "atmega2560", "-f", "16000000", str(elf)], capture_output=True,
                          text=True, timeout=300)
    text = proc.stdout + proc.stderr
    run = avr.parse(text)
    if [r[:11] for r in run.results] != [vectors.fixed_words(f) for f in fres]:
        raise SystemExit(f"seed {seed}: the profiled image differs from the Python mirror")
    marks = []
    for line in ANSI.sub("", text).splitlines():
        line = line.strip().rstrip(".").strip()
        if line.startswith("P "):
            marks.append([int(x, 16) for x in line.split()[1:]])
    rows = []
    for k, (f, m) in enumerate(zip(fres, marks)):
        if f["mode"] != 1:
            continue
        # a mark not passed (no depth: the depth FPD's) reads 0: its stage counts 0 and the time
        # goes to the next stage whose mark was passed
        pts = m[:14]
        stages = [0] * 13
        last = 0
        for i in range(1, 14):
            if pts[i]:
                stages[i - 1] = pts[i] - pts[last] - MARK
                last = i
        rows.append((sum(stages), seed, k, f["gap"], stages))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="5-14", help="random_extremes seeds (default 5-14, the datasheet's)")
    ap.add_argument("--worst", type=int, default=10, help="worst steps to print stage by stage")
    args = ap.parse_args()
    g = golden.load()
    rows = [r for s in seeds_arg(args.seeds) for r in profile(g, s)]
    rows.sort(key=lambda r: -r[0])
    tot = [r[0] for r in rows]
    print(f"AVOID steps: {len(rows)}, mean {statistics.mean(tot):,.0f}, max {max(tot):,} cycles (stages summed)")
    print(f"  {'stage':<28} {'mean':>6} {'max':>5} {'in the 1% worst steps':>22}")
    top = rows[:max(1, len(rows) // 100)]
    for i, name in enumerate(STAGES):
        col = [r[4][i] for r in rows]
        print(f"  {name:<28} {statistics.mean(col):6.0f} {max(col):5} {statistics.mean(r[4][i] for r in top):22.0f}")
    print("\nworst steps (seed:step gap | stages in the order above)")
    for t, seed, k, gap, st in rows[:args.worst]:
        print(f"  {t:5} {seed}:{k} gap {gap} | " + " ".join(f"{c:4}" for c in st))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
