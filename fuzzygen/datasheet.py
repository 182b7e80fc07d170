"""The datasheet that ``make firmware`` prints: what it built, measured on it.

    python -m fuzzygen.datasheet CONTROLLER.yaml [--build DIR] [--quick]

* **Images**: flash and RAM of each image under ``DIR`` (whole image, and the ``fz_*`` symbols --
  code, tables, configuration -- which is what an existing firmware grows by), the step it calls,
  and whether it uses the heap.
* **Control step**: cycles on the ATmega2560 (simavr at 16 MHz, Timer1) over the golden vectors
  and the random extreme inputs, instructions on the Cortex-M4F and M0+ (Unicorn) for both steps.
  The counts are taken on the golden-vector images, built from the same sources with the same
  flags as the shipped ones, after checking that every result word equals the Python mirror.
* **Surfaces**: per table its scheme, grid, bytes and error bound (the manifest's claim).

Exit 0; 1 on a user error (missing build, unreadable manifest); 3 when a goal the datasheet
checks is not met (AVR AVOID step over 2,000 cycles, image over the MCU's flash or RAM, heap use,
or the Cortex-M4F image not shipping its faster step).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

from .errors import FuzzygenError

F_CPU = 16e6
GOAL_AVR_STEP = 2000
#: per surface: the bound of the shipped table, µs of ESC pulse, and its bytes (informative: the
#: controller file's own tolerance is what fails the datasheet)
GOAL_SURFACE_US = 1.0
GOAL_SURFACE_BYTES = 16384
GOAL_AVR_LOOKUP = 250
#: flash / RAM of the MCUs the images are measured against
MCU = {"atmega2560": ("ATmega2560", 40 * 1024, 1024), "atmega328p": ("ATmega328P (Arduino Uno)", 32 * 1024, 2048)}

#: the images of ``make firmware``: (label, path under the build dir, size target, step called)
IMAGES = (
    ("ATmega2560", "atmega2560/fz_openrov.elf", "atmega2560", "fz_step_q15"),
    ("Cortex-M4F", "cortex-m4f/fz_openrov.elf", "cortex-m4f", "fz_step_q15"),
    ("Cortex-M0+", "cortex-m0plus/fz_openrov.elf", "cortex-m0plus", "fz_step_q15"),
)


def _uses_heap(nm_tool: str, elf: Path) -> bool:
    out = subprocess.run([nm_tool, str(elf)], check=True, capture_output=True, text=True).stdout
    return any(line.split()[-1] in ("malloc", "_malloc_r", "calloc", "realloc", "free") for line in out.splitlines()
               if line.split())


def image_rows(build_dir: Path) -> list[dict]:
    from .targets import build

    rows = []
    for label, rel, target, step in IMAGES:
        elf = build_dir / rel
        size_tool, nm_tool = build.TARGETS[target].tools
        if not elf.exists() or shutil.which(size_tool) is None:
            rows.append({"label": label, "built": False})
            continue
        s = build.sizes(target, elf)
        rows.append({"label": label, "built": True, "step": step, "heap": _uses_heap(nm_tool, elf), **s})
    return rows


def surface_rows(manifest: dict) -> list[dict]:
    rows = []
    for name, s in sorted(manifest["surfaces"].items()):
        q = s["error_q15"]
        bound = s.get("bound_q15", {}).get("value")
        scheme = s.get("scheme", "uniform")
        rows.append({"name": name, "scheme": "bilinear" if scheme == "uniform" else scheme,
                     "grid": f"{s['nx']}x{s['ny']}", "bytes": s["bytes_q15"], "us_per_unit": s["us_per_unit"],
                     "sample_max": q["max"], "bound": bound, "mirrored": s.get("mirrored_by"),
                     "tolerance": s.get("tolerance")})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fuzzygen.datasheet", description=__doc__.split("\n\n")[0])
    ap.add_argument("controller", help="the controller file the images were built from")
    ap.add_argument("--build", default="build", help="the build directory of make firmware (default: build)")
    ap.add_argument("--generated", help="folder of the generated files (default: firmware/generated)")
    ap.add_argument("--quick", action="store_true", help="golden vectors only (no random extreme steps)")
    args = ap.parse_args(argv)
    try:
        return _run(args)
    except FuzzygenError as exc:
        print(str(exc), file=sys.stderr)
        return 1


def _run(args) -> int:
    from . import cbind, model, sizing
    from .targets import avr, cortexm, golden, measure

    system = model.load_system(args.controller)
    gen_dir = Path(args.generated) if args.generated else cbind.firmware_dir() / "generated"
    mpath = gen_dir / f"{system.name.lower()}.json"
    try:
        manifest = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        raise FuzzygenError(f"cannot read the manifest: {exc}", file=str(mpath)) from None
    if manifest.get("sha256") != system.sha256:
        raise FuzzygenError(f"generated from another version of {system.basename}: run make firmware",
                            file=str(mpath))
    build_dir = Path(args.build)
    failed: list[str] = []

    print(f"fuzzygen datasheet: {system.basename} (SHA-256 {system.sha256[:12]}), images in {build_dir}/")
    print("\nImages (firmware/targets/fz_target_main.c; flash = text + data, RAM = data + bss, no heap)")
    print(f"  {'target':<12} {'step':<12} {'image flash':>12} {'image RAM':>10} {'fz_* flash':>11} {'fz_* RAM':>9}")
    imgs = image_rows(build_dir)
    for r in imgs:
        if not r["built"]:
            print(f"  {r['label']:<12} not built (toolchain missing)")
            continue
        print(f"  {r['label']:<12} {r['step']:<12} {r['flash']:>10,} B {r['ram']:>8,} B {r['fz_flash']:>9,} B "
              f"{r['fz_ram']:>7,} B{'  USES THE HEAP' if r['heap'] else ''}")
        if r["heap"]:
            failed.append(f"{r['label']} image uses the heap")
        if r["label"] == "ATmega2560":
            for key in ("atmega2560", "atmega328p"):
                name, flash, ram = MCU[key]
                fits = r["flash"] <= flash and r["ram"] <= ram
                goal = key == "atmega2560"
                print(f"  {'':<12} {'against ' + name + f' ({flash // 1024} KB flash, {ram:,} B RAM)':<60} "
                      f"{'fits' if fits else 'does NOT fit'}{' (goal)' if goal else ''}")
                if goal and not fits:
                    failed.append(f"ATmega2560 image over {flash // 1024} KB flash / {ram} B RAM")

    g = golden.load(args.controller)
    print("\nControl step (golden-vector images of the same sources and flags; every result bit-exact with "
          "the Python mirror)")
    if avr.available():
        a = measure.avr_golden(g)
        line = (f"  ATmega2560, simavr 16 MHz: fz_step_q15 AVOID mean {a['avoid'].mean:,.0f}, max {a['avoid'].max:,} "
                f"cycles ({a['avoid'].max / F_CPU * 1e6:.0f} us) over {a['avoid'].n} golden steps")
        print(line)
        worst = a["avoid"].max
        if not args.quick:
            x = measure.avr_extremes(g)
            print(f"  {'':<28}random extreme inputs: mean {x['all'].mean:,.0f}, max {x['all'].max:,} over "
                  f"{x['all'].n:,} AVOID steps of {x['steps'].n * x['steps'].max:,} random steps (no dropout max {x['plain'].max:,}, after 1 lost frame "
                  f"{x['gap1'].max:,}, after 2+ {x['gap2'].max:,})")
            worst = max(worst, x["all"].max)
        print(f"  {'':<28}CRUISE mean {a['cruise'].mean:,.0f} (max {a['cruise'].max:,}), HOLD mean "
              f"{a['hold'].mean:,.0f} (max {a['hold'].max:,}); one lookup mean {a['lookup'].mean:.0f}, max "
              f"{a['lookup'].max} cycles")
        by = a["lookup_by"]
        # the longest path of each mesh's lookup, counted from fz_mesh_avr.S (sizing's cycle model;
        # tests/test_mesh_avr.py checks no probe exceeds it): the figure the goal is held to
        counted = {s: sizing.avr_lookup_cycles(g.q15[s].x, g.q15[s].y) for s in g.surfaces
                   if isinstance(g.q15.get(s), sizing.MeshTableQ15)}
        print(f"  {'':<28}lookup by surface: " + "; ".join(
            f"{name.removeprefix(f'fz_{g.prefix}_')} {st.mean:.0f} (max {st.max}"
            + (f", counted {counted[name]}" if name in counted else "") + ")" for name, st in by.items()))
        lookup_worst = max([a["lookup"].max, *counted.values()])
        print(f"  {'':<28}goals: AVOID step <= {GOAL_AVR_STEP:,}: {'met' if worst <= GOAL_AVR_STEP else 'NOT MET'}; "
              f"lookup <= {GOAL_AVR_LOOKUP}: {'met' if lookup_worst <= GOAL_AVR_LOOKUP else 'NOT MET'}"
              + (f" (counted worst {max(counted.values())})" if counted else ""))
        if worst > GOAL_AVR_STEP:
            failed.append(f"ATmega2560 AVOID step {worst} cycles > {GOAL_AVR_STEP}")
        if lookup_worst > GOAL_AVR_LOOKUP:
            failed.append(f"ATmega2560 lookup {lookup_worst} cycles > {GOAL_AVR_LOOKUP}")
    else:
        print("  ATmega2560: simavr / avr-gcc not installed")
    if cortexm.available():
        c = measure.cortex(g)
        m4q, m4f, m0 = c["cortex-m4f-q15"], c["cortex-m4f"], c["cortex-m0plus"]
        faster = "fz_step_q15" if m4q["avoid_q15"].max <= m4f["avoid_float"].max else "fz_step"
        print(f"  Cortex-M4F, Unicorn: fz_step_q15 AVOID mean {m4q['avoid_q15'].mean:,.0f}, max "
              f"{m4q['avoid_q15'].max:,} instructions; fz_step (float32) mean {m4f['avoid_float'].mean:,.0f}, "
              f"max {m4f['avoid_float'].max:,}: shipped fz_step_q15 ({'the faster' if faster == 'fz_step_q15' else 'NOT the faster'})")
        print(f"  {'':<21}one lookup: fz_lookup_q15 (shipped) {m4q['lookup_q15'].max} instructions, fz_lookup_f32 "
              f"{m4f['lookup_f32'].max}")
        print(f"  Cortex-M0+, Unicorn: fz_step_q15 AVOID mean {m0['avoid_q15'].mean:,.0f}, max {m0['avoid_q15'].max:,} "
              f"instructions (soft-float fz_step: mean {m0['avoid_float'].mean:,.0f}); one lookup "
              f"{m0['lookup_q15'].max} instructions")
        if faster != "fz_step_q15":
            failed.append("the Cortex-M4F image does not ship its faster step")
    else:
        print("  Cortex-M: arm-none-eabi-gcc / unicorn not installed")

    print(f"\nSurfaces ({mpath.name}; error in output units and in us of ESC pulse: k_tau x steepest PWM slope)")
    print(f"  {'surface':<22} {'scheme':<9} {'grid':<8} {'Q15 bytes':>9}  {'error bound':>22}  "
          f"{'tolerance':>9}  {'<= 1 us, 16 KB':<15} sample max")
    for r in surface_rows(manifest):
        bound = (f"{r['bound']:.5f} ({r['bound'] * r['us_per_unit']:5.2f} us)" if r["bound"] is not None
                 else "no bound recorded")
        note = f"  (read as -{r['mirrored']})" if r["mirrored"] else ""
        tol = f"{r['tolerance'] * r['us_per_unit']:.2f} us" if r["tolerance"] else "-"
        goal = (r["bound"] is not None and r["bound"] * r["us_per_unit"] <= GOAL_SURFACE_US
                and r["bytes"] <= GOAL_SURFACE_BYTES)
        print(f"  {r['name']:<22} {r['scheme']:<9} {r['grid']:<8} {r['bytes']:>9,}  {bound:>22}  {tol:>9}  "
              f"{'met' if goal else 'NOT MET':<15} {r['sample_max']:.5f} ({r['sample_max'] * r['us_per_unit']:.2f} us){note}")
        if r["tolerance"] and (r["bound"] is None or r["bound"] > r["tolerance"]):
            failed.append(f"{r['name']}: bound above the tolerance its controller file asks")
    if failed:
        print("\ngoals not met: " + "; ".join(failed))
        return 3
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
