"""``fuzzygen paths``: where the C core and the caches are (installed package or source tree)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("paths", help="print where the C core (headers, sources) and the caches are",
                       description="Print the firmware tree the bindings and builds use (set "
                                   "FUZZYGEN_FIRMWARE to override), its include/ and src/ "
                                   "directories, and the cache directory (FUZZYGEN_CACHE). With one "
                                   "option, print only that path (for scripts: FW=$(fuzzygen paths "
                                   "--firmware)).",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group()
    for name in ("firmware", "include", "src", "cache"):
        g.add_argument(f"--{name}", dest="only", action="store_const", const=name,
                       help=f"print only the {name} directory")
    p.set_defaults(run=run)


def run(args) -> int:
    from .. import cbind

    fw = cbind.firmware_dir()
    paths = {"firmware": fw, "include": fw / "include", "src": fw / "src", "cache": cbind.cache_root()}
    if args.only:
        print(paths[args.only])
    else:
        for k, v in paths.items():
            print(f"{k:9s} {v}")
    return 0
