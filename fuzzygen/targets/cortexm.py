"""Cortex-M4F and Cortex-M0+ images under Unicorn: call the cross-compiled functions, count instructions.

:class:`Machine` loads the allocated sections of an ELF image (linked by
firmware/targets/cortex-m/link.ld: flash at 0, SRAM at 0x20000000) at their run addresses, so
``.data`` starts initialised, and calls functions the AAPCS way: integer and pointer arguments in
r0-r3, float arguments in s0-s1 on hard-float images (Cortex-M4F, ``-mfloat-abi=hard``) and as
bits in core registers on soft-float images (Cortex-M0+), the return address in LR pointing at
``fzt_halt``. ``count=True`` counts every executed instruction of the call (callees included, the
return instruction included) with a UC_HOOK_CODE hook.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FuzzygenError
from .vectors import RESULT_WORDS, Vector, bits_f32, f32_bits

FLASH, FLASH_SIZE = 0x00000000, 0x00080000
RAM, RAM_SIZE = 0x20000000, 0x00010000
STACK_TOP = RAM + RAM_SIZE


def available() -> bool:
    try:
        import unicorn  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class Elf:
    """The allocated sections and the symbol table of a little-endian ELF32 image."""

    sections: list[tuple[int, bytes | int]]   # (address, bytes) or (address, size) for NOBITS
    symbols: dict[str, int]

    @classmethod
    def read(cls, path: str | Path) -> "Elf":
        b = Path(path).read_bytes()
        if b[:4] != b"\x7fELF" or b[4] != 1 or b[5] != 1:
            raise FuzzygenError("not a little-endian ELF32 file", file=str(path))
        shoff, = struct.unpack_from("<I", b, 0x20)
        shentsize, shnum = struct.unpack_from("<HH", b, 0x2E)
        hdrs = [struct.unpack_from("<IIIIIIIIII", b, shoff + i * shentsize) for i in range(shnum)]
        sections = []
        for _name, typ, flags, addr, off, size, *_ in hdrs:
            if flags & 2 and size:  # SHF_ALLOC
                sections.append((addr, size if typ == 8 else b[off:off + size]))
        symbols = {}
        for _name, typ, _flags, _addr, off, size, link, *_ in hdrs:
            if typ != 2:  # SHT_SYMTAB
                continue
            stroff = hdrs[link][4]
            for o in range(off, off + size, 16):
                name, value = struct.unpack_from("<II", b, o)
                if name:
                    end = b.index(b"\0", stroff + name)
                    symbols[b[stroff + name:end].decode()] = value
        return cls(sections, symbols)


@dataclass
class Machine:
    """One Cortex-M image in Unicorn."""

    elf_path: Path
    cpu: str                              # "m4" or "m0"
    hard_float: bool
    elf: Elf = field(init=False)

    def __post_init__(self) -> None:
        from unicorn import UC_ARCH_ARM, UC_HOOK_CODE, UC_MODE_MCLASS, UC_MODE_THUMB, Uc
        from unicorn import arm_const as a

        self._a = a
        self._hook_kind = UC_HOOK_CODE
        self.elf = Elf.read(self.elf_path)
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        self.uc.ctl_set_cpu_model(a.UC_CPU_ARM_CORTEX_M4 if self.cpu == "m4" else a.UC_CPU_ARM_CORTEX_M0)
        self.uc.mem_map(FLASH, FLASH_SIZE)
        self.uc.mem_map(RAM, RAM_SIZE)
        for addr, data in self.elf.sections:
            self.uc.mem_write(addr, b"\0" * data if isinstance(data, int) else data)
        self.halt = self.sym("fzt_halt") & ~1
        self._count = 0

    def sym(self, name: str) -> int:
        try:
            return self.elf.symbols[name]
        except KeyError:
            raise FuzzygenError(f"symbol {name} is not in the image", file=str(self.elf_path)) from None

    def write(self, addr: int, data: bytes) -> None:
        self.uc.mem_write(addr, data)

    def read(self, addr: int, n: int) -> bytes:
        return bytes(self.uc.mem_read(addr, n))

    def _tick(self, uc, address, size, user_data) -> None:
        self._count += 1

    def call(self, fn: str | int, *args: int, floats: tuple[float, ...] = (), count: bool = False,
             max_instructions: int = 5_000_000) -> tuple[int, float | None, int]:
        """Call ``fn``; returns (r0, s0 on hard-float images, instructions executed or 0)."""
        a = self._a
        ints = [x & 0xFFFFFFFF for x in args]
        fl = list(floats)
        if fl and not self.hard_float:
            ints += [f32_bits(f) for f in fl]
            fl = []
        regs = (a.UC_ARM_REG_R0, a.UC_ARM_REG_R1, a.UC_ARM_REG_R2, a.UC_ARM_REG_R3)
        for r, v in zip(regs, ints):
            self.uc.reg_write(r, v)
        for r, f in zip((a.UC_ARM_REG_S0, a.UC_ARM_REG_S1), fl):
            self.uc.reg_write(r, f32_bits(f))
        self.uc.reg_write(a.UC_ARM_REG_SP, STACK_TOP)
        self.uc.reg_write(a.UC_ARM_REG_LR, self.halt | 1)
        addr = self.sym(fn) if isinstance(fn, str) else fn
        hook = None
        self._count = 0
        if count:
            hook = self.uc.hook_add(self._hook_kind, self._tick)
        try:
            self.uc.emu_start(addr | 1, self.halt, count=max_instructions)
        finally:
            if hook is not None:
                self.uc.hook_del(hook)
        if self.uc.reg_read(a.UC_ARM_REG_PC) & ~1 != self.halt:
            raise FuzzygenError(f"{fn} did not return within {max_instructions} instructions", file=str(self.elf_path))
        s0 = bits_f32(self.uc.reg_read(a.UC_ARM_REG_S0)) if self.hard_float else None
        return self.uc.reg_read(a.UC_ARM_REG_R0), s0, self._count


@dataclass
class CortexRun:
    results: list[list[int]] = field(default_factory=list)
    instr_q15: list[int] = field(default_factory=list)
    instr_float: list[int] = field(default_factory=list)


def run_vectors(m: Machine, vectors: list[Vector], prefix: str, fixed: bool) -> CortexRun:
    """Run the golden vectors through both steps of the image, counting each step's instructions."""
    out = CortexRun()
    cfg = m.sym(f"fz_{prefix}_vehicle")
    cfg_q = m.sym(f"fz_{prefix}_vehicle_q15") if fixed else 0
    vec, res = m.sym("fzt_vector"), m.sym("fzt_result")
    st, inp, o = m.sym("fzt_state"), m.sym("fzt_input"), m.sym("fzt_output")
    if fixed:
        stq, inq, oq = m.sym("fzt_state_q15"), m.sym("fzt_input_q15"), m.sym("fzt_output_q15")
    for v in vectors:
        m.write(vec, struct.pack("<15I", *v.words()))
        m.call("fzt_apply", cfg, cfg_q)
        if fixed:
            r0, _, n = m.call("fz_step_q15", cfg_q, stq, inq, oq, count=True)
            if r0 != 0:
                raise FuzzygenError("fz_step_q15 returned an error", file=str(m.elf_path))
            out.instr_q15.append(n)
        r0, _, n = m.call("fz_step", cfg, st, inp, o, count=True)
        if r0 != 0:
            raise FuzzygenError("fz_step returned an error", file=str(m.elf_path))
        out.instr_float.append(n)
        m.call("fzt_collect")
        out.results.append(list(struct.unpack(f"<{RESULT_WORDS}I", m.read(res, 4 * RESULT_WORDS))))
    return out


def run_lookups_q15(m: Machine, probes: list[tuple[int, int, int]], tables: list[str]) -> tuple[list[int], list[int]]:
    """fz_lookup_q15 on each probe: (results, instruction counts)."""
    addrs = [m.sym(t) for t in tables]
    res, counts = [], []
    for t, x, y in probes:
        r0, _, n = m.call("fz_lookup_q15", addrs[t], x, y, count=True)
        res.append(r0 - (1 << 32) if r0 & 0x80000000 else r0)
        counts.append(n)
    return [((r + 32768) & 0xFFFF) - 32768 for r in res], counts


def run_lookups_f32(m: Machine, points: list[tuple[int, float, float]], tables: list[str]) -> tuple[list[int], list[int]]:
    """fz_lookup_f32 on each (table, x, y): (result bits, instruction counts)."""
    addrs = [m.sym(t) for t in tables]
    res, counts = [], []
    for t, x, y in points:
        r0, s0, n = m.call("fz_lookup_f32", addrs[t], floats=(x, y), count=True)
        res.append(f32_bits(s0) if m.hard_float else r0)
        counts.append(n)
    return res, counts


def empty_counts(m: Machine) -> tuple[int, int]:
    """Instructions of the empty step and lookup functions (a call's floor: the return alone)."""
    _, _, a = m.call("fzt_empty_step", 0, 0, 0, 0, count=True)
    _, _, b = m.call("fzt_empty_lookup", 0, 0, 0, count=True)
    return a, b
