"""Host hardening: the C core under AddressSanitizer + UndefinedBehaviorSanitizer, libFuzzer, cppcheck.

:func:`build_check` compiles firmware/targets/host/fzt_host_check.c with the core, the generated
tables and configurations: with ``gcc -fsanitize=address,undefined,float-cast-overflow`` (golden
vectors and a seeded random step stream) or with ``clang -fsanitize=fuzzer,address,undefined``
(libFuzzer). Every sanitizer report is fatal (``-fno-sanitize-recover=all``).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

from .. import cbind
from ..errors import FuzzygenError
from .build import CORE

SAN = ("-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1:halt_on_error=1",
       "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}


def libfuzzer_available() -> bool:
    """clang with the libFuzzer runtime (Debian: clang + libclang-rt-dev)."""
    if shutil.which("clang") is None:
        return False
    probe = subprocess.run(["clang", "-print-resource-dir"], capture_output=True, text=True)
    root = Path(probe.stdout.strip())
    return any(root.glob("lib/**/libclang_rt.fuzzer*.a"))


def _config_header(out: Path, prefix: str) -> None:
    text = (f'#include "{prefix}_tables.h"\n#define FZT_VEHICLE fz_{prefix}_vehicle\n'
            "#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15\n"
            f'#include "{prefix}_q15.h"\n#define FZT_VEHICLE_Q15 fz_{prefix}_vehicle_q15\n'
            f"#define FZT_VEHICLE_Q15_PTR (&fz_{prefix}_vehicle_q15)\n"
            "#else\n#define FZT_VEHICLE_Q15_PTR 0\n#endif\n")
    p = out / "fzt_host_config.h"
    if not p.exists() or p.read_text() != text:
        p.write_text(text)


def build_check(generated_c: str | Path, fmt: str, fuzzer: bool = False) -> Path:
    """The sanitizer (or libFuzzer) build of fzt_host_check; returns the executable."""
    fw = cbind.firmware_dir()
    gen = Path(generated_c).resolve()
    prefix = gen.name[: -len("_tables.c")]
    src = [fw / "src" / s for s in CORE] + [gen, fw / "targets" / "common" / "fzt_harness.c",
                                            fw / "targets" / "host" / "fzt_host_check.c"]
    if fmt == "q15":
        src += [fw / "src" / "fz_step_q15.c", gen.with_name(f"{prefix}_q15.c")]
    cc = "clang" if fuzzer else os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise FuzzygenError(f"{cc} is not installed")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1", f"-DFZ_TABLE_FORMAT={cbind.FORMATS[fmt]}", *SAN]
    if fuzzer:
        flags = [f.replace("-fsanitize=address", "-fsanitize=fuzzer,address") for f in flags] + ["-DFZT_LIBFUZZER"]
    h = hashlib.sha256(" ".join([cc, *flags]).encode())
    for p in src + sorted((fw / "include").glob("*.h")) + sorted((fw / "targets" / "common").glob("*.h")):
        h.update(p.read_bytes())
    out = cbind.cache_root() / "sanitize" / f"{'fuzz' if fuzzer else 'asan'}-{fmt}-{h.hexdigest()[:12]}"
    exe = out / "fzt_host_check"
    if exe.exists():
        return exe
    out.mkdir(parents=True, exist_ok=True)
    with cbind.build_lock(out / "build.lock"):    # processes wanting this build do it once
        if exe.exists():
            return exe
        _config_header(out, prefix)
        incs = [fw / "include", gen.parent, fw / "targets" / "common", out]
        tmp = f"{exe}.{os.getpid()}.tmp"
        cmd = [cc, *flags, *(f"-I{i}" for i in incs), *map(str, src), "-lm", "-o", tmp]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FuzzygenError(f"the sanitizer build failed:\n{' '.join(cmd)}\n{proc.stderr}")
        Path(tmp).replace(exe)
    return exe


def _env() -> dict:
    env = dict(os.environ)
    env.update(ENV)
    return env


def run_vectors(exe: Path, vector_words: list[list[int]], work: Path) -> list[list[int]]:
    """Golden vectors through the sanitizer build; returns the 22 result words per vector."""
    work.mkdir(parents=True, exist_ok=True)
    f = work / "vectors.txt"
    f.write_text("".join(" ".join(f"{w:08x}" for w in v) + "\n" for v in vector_words))
    proc = subprocess.run([str(exe), "vectors", str(f)], capture_output=True, text=True, env=_env(), timeout=300)
    if proc.returncode != 0:
        raise FuzzygenError(f"{exe.name} vectors failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return [[int(x, 16) for x in line.split()] for line in proc.stdout.splitlines()]


def run_random(exe: Path, steps: int, seed: int = 1) -> int:
    """A seeded random step stream; returns the number of steps run (raises on any report)."""
    proc = subprocess.run([str(exe), "random", str(steps), str(seed)], capture_output=True, text=True, env=_env(),
                          timeout=900)
    if proc.returncode != 0:
        raise FuzzygenError(f"{exe.name} random failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return int(re.search(r"(\d+) steps, 0 failures", proc.stdout).group(1))


def run_libfuzzer(exe: Path, runs: int, work: Path, seed: int = 1, max_len: int = 1024) -> int:
    """``runs`` libFuzzer iterations; returns the number of steps executed (raises on a crash)."""
    import random

    corpus = work / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    rnd = random.Random(seed)
    for k in range(8):  # full-length seeds, so mutations start from inputs that run many steps
        (corpus / f"seed{k}").write_bytes(bytes(rnd.getrandbits(8) for _ in range(max_len)))
    proc = subprocess.run([str(exe), f"-runs={runs}", f"-seed={seed}", f"-max_len={max_len}", "-len_control=0",
                           "-print_final_stats=1",
                           f"-artifact_prefix={work}/", str(corpus)], capture_output=True, text=True, env=_env(),
                          timeout=1800, cwd=work)
    if proc.returncode != 0:
        raise FuzzygenError(f"libFuzzer found a failure ({proc.returncode}):\n{proc.stderr[-4000:]}")
    m = re.findall(r"fzt_host_check: (\d+) steps", proc.stderr)
    return int(m[-1]) if m else 0


def cppcheck(paths: list[Path], includes: list[Path], defines: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """cppcheck over C sources (warnings, style, performance, portability; any finding fails).

    Not reported: ``variableScope`` (the core declares its variables at the start of a block, as
    C89 code does), ``unusedFunction`` (a library), ``missingIncludeSystem`` (toolchain headers).
    """
    cmd = ["cppcheck", "--std=c99", "--enable=warning,style,performance,portability", "--error-exitcode=1",
           "--inline-suppr", "--quiet", "--suppress=missingIncludeSystem", "--suppress=unusedFunction",
           "--suppress=variableScope",
           *(f"-D{d}" for d in defines), *(f"-I{i}" for i in includes), *map(str, paths)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)
