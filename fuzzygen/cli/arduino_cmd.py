"""``fuzzygen arduino CONTROLLER.yaml -o DIR``: the Arduino library of a controller (fuzzygen.arduino)."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("arduino", help="write the Arduino library of a controller and build its example",
                       description="Write an Arduino library folder (library.properties, the C core and the "
                                   "generated tables copied verbatim, the SerialThrusters example) for a "
                                   "controller file with a vehicle section; with --build also compile the "
                                   "example for the Mega 2560 against the Arduino AVR core and print its "
                                   "size. Copy the folder into a sketchbook's libraries/ or a PlatformIO lib/.")
    p.add_argument("controller", metavar="CONTROLLER", help="controller YAML file (with a vehicle section)")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="library folder to write (replaced if fuzzygen wrote it)")
    p.add_argument("--name", help="library name (default: the -o folder's name when it is a valid one, "
                                  "as the specification wants, else Fuzzygen<System>)")
    p.add_argument("--generated", metavar="DIR",
                   help="folder of the generated tables (default: the firmware tree's generated/)")
    p.add_argument("--firmware", metavar="DIR",
                   help="the firmware folder with include/ and src/ (default: fuzzygen paths --firmware)")
    p.add_argument("--url", default="", help="url= of library.properties (default: the project's)")
    p.add_argument("--maintainer", default="", metavar="'NAME <EMAIL>'",
                   help="author= and maintainer= of library.properties (default: the project's)")
    p.add_argument("--build", metavar="DIR",
                   help="also compile the example for the ATmega2560 in DIR and print its size")
    p.set_defaults(run=run)


def run(args) -> int:
    import re
    import shutil
    from pathlib import Path

    from .. import arduino

    folder = Path(args.output).resolve().name
    name = args.name or (folder if re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,62}", folder) else None)
    from ..cliutil import Stages

    with Stages("arduino", quiet=args.quiet) as stages:
        stages("writing the library")
        out = arduino.package(args.controller, args.output, generated=args.generated, firmware=args.firmware,
                              name=name, url=args.url, maintainer=args.maintainer)
    print(f"wrote Arduino library {out}")
    if args.build:
        if shutil.which("avr-g++") is None:
            print("skipping the example build: avr-g++ not installed")
            return 0
        with Stages("arduino", quiet=args.quiet) as stages:
            stages("building the example for the ATmega2560")
            r = arduino.build_example(out, args.build)
        print(f"{r.elf}: ATmega2560 flash {r.flash} of {arduino.MEGA_FLASH} bytes, RAM {r.ram} of "
              f"{arduino.MEGA_RAM} bytes (core: {r.core}; Servo: stand-in)")
    return 0
