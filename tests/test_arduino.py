"""Arduino library packaging: layout, verbatim sources, stale-table check, Mega 2560 build."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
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
                            "src/openrov_q15.c", "src/openrov_q15_avr.inc",
                            "examples/SerialThrusters/SerialThrusters.ino"])


def test_sources_are_copied_verbatim(library):
    for sub, pattern in arduino.CORE_GLOBS:
        for p in (ROOT / "firmware" / sub).glob(pattern):
            if p.name != "fz_options.h":   # the library's own: the options its tables allow
                assert (library / "src" / p.name).read_bytes() == p.read_bytes()
    for g in ("openrov_tables.h", "openrov_tables.c", "openrov_q15.h", "openrov_q15.c", "openrov_q15_avr.inc"):
        assert (library / "src" / g).read_bytes() == (GENERATED / g).read_bytes()
    # the step specialised to the copied configuration, as make firmware builds it
    assert '#define FZ_Q15_AVR_INC "openrov_q15_avr.inc"' in (library / "src" / "fz_options.h").read_text()


def test_library_properties(library):
    props = dict(line.split("=", 1) for line in (library / "library.properties").read_text().splitlines())
    assert props["name"] == NAME
    assert props["version"].count(".") == 2
    assert props["architectures"] == "*" and "depends" not in props   # Servo: the example's, not the library's
    assert props["url"] == arduino.PROJECT_URL and props["maintainer"] == arduino.MAINTAINER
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
    # (without brake_decel_mps2, whose brake_k = 2^16 / (2 a T^2 in mm) would not fit 16 bits at 12.5 ms)
    odd.write_text(text.replace("control_period_s: 0.2 ", "control_period_s: 0.0125 ")
                   .replace("    brake_decel_mps2: 0.86\n", ""))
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
    # every shipped table is a fast mesh: the library's fz_options.h leaves out the uniform-grid
    # lookups and the portable-C mesh lookup (the 6-byte stub the assembly's fallback jumps to)
    nm = subprocess.run(["avr-nm", "-S", str(r.elf)], capture_output=True, text=True, check=True).stdout
    size = {ln.split()[3]: int(ln.split()[1], 16) for ln in nm.splitlines() if len(ln.split()) == 4}
    assert "fz_mesh_lookup_q15" in size and "fz_lookup_q15_c" not in size
    assert size["fz_mesh_lookup_q15_c"] <= 8


def test_options_header_follows_the_tables(library, tmp_path):
    """fz_options.h defines what the generated tables allow (as make firmware's -D flags), and a
    table that needs the left-out code takes its option away."""
    from fuzzygen.targets import build

    opts = (library / "src" / "fz_options.h").read_text()
    assert build.mesh_only_defines(GENERATED / "openrov_tables.c") == ("FZ_Q15_MESH_ONLY", "FZ_MESH_FAST_ONLY")
    assert "#define FZ_Q15_MESH_ONLY 1" in opts and "#define FZ_MESH_FAST_ONLY 1" in opts
    tables = (GENERATED / "openrov_tables.c").read_text()
    slow = tables + '\n#if defined(FZ_MESH_FAST_ONLY)\n#error "x: build without FZ_MESH_FAST_ONLY"\n#endif\n'
    opts = arduino.options_header(slow).decode()
    assert "#define FZ_Q15_MESH_ONLY 1" in opts and "FZ_MESH_FAST_ONLY" not in opts
    uniform = tables + '\n#error "y: build without FZ_Q15_MESH_ONLY"\n'
    opts = arduino.options_header(uniform).decode()
    assert "FZ_Q15_MESH_ONLY" not in opts and "#define FZ_MESH_FAST_ONLY 1" in opts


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


# ------------------------------------------------------------------------------------------
# The Arduino library specification (arduino.github.io/arduino-cli/latest/library-specification,
# 1.5 format) and the Library Manager / arduino-lint rules it implies
# ------------------------------------------------------------------------------------------

REQUIRED = ("name", "version", "author", "maintainer", "sentence", "paragraph", "category", "url", "architectures")
CATEGORIES = {"Display", "Communication", "Signal Input/Output", "Sensors", "Device Control", "Timing",
              "Data Storage", "Data Processing", "Other", "Uncategorized"}


def spec_violations(root: Path) -> list[str]:
    """What breaks the library specification's rules (empty: none)."""
    import re
    import stat

    bad = []
    props_path = root / "library.properties"
    if not props_path.is_file():
        return ["no library.properties in the library root"]
    text = props_path.read_bytes()
    try:
        lines = text.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return ["library.properties is not UTF-8"]
    props = {}
    for line in lines:
        if line.strip() and not line.startswith("#"):
            if "=" not in line:
                bad.append(f"library.properties: not key=value: {line!r}")
                continue
            k, v = line.split("=", 1)
            if k in props:
                bad.append(f"library.properties: duplicate field {k}")
            props[k] = v
    bad += [f"library.properties: missing {k}" for k in REQUIRED if not props.get(k)]
    name = props.get("name", "")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9 _.\-]{0,62}", name):
        bad.append(f"name {name!r}: letters, digits, spaces, _ . - only, starting with a letter or digit, <= 63")
    if name.startswith("Arduino"):
        bad.append("name: the Arduino prefix is reserved")
    if root.name != name:
        bad.append(f"the folder ({root.name}) is not named after the library ({name})")
    if not re.fullmatch(r"\d+\.\d+\.\d+(-[0-9A-Za-z.-]+)?", props.get("version", "")):
        bad.append(f"version {props.get('version')!r} is not semver")
    if props.get("category") not in CATEGORIES:
        bad.append(f"category {props.get('category')!r} is not one of the specification's")
    if not re.fullmatch(r"https?://[^\s/]+\.[^\s/]+(/\S*)?", props.get("url", "")):
        bad.append(f"url {props.get('url')!r} is not an http(s) URL")
    for who in ("author", "maintainer"):
        if not re.search(r"<[^<>@\s]+@[^<>@\s]+\.[^<>@\s]+>", props.get(who, "")):
            bad.append(f"{who} has no <email>")
    if not re.fullmatch(r"\*|[a-z0-9_]+(\s*,\s*[a-z0-9_]+)*", props.get("architectures", "")):
        bad.append("architectures: * or a comma-separated list")
    src = root / "src"
    if not src.is_dir():
        bad.append("no src/ folder (1.5 layout)")
    else:
        if (root / "utility").exists():
            bad.append("utility/ is not allowed next to src/")
        for h in filter(None, (x.strip() for x in props.get("includes", "").split(","))):
            if not (src / h).is_file():
                bad.append(f"includes: src/{h} does not exist")
        included = set()
        for f in src.rglob("*"):
            if f.suffix in (".h", ".c", ".cpp", ".S"):
                included |= set(re.findall(r"#\s*include\s*[<\"]([^>\"]+)\.h[>\"]", f.read_text(errors="replace")))
        for dep in filter(None, (d.strip().split(" ")[0] for d in props.get("depends", "").split(","))):
            if dep not in included:
                bad.append(f"depends={dep}: the library's sources do not use it (an example's dependency)")
    for ex in (root / "examples").iterdir() if (root / "examples").is_dir() else ():
        if not (ex / f"{ex.name}.ino").is_file():
            bad.append(f"examples/{ex.name}: no {ex.name}.ino")
    if (root / ".development").exists():
        bad.append(".development must not be published")
    for p in [root, *root.rglob("*")]:
        mode = p.lstat().st_mode
        if stat.S_ISLNK(mode):
            bad.append(f"{p.relative_to(root)}: symlink")
        elif p.is_dir() and (mode & 0o055) != 0o055:
            bad.append(f"{p.relative_to(root) if p != root else '.'}: folder mode {oct(mode & 0o777)} (others cannot list it)")
        elif p.is_file() and not mode & 0o044:
            bad.append(f"{p.relative_to(root)}: file mode {oct(mode & 0o777)} (others cannot read it)")
    return bad


def test_library_meets_the_arduino_library_specification(library):
    assert spec_violations(library) == []


def test_the_specification_check_catches_what_the_old_library_had(library, tmp_path):
    """The checker fails on each fault the library used to have (no url, maintainer without an
    email, depends=Servo for the example, root folder drwx------)."""
    import os

    bad = tmp_path / NAME
    shutil.copytree(library, bad)
    props = (bad / "library.properties").read_text()
    text = props.replace(f"url={arduino.PROJECT_URL}\n", "").replace(f"maintainer={arduino.MAINTAINER}", "maintainer=fuzzygen")
    (bad / "library.properties").write_text(text + "depends=Servo\n")
    os.chmod(bad, 0o700)
    found = "\n".join(spec_violations(bad))
    os.chmod(bad, 0o755)
    for needle in ("missing url", "maintainer has no <email>", "depends=Servo", "folder mode 0o700"):
        assert needle in found, needle


def test_cli_arduino(tmp_path, capsys):
    from fuzzygen.cli import main

    out = tmp_path / NAME
    assert main(["arduino", str(CONTROLLER), "-o", str(out), "--maintainer", "A B <a@b.org>"]) == 0
    assert f"wrote Arduino library {out}" in capsys.readouterr().out
    assert "maintainer=A B <a@b.org>" in (out / "library.properties").read_text()
    assert spec_violations(out) == []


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
