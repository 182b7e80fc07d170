"""Arduino library packaging: layout, verbatim sources, stale-table check, Mega 2560 build."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from fuzzygen import arduino, model
from fuzzygen.errors import FuzzygenError

ROOT = Path(__file__).resolve().parent.parent
CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"
GENERATED = ROOT / "firmware" / "generated"
NAME = "FuzzygenOpenROV"
HAVE_AVR = all(shutil.which(t) for t in ("avr-gcc", "avr-g++", "avr-gcc-ar", "avr-size"))


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    out = tmp_path_factory.mktemp("arduino") / NAME
    return arduino.package(CONTROLLER, out, name=NAME)


def test_layout(library):
    files = sorted(str(p.relative_to(library)) for p in library.rglob("*") if p.is_file())
    core = [f"src/{p.name}" for sub, pat in arduino.CORE_GLOBS for p in (ROOT / "firmware" / sub).glob(pat)]
    assert {"src/fz_table.h", "src/fz_mixer.h", "src/fz_step.h", "src/fz_table.c", "src/fz_mixer.c",
            "src/fz_step.c"} <= set(core)
    assert files == sorted(["library.properties", "README.md", f"src/{NAME}.h", *core,
                            "src/openrov_tables.h", "src/openrov_tables.c", "src/openrov_q15.h",
                            "src/openrov_q15.c", "examples/SerialThrusters/SerialThrusters.ino"])


def test_sources_are_copied_verbatim(library):
    for sub, pattern in arduino.CORE_GLOBS:
        for p in (ROOT / "firmware" / sub).glob(pattern):
            assert (library / "src" / p.name).read_bytes() == p.read_bytes()
    for g in ("openrov_tables.h", "openrov_tables.c", "openrov_q15.h", "openrov_q15.c"):
        assert (library / "src" / g).read_bytes() == (GENERATED / g).read_bytes()


def test_library_properties(library):
    props = dict(line.split("=", 1) for line in (library / "library.properties").read_text().splitlines())
    assert props["name"] == NAME
    assert props["version"].count(".") == 2
    assert props["architectures"] == "*" and props["depends"] == "Servo"
    assert props["includes"] == f"{NAME}.h"
    assert {"author", "maintainer", "sentence", "paragraph", "category"} <= set(props)
    assert '#include "openrov_q15.h"' in (library / "src" / f"{NAME}.h").read_text()


def test_example_sketch(library):
    ino = (library / "examples" / "SerialThrusters" / "SerialThrusters.ino").read_text()
    assert "#include <Servo.h>" in ino and f"#include <{NAME}.h>" in ino
    # the integer step, and no float arithmetic of the sketch's own
    assert "writeMicroseconds" in ino and "fz_step_q15(&fz_openrov_vehicle_q15" in ino
    assert "fz_step(" not in ino and "float" not in ino and "strtod" not in ino
    assert "Serial.begin(115200)" in ino and "void setup()" in ino and "void loop()" in ino
    assert "PERIOD_MS = 200UL" in ino


def test_stale_tables_are_refused(tmp_path):
    gen = tmp_path / "gen"
    shutil.copytree(GENERATED, gen)
    h = gen / "openrov_tables.h"
    text = h.read_text()
    h.write_text(text.replace(text.split('FZ_OPENROV_SHA256 "')[1][:64], "0" * 64))
    with pytest.raises(FuzzygenError, match="generated from another version"):
        arduino.package(CONTROLLER, tmp_path / "lib", generated=gen)


def test_existing_folders(tmp_path, library):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(FuzzygenError, match="not a library written by fuzzygen"):
        arduino.package(CONTROLLER, foreign)
    assert (foreign / "notes.txt").exists()
    again = tmp_path / "again"
    arduino.package(CONTROLLER, again)
    (again / "src" / "stale.c").write_text("int x;")
    arduino.package(CONTROLLER, again)                    # ours: replaced whole
    assert not (again / "src" / "stale.c").exists()
    assert arduino.default_name("openrov") == "FuzzygenOpenrov"


def test_needs_a_vehicle_and_whole_milliseconds(tmp_path):
    text = CONTROLLER.read_text()
    novehicle = tmp_path / "openrov.yaml"
    novehicle.write_text(text[:text.index("\nvehicle:")] + "\n")
    with pytest.raises(FuzzygenError, match="needs a 'vehicle' section"):
        arduino.package(novehicle, tmp_path / "x", generated=GENERATED)
    odd = tmp_path / "odd.yaml"
    odd.write_text(text.replace("control_period_s: 0.2 ", "control_period_s: 0.0125 "))
    with pytest.raises(FuzzygenError, match="generated from another version"):
        arduino.package(odd, tmp_path / "y", generated=GENERATED)
    system = dataclasses.replace(model.load_system(CONTROLLER), control_period_s=0.0125)
    with pytest.raises(FuzzygenError, match="not a whole number of milliseconds"):
        arduino.library_files(system, GENERATED, ROOT / "firmware", NAME)


@pytest.mark.skipif(not HAVE_AVR, reason="avr-gcc toolchain not installed (make test installs it)")
@pytest.mark.parametrize("use_core", [True, False], ids=["arduino-core", "stand-in"])
def test_example_builds_for_the_mega_2560(library, tmp_path, use_core):
    if use_core and arduino.find_core() is None:
        pytest.skip("Arduino AVR core not installed (Debian arduino-core-avr; make test installs it)")
    r = arduino.build_example(library, tmp_path / "build", use_core=use_core)
    assert r.elf.is_file()
    assert r.core.startswith("arduino-core-avr") == use_core
    # the four Q15 tables (4 x 65 x 65 x 2 bytes) are in flash, and everything fits
    assert 4 * 65 * 65 * 2 < r.flash <= arduino.MEGA_FLASH
    assert r.ram <= arduino.MEGA_RAM // 2


PARSE_CASES = [  # text, decimals, expected value (None: refused), rest of the text after the number
    ("0.80", 3, 800, ""), ("-1.2345", 3, -1235, ""), ("1.2344", 3, 1234, ""), ("85", 2, 8500, ""),
    ("  +2.5 x", 3, 2500, " x"), (".5", 2, 50, ""), ("-0.0004", 3, 0, ""), ("1", 0, 1, ""),
    ("99999999999", 3, 2147483647, ""), ("-99999999999", 3, -2147483647, ""), ("abc", 3, None, "abc"),
    ("-", 3, None, "-"), ("", 3, None, ""), ("1.2.3", 3, 1200, ".3"),
]


@pytest.mark.skipif(shutil.which("c++") is None, reason="no host C++ compiler")
def test_example_number_parser_on_the_host(library, tmp_path):
    """The sketch's integer decimal parser (parse_fixed), compiled on the host from the sketch's text."""
    import re
    import subprocess

    ino = (library / "examples" / "SerialThrusters" / "SerialThrusters.ino").read_text()
    m = re.search(r"static bool parse_fixed\(.*?\n}\n", ino, re.S)
    assert m, "parse_fixed not found in the sketch"
    cases = "\n".join(f'    run("{t}", {d});' for t, d, _, _ in PARSE_CASES)
    src = tmp_path / "parse.cpp"
    src.write_text("#include <stdint.h>\n#include <stdio.h>\n" + m.group(0) + """
static void run(const char *t, uint8_t d)
{
    const char *p = t;
    int32_t v = 0;
    bool ok = parse_fixed(&p, d, &v);
    printf("%d %ld|%s|\\n", ok ? 1 : 0, (long)v, p);
}
int main(void)
{
""" + cases + "\n    return 0;\n}\n")
    exe = tmp_path / "parse"
    subprocess.run(["c++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-Wconversion", str(src), "-o", str(exe)],
                   check=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    for (text, _, want, rest), line in zip(PARSE_CASES, lines, strict=True):
        ok, value, got_rest = line.split(" ", 1)[0], int(line.split(" ", 1)[1].split("|")[0]), line.split("|")[1]
        if want is None:
            assert ok == "0" and got_rest == text, (text, line)
        else:
            assert ok == "1" and value == want and got_rest == rest, (text, line)
