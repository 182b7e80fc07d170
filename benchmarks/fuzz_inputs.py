"""Mutation fuzzing of every user input at length: controller YAML, .fis, .fcl, scenarios, frames.

Runs the real command lines (``fuzzygen generate``, ``fuzzygen import`` then ``generate``,
``fuzzygen simulate --plot``, ``lvs measure DIR``) on seeded mutations of the shipped inputs and
the fixed hostile cases (alias bombs, recursion, deep nesting, ``!!binary``, dates, control
characters, a 50 MB file, PNG bombs and lying headers), each in a forked child limited to
``--timeout`` seconds and ``--memory`` MB over the parent, and prints per input kind the counts of
accepted, ``file:line:`` errors (or frame statuses), documented statuses, whole-file errors,
tracebacks, timeouts, memory overruns and failures that changed the previous output, the
slowest case and the peak RSS. A sample of the accepted controller sets is compiled with the
strict flags.

Run: ``python benchmarks/fuzz_inputs.py [--yaml N --fis N --fcl N --scenario N --image N --seed S]``
(the acceptance run: ``--yaml 10000 --fis 2000 --fcl 2000 --scenario 500 --image 500``).
Exit status 1 when any traceback, timeout, memory overrun, changed output or compile failure is found.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

if os.environ.get("FUZZ_ROOT"):   # measure another checkout (e.g. main: the "before" figures)
    sys.path.insert(0, os.environ["FUZZ_ROOT"])
    import importlib.util
    _spec = importlib.util.spec_from_file_location(
        "fuzzing", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fuzzygen", "fuzzing.py"))
    fuzzing = importlib.util.module_from_spec(_spec)
    sys.modules["fuzzing"] = fuzzing
    _spec.loader.exec_module(fuzzing)
else:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    from fuzzygen import fuzzing  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--yaml", type=int, default=400)
    p.add_argument("--fis", type=int, default=300)
    p.add_argument("--fcl", type=int, default=300)
    p.add_argument("--scenario", type=int, default=40)
    p.add_argument("--image", type=int, default=80)
    p.add_argument("--seed", type=int, default=1000, help="held-out seeds start here (tests use 0-9)")
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--memory", type=float, default=1024.0)
    p.add_argument("--huge", action="store_true", help="also the 50 MB controller file")
    p.add_argument("--compile", type=int, default=20, help="accepted controller sets compiled with the strict flags")
    p.add_argument("--plausible", type=int, default=0,
                   help="plausible controller variants generated, each accepted set compiled (gcc, avr-gcc, "
                        "arm-none-eabi-gcc)")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    fuzzing.preload()
    progress = print if args.verbose else None
    bad = 0
    with tempfile.TemporaryDirectory(prefix="fuzz-inputs-") as tmp:
        work = Path(tmp)
        rows = []
        for label, n, fn in (
                ("controller", args.yaml, lambda w: fuzzing.fuzz_controllers(
                    args.yaml, args.seed, w, timeout_s=args.timeout, memory_mb=args.memory, huge=args.huge,
                    keep_accepted=args.compile, progress=progress)),
                (".fis", args.fis, lambda w: fuzzing.fuzz_interop(".fis", args.fis, args.seed, w, timeout_s=args.timeout,
                                                                  memory_mb=args.memory, progress=progress)),
                (".fcl", args.fcl, lambda w: fuzzing.fuzz_interop(".fcl", args.fcl, args.seed, w, timeout_s=args.timeout,
                                                                  memory_mb=args.memory, progress=progress)),
                ("scenario", args.scenario, lambda w: fuzzing.fuzz_scenarios(
                    args.scenario, args.seed, w, timeout_s=args.timeout, memory_mb=args.memory, progress=progress)),
                ("image", args.image, lambda w: fuzzing.fuzz_images(
                    args.image, args.seed, w, timeout_s=args.timeout, memory_mb=args.memory, progress=progress))):
            if n <= 0:
                continue
            w = work / label.strip(".")
            w.mkdir()
            t0 = time.monotonic()
            tally = fn(w)
            rows.append((label, tally, time.monotonic() - t0))
            print(f"{tally.line(label)}; {time.monotonic() - t0:.0f} s", flush=True)
            for kind, ex in tally.examples.items():
                if kind != "fileerror" or args.verbose:
                    for e in ex:
                        print(f"    {kind}: {e}")
            bad += tally.bad
            if label == "controller" and tally.accepted_dirs:
                fails = []
                for d in tally.accepted_dirs:
                    fails += [f"{d.name}: {f}" for f in fuzzing.compile_set(d)]
                print(f"compiled {len(tally.accepted_dirs)} accepted sets with gcc {' '.join(('WARN', '-Werror'))}: "
                      f"{len(fails)} failures")
                for f in fails[:10]:
                    print(f"    {f}")
                bad += len(fails)
        if args.plausible:
            w = work / "plausible"
            w.mkdir()
            t0 = time.monotonic()
            tally, fails, compiled = fuzzing.fuzz_accepted(args.plausible, args.seed, w, timeout_s=args.timeout,
                                                 memory_mb=args.memory,
                                                 compilers=("gcc", "avr-gcc", "arm-none-eabi-gcc"))
            print(f"{tally.line('plausible')}; {time.monotonic() - t0:.0f} s; compiled "
                  f"{compiled} accepted sets with gcc, avr-gcc, arm-none-eabi-gcc "
                  f"(WARN -Werror): {len(fails)} failures", flush=True)
            for f in fails[:10]:
                print(f"    {f}")
            bad += tally.bad + len(fails)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
