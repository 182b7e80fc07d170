"""SIGKILL during ``fuzzygen generate`` and during the Arduino packager, at random times.

For each kill the output directory starts as a whole set of another controller version; the
command runs in a forked child (modules preloaded) and is killed after a random delay. For
``generate``, half the kills are drawn over the whole run, half are a SIGKILL the run sends itself
just before a random write or rename of its write phase (between two renames included); for the packager, half over the whole run and half over its last 15 %. Afterwards the
``generate`` directory is first recovered as the next reader or writer would (``output.recover``: a run killed
after its journal is rolled forward, one killed before it rolled back), then classified: the old
set (every file as its manifest records), the new set, or ``refused`` (neither); runs that left
temporaries are counted, and whether recovery removed them. The library folder must be
the old one or the new one, never partial.

Run: ``python benchmarks/kill_outputs.py [--kills 100] [--seed 1]``
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from fuzzygen import arduino, fuzzing, output  # noqa: E402
from fuzzygen.cli import main as cli_main  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _fork_and_kill(fn, delay: float) -> bool:
    """Run fn() in a child, SIGKILL it after ``delay`` s; True if it was still running."""
    pid = os.fork()
    if pid == 0:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            fn()
        finally:
            os._exit(0)
    time.sleep(delay)
    if os.waitpid(pid, os.WNOHANG) != (0, 0):
        return False   # it had finished (and is reaped)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return True


def _fork_wait(fn) -> bool:
    """Run fn() in a child to its end; True if it died of a signal."""
    pid = os.fork()
    if pid == 0:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            fn()
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    return os.WIFSIGNALED(status)


def _timed(fn) -> float:
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        fn()
        os._exit(0)
    os.waitpid(pid, 0)
    return time.monotonic() - t0


def kill_generate(n: int, rng: random.Random, work: Path) -> dict:
    seeds = fuzzing.controller_seeds()
    new_yaml = work / "openrov.yaml"
    new_yaml.write_text(seeds["openrov.yaml"])
    old_yaml = work / "old" / "openrov.yaml"
    old_yaml.parent.mkdir()
    old_yaml.write_text(seeds["openrov.yaml"].replace("scale: 90.0", "scale: 80.0", 1))
    old_set = work / "old_set"
    assert cli_main(["generate", str(old_yaml), "-o", str(old_set), "-q"]) == 0
    d = work / "out"
    shutil.copytree(old_set, d)
    duration = _timed(lambda: cli_main(["generate", str(new_yaml), "-o", str(d), "-q"]))
    new_man = output.verify_set(d, "openrov.json")

    n_steps = 2 * len(new_man["files"]) + 2   # a write and a rename per file, the manifest's too

    def self_killed(k: int):   # SIGKILL just before the k-th write or rename of the write phase
        # generate imports write_files from fuzzygen.output when it runs: patch it there
        real = output.write_files
        calls = []

        def fault(step):
            calls.append(step)
            if len(calls) == k:
                os.kill(os.getpid(), signal.SIGKILL)
        output.write_files = lambda files, directory, **kw: real(files, directory, fault=fault, **kw)
        cli_main(["generate", str(new_yaml), "-o", str(d), "-q"])
    old_man = output.verify_set(old_set, "openrov.json")
    counts = {"old": 0, "new": 0, "refused": 0, "finished": 0, "temporaries_left": 0, "rolled_forward": 0,
              "rolled_back": 0, "cleaned_by_next_run": 0, "injection_missed": 0}
    for i in range(n):
        shutil.rmtree(d)
        shutil.copytree(old_set, d)
        if i % 2 == 0:
            alive = _fork_and_kill(lambda: cli_main(["generate", str(new_yaml), "-o", str(d), "-q"]),
                                   rng.uniform(0, duration))
        else:   # killed from inside at a random step of the write phase (k = n_steps + 1: after it)
            k = rng.randint(1, n_steps + 1)
            alive = _fork_wait(lambda: self_killed(k))
            if not alive and k <= n_steps:
                counts["injection_missed"] += 1   # the fault hook was not reached: the harness is broken
        if not alive:
            counts["finished"] += 1
        if [p for p in d.iterdir() if p.name.startswith(output.TMP_PREFIX)]:
            counts["temporaries_left"] += 1
        r = output.recover(d)            # what the next reader or writer does first
        if r:
            counts[f"rolled_{r}"] += 1
        if not [p for p in d.iterdir() if p.name.startswith(output.TMP_PREFIX)]:
            counts["cleaned_by_next_run"] += counts["temporaries_left"] > counts["cleaned_by_next_run"]
        man = output.verify_set(d, "openrov.json")
        if man is None:
            counts["refused"] += 1
        elif man == old_man:
            counts["old"] += 1
        elif man == new_man:
            counts["new"] += 1
        else:
            raise AssertionError("a set that is neither")
    counts["run_s"] = round(duration, 2)
    counts["write_steps"] = n_steps
    return counts


def kill_arduino(n: int, rng: random.Random, work: Path) -> dict:
    controller = ROOT / "firmware" / "controllers" / "openrov.yaml"
    out = work / "lib" / "FuzzygenOpenROV"
    arduino.package(controller, out)
    (out / "src" / "old_marker.c").write_text("int old;\n")
    old = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    duration = _timed(lambda: arduino.package(controller, work / "lib" / "probe"))
    counts = {"old": 0, "new": 0, "partial": 0, "finished": 0, "temporaries_left": 0, "cleaned_by_next_run": 0}
    new = None
    for i in range(n):
        delay = rng.uniform(0, duration) if i % 2 == 0 else rng.uniform(0.85 * duration, 1.05 * duration)
        if not _fork_and_kill(lambda: arduino.package(controller, out), delay):
            counts["finished"] += 1
        now = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        if now == old:
            counts["old"] += 1
        elif new is not None and now == new or (new is None and now == {k: v for k, v in old.items()
                                                                         if k != "src/old_marker.c"}):
            counts["new"] += 1
            new = now
        else:
            counts["partial"] += 1
        left = [p for p in out.parent.iterdir() if p.name.startswith(arduino.TMP_DIR_PREFIX)]
        if left:
            counts["temporaries_left"] += 1
            arduino._remove_stale_libraries(out)
            if not [p for p in out.parent.iterdir() if p.name.startswith(arduino.TMP_DIR_PREFIX)]:
                counts["cleaned_by_next_run"] += 1
        arduino.package(controller, out)
        (out / "src" / "old_marker.c").write_text("int old;\n")
    counts["run_s"] = round(duration, 2)
    return counts


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--only", choices=("generate", "arduino"))
    args = p.parse_args(argv)
    fuzzing.preload()
    rng = random.Random(args.seed)
    bad = 0
    with tempfile.TemporaryDirectory(prefix="kill-outputs-") as tmp:
        for label, fn in (("generate", kill_generate), ("arduino", kill_arduino)):
            if args.only and args.only != label:
                continue
            w = Path(tmp) / label
            w.mkdir()
            t0 = time.monotonic()
            c = fn(args.kills, rng, w)
            print(f"{label}: {args.kills} kills in {time.monotonic() - t0:.0f} s: {c}", flush=True)
            bad += c.get("partial", 0) + c.get("refused", 0) + c.get("injection_missed", 0) + c["temporaries_left"] - c["cleaned_by_next_run"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
