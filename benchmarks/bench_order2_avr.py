"""Benchmark: what an order-2 (quadratic) mesh lookup costs on the ATmega2560.

The depth surface meets 1 us within 16 KB only as an order-2 mesh (docs/tables.md); the shipped
ATmega2560 image is built with FZ_MESH_ORDER1_ONLY because only the order-1 lookup has an
assembly version (firmware/src/fz_mesh_avr.S, counted <= 250 cycles, the goal). This:

  1. sizes the depth surface as `fuzzygen report --tolerance-us 1 --budget 16384 -o DIR` does (meshgen.size_system,
     Q15, 16 KB, order 2) and generates the openrov tables with depth on that mesh (the other
     surfaces as shipped: meshgen.size_tables with depth replaced), into a temporary directory;
  2. runs the order-2 portable C lookup (fz_mesh.c, the project's avr-gcc flags) under simavr on
     PROBE_SEED probes made as tests/test_mesh_avr.py makes them (uniform random Q15 inputs plus
     the corners; then every node / interval / bucket edge and crease diagonals), each result
     checked bit-exact against the Python mirror (sizing.mesh_lookup_q15, order 2);
  3. the same probes on the shipped order-1 depth mesh (assembly, and the portable C with
     -DFZ_NO_ASM) for the ratio;
  4. the Makefile's ATmega2560 image (one step) with the shipped tables and with depth on the
     order-2 mesh: flash / RAM, and which flags the build takes;
  5. the golden vectors' step cycles per mode in both harness images.

    python benchmarks/bench_order2_avr.py      # under a minute; exit 1 if a lookup disagrees with the mirror
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fuzzygen import codegen, meshgen, model, sampling, sizing, sil, tables  # noqa: E402
from fuzzygen.output import seal, write_files  # noqa: E402
from fuzzygen.targets import avr, build, golden  # noqa: E402

CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"
GENERATED = ROOT / "firmware" / "generated"
#: fixed before the first run, used nowhere else
PROBE_SEED = 20261230
N_RANDOM = 3000
MODES = {0: "CRUISE", 1: "AVOID", 2: "HOLD"}   # fz_step.h fz_mode_t
#: an order-2 assembly lookup counted from the order-1 assembly's counted costs (fz_mesh_avr.S's
#: comment block; docs/targets.md "Order-2 meshes on the ATmega2560"): (part, low, high) cycles
COUNTED_P2 = (("entry", 9, 9), ("two axes", 106, 106), ("diagonal bit, data pointer, nx", 14, 14),
              ("triangle choice", 3, 8), ("barycentrics", 6, 6),
              ("five weight products (24 + 5 shift), vertex -l, sixth weight", 163, 163),
              ("six corners, three rows", 48, 56), ("five node products on differences", 135, 150),
              ("rounding, int16 saturation, return", 17, 17))
GOAL = 250          # the order-1 assembly's counted cycles (fz_mesh_avr.S), the goal


def order2_tables(tmp: Path) -> tuple[Path, "sizing.Design"]:
    system = model.load_system(CONTROLLER)
    sized = meshgen.size_system(system, tolerance_us=1.0, budget=16384, dtypes=("q15",), orders=(2,))
    s2 = next(s for s in sized if s.controller.name == "depth")
    d2 = s2.designs["q15"]
    orig = meshgen.size_tables

    def patched(system_, c, progress=None):
        out = orig(system_, c, progress)
        if c.name != "depth":
            return out
        o = c.outputs[0]
        d32 = sizing.measure(system_, c, o, d2.mesh, "float32", s2.tolerance)
        designs = {"q15": d2, "float32": d32}
        bounds = {dt: meshgen.mesh_bound(d) for dt, d in designs.items()}
        for d in designs.values():
            d.met = d.met and bounds[d.dtype].value <= s2.tolerance
        old = out[o.name]
        out[o.name] = dataclasses.replace(old, designs=designs, bounds=bounds, tolerance=s2.tolerance)
        return out

    meshgen.size_tables = patched
    try:
        files = seal(codegen.render(system, tables.tabulate(system)), "openrov.json")
    finally:
        meshgen.size_tables = orig
    write_files(files, tmp)
    upu = sampling.us_per_unit(system, s2.controller, s2.output)
    print(f"1. depth order-2 mesh (1 us, 16 KB): {d2.mesh.shape[0]}x{d2.mesh.shape[1]} nodes, {d2.bytes} B, "
          f"bound {s2.bound('q15') * upu:.3f} us")
    return tmp / "openrov_tables.c", d2


def load_golden(gen_c: Path):
    real = sil.generated_sources
    sil.generated_sources = lambda system, generated_dir=None: gen_c
    try:
        return golden.load.__wrapped__()     # not the lru_cache: that holds the shipped tables' context
    finally:
        sil.generated_sources = real


def probes_of(g, k: int, rng) -> tuple[list, list]:
    """Random (N_RANDOM + 4 corners) and boundary probes of surface k (tests/test_mesh_avr.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    import test_mesh_avr as t   # noqa: E402  (its probe makers; pytest is only imported there)

    m = g.q15[g.surfaces[k]]
    rand = [(k, int(x), int(y)) for x, y in rng.integers(-32768, 32768, size=(N_RANDOM, 2))]
    rand += [(k, x, y) for x in (-32768, 32767) for y in (-32768, 32767)]
    return rand, t._boundary_probes(k, m, rng)


def run_probes(g, gen_c: Path, probes, extra=()):
    out, cyc = [], []
    for a in range(0, len(probes), 4000):
        r = avr.run(gen_c, [g.vectors[0].words()], probes[a:a + 4000], g.surfaces, extra_flags=extra)
        out += r.lookups
        cyc += r.cycles_lookup
    expect = [int(g.q15[g.surfaces[t]].lookup(np.array([x]), np.array([y]))[0]) for t, x, y in probes]
    bad = sum(1 for r, e in zip(out, expect) if r != e) + abs(len(out) - len(probes))
    return np.array(cyc), bad


def makefile_image(gen_dir: Path, tmp: Path) -> tuple[dict, list[str]]:
    """The Makefile's atmega2560 target (AVR_CFLAGS, Q15_DEF, Q15_SRC, AVR_SRC) on gen_dir."""
    text = (gen_dir / "openrov_tables.c").read_text()
    flags = [*build.WARN, "-Os", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-ffunction-sections", "-fdata-sections",
             *build.order1_flags(gen_dir / "openrov_tables.c"), "-DFZ_TABLE_FORMAT=FZ_FORMAT_Q15",
             *(f"-D{d}" for d in build.table_options(text))]
    fw = ROOT / "firmware"
    src = [fw / "src" / s for s in build.CORE] + [fw / "src" / "fz_step_q15.c", gen_dir / "openrov_tables.c",
                                                  gen_dir / "openrov_q15.c", fw / "targets" / "fz_target_main.c"]
    src += [fw / "src" / s for s in build.AVR_ASM]
    elf = tmp / f"fz_openrov_{gen_dir.name}.elf"
    subprocess.run(["avr-gcc", *flags, f"-I{fw / 'include'}", f"-I{gen_dir}", *map(str, src), "-Wl,--gc-sections",
                    "-o", str(elf)], check=True)
    nm = subprocess.run(["avr-nm", "-S", str(elf)], check=True, capture_output=True, text=True).stdout
    parts = {"depth table": 0, "mesh lookup code": 0, "data (RAM)": 0}
    for line in nm.splitlines():
        p = line.split()
        if len(p) != 4:
            continue
        size, kind, name = int(p[1], 16), p[2].lower(), p[3]
        if "depth_t_z" in name and kind in "tr":
            parts["depth table"] += size
        elif name.startswith("fz_mesh") and kind == "t":
            parts["mesh lookup code"] += size
        elif kind == "d":
            parts["data (RAM)"] += size
    return build.sizes("atmega2560", elf), [f for f in flags if f.startswith("-DFZ_")], parts


def stats(c: np.ndarray) -> str:
    return f"mean {c.mean():7.1f}  max {c.max():5d}  min {c.min():5d}"


def main() -> int:
    t0 = time.perf_counter()
    ok = True
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        gdir = tmp / "order2"
        gdir.mkdir()
        gen2, d2 = order2_tables(gdir)
        g2 = load_golden(gen2)
        g1 = golden.load()
        k = next(i for i, s in enumerate(g2.surfaces) if "depth" in s)
        m2, m1 = g2.q15[g2.surfaces[k]], g1.q15[g1.surfaces[k]]
        assert m2.order == 2 and m1.order == 1, (m2.order, m1.order)
        print(f"   surface {g2.surfaces[k]}: order {m2.order}, {m2.data.shape[1]}x{m2.data.shape[0]} Q15 nodes "
              f"(shipped: order {m1.order}, {m1.data.shape[1]}x{m1.data.shape[0]})")
        rng = np.random.default_rng(PROBE_SEED)
        r2, b2 = probes_of(g2, k, rng)
        rng = np.random.default_rng(PROBE_SEED)
        r1, b1 = probes_of(g1, k, rng)
        print(f"2. ATmega2560 cycles per fz_lookup_q15 (simavr, call overhead removed), seed {PROBE_SEED}, "
              f"goal {GOAL}:")
        rows = [("order 2, portable C (fz_mesh.c)", g2, gen2, (), r2, b2),
                ("order 1 shipped, assembly", g1, g1.generated_c, (), r1, b1),
                ("order 1 shipped, portable C (-DFZ_NO_ASM)", g1, g1.generated_c, ("-DFZ_NO_ASM",), r1, b1)]
        res = {}
        for name, g, gen, extra, rand, bnd in rows:
            for pname, pr in (("random", rand), ("boundary", bnd)):
                cyc, bad = run_probes(g, gen, pr, extra)
                ok &= bad == 0
                res[(name, pname)] = cyc
                print(f"   {name:<42} {pname:<8} {len(pr):5d} probes  {stats(cyc)}  "
                      f"{'bit-exact' if bad == 0 else f'{bad} DISAGREE'}  x{cyc.mean() / GOAL:.2f} of the goal")
        c2 = res[("order 2, portable C (fz_mesh.c)", "random")].mean()
        ca = res[("order 1 shipped, assembly", "random")].mean()
        cc = res[("order 1 shipped, portable C (-DFZ_NO_ASM)", "random")].mean()
        print(f"   ratios (random): order-2 C / order-1 C {c2 / cc:.2f}, order-1 C / order-1 assembly {cc / ca:.2f}; "
              f"order-2 C scaled by the order-1 C/assembly ratio: {c2 * ca / cc:.0f}")
        lo, hi = sum(p[1] for p in COUNTED_P2), sum(p[2] for p in COUNTED_P2)
        print(f"   order 2 in assembly, counted estimate (not written, not measured): {lo}..{hi} cycles "
              f"(x{lo / GOAL:.2f}..x{hi / GOAL:.2f} of the goal {GOAL}): "
              + ", ".join(f"{n} {a}" + (f"..{b}" if b != a else "") for n, a, b in COUNTED_P2))
        print("3. the Makefile's ATmega2560 image (one step, fz_target_main.c):")
        for label, gd in (("shipped tables", GENERATED), ("depth on the order-2 mesh", gdir)):
            sz, fl, parts = makefile_image(gd, tmp)
            print(f"   {label:<26} flash {sz['flash']:6d} B  RAM {sz['ram']:4d} B  (fz_* {sz['fz_flash']} / "
                  f"{sz['fz_ram']})  {' '.join(fl)}")
            print("   " + " " * 26 + "  ".join(f"{k} {v} B" for k, v in parts.items()))
        print("4. golden-vector step cycles (harness images, fz_step_q15, per mode):")
        for label, g in (("shipped", g1), ("depth order 2", g2)):
            r = avr.run(g.generated_c, [v.words() for v in g.vectors], [(0, 0, 0)], g.surfaces)
            modes = {}
            for fr, c in zip(g.fixed_results, r.cycles_q15):
                modes.setdefault(MODES.get(int(fr["mode"]), fr["mode"]), []).append(c)
            exact = r.results == g.expected_q15
            print(f"   {label:<14} " + "  ".join(f"{mo}: mean {np.mean(c):.0f} max {max(c)}" for mo, c in modes.items())
                  + f"  {'results as the host mirror' if exact else 'RESULTS DIFFER'}")
            ok &= exact
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
