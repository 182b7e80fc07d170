"""Cross-compiling the C core and the golden-vector harness for the MCU targets.

Every image is built with the strict warning set of the Makefile (``-Werror``) and cached under
``build/targets/<target>-<hash>/`` by the hash of its sources and flags. Targets:

=================  ========================================  ======  ===============================
name               compiler flags                            tables  steps in the image
=================  ========================================  ======  ===============================
atmega2560         avr-gcc -mmcu=atmega2560 -Os              Q15     fz_step_q15, fz_step (soft float)
cortex-m4f         arm-none-eabi-gcc -mcpu=cortex-m4 hard FP  float32 fz_step
cortex-m4f-q15     same, FZ_FORMAT_Q15                       Q15     fz_step_q15, fz_step
cortex-m0plus      -mcpu=cortex-m0plus -mfloat-abi=soft      Q15     fz_step_q15, fz_step (soft float)
cortex-m0plus-f32  same, FZ_FORMAT_F32                       float32 fz_step (soft float)
=================  ========================================  ======  ===============================
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from .. import cbind
from ..errors import FuzzygenError

WARN = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow",
        "-Wdouble-promotion", "-Wfloat-equal", "-Wcast-align")
CORE = ("fz_table.c", "fz_mesh.c", "fz_mixer.c", "fz_step.c")
# the AVR assembly (cores with MUL; empty elsewhere): the mesh lookup, the uniform-grid lookups and
# the integer step, beside the portable C they replace
AVR_ASM = ("fz_mesh_avr.S", "fz_table_avr.S", "fz_step_q15_avr.S")
M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
M0P = ("-mcpu=cortex-m0plus", "-mthumb", "-mfloat-abi=soft")


@dataclass(frozen=True)
class Target:
    name: str
    kind: str                  # "avr" or "cortex-m"
    cc: str
    arch: tuple[str, ...]
    fmt: str                   # "q15" or "f32"
    description: str

    @property
    def tools(self) -> tuple[str, str]:
        """(size, nm) of the toolchain."""
        pre = "avr-" if self.kind == "avr" else "arm-none-eabi-"
        return pre + "size", pre + "nm"

    @property
    def has_fixed(self) -> bool:
        return self.fmt == "q15"


TARGETS = {t.name: t for t in (
    Target("atmega2560", "avr", "avr-gcc", ("-mmcu=atmega2560", "-DF_CPU=16000000UL"), "q15",
           "ATmega2560, 16 MHz (OpenROV 2.x)"),
    Target("cortex-m4f", "cortex-m", "arm-none-eabi-gcc", M4F, "f32", "Cortex-M4F, float32 tables"),
    Target("cortex-m4f-q15", "cortex-m", "arm-none-eabi-gcc", M4F, "q15", "Cortex-M4F, Q15 tables"),
    Target("cortex-m0plus", "cortex-m", "arm-none-eabi-gcc", M0P, "q15", "Cortex-M0+ (SAMD21), Q15 tables"),
    Target("cortex-m0plus-f32", "cortex-m", "arm-none-eabi-gcc", M0P, "f32", "Cortex-M0+, float32 tables"),
)}

#: Symbols the Unicorn runner calls or reads (kept by the linker).
KEEP = ("fz_step", "fz_lookup_f32", "fz_lookup_q15", "fz_state_init", "fzt_apply", "fzt_collect",
        "fzt_empty_step", "fzt_empty_lookup", "fzt_vector", "fzt_result", "fzt_state", "fzt_input",
        "fzt_output")
KEEP_Q15 = ("fz_step_q15", "fz_state_q15_init", "fzt_state_q15", "fzt_input_q15", "fzt_output_q15")


def available(target: str) -> bool:
    """Whether the cross compiler of ``target`` is installed."""
    return shutil.which(TARGETS[target].cc) is not None


def _prefix(generated_c: Path) -> str:
    return generated_c.name[: -len("_tables.c")]


def write_avr_data(path: Path, prefix: str, vector_words: list[list[int]], probes: list[tuple[int, int, int]],
                   tables: list[str]) -> None:
    """fzt_data.h of the AVR firmware: vectors and probes in flash above the code, the configurations."""
    lines = [f'#include "{prefix}_q15.h"', "", f"#define FZT_VEHICLE fz_{prefix}_vehicle",
             f"#define FZT_VEHICLE_Q15 fz_{prefix}_vehicle_q15", f"#define FZT_N_VECTORS {len(vector_words)}u",
             f"#define FZT_N_PROBES {len(probes)}u", "",
             "/* above the code: read with memcpy_PF (the Q15 tables keep the low 64 KB) */",
             f"static const uint32_t fzt_vector_words[{max(1, 15 * len(vector_words))}] "
             '__attribute__((section(".text.fzt_vectors"), used)) = {']
    for w in vector_words:
        lines.append("    " + ", ".join(f"0x{x:08x}u" for x in w) + ",")
    if not vector_words:
        lines.append("    0u")
    lines += ["};", f"static const int16_t fzt_probe_words[{max(1, 3 * len(probes))}] "
              '__attribute__((section(".text.fzt_probes"), used)) = {']
    for t, x, y in probes:
        lines.append(f"    {t}, {x}, {y},")
    if not probes:
        lines.append("    0")
    lines += ["};", "static const fz_table_q15_t *const fzt_tables[] = {",
              "    " + ", ".join(f"&{s}" for s in tables), "};", ""]
    text = "\n".join(lines)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


#: What the generated tables write for a uniform Q15 table (tables.c.j2): its #error under FZ_Q15_MESH_ONLY.
UNIFORM_Q15_MARK = "build without FZ_Q15_MESH_ONLY"


#: What they write for a Q15 mesh without the fast flag: its #error under FZ_MESH_FAST_ONLY.
SLOW_MESH_MARK = "build without FZ_MESH_FAST_ONLY"


def mesh_only_defines(generated_c: str | Path) -> tuple[str, ...]:
    """The table options the generated tables allow: ``FZ_Q15_MESH_ONLY`` when every Q15 table is
    a mesh (the uniform-grid lookup code is then left out, fz_table.c), ``FZ_MESH_FAST_ONLY`` when
    every Q15 mesh has the fast flag (the portable-C mesh lookup is then left out of AVR images
    and reduced to the fast meshes' path elsewhere, fz_mesh.c). The Makefile's Q15 images and the
    Arduino library (fz_options.h) decide the same way."""
    return table_options(Path(generated_c).read_text())


def table_options(text: str) -> tuple[str, ...]:
    """:func:`mesh_only_defines` of the generated tables' text."""
    return tuple(d for d, mark in (("FZ_Q15_MESH_ONLY", UNIFORM_Q15_MARK), ("FZ_MESH_FAST_ONLY", SLOW_MESH_MARK))
                 if mark not in text)


#: What they write for an order-2 mesh: its #error under FZ_MESH_ORDER1_ONLY.
ORDER2_MESH_MARK = "build without FZ_MESH_ORDER1_ONLY"


def order1_flags(generated_c: str | Path) -> tuple[str, ...]:
    """``-DFZ_MESH_ORDER1_ONLY`` when no generated table is an order-2 mesh (the quadratic lookups
    are then left out, fz_mesh.h): what the Makefile passes to the ATmega2560 image."""
    return () if ORDER2_MESH_MARK in Path(generated_c).read_text() else ("-DFZ_MESH_ORDER1_ONLY",)


def mesh_only_flags(generated_c: str | Path) -> tuple[str, ...]:
    """:func:`mesh_only_defines` as compiler flags."""
    return tuple(f"-D{d}" for d in mesh_only_defines(generated_c))


def build(target: str, generated_c: str | Path, *, data_header: Path | None = None, out_root: Path | None = None,
          extra_sources: tuple[Path, ...] = (), extra_flags: tuple[str, ...] = (), tag: str = "") -> Path:
    """Build the test image of ``target``; returns the ELF path.

    ``data_header`` is the fzt_data.h of an AVR image (:func:`write_avr_data`).
    """
    t = TARGETS[target]
    if shutil.which(t.cc) is None:
        raise FuzzygenError(f"{t.cc} is not installed (make test installs the cross toolchains)")
    fw = cbind.firmware_dir()
    gen = Path(generated_c).resolve()
    prefix = _prefix(gen)
    src = [fw / "src" / s for s in CORE] + [gen, fw / "targets" / "common" / "fzt_harness.c"]
    if t.has_fixed:
        src += [fw / "src" / "fz_step_q15.c", gen.with_name(f"{prefix}_q15.c")]
    incs = [fw / "include", gen.parent, fw / "targets" / "common"]
    flags = [*WARN, "-Os", *t.arch, f"-DFZ_TABLE_FORMAT={cbind.FORMATS[t.fmt]}", "-ffunction-sections",
             "-fdata-sections", *(mesh_only_flags(gen) if t.fmt == "q15" else ()),
             *(order1_flags(gen) if t.kind == "avr" else ()), *extra_flags]
    avr_inc = gen.with_name(f"{prefix}_q15_avr.inc")
    if t.kind == "avr" and t.has_fixed and avr_inc.is_file():   # the step specialised to its configuration
        flags.append(f'-DFZ_Q15_AVR_INC="{avr_inc.name}"')
    if t.kind == "avr":
        if data_header is None:
            raise ValueError("the AVR image needs its fzt_data.h")
        src += [fw / "src" / s for s in AVR_ASM] + [fw / "targets" / "atmega2560" / "fzt_avr_main.c"]
        incs.append(Path(data_header).parent)
        ldflags = ["-Wl,--gc-sections"]
    else:
        src.append(fw / "targets" / "cortex-m" / "startup.c")
        keep = KEEP + (KEEP_Q15 if t.has_fixed else ()) + (f"fz_{prefix}_vehicle",) + \
            ((f"fz_{prefix}_vehicle_q15",) if t.has_fixed else ())
        ldflags = ["-nostartfiles", "-T", str(fw / "targets" / "cortex-m" / "link.ld"), "-Wl,--gc-sections",
                   "--specs=nano.specs", *(f"-Wl,-u,{s}" for s in keep)]
    src += list(extra_sources)
    h = hashlib.sha256()
    for part in [t.cc, *flags, *ldflags, *map(str, src), tag]:
        h.update(part.encode())
    for p in src + sorted((fw / "include").glob("*.h")) + sorted((fw / "targets" / "common").glob("*.h")) + \
            [gen.with_name(f"{prefix}_tables.h"), gen.with_name(f"{prefix}_q15.h"), avr_inc] + \
            ([Path(data_header)] if data_header else []):
        if p.exists():
            h.update(p.read_bytes())
    out = (out_root or cbind.cache_root() / "targets") / f"{target}{('-' + tag) if tag else ''}-{h.hexdigest()[:12]}"
    elf = out / "image.elf"
    if elf.exists():
        return elf
    out.mkdir(parents=True, exist_ok=True)
    with cbind.build_lock(out / "image.lock"):    # processes wanting this image build it once
        if elf.exists():
            return elf
        tmp = f"{elf}.{os.getpid()}.tmp"
        cmd = [t.cc, *flags, *(f"-I{i}" for i in incs), *map(str, src), *ldflags, "-o", tmp]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FuzzygenError(f"building the {target} image failed:\n{' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
        Path(tmp).replace(elf)
    return elf


def sizes(target: str, elf: Path) -> dict[str, int]:
    """Flash and RAM of an image: whole image and the fz_* symbols (code, tables, configuration)."""
    size_tool, nm_tool = TARGETS[target].tools
    out = subprocess.run([size_tool, "-A", str(elf)], check=True, capture_output=True, text=True).stdout
    sec = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    text = sum(v for k, v in sec.items() if k in (".text", ".rodata", ".ARM.exidx", ".vectors"))
    data, bss = sec.get(".data", 0), sec.get(".bss", 0)
    fz_flash = fz_ram = 0
    nm = subprocess.run([nm_tool, "-S", "--size-sort", str(elf)], check=True, capture_output=True, text=True).stdout
    for line in nm.splitlines():
        p = line.split()
        if len(p) != 4 or not p[3].startswith("fz_"):
            continue
        size, kind = int(p[1], 16), p[2].lower()
        if kind in "tr":
            fz_flash += size
        elif kind == "d":
            fz_flash += size
            fz_ram += size
        elif kind == "b":
            fz_ram += size
    return {"flash": text + data, "ram": data + bss, "fz_flash": fz_flash, "fz_ram": fz_ram}
