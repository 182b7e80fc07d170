"""MCU benchmark: cycles on the ATmega2560 (simavr, Timer1), instructions on Cortex-M4F / M0+ (Unicorn),
flash and RAM per target, side by side with anchors measured in the same run, plus the long fuzz run.

    .venv/bin/python benchmarks/bench_mcu.py [--efll DIR] [--cmsis DIR] [--fuzz-steps N] [--markdown]

Anchors (their sources are only read from the given directories, e.g. checkouts in /tmp; nothing of
them is kept in this tree): eFLL (Arduino fuzzy library) evaluating the same orientation controller
on the ATmega2560, with its heap allocations counted; a straightforward Q15 bilinear lookup (32-bit
arithmetic, variable shifts) on the ATmega2560; CMSIS-DSP's arm_bilinear_interp_f32 on the M4F
(grid coordinates in, no scaling, no clamping). Without --efll / --cmsis (or the default
/tmp/fz_anchors/{eFLL,CMSIS-DSP}) those rows say "not built".

Goals: ATmega2560 <= 250 cycles per lookup (issue 13, the mesh lookup; issue 5 asked 200 of the
uniform one) and <= 2,000 per full step; M4F <= 40 instructions per lookup including scaling and
clamping.
"""

from __future__ import annotations

import argparse
import math
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fuzzygen import cbind  # noqa: E402
from fuzzygen import fixed  # noqa: E402
from fuzzygen.targets import avr, build, cortexm, golden, measure, sanitize, vectors  # noqa: E402

F_CPU = 16e6
GOAL_AVR_LOOKUP, GOAL_AVR_STEP, GOAL_M4F_LOOKUP = 250, 2000, 40


def _stats(xs):
    return statistics.mean(xs), max(xs)


# ----------------------------------------------------------------------------------------
# anchors
# ----------------------------------------------------------------------------------------

def _efll_rules(g, n_eval: int) -> str:
    """C++ building the orientation controller in eFLL from the controller file, and the inputs."""
    c = g.system.controllers[g.system.vehicle.roles["orientation"]]
    lines = ["static Fuzzy *fzb_build(void)", "{", "    Fuzzy *f = new Fuzzy();"]
    sets = {}

    def fuzzy_set(var, t):
        a = t.mf.params
        if t.mf.kind == "trimf":
            pts = (a[0], a[1], a[1], a[2])
        elif t.mf.kind == "trapmf":
            pts = tuple(a)
        else:
            raise SystemExit("eFLL anchor: only trimf / trapmf terms")
        name = f"s_{var}_{t.name}"
        sets[(var, t.name)] = name
        lines.append(f"    FuzzySet *{name} = new FuzzySet({pts[0]}f, {pts[1]}f, {pts[2]}f, {pts[3]}f);")
        return name

    for idx, var in enumerate((c.error, c.rate), start=1):
        lines.append(f"    FuzzyInput *in{idx} = new FuzzyInput({idx});")
        for t in var.terms:
            lines.append(f"    in{idx}->addFuzzySet({fuzzy_set(var.name, t)});")
        lines.append(f"    f->addFuzzyInput(in{idx});")
    outs = [o for o in c.outputs]
    for idx, o in enumerate(outs, start=1):
        lines.append(f"    FuzzyOutput *out{idx} = new FuzzyOutput({idx});")
        for t in o.terms:
            lines.append(f"    out{idx}->addFuzzySet({fuzzy_set(o.name, t)});")
        lines.append(f"    f->addFuzzyOutput(out{idx});")
    for k, r in enumerate(c.rules, start=1):
        a = [sets[(cl.variable, cl.term)] for cl in r.antecedents]
        lines.append(f"    FuzzyRuleAntecedent *a{k} = new FuzzyRuleAntecedent();")
        lines.append(f"    a{k}->joinWithAND({a[0]}, {a[1]});" if len(a) == 2 else f"    a{k}->joinSingle({a[0]});")
        lines.append(f"    FuzzyRuleConsequent *c{k} = new FuzzyRuleConsequent();")
        for cl in r.consequents:
            lines.append(f"    c{k}->addOutput({sets[(cl.variable, cl.term)]});")
        lines.append(f"    f->addFuzzyRule(new FuzzyRule({k}, a{k}, c{k}));")
    lines += ["    return f;", "}", ""]
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1, 1, (n_eval, 2)).astype(np.float32)
    body = ", ".join(f"{float(v)!r}f" for v in pts.ravel())
    table = g.surfaces[1]
    head = [f'#include "{g.prefix}_tables.h"', f"#define FZB_N_EVAL {n_eval}u", f"#define FZB_TABLE {table}",
            f"static const float fzb_inputs[{2 * n_eval}] PROGMEM = {{ {body} }};", ""]
    return "\n".join(head + lines)


def avr_anchors(g, efll_dir: Path | None, n_eval: int = 24) -> dict:
    """eFLL and the straightforward Q15 lookup on the ATmega2560 (simavr)."""
    if efll_dir is None or not (efll_dir / "Fuzzy.cpp").exists():
        return {}
    fw = cbind.firmware_dir()
    work = Path(tempfile.mkdtemp(prefix="fzb_avr_"))
    (work / "fzb_efll_rules.inc").write_text(_efll_rules(g, n_eval))
    cpp = sorted(efll_dir.glob("Fuzzy*.cpp"))
    elf = work / "anchors.elf"
    objs = []
    common = ["-Os", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-ffunction-sections", "-fdata-sections",
              f"-DFZ_TABLE_FORMAT={cbind.FORMATS['q15']}", f"-I{fw / 'include'}", f"-I{g.generated_c.parent}",
              f"-I{efll_dir}", f"-I{work}"]
    for src in [*cpp, fw / "targets" / "bench" / "fzb_avr_anchors.cpp"]:
        o = work / (src.stem + ".o")
        subprocess.run(["avr-g++", *common, "-std=gnu++11", "-fno-exceptions", "-fno-rtti", "-c", str(src), "-o",
                        str(o)], check=True)
        objs.append(o)
    for src in [fw / "src" / "fz_table.c", fw / "src" / "fz_mesh.c", fw / "src" / "fz_mesh_avr.S",
                fw / "src" / "fz_table_avr.S", g.generated_c]:
        o = work / (src.stem + ".o")
        subprocess.run(["avr-gcc", *common, "-std=c99", "-c", str(src), "-o", str(o)], check=True)
        objs.append(o)
    subprocess.run(["avr-g++", "-mmcu=atmega2560", "-Wl,--gc-sections", "-Wl,--wrap=malloc", *map(str, objs),
                    "-o", str(elf)], check=True)
    proc = subprocess.run([avr.SIMAVR, "-m", "atmega2560", "-f", "16000000", str(elf)], capture_output=True,
                          text=True, timeout=600)
    rows = {"efll": [], "naive": []}
    overhead = 0
    naive_ok = True
    for line in avr._ANSI.sub("", proc.stdout + proc.stderr).splitlines():
        p = line.strip().rstrip(".").split()
        if len(p) >= 7 and p[0] == "A":
            cyc, mallocs, v1, v2 = (int(x, 16) for x in p[3:7])
            rows[p[1]].append((cyc, mallocs))
            if p[1] == "naive":
                naive_ok &= v1 == v2
        elif len(p) >= 2 and p[0] == "E":
            overhead = int(p[1], 16)
    out = {}
    if rows["efll"]:
        cyc = [c - overhead for c, _ in rows["efll"]]
        out["efll"] = (statistics.mean(cyc), min(cyc), max(cyc), statistics.mean(m for _, m in rows["efll"]))
    if rows["naive"]:
        out["naive"] = (_stats([c - overhead for c, _ in rows["naive"]]), naive_ok)
    return out


def cmsis_anchor(g, cmsis_dir: Path | None) -> tuple[float, int] | None:
    """arm_bilinear_interp_f32 on the M4F under Unicorn: instructions per call on in-table points."""
    if cmsis_dir is None or not (cmsis_dir / "Include" / "arm_math.h").exists():
        return None
    fw = cbind.firmware_dir()
    work = Path(tempfile.mkdtemp(prefix="fzb_cmsis_"))
    tab = g.f32[g.surfaces[1]]
    tab = np.asarray(getattr(tab, "data", tab))   # a mesh's node values: a grid of the same size
    ny, nx = tab.shape
    (work / "fzb_cmsis_table.h").write_text(
        f"#define FZB_NX {nx}\n#define FZB_NY {ny}\nstatic const float fzb_table[{nx * ny}] = {{ "
        + ", ".join(f"{float(v)!r}f" for v in tab.ravel()) + " };\n")
    src = [cmsis_dir / "Source" / "InterpolationFunctions" / "arm_bilinear_interp_f32.c",
           fw / "targets" / "bench" / "fzb_cmsis_bilinear.c", fw / "targets" / "cortex-m" / "startup.c"]
    elf = work / "cmsis.elf"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", *build.M4F, "-D__GNUC_PYTHON__", "-ffunction-sections",
                    "-fdata-sections", f"-I{cmsis_dir / 'Include'}", f"-I{cmsis_dir / 'PrivateInclude'}", f"-I{work}", *map(str, src), "-nostartfiles",
                    "-T", str(fw / "targets" / "cortex-m" / "link.ld"), "-Wl,--gc-sections", "--specs=nano.specs",
                    "-Wl,-u,arm_bilinear_interp_f32", "-Wl,-u,fzb_cmsis_instance", "-lm", "-o", str(elf)], check=True)
    m = cortexm.Machine(elf, "m4", True)
    inst, _, _ = m.call("fzb_cmsis_instance")
    counts = []
    for _, x, y in g.float_points()[:len(g.probes)]:
        gx = min((x + 1) * (nx - 1) / 2, nx - 1.001)
        gy = min((y + 1) * (ny - 1) / 2, ny - 1.001)
        _, _, n = m.call("arm_bilinear_interp_f32", inst, floats=(gx, gy), count=True)
        counts.append(n)
    return statistics.mean(counts), max(counts)


# ----------------------------------------------------------------------------------------
# ours
# ----------------------------------------------------------------------------------------

def _t(st) -> tuple[float, int]:
    return st.mean, st.max


def ours_avr(g) -> dict:
    a = measure.avr_golden(g)
    return {"lookup": _t(a["lookup"]), "lookup_by": {k: _t(v) for k, v in a["lookup_by"].items()},
            "step_q15": _t(a["step"]), "step_q15_avoid": _t(a["avoid"]),
            "step_q15_avoid_plain": _t(a["avoid_plain"]), "step_q15_avoid_gap": _t(a["avoid_gap"]),
            "step_q15_cruise": _t(a["cruise"]), "step_q15_hold": _t(a["hold"]), "step_float": _t(a["float"]),
            "elf": a["elf"]}


def ours_avr_extremes(g) -> dict:
    """AVOID-step cycles on random extreme inputs (``vectors.random_extremes``, the datasheet's seeds), by
    the dropout gap: ((mean, max), steps over the goal, steps)."""
    x = measure.avr_extremes(g)
    return {k: (_t(x[k]), x[k].over(GOAL_AVR_STEP), x[k].n) for k in ("plain", "gap1", "gap2")}


def ours_avr_unmirrored(g, n: int = 400, seeds=(5, 6, 7)) -> dict:
    """AVOID-step cycles with the orientation pair as two tables (generated with q15_mirror=False:
    what a controller without the antisymmetry costs): golden vectors and random extremes."""
    from fuzzygen import codegen, tables
    from fuzzygen.output import write_files

    fv = fixed.derive(g.system, mirror=False)
    with tempfile.TemporaryDirectory() as tmp:
        write_files(codegen.render(g.system, tables.tabulate(g.system), q15_mirror=False), tmp)
        gen = Path(tmp) / Path(g.generated_c).name
        out = {}
        for name, vs in [("golden", g.vectors)] + [(f"x{s}", vectors.random_extremes(n, s)) for s in seeds]:
            fres = vectors.expected_fixed(fv, g.q15, vs)
            run = avr.run(gen, [v.words() for v in vs], g.probes, g.surfaces, work=Path(tmp) / name)
            assert [r[:11] for r in run.results] == [vectors.fixed_words(f) for f in fres], "AVR differs"
            out.setdefault("golden" if name == "golden" else "extremes", []).extend(
                c for c, f in zip(run.cycles_q15, fres) if f["mode"] == 1)
    return {k: (_stats(v), sum(c > GOAL_AVR_STEP for c in v), len(v)) for k, v in out.items()}


def ours_cortex(g) -> dict:
    out = {}
    for target, r in measure.cortex(g, ("cortex-m4f", "cortex-m4f-q15", "cortex-m0plus", "cortex-m0plus-f32")).items():
        out[target] = {k: (_t(v) if isinstance(v, measure.Stats) else v) for k, v in r.items()}
    # the portable C of fz_lookup_f32 on the M4F (FZ_NO_ASM): the same bits as the assembly
    m = cortexm.Machine(build.build("cortex-m4f", g.generated_c, extra_flags=("-DFZ_NO_ASM",), tag="no-asm"), "m4",
                        True)
    res, counts = cortexm.run_lookups_f32(m, g.float_points(), g.surfaces)
    assert res == g.expected_lookup_f32(), "cortex-m4f FZ_NO_ASM lookups differ"
    out["cortex-m4f"]["lookup_f32_c"] = _stats(counts)
    return out


def fuzz(g, steps: int) -> list[str]:
    lines = []
    work = Path(tempfile.mkdtemp(prefix="fzb_fuzz_"))
    for fmt in ("q15", "f32"):
        exe = sanitize.build_check(g.generated_c, fmt)
        t0 = time.perf_counter()
        n = sanitize.run_random(exe, steps, seed=17)
        lines.append(f"ASan+UBSan random steps ({fmt}): {n} steps, 0 failures ({time.perf_counter() - t0:.1f} s)")
        if sanitize.libfuzzer_available():
            exe = sanitize.build_check(g.generated_c, fmt, fuzzer=True)
            t0 = time.perf_counter()
            n = sanitize.run_libfuzzer(exe, max(1000, steps // 10), work / fmt, seed=23)
            lines.append(f"libFuzzer ({fmt}): {n} steps, 0 failures ({time.perf_counter() - t0:.1f} s)")
    return lines


# ----------------------------------------------------------------------------------------

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--efll", type=Path, default=Path("/tmp/fz_anchors/eFLL"))
    ap.add_argument("--cmsis", type=Path, default=Path("/tmp/fz_anchors/CMSIS-DSP"))
    ap.add_argument("--fuzz-steps", type=int, default=1_000_000)
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = ap.parse_args(argv)

    g = golden.load()
    a = ours_avr(g)
    ax = ours_avr_extremes(g)
    au = ours_avr_unmirrored(g) if g.fv.orientation.mirror else None
    cm = ours_cortex(g)
    anchors = avr_anchors(g, args.efll)
    cmsis = cmsis_anchor(g, args.cmsis)

    def cyc(x):
        return f"{x[0]:,.0f} (max {x[1]:,})"

    rows = [("ATmega2560 cycles / lookup", "fz_lookup_q15", cyc(a["lookup"]),
             f"naive Q15: {cyc(anchors['naive'][0])}" if "naive" in anchors else "naive Q15: not built",
             f"<= {GOAL_AVR_LOOKUP}", a["lookup"][1] <= GOAL_AVR_LOOKUP),
            *[(f"  same, {name.removeprefix(f'fz_{g.prefix}_')}", "fz_lookup_q15", cyc(st), "", f"<= {GOAL_AVR_LOOKUP}",
               st[1] <= GOAL_AVR_LOOKUP) for name, st in a["lookup_by"].items()],
            ("ATmega2560 cycles / full step", "fz_step_q15", cyc(a["step_q15"]),
             "eFLL orientation only: {:,.0f} ({:,.0f}-{:,.0f}, {:.1f} ms), {:.0f} mallocs / eval".format(
                 anchors["efll"][0], anchors["efll"][1], anchors["efll"][2], anchors["efll"][0] / F_CPU * 1e3,
                 anchors["efll"][3]) if "efll" in anchors else "eFLL: not built",
             f"<= {GOAL_AVR_STEP}", a["step_q15"][1] <= GOAL_AVR_STEP),
            ("  same, AVOID steps (3 FPDs, 4 lookups)", "fz_step_q15", cyc(a["step_q15_avoid"]), "",
             f"<= {GOAL_AVR_STEP}", a["step_q15_avoid"][1] <= GOAL_AVR_STEP),
            ("    of them, not right after a dropout", "fz_step_q15", cyc(a["step_q15_avoid_plain"]), "", "", None),
            ("    of them, first after a dropout", "fz_step_q15", cyc(a["step_q15_avoid_gap"]), "", "",
             None),
            ("    extreme inputs, no dropout", "fz_step_q15", cyc(ax["plain"][0]),
             f"{ax['plain'][1]} of {ax['plain'][2]} above {GOAL_AVR_STEP:,}", f"<= {GOAL_AVR_STEP}",
             ax["plain"][1] == 0),
            ("    extreme inputs, 1 lost frame", "fz_step_q15", cyc(ax["gap1"][0]),
             f"{ax['gap1'][1]} of {ax['gap1'][2]} above {GOAL_AVR_STEP:,}", f"<= {GOAL_AVR_STEP}",
             ax["gap1"][1] == 0),
            ("    extreme inputs, 2+ lost frames", "fz_step_q15", cyc(ax["gap2"][0]),
             f"{ax['gap2'][1]} of {ax['gap2'][2]} above {GOAL_AVR_STEP:,}", f"<= {GOAL_AVR_STEP}",
             ax["gap2"][1] == 0)]
    if au:
        rows += [("    orientation pair as 2 tables, golden", "fz_step_q15", cyc(au["golden"][0]),
                  f"{au['golden'][1]} of {au['golden'][2]} above {GOAL_AVR_STEP:,} (not antisymmetric)", "", None),
                 ("    same, extreme inputs", "fz_step_q15", cyc(au["extremes"][0]),
                  f"{au['extremes'][1]} of {au['extremes'][2]} above {GOAL_AVR_STEP:,}", "", None)]
    rows += [("  same, CRUISE / HOLD steps (depth FPD)", "fz_step_q15",
              f"{cyc(a['step_q15_cruise'])} / {cyc(a['step_q15_hold'])}", "", "", None),
             ("  same, float step (soft float)", "fz_step", cyc(a["step_float"]), "", "", None)]
    m4 = cm["cortex-m4f"]
    rows.append(("M4F instructions / lookup", "fz_lookup_f32", cyc(m4["lookup_f32"]),
                 f"CMSIS arm_bilinear_interp_f32: {cyc(cmsis)} (no scaling / clamping)" if cmsis
                 else "CMSIS: not built", f"<= {GOAL_M4F_LOOKUP}", m4["lookup_f32"][1] <= GOAL_M4F_LOOKUP))
    rows.append(("  same, portable C (-DFZ_NO_ASM)", "fz_lookup_f32", cyc(m4["lookup_f32_c"]), "", "", None))
    rows.append(("  same, Q15 table", "fz_lookup_q15", cyc(cm["cortex-m4f-q15"]["lookup_q15"]), "", "", None))
    rows.append(("M4F instructions / step", "fz_step (float32)", cyc(m4["step_float"]), "", "", None))
    rows.append(("  same, fixed point", "fz_step_q15", cyc(cm["cortex-m4f-q15"]["step_q15"]), "", "", None))
    m0 = cm["cortex-m0plus"]
    rows.append(("M0+ instructions / lookup", "fz_lookup_q15", cyc(m0["lookup_q15"]), "", "", None))
    rows.append(("  same, float32 table (soft float)", "fz_lookup_f32", cyc(cm["cortex-m0plus-f32"]["lookup_f32"]),
                 "", "", None))
    rows.append(("M0+ instructions / step", "fz_step_q15", cyc(m0["step_q15"]), "", "", None))
    rows.append(("  same, float step (soft float)", "fz_step", cyc(m0["step_float"]), "", "", None))

    sizes = [("ATmega2560 (Q15 in PROGMEM, both steps)", build.sizes("atmega2560", a["elf"]))]
    for t in ("cortex-m4f", "cortex-m4f-q15", "cortex-m0plus", "cortex-m0plus-f32"):
        sizes.append((build.TARGETS[t].description, build.sizes(t, cm[t]["elf"])))

    print(f"fuzzygen MCU benchmark: {len(g.vectors)} golden vectors, {len(g.probes)} lookup probes; every result "
          "bit-exact with the Python mirror / host build")
    if args.markdown:
        print("\n| measurement | ours | value | anchor (same run) | goal | met |\n|---|---|---|---|---|---|")
        for r in rows:
            met = "" if r[5] is None else ("yes" if r[5] else "no")
            print(f"| {r[0].strip()} | `{r[1]}` | {r[2]} | {r[3]} | {r[4]} | {met} |")
        print("\n| target | fz_* flash | fz_* RAM |\n|---|---|---|")
        for name, s in sizes:
            print(f"| {name} | {s['fz_flash']:,} | {s['fz_ram']:,} |")
    else:
        print(f"\n{'measurement':<42} {'ours':<18} {'value':<22} {'goal':<7} met  anchor (same run)")
        for r in rows:
            met = "" if r[5] is None else ("yes" if r[5] else "NO")
            print(f"{r[0]:<42} {r[1]:<18} {r[2]:<22} {r[4]:<7} {met:<4} {r[3]}")
        print(f"\n{'target':<42} {'fz_* flash':>11} {'fz_* RAM':>9}   (code, tables, configuration)")
        for name, s in sizes:
            print(f"{name:<42} {s['fz_flash']:>11,} {s['fz_ram']:>9,}")
    if "naive" in anchors and not anchors["naive"][1]:
        print("warning: the naive lookup disagreed with fz_lookup_q15")
    print()
    for line in fuzz(g, args.fuzz_steps):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
