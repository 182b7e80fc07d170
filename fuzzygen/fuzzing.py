"""Seeded mutation fuzzers for everything a user hands to ``fuzzygen`` and ``lvs``.

Five input kinds: controller YAML (``fuzzygen generate``), MATLAB ``.fis`` and IEC 61131-7
``.fcl`` (``fuzzygen import``, then ``generate`` on what it wrote), scenario files
(``fuzzygen simulate``) and camera frames (``lvs measure`` on a directory). Each case is a
file (or directory) derived from a seed input by a few mutations drawn from ``random.Random(seed)``
(text-level: bytes, lines, control characters, hostile snippets; structure-level: a field
replaced by a hostile value, deleted, duplicated or renamed) or one of the fixed hostile cases
(alias bombs, recursion, deep nesting, ``!!binary``, dates, a huge file).

:func:`run_case` runs the real command line in a forked child with an address-space limit and a
time limit and classifies the outcome:

``accepted``   exit 0
``error``      exit 1 with ``file:line: error: field: message`` (or ``lvs`` frame statuses)
``status``     a documented status (``generate`` exit 3: tolerance not met)
``fileerror``  ``file: error: ...`` without a line (the whole file is the problem: too large, not UTF-8)
``traceback``  a Python traceback (or an ``internal error``) reached the user
``timeout``    over the time limit
``memory``     over the memory limit (MemoryError or killed)
``changed``    a failure that altered the previous output set
``leftover``   a run that finished and left a temporary (``.fzw-*``) in the output directory
``other``      anything else (an unexpected exit status)

``benchmarks/fuzz_inputs.py`` runs thousands of cases; ``tests/test_fuzz_inputs.py`` a few dozen.
"""

from __future__ import annotations

import copy
import datetime
import hashlib
import io
import os
import random
import re
import resource
import shutil
import signal
import struct
import sys
import tempfile
import time
import traceback
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

#: The tree whose seeds are mutated (FUZZ_ROOT: another checkout, to measure it with these fuzzers).
ROOT = Path(os.environ.get("FUZZ_ROOT", Path(__file__).resolve().parent.parent))

#: Values that have broken, or could break, a field somewhere between YAML and C.
HOSTILE_VALUES = [
    0, -1, 1, 2, 3, -500, 4097, 65535, 65536, 2 ** 31, 2 ** 63, -2 ** 63, 10 ** 30, 1e9, 1e15,
    0.0, -0.0, 1e-46, 1e-300, 1e-39, 1e39, -1e39, 3.5e38, 1e300, 1e308, -1e308, 1e30, 0.5, -0.5,
    float("inf"), float("-inf"), float("nan"),
    "", "abc", "1e400", " ", "x" * 300, "T_N2_RM", "t_n2_rm", "fz_step", "pwm", "Servo", "../../x",
    "a\nb", "a\rb", "a\x00b", "a\x1bb", "\u202eevil", "a\u2066b", "é", "*)", "\"", "'",
    None, True, False, [], {}, [1, 2], {"a": 1},
    datetime.date(2024, 5, 1), datetime.datetime(2024, 5, 1, 12, 0, 0),
]

HOSTILE_NUMBERS = [v for v in HOSTILE_VALUES if isinstance(v, (int, float)) and not isinstance(v, bool)]

#: Snippets inserted as text (YAML-level hostility).
HOSTILE_SNIPPETS = [
    "\x00", "\x07", "\x1b[31m", "\x7f", "\x85", "\ufeff", "\u202e", "\r", "\t", ": ", "- ", "&a ", "*a",
    "!!binary aGVsbG8=", "!!python/object:os.system", "!!set {a}", "!!timestamp 2024-05-01",
    "{", "}", "[", "]", "'", '"', "\\u12", "#", "---\n", "...\n", "? ", "%YAML 1.1\n", "<<: *a",
    "2024-05-01", "0x7fffffff", "0o777", "1e39", ".nan", ".inf", "-.inf", "~", "&x [*x]",
]


@dataclass
class Outcome:
    kind: str
    rc: int | None
    seconds: float
    peak_rss_mb: float
    stderr: str = ""

    def short(self) -> str:
        last = self.stderr.strip().splitlines()[-1:] or [""]
        return f"{self.kind} rc={self.rc} {self.seconds:.1f}s {self.peak_rss_mb:.0f}MB: {last[0][:200]}"


# ----------------------------------------------------------------------------------------
# Running one case
# ----------------------------------------------------------------------------------------

_LINE_ERROR = re.compile(r"^.+:\d+: error: ", re.M)
_FILE_ERROR = re.compile(r"^.+: error: ", re.M)


def _vm_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")


def preload() -> None:
    """Import what the commands import, once, before forking (a case then costs its own work only)."""
    import importlib

    for mod in ("fuzzygen.cli", "fuzzygen.codegen", "fuzzygen.tables", "fuzzygen.reference", "fuzzygen.lint",
                "fuzzygen.interop", "fuzzygen.interop.fis", "fuzzygen.interop.fcl", "fuzzygen.sil",
                "fuzzygen.fixed", "fuzzygen.meshgen", "fuzzygen.sim.scenario", "fuzzygen.sim.plots",
                "lvs.cli", "lvs.measure", "matplotlib.pyplot"):
        try:
            importlib.import_module(mod)
        except ImportError:
            pass
    from fuzzygen.cli import build_parser
    build_parser()


def run_case(argv: list[str], *, program: str = "fuzzygen", timeout_s: float = 30.0,
             memory_mb: float = 1024.0, snapshot: Path | None = None) -> Outcome:
    """Run ``fuzzygen argv`` (or ``lvs argv``) in a forked child.

    The child may grow its address space by ``memory_mb`` over this process's and run for
    ``timeout_s``; ``snapshot`` is a directory whose contents must be byte-identical after a
    failure (the previous output set).
    """
    before = _tree_digest(snapshot) if snapshot is not None else None
    err = tempfile.TemporaryFile()
    t0 = time.monotonic()
    limit = _vm_bytes() + int(memory_mb * 2 ** 20)
    pid = os.fork()
    if pid == 0:  # child
        code = 99
        try:
            os.dup2(err.fileno(), 2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
            signal.alarm(int(timeout_s) + 1)
            sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", buffering=0, closefd=False), encoding="utf-8",
                                          errors="backslashreplace", write_through=True)
            sys.stdout = open(os.devnull, "w")
            if program == "lvs":
                from lvs.cli import main
            else:
                from fuzzygen.cli import main
            code = int(main(argv) or 0)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
        except MemoryError:
            os.write(2, b"\nMemoryError\n")
            code = 98
        except BaseException:  # noqa: BLE001 - what a user would see
            try:
                traceback.print_exc()
                sys.stderr.flush()
            finally:
                code = 97
        finally:
            os._exit(code)
    deadline = t0 + timeout_s
    status = None
    rusage = None
    while True:
        wpid, status, rusage = os.wait4(pid, os.WNOHANG)
        if wpid:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            _, status, rusage = os.wait4(pid, 0)
            status = None
            break
        time.sleep(0.005)
    seconds = time.monotonic() - t0
    err.seek(0)
    text = err.read().decode("utf-8", "backslashreplace")
    err.close()
    rss = rusage.ru_maxrss / 1024.0 if rusage else 0.0
    if status is None:
        return Outcome("timeout", None, seconds, rss, text)
    if rss > memory_mb:   # resident over the limit, even if the command then failed cleanly
        return Outcome("memory", os.WEXITSTATUS(status) if os.WIFEXITED(status) else None, seconds, rss,
                       text + f"\npeak RSS {rss:.0f} MB over {memory_mb:.0f} MB")
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        kind = "timeout" if sig == signal.SIGALRM else "memory" if sig in (signal.SIGKILL, signal.SIGSEGV) else "other"
        return Outcome(kind, -sig, seconds, rss, text)
    rc = os.WEXITSTATUS(status)
    kind = classify(rc, text, program)
    if kind not in ("accepted", "status") and before is not None and _tree_digest(snapshot) != before:
        kind = "changed"
    return Outcome(kind, rc, seconds, rss, text)


def classify(rc: int, stderr: str, program: str = "fuzzygen") -> str:
    if "MemoryError" in stderr or rc == 98:
        return "memory"
    if "Traceback (most recent call last)" in stderr or "internal error" in stderr or rc == 97:
        return "traceback"
    if rc == 0:
        return "accepted"
    if program == "lvs":
        return "error" if rc == 1 else ("fileerror" if rc == 2 and _FILE_ERROR.search(stderr) else "other")
    if rc == 3 and "tolerance not met" in stderr:   # EXIT_NOT_MET: the files hold the best meshes reached
        return "status"
    if rc == 1 and _LINE_ERROR.search(stderr):
        return "error"
    if rc == 1 and _FILE_ERROR.search(stderr):
        return "fileerror"
    return "other"


def _tree_digest(d: Path | None) -> str:
    h = hashlib.sha256()
    if d is None or not d.exists():
        return "absent"
    for p in sorted(d.rglob("*")):
        h.update(str(p.relative_to(d)).encode() + b"\0")
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------------------
# Seeds
# ----------------------------------------------------------------------------------------

def _small(text: str) -> str:
    """The shipped controller with small uniform tables and few check points (fast to generate:
    its table scheme "mesh" would size every mutant's meshes; the mutations still reach the
    scheme's fields through the tiny seed's and the mutated values)."""
    text = re.sub(r"table: \{points: \[65, 65\], dtype: \[float32, q15\][^\n]*\}",
                  "table: {points: [17, 17], check_points: 200, dtype: [float32, q15]}", text)
    return re.sub(r"points: (257|201)\}", "points: 101}", text)


TINY = """\
fuzzygen: 1
name: tiny
description: a small controller
control_period_s: 0.2
controllers:
  dist:
    description: distance to the wall
    inputs:
      e:
        role: error
        unit: m
        scale: 2.4
        universe: {min: -1.0, max: 1.0, points: 101}
        terms:
          N: {mf: trimf, params: [-1.0, -1.0, 0.0]}
          Z: {mf: trimf, params: [-1.0, 0.0, 1.0]}
          P: {mf: trimf, params: [0.0, 1.0, 1.0]}
      de:
        role: rate
        unit: m/s
        scale: 0.6
        universe: {min: -1.0, max: 1.0, points: 101}
        terms:
          N: {mf: trapmf, params: [-1.0, -1.0, -0.5, 0.0]}
          Z: {mf: gaussmf, params: [0.0, 0.3]}
          P: {mf: trapmf, params: [0.0, 0.5, 1.0, 1.0]}
    outputs:
      T:
        unit: "1"
        scale: 0.5
        defuzzify: centroid
        universe: {min: -1.0, max: 1.0, points: 101}
        terms:
          R: {mf: trimf, params: [-1.0, -1.0, 0.0]}
          NM: {mf: trimf, params: [-1.0, 0.0, 1.0]}
          F: {mf: trimf, params: [0.0, 1.0, 1.0]}
    rules:
      table:
        rows: de
        columns: e
        cells:
          N: [R, R, NM]
          Z: [R, NM, F]
          P: [NM, F, F]
      list:
        - {if: {e: P, de: not N}, then: {T: F}, weight: 0.5}
        - {if: {e: Z, de: Z}, connective: or, then: {T: NM}}
    table: {points: [17, 17], dtype: [float32, q15], check_points: 200}
"""


def controller_seeds() -> dict[str, str]:
    """Seed controller files: the README's tiny controller (also with the table scheme "mesh") and
    the shipped vehicle (small uniform tables)."""
    openrov = (ROOT / "firmware" / "controllers" / "openrov.yaml").read_text()
    mesh = TINY.replace("table: {points: [17, 17], dtype: [float32, q15], check_points: 200}",
                        "table: {points: [17, 17], dtype: [float32, q15], check_points: 200, scheme: mesh, "
                        "tolerance: {percent: 3.0}, budget_bytes: 4096}")
    assert mesh != TINY
    return {"tiny.yaml": TINY, "tiny_mesh.yaml": mesh, "openrov.yaml": _small(openrov)}


def fis_seeds() -> dict[str, str]:
    d = ROOT / "tests" / "data"
    return {p.name: p.read_text() for p in sorted(d.glob("*.fis"))}


def fcl_seeds() -> dict[str, str]:
    d = ROOT / "tests" / "data"
    return {p.name: p.read_text() for p in sorted(d.glob("*.fcl"))}


def scenario_seeds() -> dict[str, str]:
    d = ROOT / "fuzzygen" / "sim" / "scenarios"
    out = {}
    for name in ("fig14", "fig15", "depth"):
        text = (d / f"{name}.yaml").read_text()
        # short runs: the fuzzer is after the loader and the paths, not the dynamics
        text = re.sub(r"^duration_s: .*$", "duration_s: 2.0", text, flags=re.M)
        out[f"{name}.yaml"] = text
    return out


# ----------------------------------------------------------------------------------------
# Mutators
# ----------------------------------------------------------------------------------------

def _paths(data, prefix=()):
    yield prefix
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, prefix + (i,))


def _get(data, path):
    for k in path:
        data = data[k]
    return data


def _mutate_structure(rng: random.Random, data):
    paths = list(_paths(data))[1:]
    if not paths:
        return HOSTILE_VALUES[rng.randrange(len(HOSTILE_VALUES))]
    path = rng.choice(paths)
    parent = _get(data, path[:-1])
    key = path[-1]
    op = rng.random()
    if op < 0.55:
        old = parent[key]
        if isinstance(old, (int, float)) and not isinstance(old, bool) and rng.random() < 0.7:
            value = rng.choice(HOSTILE_NUMBERS)
        else:
            value = rng.choice(HOSTILE_VALUES)
        if isinstance(value, (list, dict)):
            value = copy.deepcopy(value)
        parent[key] = value
    elif op < 0.65:
        if isinstance(parent, dict):
            del parent[key]
        else:
            del parent[key]
    elif op < 0.72 and isinstance(parent, dict):  # a renamed key (collisions, case, hostile)
        new = rng.choice(["T_N2_RM", "t_n2_rm", "T_n2_rm", "fz_step", "pwm", "us", "Servo", "Arduino",
                          "a.b", "x y", "\u202eK", "é", "_", "__x", "FZ_ABI", str(key).upper(), str(key).lower(),
                          str(key) + "_", "9" + str(key)])
        parent[new] = parent.pop(key)
    elif op < 0.80:  # a scaled number
        v = parent[key]
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            parent[key] = type(v)(v * rng.choice([-1, 0, 10, 1000, 1e6, 1e-6])) if isinstance(v, float) \
                else int(v * rng.choice([-1, 0, 2, 1000, 10 ** 6]))
        else:
            parent[key] = rng.choice(HOSTILE_VALUES)
    elif op < 0.88:  # a duplicated sibling
        if isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        else:
            parent[str(key) + "2"] = copy.deepcopy(parent[key])
    else:  # a sibling swapped in
        sib = rng.choice(paths)
        try:
            parent[key] = copy.deepcopy(_get(data, sib))
        except (KeyError, IndexError, TypeError):
            pass
    return data


def _mutate_text(rng: random.Random, text: str) -> str:
    lines = text.split("\n")
    op = rng.random()
    i = rng.randrange(len(lines))
    if op < 0.2:
        del lines[i]
    elif op < 0.3:
        lines.insert(i, lines[rng.randrange(len(lines))])
    elif op < 0.55:
        line = lines[i]
        j = rng.randrange(len(line) + 1)
        lines[i] = line[:j] + rng.choice(HOSTILE_SNIPPETS) + line[j:]
    elif op < 0.8:  # a number replaced
        nums = list(re.finditer(r"-?\d+(\.\d+)?(e[-+]?\d+)?", lines[i]))
        if nums:
            m = rng.choice(nums)
            v = rng.choice(["0", "-1", "1e39", "-1e39", "1e-46", "1e308", "99999999", "1000000000",
                            "4097", "2", "nan", "inf", "-500", "1e30", "0.0", "3.5e38", "1e-300"])
            lines[i] = lines[i][:m.start()] + v + lines[i][m.end():]
        else:
            lines[i] = lines[i][::-1]
    elif op < 0.9:  # characters flipped
        line = list(lines[i])
        for _ in range(rng.randint(1, 3)):
            if line:
                line[rng.randrange(len(line))] = chr(rng.choice([0, 9, 10, 13, 27, 32, 34, 39, 42, 58, 91, 123,
                                                                 0x202E, 0xFFFD, rng.randrange(32, 127)]))
        lines[i] = "".join(line)
    else:
        return "\n".join(lines[:i])  # truncated
    return "\n".join(lines)


def _yaml_dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def hostile_yaml_cases(seed_text: str, huge: bool = False) -> list[tuple[str, bytes]]:
    """Fixed hostile controller files (name, bytes)."""
    laughs = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        laughs.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]")
    cases = [
        ("laughs.yaml", (seed_text + "\n" + "\n".join(laughs).replace("a0:", "x_a0:", 1) + "\n").encode()),
        ("laughs_in_description.yaml", ("\n".join(laughs) + "\n" + seed_text.replace(
            "description: a small controller", "description: *a9", 1)).encode()),
        ("recursive.yaml", (seed_text.replace("description: a small controller", "description: &r [*r]", 1)).encode()),
        ("recursive_map.yaml", b"fuzzygen: 1\nname: &n {a: *n}\n"),
        ("deep_seq.yaml", (seed_text + "x: " + "[" * 5000 + "]" * 5000 + "\n").encode()),
        ("deep_map.yaml", (seed_text + "x: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n").encode()),
        ("binary.yaml", seed_text.replace("description: a small controller", "description: !!binary aGVsbG8=", 1).encode()),
        ("date.yaml", seed_text.replace("description: a small controller", "description: 2024-05-01", 1).encode()),
        ("control.yaml", seed_text.replace("a small controller", "a small\x07controller", 1).encode()),
        ("nul.yaml", seed_text.replace("a small controller", "a small\x00controller", 1).encode()),
        ("latin1.yaml", seed_text.replace("a small controller", "caf\xe9", 1).encode("latin-1")),
        ("bom.yaml", b"\xef\xbb\xbf" + seed_text.encode()),
        ("empty.yaml", b""),
        ("list.yaml", b"- 1\n- 2\n"),
        ("multi.yaml", (seed_text + "---\n" + seed_text).encode()),
        ("set.yaml", seed_text.replace("description: a small controller", "description: !!set {a, b}", 1).encode()),
        ("pyobj.yaml", seed_text.replace("description: a small controller",
                                         "description: !!python/object/apply:os.system [ls]", 1).encode()),
        ("bigint.yaml", seed_text.replace("check_points: 200", "check_points: " + "9" * 5000, 1).encode()),
        ("many_keys.yaml", (seed_text + "".join(f"k{i}: {i}\n" for i in range(200000))).encode()),
    ]
    if huge:
        cases.append(("huge.yaml", (seed_text + "#" + "x" * (50 * 2 ** 20) + "\n").encode()))
    return cases


def mutate_yaml(rng: random.Random, text: str) -> bytes:
    """One mutated YAML file from ``text``: structural (2/3) or textual (1/3) mutations."""
    if rng.random() < 0.67:
        data = yaml.safe_load(text)
        for _ in range(rng.choice([1, 1, 1, 2, 3])):
            data = _mutate_structure(rng, data)
        try:
            out = _yaml_dump(data)
        except yaml.YAMLError:
            out = text
        if rng.random() < 0.15:
            out = _mutate_text(rng, out)
    else:
        out = text
        for _ in range(rng.randint(1, 3)):
            out = _mutate_text(rng, out)
    return out.encode("utf-8", "surrogatepass")


def mutate_yaml_benign(rng: random.Random, text: str) -> bytes:
    """A plausible variant of ``text`` (most are accepted): 1-4 numbers scaled by 0.5..2 or moved
    a little, so the accepted controllers cover unusual but valid configurations (their C must compile)."""
    data = yaml.safe_load(text)
    nums = [p for p in _paths(data) if p and isinstance(_get(data, p), (int, float))
            and not isinstance(_get(data, p), bool)]
    for _ in range(rng.randint(1, 4)):
        path = rng.choice(nums)
        parent, key = _get(data, path[:-1]), path[-1]
        v = parent[key]
        if isinstance(v, int):
            parent[key] = max(0, int(v + rng.choice([-1, 1, 2, v])))
        else:
            parent[key] = float(np.float32(v * rng.uniform(0.5, 2.0) if rng.random() < 0.7 else v + rng.uniform(-0.2, 0.2)))
    return _yaml_dump(data).encode()


def fuzz_accepted(n: int, seed: int, work: Path, *, timeout_s=30.0, memory_mb=1024.0, compilers=("gcc",),
                  progress=None) -> tuple[Tally, list[str], int]:
    """``generate`` on ``n`` plausible variants (:func:`mutate_yaml_benign`); every set it exits 0
    for is compiled with the strict flags. Returns the tally, the compile failures and how many sets were compiled."""
    rng = random.Random(seed)
    tally = Tally()
    seeds = controller_seeds()
    failures: list[str] = []
    compiled = 0
    for i in range(n):
        sname = rng.choice(sorted(seeds))
        f = work / f"ok{i:05d}-{Path(sname).stem}.yaml"
        f.write_bytes(mutate_yaml_benign(rng, seeds[sname]))
        out = work / f"ok{i:05d}"
        res = run_case(["generate", str(f), "-o", str(out), "-q"], timeout_s=timeout_s, memory_mb=memory_mb)
        _check_temporaries(res, out)
        tally.add(f.name, res)
        if res.kind in ("accepted", "status"):
            compiled += 1
            failures += [f"{f.name}: {x}" for x in compile_set(out, compilers)]
        shutil.rmtree(out, ignore_errors=True)
        f.unlink()
        if progress and (i + 1) % 50 == 0:
            progress(tally.line("plausible"))
    return tally, failures, compiled


FIS_FCL_HOSTILE = {
    ".fis": ["NumMFs=1000000000", "NumOutputs=99999999", "NumInputs=100000", "NumRules=1000000000",
             "Range=[-1e39 1e39]", "Range=[1 1]", "Range=[nan 1]", "Name='\u202eevil'", "Name='fz_step'",
             "Name='a\x07b'", "MF1='Z':'gaussmf',[1e-300 0]", "MF1='Z':'trimf',[1e308 1e308 1e308]",
             "% fuzzygen: {\"period\": 1e39}", "% fuzzygen: {\"x\": \"\\u12\"}", "% fuzzygen: {\"x\": \"a\rb\"}",
             "[Rules]", "1 1, 1 (1) : 1", "1 1 1, 1 (1e39) : 1", "0 0, 0 (1) : 1", "99 99, 99 (1) : 1"],
    ".fcl": ["(* fuzzygen: control_period_s=1e39 *)", "(* fuzzygen: system=\"\\u12\" *)",
             "(* fuzzygen: description=\"a\rb\" *)", "TERM Z := (1e39, 0) (1e39, 1);",
             "RANGE := (-1e308 .. 1e308);", "RULE 1 : IF e_psi IS Z THEN T_N2_RM IS NM;",
             "RULE 1 : IF e_psi IS Q THEN T_N2_RM IS NM;", "TERM N := gauss 0 1e-300;",
             "(*", "*)", "END_RULEBLOCK", "FUNCTION_BLOCK fz_step", "VAR_INPUT\n x : REAL;\nEND_VAR",
             "ACCU : MAX;", "METHOD : COG;", "DEFAULT := 1e39;"],
}


def mutate_interop(rng: random.Random, text: str, ext: str) -> bytes:
    out = text
    for _ in range(rng.randint(1, 3)):
        if rng.random() < 0.35:
            lines = out.split("\n")
            i = rng.randrange(len(lines))
            snippet = rng.choice(FIS_FCL_HOSTILE[ext])
            if rng.random() < 0.5:
                lines.insert(i, snippet)
            else:
                lines[i] = snippet
            out = "\n".join(lines)
        else:
            out = _mutate_text(rng, out)
    return out.encode("utf-8", "surrogatepass")


def mutate_scenario(rng: random.Random, text: str) -> bytes:
    data = yaml.safe_load(text)
    if rng.random() < 0.75:
        for _ in range(rng.randint(1, 2)):
            data = _mutate_structure(rng, data)
        if rng.random() < 0.3 and isinstance(data, dict):
            data["name"] = rng.choice(["../../escape", "/tmp/abs", "a/b", "..", ".", "x\ny", "\u202e", "", "ok_name",
                                       "a" * 300, None, 5])
        out = _yaml_dump(data)
    else:
        out = _mutate_text(rng, text)
    return out.encode("utf-8", "surrogatepass")


# -- images ------------------------------------------------------------------------------

def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png_header_only(width: int, height: int, depth: int = 8, colour: int = 0) -> bytes:
    """A PNG that claims ``width`` x ``height`` and holds one empty zlib stream."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(b""))
            + _png_chunk(b"IEND", b""))


def png_bomb(width: int, height: int, depth: int = 8) -> bytes:
    """A valid, highly compressible all-zero PNG of ``width`` x ``height`` (grey)."""
    bpp = 2 if depth == 16 else 1
    row = b"\x00" + b"\x00" * (width * bpp)
    comp = zlib.compressobj(9)
    chunks = [comp.compress(row) for _ in range(height)]
    data = b"".join(chunks) + comp.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, depth, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", data) + _png_chunk(b"IEND", b""))


def tiff_bomb(width: int, height: int, bits: int = 16, rows_per_strip: int = 64) -> bytes:
    """A deflate-compressed all-zero grey TIFF of ``width`` x ``height``: every strip points at one
    compressed block, so the file stays a few KB however large the image it decodes to."""
    strip = zlib.compress(b"\0" * (width * bits // 8 * rows_per_strip), 9)
    n = (height + rows_per_strip - 1) // rows_per_strip
    offs = 8 + len(strip)
    cnts = offs + 4 * n
    ifd = cnts + 4 * n
    tags = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, bits), (259, 3, 1, 8), (262, 3, 1, 1),
            (273, 4, n, offs), (277, 3, 1, 1), (278, 4, 1, rows_per_strip), (279, 4, n, cnts)]
    body = struct.pack("<H", len(tags))
    for tag, typ, count, val in tags:
        body += struct.pack("<HHIHH" if typ == 3 else "<HHII", tag, typ, count, *((val, 0) if typ == 3 else (val,)))
    return (b"II*\0" + struct.pack("<I", ifd) + strip + struct.pack(f"<{n}I", *[8] * n)
            + struct.pack(f"<{n}I", *[len(strip)] * n) + body + struct.pack("<I", 0))


def image_seed() -> bytes:
    """A rendered frame (PNG bytes) of the default camera: the seed of the image mutations."""
    import cv2

    from lvs.render import render

    img = render(distance_m=0.8, psi_deg=100.0, seed=1).image
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def mutate_image(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """(extension, bytes) of a mutated frame."""
    op = rng.random()
    if op < 0.1:
        w, h = rng.choice([(100000, 100000), (20000, 20000), (65535, 65535), (1, 1), (0, 0), (2 ** 31 - 1, 1)])
        return ".png", png_header_only(w, h, rng.choice([8, 16]))
    if op < 0.13:
        return ".png", png_bomb(rng.choice([9000, 12000]), rng.choice([9000, 12000]), rng.choice([8, 16]))
    if op < 0.16:   # a few KB that decode to 0.2-2 GB (TIFF: no PNG-style header check applies)
        return ".tif", tiff_bomb(rng.choice([7000, 12000, 30000]), rng.choice([7000, 12000, 30000]),
                                 rng.choice([8, 16]))
    if op < 0.25:  # IHDR width/height rewritten in a real PNG (CRC fixed up or not)
        w, h = rng.randrange(1, 2 ** 31), rng.randrange(1, 2 ** 31)
        body = struct.pack(">II", w, h) + data[24:29]
        crc = struct.pack(">I", zlib.crc32(b"IHDR" + body) & 0xFFFFFFFF) if rng.random() < 0.7 else b"\0\0\0\0"
        return ".png", data[:16] + body + crc + data[33:]
    b = bytearray(data)
    for _ in range(rng.randint(1, 20)):
        r = rng.random()
        i = rng.randrange(len(b))
        if r < 0.6:
            b[i] = rng.randrange(256)
        elif r < 0.8:
            del b[i:i + rng.randint(1, 1000)]
        else:
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    if rng.random() < 0.1:
        b = b[:rng.randrange(len(b))]
    ext = rng.choice([".png", ".png", ".jpg", ".bmp", ".tif"])
    return ext, bytes(b)


# ----------------------------------------------------------------------------------------
# Campaigns
# ----------------------------------------------------------------------------------------

@dataclass
class Tally:
    counts: dict[str, int] = field(default_factory=dict)
    worst_s: float = 0.0
    peak_rss_mb: float = 0.0
    examples: dict[str, list[str]] = field(default_factory=dict)
    accepted_dirs: list[Path] = field(default_factory=list)

    def add(self, name: str, out: Outcome) -> None:
        self.counts[out.kind] = self.counts.get(out.kind, 0) + 1
        self.worst_s = max(self.worst_s, out.seconds)
        self.peak_rss_mb = max(self.peak_rss_mb, out.peak_rss_mb)
        if out.kind not in ("accepted", "error", "status"):
            self.examples.setdefault(out.kind, [])
            if len(self.examples[out.kind]) < 8:
                self.examples[out.kind].append(f"{name}: {out.short()}")

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def bad(self) -> int:
        return sum(v for k, v in self.counts.items() if k not in ("accepted", "error", "status", "fileerror"))

    def line(self, label: str) -> str:
        keys = ("accepted", "error", "status", "fileerror", "traceback", "timeout", "memory", "changed", "leftover",
                "other")
        body = ", ".join(f"{k} {self.counts.get(k, 0)}" for k in keys)
        return f"{label:10s} {self.total:6d} cases: {body}; slowest {self.worst_s:.1f} s, peak RSS {self.peak_rss_mb:.0f} MB"


def _check_temporaries(res: Outcome, out_dir: Path) -> None:
    """A run that finished (accepted or not) must leave no temporary of the output set."""
    from .output import TMP_PREFIX

    if res.kind in ("timeout", "memory") or not out_dir.is_dir():
        return
    left = sorted(p.name for p in out_dir.iterdir() if p.name.startswith(TMP_PREFIX))
    if left:
        res.kind = "leftover"
        res.stderr += f"\ntemporaries left in the output directory: {left[:3]}"


def _previous_set(work: Path, seed_file: Path, name: str) -> Path:
    """A generated set for ``seed_file`` in ``work/prev-<name>`` (the 'previous output')."""
    d = work / f"prev-{name}"
    if not d.exists():
        from fuzzygen.cli import main
        rc = main(["generate", str(seed_file), "-o", str(d), "-q"])
        assert rc == 0, f"seed {seed_file} does not generate"
    return d


def fuzz_controllers(n: int, seed: int, work: Path, *, timeout_s=30.0, memory_mb=1024.0,
                     hostile: bool = True, huge: bool = False, keep_accepted: int = 0,
                     progress=None) -> Tally:
    """``fuzzygen generate`` on ``n`` mutated controller files (plus the fixed hostile ones)."""
    rng = random.Random(seed)
    tally = Tally()
    seeds = controller_seeds()
    seed_files = {}
    for name, text in seeds.items():
        p = work / f"seed-{name}"
        p.write_text(text)
        seed_files[name] = p
    prev = {name: _previous_set(work, p, Path(name).stem) for name, p in seed_files.items()}
    cases: list[tuple[str, str, bytes]] = []
    if hostile:
        for cname, data in hostile_yaml_cases(seeds["tiny.yaml"], huge=huge):
            cases.append(("tiny.yaml", cname, data))
    for i in range(n):
        sname = rng.choice(sorted(seeds))
        cases.append((sname, f"case{i:05d}-{Path(sname).stem}.yaml", mutate_yaml(rng, seeds[sname])))
    for k, (sname, cname, data) in enumerate(cases):
        f = work / cname
        f.write_bytes(data)
        out_dir = work / "out"
        if out_dir.exists():
            shutil.rmtree(out_dir)
        shutil.copytree(prev[sname], out_dir)
        res = run_case(["generate", str(f), "-o", str(out_dir), "-q"], timeout_s=timeout_s,
                       memory_mb=memory_mb, snapshot=out_dir)
        _check_temporaries(res, out_dir)
        tally.add(cname, res)
        if res.kind == "accepted" and len(tally.accepted_dirs) < keep_accepted:
            keep = work / f"accepted-{k:05d}"
            shutil.copytree(out_dir, keep)
            shutil.copy(f, keep / "_source.yaml")
            tally.accepted_dirs.append(keep)
        f.unlink()
        if progress and (k + 1) % 200 == 0:
            progress(tally.line("controller"))
    return tally


def fuzz_interop(ext: str, n: int, seed: int, work: Path, *, timeout_s=30.0, memory_mb=1024.0,
                 generate_every: int = 10, progress=None) -> Tally:
    """``fuzzygen import`` on ``n`` mutated ``ext`` files; every ``generate_every``-th accepted
    import is also generated (an import ``generate`` then fails on is counted there)."""
    rng = random.Random(seed)
    tally = Tally()
    seeds = fis_seeds() if ext == ".fis" else fcl_seeds()
    accepted = 0
    for i in range(n):
        sname = rng.choice(sorted(seeds))
        f = work / f"case{i:05d}{ext}"
        f.write_bytes(mutate_interop(rng, seeds[sname], ext))
        y = work / "imported.yaml"
        y.write_text("previous: content\n")
        res = run_case(["import", str(f), "-o", str(y), "-q"], timeout_s=timeout_s, memory_mb=memory_mb)
        if res.kind != "accepted" and y.read_text() != "previous: content\n":
            res.kind = "changed"
        if res.kind == "accepted":
            accepted += 1
            if generate_every and accepted % generate_every == 0:
                g = run_case(["generate", str(y), "-o", str(work / "gen"), "-q"], timeout_s=timeout_s,
                             memory_mb=memory_mb)
                if g.kind not in ("accepted", "error", "status"):
                    res = g
        tally.add(f.name, res)
        f.unlink()
        if progress and (i + 1) % 200 == 0:
            progress(tally.line(ext))
    return tally


def fuzz_scenarios(n: int, seed: int, work: Path, *, timeout_s=30.0, memory_mb=1024.0, progress=None) -> Tally:
    """``fuzzygen simulate FILE --kind reference --plot DIR`` on ``n`` mutated scenario files;
    a plot outside DIR counts as ``changed``."""
    rng = random.Random(seed)
    tally = Tally()
    seeds = scenario_seeds()
    plot_root = work / "plots"
    for i in range(n):
        sname = rng.choice(sorted(seeds))
        sub = work / f"s{i:05d}"
        sub.mkdir()
        f = sub / f"case{i:05d}.yaml"
        f.write_bytes(mutate_scenario(rng, seeds[sname]))
        plot_dir = plot_root / f"p{i:05d}"
        argv = ["simulate", str(f), "--kind", "reference"]
        if i % 4 == 0:
            argv += ["--plot", str(plot_dir)]
        listing = sorted(str(p) for p in work.rglob("*"))
        res = run_case(argv, timeout_s=timeout_s, memory_mb=memory_mb)
        after = sorted(str(p) for p in work.rglob("*"))
        escaped = [p for p in set(after) - set(listing)
                   if not (p + "/").startswith(str(plot_dir) + "/") and not str(plot_dir).startswith(p + "/")]
        if escaped:
            res.kind = "changed"
            res.stderr += f"\nwrote outside the plot directory: {escaped[:3]}"
        tally.add(f.name, res)
        shutil.rmtree(sub)
        if progress and (i + 1) % 50 == 0:
            progress(tally.line("scenario"))
    return tally


def fuzz_images(n: int, seed: int, work: Path, *, per_dir: int = 10, timeout_s=30.0, memory_mb=1024.0,
                progress=None) -> Tally:
    """``lvs measure DIR`` on directories of ``per_dir`` frames, each with a good frame first and last
    and mutated ones between; every frame must get a record (``changed`` otherwise), the good
    ones measured."""
    import json

    rng = random.Random(seed)
    tally = Tally()
    good = image_seed()
    made = 0
    d_i = 0
    while made < n:
        d = work / f"frames{d_i:04d}"
        d.mkdir()
        names = [f"f000_good.png"]
        (d / names[0]).write_bytes(good)
        k = min(per_dir - 2, n - made)
        for j in range(k):
            ext, data = mutate_image(rng, good)
            nm = f"f{j + 1:03d}_mut{ext}"
            (d / nm).write_bytes(data)
            names.append(nm)
        last = f"f{k + 1:03d}_good.png"
        (d / last).write_bytes(good)
        names.append(last)
        out = work / f"rec{d_i:04d}.jsonl"
        res = run_case(["measure", str(d), "--format", "jsonl", "-o", str(out), "-q"], program="lvs",
                       timeout_s=timeout_s, memory_mb=memory_mb)
        if res.kind in ("accepted", "error"):
            try:
                recs = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
            except (OSError, ValueError):
                recs = []
            got = {Path(str(r.get("source", ""))).name: r for r in recs}
            ok = len(recs) == len(names) and all(got.get(nm, {}).get("status") == "ok"
                                                 for nm in (names[0], names[-1]))
            if not ok:
                res.kind = "changed"
                res.stderr += f"\n{len(recs)} records for {len(names)} frames"
        for _ in range(k):
            tally.add(d.name, res)
        made += k
        shutil.rmtree(d)
        out.unlink(missing_ok=True)
        d_i += 1
        if progress and d_i % 10 == 0:
            progress(tally.line("image"))
    return tally


# ----------------------------------------------------------------------------------------
# Accepted sets compile
# ----------------------------------------------------------------------------------------

def compile_set(directory: Path, compilers=("gcc",)) -> list[str]:
    """Compile every generated ``.c`` of ``directory`` with the Makefile's WARN flags plus -Werror
    (tables under both table formats; skipped: a ``_q15.c`` that holds the documented ``#error``
    and a table format the controller's ``table.dtype`` leaves out, whose build is the documented
    ``#error``). Returns the failures (empty: all compiled)."""
    import subprocess

    from fuzzygen.targets.build import WARN

    inc = ROOT / "firmware" / "include"
    failures = []
    for src in sorted(Path(directory).glob("*.c")):
        text = src.read_text(errors="replace")
        if src.name.endswith("_q15.c") and "#error" in text:
            continue
        fmts = ("1", "2") if src.name.endswith("_tables.c") else ("2",) if src.name.endswith("_q15.c") else ("1",)
        # a table format the controller has no tables for is the documented #error of that build
        fmts = tuple(f for f in fmts if not (f == "1" and "without a float32 table" in text)
                     and not (f == "2" and "without a Q15 table" in text))
        for cc in compilers:
            extra = ["-mmcu=atmega2560"] if cc == "avr-gcc" else []
            for fmt in fmts:
                cmd = [cc, *WARN, "-O1", *extra, f"-DFZ_TABLE_FORMAT={fmt}", f"-I{inc}", f"-I{directory}",
                       "-c", str(src), "-o", os.devnull]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    failures.append(f"{cc} FZ_TABLE_FORMAT={fmt} {src.name}: {proc.stderr.strip()[:400]}")
    return failures
