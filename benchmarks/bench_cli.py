"""Start-up time of the command lines: ``fuzzygen --version`` / ``--help`` and ``lvs --version`` /
``--help`` (goal < 0.3 s), beside the anchor ``python -c pass`` (the interpreter alone) in the same
run, as separate processes from the source tree. Median and max of N runs each.

Run: ``python benchmarks/bench_cli.py [-n 15] [--all]`` (``--all``: every subcommand's ``--help`` too)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
GOAL_S = 0.3


def _time(argv, n):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *argv], cwd=ROOT, stdout=subprocess.DEVNULL, check=True)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), max(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=15, help="runs per command")
    ap.add_argument("--all", action="store_true", help="also time --help of every subcommand")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.n} runs each")
    anchor = _time(["-c", "pass"], args.n)
    print(f"{'command':<26} {'median s':>9} {'max s':>7}  {'goal':>6}  met")
    print(f"{'python -c pass':<26} {anchor[0]:9.3f} {anchor[1]:7.3f}  {'':>6}  (anchor)")
    ok = True
    cmds = [["fuzzygen", "--version"], ["fuzzygen", "--help"], ["lvs", "--version"], ["lvs", "--help"]]
    if args.all:   # every subcommand's --help (each builds its own parser only)
        sys.path.insert(0, ROOT)
        from fuzzygen.cli import COMMANDS as FC
        from lvs.cli import COMMANDS as LC

        cmds += [["fuzzygen", c, "--help"] for c in FC] + [["lvs", c, "--help"] for c in LC]
    for cmd in cmds:
        med, mx = _time(["-m", *cmd], args.n)
        ok &= med < GOAL_S
        print(f"{' '.join(cmd):<26} {med:9.3f} {mx:7.3f}  {GOAL_S:6.2f}  {'yes' if med < GOAL_S else 'no'}")
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
