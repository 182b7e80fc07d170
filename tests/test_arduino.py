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
                            "src/openrov_tables.h", "src/openrov_tables.c",
                            "examples/SerialThrusters/SerialThrusters.ino"])


def test_sources_are_copied_verbatim(library):
    for sub, pattern in arduino.CORE_GLOBS:
        for p in (ROOT / "firmware" / sub).glob(pattern):
            assert (library / "src" / p.name).read_bytes() == p.read_bytes()
    for g in ("openrov_tables.h", "openrov_tables.c"):
        assert (library / "src" / g).read_bytes() == (GENERATED / g).read_bytes()


def test_library_properties(library):
    props = dict(line.split("=", 1) for line in (library / "library.properties").read_text().splitlines())
    assert props["name"] == NAME
    assert props["version"].count(".") == 2
    assert props["architectures"] == "*" and props["depends"] == "Servo"
    assert props["includes"] == f"{NAME}.h"
    assert {"author", "maintainer", "sentence", "paragraph", "category"} <= set(props)
    assert '#include "openrov_tables.h"' in (library / "src" / f"{NAME}.h").read_text()


def test_example_sketch(library):
    ino = (library / "examples" / "SerialThrusters" / "SerialThrusters.ino").read_text()
    assert "#include <Servo.h>" in ino and f"#include <{NAME}.h>" in ino
    assert "writeMicroseconds" in ino and "fz_step(&fz_openrov_vehicle" in ino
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


@pytest.mark.parametrize("name", ["fz_step", "fz_mixer", "fz_table", "openrov_tables", "Servo", "Arduino"])
def test_a_library_name_cannot_replace_a_header(tmp_path, name):
    with pytest.raises(FuzzygenError, match="choose another"):
        arduino.package(CONTROLLER, tmp_path / "lib", name=name)
    assert not (tmp_path / "lib").exists()


def test_properties_cannot_be_injected(tmp_path):
    with pytest.raises(FuzzygenError, match="--url"):
        arduino.package(CONTROLLER, tmp_path / "lib", url="https://x\nldflags=-lPWNED")
    evil = tmp_path / "a\nldflags=-lPWNED.yaml"
    evil.write_text(CONTROLLER.read_text())
    out = arduino.package(evil, tmp_path / "lib2")
    props = (out / "library.properties").read_text()
    assert not any(line.startswith("ldflags") for line in props.splitlines())
    assert "\\u000aldflags" in props


def test_build_never_deletes_a_user_directory(tmp_path, library):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    with pytest.raises(FuzzygenError, match="not deleting it"):
        arduino.build_example(library, mine)
    assert (mine / "thesis.tex").read_text() == "keep me"


def test_line_directive_escapes_the_path():
    assert arduino.c_string('a"b\\c\nd') == 'a\\"b\\\\c\\012d'


def test_sigkill_while_packaging_leaves_old_or_new(tmp_path):
    """A handful of kills at random points (benchmarks/kill_outputs.py does 100): the folder is
    always a whole library, the old or the new one, and the next run removes what a killed run left."""
    import os
    import random
    import signal
    import time

    out = tmp_path / NAME
    arduino.package(CONTROLLER, out, name=NAME)
    (out / "src" / "old_marker.c").write_text("int old;")
    old = {str(p.relative_to(out)) for p in out.rglob("*")}
    rng = random.Random(5)
    for _ in range(4):
        pid = os.fork()
        if pid == 0:
            try:
                arduino.package(CONTROLLER, out, name=NAME)
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 0.3))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        now = {str(p.relative_to(out)) for p in out.rglob("*")}
        assert now == old or now == old - {"src/old_marker.c"}, "a partial library"
        arduino.package(CONTROLLER, out, name=NAME)
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(arduino.TMP_DIR_PREFIX)]
        (out / "src" / "old_marker.c").write_text("int old;")
