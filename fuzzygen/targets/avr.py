"""The ATmega2560 golden-vector firmware under simavr (Debian's ``simavr`` package).

:func:`run` builds the image with the vectors and probes in flash, runs
``simavr -m atmega2560 -f 16000000``, and parses the UART lines (simavr prints them on stderr,
coloured, with the newline shown as '.'). Cycle counts are Timer1 counts (prescaler 1) of each
call, minus the same count for an empty function with the same signature.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from . import build
from .. import cbind
from ..errors import FuzzygenError
from .vectors import RESULT_WORDS

SIMAVR = "simavr"
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@dataclass
class AvrRun:
    results: list[list[int]] = field(default_factory=list)     # 22 words per vector
    cycles_q15: list[int] = field(default_factory=list)        # fz_step_q15, call overhead removed
    cycles_float: list[int] = field(default_factory=list)      # fz_step
    lookups: list[int] = field(default_factory=list)           # fz_lookup_q15 results per probe
    cycles_lookup: list[int] = field(default_factory=list)
    overhead: tuple[int, int] = (0, 0)                          # empty step, empty lookup
    status: list[int] = field(default_factory=list)
    elf: Path | None = None


def available() -> bool:
    return shutil.which(SIMAVR) is not None and build.available("atmega2560")


def parse(text: str) -> AvrRun:
    """Parse simavr's output of the firmware."""
    run = AvrRun()
    raw_q, raw_f, raw_l = [], [], []
    done = False
    for line in _ANSI.sub("", text).splitlines():
        line = line.strip().rstrip(".").strip()
        if not line or line[0] not in "SVLED" or (len(line) > 1 and line[1] != " "):
            continue
        parts = line.split()
        vals = [int(x, 16) for x in parts[1:]]
        if parts[0] == "V":
            if vals[0] != len(run.results) or len(vals) != 1 + RESULT_WORDS + 3:
                raise FuzzygenError(f"simavr output out of order or cut: {line[:80]}")
            run.results.append(vals[1:1 + RESULT_WORDS])
            raw_q.append(vals[-3])
            raw_f.append(vals[-2])
            run.status.append(vals[-1])
        elif parts[0] == "L":
            run.lookups.append(vals[1] - (1 << 32) if vals[1] >= 1 << 31 else vals[1])
            raw_l.append(vals[2])
        elif parts[0] == "E":
            run.overhead = (vals[0], vals[1])
        elif parts[0] == "D":
            done = True
    if not done:
        raise FuzzygenError("the AVR firmware did not finish (no 'D' line from simavr)")
    run.cycles_q15 = [c - run.overhead[0] for c in raw_q]
    run.cycles_float = [c - run.overhead[0] for c in raw_f]
    run.cycles_lookup = [c - run.overhead[1] for c in raw_l]
    return run


def run(generated_c: str | Path, vector_words: list[list[int]], probes: list[tuple[int, int, int]],
        tables: list[str], *, timeout: float = 300.0, work: Path | None = None,
        extra_flags: tuple[str, ...] = ()) -> AvrRun:
    """Build and simulate the firmware; ``tables`` are the C symbols the probe indices refer to.

    ``extra_flags`` go to the compiler (e.g. ``-DFZ_NO_ASM`` for the portable C on AVR).
    """
    gen = Path(generated_c).resolve()
    prefix = gen.name[: -len("_tables.c")]
    # fzt_data.h is rewritten per run: a directory of this process, so that concurrent runs with
    # other vectors never compile each other's (the image cache is keyed by its bytes)
    work = work or cbind.cache_root() / "targets" / f"avr-data-{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    header = work / "fzt_data.h"
    build.write_avr_data(header, prefix, vector_words, probes, tables)
    elf = build.build("atmega2560", gen, data_header=header, extra_flags=extra_flags,
                      tag="c" if extra_flags else "")
    proc = subprocess.run([SIMAVR, "-m", "atmega2560", "-f", "16000000", str(elf)], capture_output=True, text=True,
                          timeout=timeout)
    result = parse(proc.stdout + proc.stderr)
    result.elf = elf
    return result
