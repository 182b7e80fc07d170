"""Arduino library packaging: the generated tables and the C core as an Arduino library folder.

``python -m fuzzygen.arduino CONTROLLER.yaml -o DIR`` (``make arduino``) writes::

    DIR/library.properties          Arduino library format 1.5 (also read by PlatformIO)
    DIR/README.md
    DIR/src/<Name>.h                the entry header: includes <system>_tables.h
    DIR/src/fz_*.h, fz_*.c          firmware/include/*.h and firmware/src/*.c (*.S), byte for byte,
                                    but fz_options.h: the build options the tables allow
    DIR/src/<system>_tables.{h,c}   the generated tables, copied byte for byte
    DIR/examples/SerialThrusters/SerialThrusters.ino

The generated tables must be current: their recorded SHA-256 must be the controller file's
(regenerate with ``fuzzygen generate`` otherwise). The library is regenerated into a fresh
folder; an existing DIR is replaced only if it holds a library this packager wrote.

:func:`build_example` compiles the example for the Arduino Mega 2560 the way the Arduino IDE
does (platform.txt of the AVR core: avr-gcc/avr-g++ with its flags, the sketch as C++ after
``#include <Arduino.h>``, LTO, ``--gc-sections``) against the Arduino AVR core when it is
installed (Debian: arduino-core-avr), else against a minimal ``<Arduino.h>`` stand-in; the
Servo library is always a stand-in (it is in no package registry). It returns the sizes.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import jinja2

from . import __version__, limits, model
from .errors import FuzzygenError
from .output import sha256, verify_set

#: What is copied from the firmware tree: every core header and source (C and AVR assembly).
CORE_GLOBS = (("include", "*.h"), ("src", "*.c"), ("src", "*.S"))
EXAMPLE = "SerialThrusters"
MARKER = "sentence=Fuzzy control of a three-thruster ROV"
#: A build directory this packager made holds this file; --build replaces no other directory.
BUILD_MARKER = ".fuzzygen-arduino-build"
#: Library names that would shadow a header of the sketch's toolchain.
RESERVED_NAMES = frozenset({"arduino", "servo", "wprogram", "wiring", "hardwareserial", "print", "stream",
                            "string", "wstring", "avr", "stdint", "stdlib", "math", "string", "eeprom", "wire",
                            "spi", "pins_arduino"})
STANDIN = Path(__file__).resolve().parent / "templates" / "arduino" / "standin"
#: library.properties url= and maintainer= unless given (the Arduino library specification needs
#: both; its linter wants an email in maintainer)
PROJECT_URL = "https://github.com/fuzzygen/fuzzygen"
MAINTAINER = "fuzzygen developers <fuzzygen@users.noreply.github.com>"

#: Where Debian's arduino-core-avr installs the AVR core.
DEFAULT_CORE = Path("/usr/share/arduino/hardware/arduino/avr")

#: ATmega2560 limits (Mega 2560 boards.txt: upload.maximum_size; 8 KiB SRAM).
MEGA_FLASH = 253952
MEGA_RAM = 8192


def default_name(system_name: str) -> str:
    return "Fuzzygen" + system_name[:1].upper() + system_name[1:]


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("fuzzygen", "templates/arduino"),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True, autoescape=False)


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise FuzzygenError(f"cannot read: {exc.strerror}", file=str(path)) from None


def library_files(system: model.System, generated: Path, firmware: Path, name: str,
                  url: str = "", maintainer: str = "") -> dict[str, bytes]:
    """``{relative path: content}`` of the library (pure apart from reading the sources)."""
    if system.vehicle is None:
        raise FuzzygenError("the example sketch drives a vehicle: the controller file needs a "
                            "'vehicle' section", file=system.source)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}", name):
        raise FuzzygenError(f"library name {limits.safe_text(name)!r}: use letters, digits, '_', '-' and '.', "
                            f"starting with a letter or digit")
    if name.lower() in RESERVED_NAMES:
        raise FuzzygenError(f"library name '{name}' is the name of a header the sketch or the Arduino core "
                            f"includes ({', '.join(sorted(RESERVED_NAMES))}): choose another")
    if url and (not re.fullmatch(r"[\x21-\x7e]{1,300}", url) or not re.match(r"https?://", url)):
        raise FuzzygenError(f"--url {limits.safe_text(url)!r}: one http(s) URL of printable characters, no spaces")
    if maintainer and not re.fullmatch(r"[\x20-\x7e]{1,200}", maintainer):
        raise FuzzygenError(f"--maintainer {limits.safe_text(maintainer)!r}: one line of printable ASCII, "
                            "e.g. 'Name <name@example.org>'")
    prefix = system.name.lower()
    header, tables_c = f"{prefix}_tables.h", f"{prefix}_tables.c"
    gen_h = _read(generated / header)
    m = re.search(rb'#define FZ_%s_SHA256 "([0-9a-f]{64})"' % prefix.upper().encode(), gen_h)
    if m is None:
        raise FuzzygenError(f"{header} records no source SHA-256: regenerate it with fuzzygen generate",
                            file=str(generated / header))
    if m.group(1).decode() != system.sha256:
        raise FuzzygenError(f"{header} was generated from another version of {system.basename} "
                            f"(SHA-256 {m.group(1).decode()[:12]}..., the file is {system.sha256[:12]}...): "
                            f"regenerate with fuzzygen generate", file=str(generated / header))
    q15_header, q15_c, avr_inc = f"{prefix}_q15.h", f"{prefix}_q15.c", f"{prefix}_q15_avr.inc"
    files: dict[str, bytes] = {f"src/{header}": gen_h, f"src/{tables_c}": _read(generated / tables_c),
                               f"src/{q15_header}": _read(generated / q15_header),
                               f"src/{q15_c}": _read(generated / q15_c)}
    if (generated / avr_inc).is_file():   # the AVR step specialised to this configuration (fz_options.h)
        files[f"src/{avr_inc}"] = _read(generated / avr_inc)
    man = verify_set(generated, f"{prefix}.json")
    if man is not None:   # a sealed set: the copied files must be the ones its manifest lists
        for rel in (header, tables_c, q15_header, q15_c) + ((avr_inc,) if f"src/{avr_inc}" in files else ()):
            if man["files"].get(rel) != sha256(files[f"src/{rel}"]):
                raise FuzzygenError(f"{rel} does not match the manifest {prefix}.json (an interrupted or "
                                    f"edited set): regenerate with fuzzygen generate", file=str(generated / rel))
    elif (generated / f"{prefix}.json").is_file() and "files" in (generated / f"{prefix}.json").read_text(errors="replace"):
        raise FuzzygenError(f"the generated set does not match its manifest {prefix}.json (an interrupted or "
                            f"edited set): regenerate with fuzzygen generate", file=str(generated))
    for sub, pattern in CORE_GLOBS:
        for p in sorted((firmware / sub).glob(pattern)):
            if p.is_file():
                files[f"src/{p.name}"] = _read(p)
    files["src/fz_options.h"] = options_header(files[f"src/{tables_c}"].decode("utf-8", "replace"),
                                               avr_inc if f"src/{avr_inc}" in files else None)
    if any(k.lower() == f"src/{name}.h".lower() for k in files):
        raise FuzzygenError(f"library name '{name}' would replace the library's own {name}.h: choose another")
    if not any(k.startswith("src/fz_step") for k in files):
        raise FuzzygenError("no C core found (expected include/*.h and src/*.c)", file=str(firmware))
    period_ms = round(system.control_period_s * 1000)
    if period_ms < 1 or abs(period_ms - system.control_period_s * 1000) > 1e-6:
        raise FuzzygenError(f"control_period_s {system.control_period_s:g} is not a whole number of "
                            f"milliseconds, which the example's millis() scheduling needs", file=system.source)
    view = {
        "name": name, "version": __version__, "system": system.name, "source": limits.safe_text(system.basename),
        "sha256": system.sha256, "header": header, "tables_c": tables_c, "url": url or PROJECT_URL,
        "maintainer": maintainer or MAINTAINER, "q15_header": q15_header,
        "guard": re.sub(r"[^A-Za-z0-9]", "_", name).upper() + "_H",
        "vehicle": f"fz_{prefix}_vehicle", "example": EXAMPLE, "period_ms": period_ms,
        "period_macro": f"FZ_{prefix.upper()}_PERIOD_S = {system.control_period_s:g} s",
    }
    env = _env()
    files["library.properties"] = env.get_template("library.properties.j2").render(view).encode()
    files["README.md"] = env.get_template("README.md.j2").render(view).encode()
    files[f"src/{name}.h"] = env.get_template("library.h.j2").render(view).encode()
    files[f"examples/{EXAMPLE}/{EXAMPLE}.ino"] = env.get_template("example.ino.j2").render(view).encode()
    return files


def options_header(tables_c: str, avr_inc: str | None = None) -> bytes:
    """The library's fz_options.h (firmware/include/fz_options.h): the build options its generated
    tables allow (FZ_Q15_MESH_ONLY, FZ_MESH_FAST_ONLY, decided as make firmware does), so every
    build of the library leaves out the code they do not need, without -D flags; with ``avr_inc``
    also FZ_Q15_AVR_INC, the AVR step specialised to the generated configuration (as make firmware)."""
    from .targets.build import table_options

    lines = ["/* fz_options.h of this library, written by fuzzygen from its generated tables (see the",
             " * C core's fz_options.h): the build options they allow. Do not edit. */",
             "#ifndef FZ_OPTIONS_H", "#define FZ_OPTIONS_H", ""]
    for d in table_options(tables_c):
        lines += [f"#ifndef {d}", f"#define {d} 1", "#endif"]
    if avr_inc:
        lines += ["#ifndef FZ_Q15_AVR_INC", f'#define FZ_Q15_AVR_INC "{avr_inc}"', "#endif"]
    lines += ["", "#endif /* FZ_OPTIONS_H */", ""]
    return "\n".join(lines).encode()


def package(controller: str | Path, out: str | Path, *, generated: str | Path | None = None,
            firmware: str | Path | None = None, name: str | None = None, url: str = "",
            maintainer: str = "") -> Path:
    """Write the library folder ``out`` and return it (see the module docstring)."""
    system = model.load_system(controller)
    if not firmware:
        from .cbind import firmware_dir

        firmware = firmware_dir()
    firmware = Path(firmware)
    generated = Path(generated) if generated else firmware / "generated"
    name = name or default_name(system.name)
    files = library_files(system, generated, firmware, name, url, maintainer)
    out = Path(out)
    if out.exists():
        props = out / "library.properties"
        ours = props.is_file() and MARKER in props.read_text(encoding="utf-8", errors="replace")
        if not ours and (not out.is_dir() or any(out.iterdir())):
            raise FuzzygenError("exists and is not a library written by fuzzygen: not replacing it",
                                file=str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_libraries(out)
    tmp = out.parent / f"{TMP_DIR_PREFIX}{os.getpid()}-{out.name}"
    try:
        tmp.mkdir()
        for rel, data in files.items():
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        if out.exists():
            _exchange(tmp, out)   # one atomic step: out is the new library, tmp the old one
        else:
            os.rename(tmp, out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise FuzzygenError(f"cannot write the library: {exc.strerror}", file=str(out)) from None
    shutil.rmtree(tmp, ignore_errors=True)
    return out


#: The new library is assembled in ``.fzlib-<pid>-<name>`` beside DIR.
TMP_DIR_PREFIX = ".fzlib-"


def _exchange(a: Path, b: Path) -> None:
    """Swap two directories in one step (Linux renameat2 RENAME_EXCHANGE); where that is missing,
    rename b aside and a into place."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is not None:
        AT_FDCWD, RENAME_EXCHANGE = -100, 2
        if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
            return
        err = ctypes.get_errno()
        if err not in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: fall back
            raise OSError(err, os.strerror(err), str(b))
    aside = a.with_name(a.name + ".old")
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


def _remove_stale_libraries(out: Path) -> None:
    """Remove library folders a killed packager left beside ``out`` (its pid is gone)."""
    for p in out.parent.glob(f"{TMP_DIR_PREFIX}*-{out.name}*"):
        m = re.match(re.escape(TMP_DIR_PREFIX) + r"(\d+)-", p.name)
        if m and p.is_dir():
            try:
                os.kill(int(m.group(1)), 0)
                continue
            except ProcessLookupError:
                shutil.rmtree(p, ignore_errors=True)
            except PermissionError:
                continue


# ----------------------------------------------------------------------------------------
# Building the example for the Mega 2560
# ----------------------------------------------------------------------------------------

@dataclass
class BuildResult:
    elf: Path
    text: int
    data: int
    bss: int
    core: str            # "arduino-core-avr at <path>" or "stand-in"

    @property
    def flash(self) -> int:
        return self.text + self.data

    @property
    def ram(self) -> int:
        return self.data + self.bss


# Flags of the AVR core's platform.txt (compiler.c.flags, compiler.cpp.flags, ...), Mega 2560.
_DEFS = ["-mmcu=atmega2560", "-DF_CPU=16000000L", "-DARDUINO=10819", "-DARDUINO_AVR_MEGA2560",
         "-DARDUINO_ARCH_AVR"]
_C_FLAGS = ["-c", "-g", "-Os", "-std=gnu11", "-ffunction-sections", "-fdata-sections", "-flto",
            "-fno-fat-lto-objects"]
_CPP_FLAGS = ["-c", "-g", "-Os", "-std=gnu++11", "-fpermissive", "-fno-exceptions", "-ffunction-sections",
              "-fdata-sections", "-fno-threadsafe-statics", "-Wno-error=narrowing", "-flto"]
_S_FLAGS = ["-c", "-g", "-x", "assembler-with-cpp", "-flto"]
_LD_FLAGS = ["-Os", "-g", "-flto", "-fuse-linker-plugin", "-Wl,--gc-sections"]
#: The IDE's "all warnings" level, as errors, for the library and the sketch.
_STRICT = ["-Wall", "-Wextra", "-Werror"]


def find_core(core: str | Path | None = None) -> Path | None:
    """The Arduino AVR core folder (``cores/arduino``, ``variants/mega``), if installed."""
    cand = [Path(core)] if core else []
    if os.environ.get("FUZZYGEN_ARDUINO_AVR"):
        cand.append(Path(os.environ["FUZZYGEN_ARDUINO_AVR"]))
    cand.append(DEFAULT_CORE)
    for c in cand:
        if (c / "cores" / "arduino" / "Arduino.h").is_file() and (c / "variants" / "mega").is_dir():
            return c
    return None


def c_string(text: str) -> str:
    """``text`` as the inside of a C string literal (``#line``): quotes, backslashes and anything
    outside printable ASCII escaped in octal (bytes of its UTF-8)."""
    out = []
    for byte in text.encode("utf-8", "surrogateescape"):
        ch = chr(byte)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 0x20 <= byte < 0x7F and ch != "?":
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return "".join(out)


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FuzzygenError(f"build failed: {' '.join(cmd)}\n{proc.stdout}{proc.stderr}".rstrip())


def build_example(library: str | Path, build_dir: str | Path, *, core: str | Path | None = None,
                  use_core: bool = True) -> BuildResult:
    """Compile and link the library's example for the ATmega2560; see the module docstring."""
    for tool in ("avr-gcc", "avr-g++", "avr-gcc-ar", "avr-size"):
        if shutil.which(tool) is None:
            raise FuzzygenError(f"{tool} not found (Debian: apt-get install gcc-avr avr-libc binutils-avr)")
    lib = Path(library)
    b = Path(build_dir)
    if b.exists() or b.is_symlink():
        ours = {"core", "lib", "sketch", f"{EXAMPLE}.ino.elf", BUILD_MARKER}   # an earlier build's layout
        if not (b.is_dir() and not b.is_symlink() and ((b / BUILD_MARKER).is_file()
                                                        or {c.name for c in b.iterdir()} <= ours)):
            raise FuzzygenError("exists and is not a build directory this packager made: not deleting it "
                                "(give a new or empty directory)", file=str(b))
        for child in b.iterdir():
            shutil.rmtree(child) if child.is_dir() and not child.is_symlink() else child.unlink()
    (b / "core").mkdir(parents=True)
    (b / BUILD_MARKER).write_text("made by python -m fuzzygen.arduino --build; replaced by the next build\n")
    (b / "lib").mkdir()
    (b / "sketch").mkdir()
    core_dir = find_core(core) if use_core else None
    servo = STANDIN / "Servo.cpp"
    jobs: list[list[str]] = []
    core_objs: list[str] = []
    if core_dir is not None:
        inc = [f"-I{core_dir / 'cores' / 'arduino'}", f"-I{core_dir / 'variants' / 'mega'}"]
        for src in sorted((core_dir / "cores" / "arduino").iterdir()):
            obj = str(b / "core" / (src.name + ".o"))
            if src.suffix == ".c":
                jobs.append(["avr-gcc", *_C_FLAGS, "-w", *_DEFS, *inc, str(src), "-o", obj])
            elif src.suffix == ".cpp":
                # avr-gcc 5 (Debian) does not define DECIMAL_DIG for C++11; the core's
                # WString.cpp needs it (the IDE's own avr-gcc 7 does).
                jobs.append(["avr-g++", *_CPP_FLAGS, "-w", *_DEFS, "-DDECIMAL_DIG=__DECIMAL_DIG__", *inc,
                             str(src), "-o", obj])
            elif src.suffix == ".S":
                jobs.append(["avr-gcc", *_S_FLAGS, *_DEFS, *inc, str(src), "-o", obj])
            else:
                continue
            core_objs.append(obj)
        label = f"arduino-core-avr at {core_dir}"
    else:
        inc = [f"-I{STANDIN}"]
        obj = str(b / "core" / "arduino_standin.cpp.o")
        jobs.append(["avr-g++", *_CPP_FLAGS, *_STRICT, *_DEFS, *inc, str(STANDIN / "arduino_standin.cpp"),
                     "-o", obj])
        core_objs.append(obj)
        label = "stand-in"
    inc_all = inc + [f"-I{lib / 'src'}", f"-I{STANDIN}"]
    lib_objs = []
    for src in sorted((lib / "src").iterdir()):
        if src.suffix in (".c", ".cpp", ".S"):
            obj = str(b / "lib" / (src.name + ".o"))
            if src.suffix == ".S":
                jobs.append(["avr-gcc", *_S_FLAGS, *_DEFS, *inc_all, str(src), "-o", obj])
            else:
                cc, flags = ("avr-gcc", _C_FLAGS) if src.suffix == ".c" else ("avr-g++", _CPP_FLAGS)
                jobs.append([cc, *flags, *_STRICT, *_DEFS, *inc_all, str(src), "-o", obj])
            lib_objs.append(obj)
    servo_obj = str(b / "lib" / "Servo.cpp.o")
    jobs.append(["avr-g++", *_CPP_FLAGS, *_STRICT, *_DEFS, *inc_all, str(servo), "-o", servo_obj])
    lib_objs.append(servo_obj)
    ino = lib / "examples" / EXAMPLE / f"{EXAMPLE}.ino"
    sketch_cpp = b / "sketch" / f"{EXAMPLE}.ino.cpp"
    sketch_cpp.write_text(f'#include <Arduino.h>\n#line 1 "{c_string(str(ino))}"\n' + ino.read_text(encoding="utf-8"),
                          encoding="utf-8")
    sketch_obj = str(b / "sketch" / f"{EXAMPLE}.ino.cpp.o")
    jobs.append(["avr-g++", *_CPP_FLAGS, *_STRICT, *_DEFS, *inc_all, str(sketch_cpp), "-o", sketch_obj])
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        for f in [pool.submit(_run, j) for j in jobs]:
            f.result()
    archive = str(b / "core" / "core.a")
    _run(["avr-gcc-ar", "rcs", archive, *core_objs])
    elf = b / f"{EXAMPLE}.ino.elf"
    _run(["avr-gcc", *_LD_FLAGS, "-mmcu=atmega2560", "-o", str(elf), sketch_obj, *lib_objs, archive,
          f"-L{b}", "-lm"])
    proc = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sec = {}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    return BuildResult(elf, sec.get(".text", 0), sec.get(".data", 0), sec.get(".bss", 0), label)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m fuzzygen.arduino",
                                description="Write the Arduino library folder of a controller file.")
    p.add_argument("controller", help="controller YAML file (with a vehicle section)")
    p.add_argument("-o", "--output", required=True, help="library folder to write (replaced)")
    p.add_argument("--name", help="library name (default: Fuzzygen<System>)")
    p.add_argument("--generated", help="folder of the generated tables (default: firmware/generated)")
    p.add_argument("--firmware", help="the firmware folder with include/ and src/ (default: this tree's)")
    p.add_argument("--url", default="", help="url= of library.properties (default: the project's)")
    p.add_argument("--maintainer", default="", help="author= and maintainer=, 'NAME <EMAIL>' (default: the project's)")
    p.add_argument("--build", metavar="DIR",
                   help="also compile the example for the ATmega2560 in DIR and print its size")
    args = p.parse_args(argv)
    try:
        out = package(args.controller, args.output, generated=args.generated, firmware=args.firmware,
                      name=args.name, url=args.url, maintainer=args.maintainer)
        print(f"wrote Arduino library {out}")
        if args.build:
            if shutil.which("avr-g++") is None:
                print("skipping the example build: avr-g++ not installed")
                return 0
            r = build_example(out, args.build)
            print(f"{r.elf}: ATmega2560 flash {r.flash} of {MEGA_FLASH} bytes, RAM {r.ram} of {MEGA_RAM} "
                  f"bytes (core: {r.core}; Servo: stand-in)")
    except FuzzygenError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
