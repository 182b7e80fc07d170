"""Hostile and careless controller, scenario, .fis/.fcl and frame input: each a `file:line:` error
(or a frame status), found before anything large is allocated, never a traceback."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from fuzzygen import fuzzing, limits
from fuzzygen.cli import main
from fuzzygen.errors import FuzzygenError
from fuzzygen.model import load_system, loads_system

ROOT = Path(__file__).resolve().parent.parent
OPENROV = (ROOT / "firmware" / "controllers" / "openrov.yaml").read_text()
TINY = fuzzing.TINY


def err(text: str, name: str = "c.yaml") -> FuzzygenError:
    with pytest.raises(FuzzygenError) as info:
        loads_system(text, name)
    return info.value


def line_of(text: str, needle: str) -> int:
    return text[:text.index(needle)].count("\n") + 1


def test_the_shipped_controllers_pass():
    loads_system(OPENROV, "openrov.yaml")
    loads_system(TINY, "tiny.yaml")


@pytest.mark.parametrize("snippet, line, pattern", [
    ("description: a small\x07controller", 3, r"U\+0007"),
    ("description: a small\u202econtroller", 3, r"U\+202E"),
    ("description: !!binary aGVsbG8=", 3, r"'!!binary' is not supported"),
    ("description: !!set {a, b}", 3, r"'!!set' is not supported"),
    ("description: &r [*r]", 3, r"nesting deeper than 32"),
])
def test_document_level_hostility(snippet, line, pattern):
    e = err(TINY.replace("description: a small controller", snippet, 1))
    assert e.line == line and re.search(pattern, e.message), str(e)


def test_a_date_is_a_string():
    s = loads_system(TINY.replace("description: a small controller", "description: 2024-05-01", 1))
    assert s.description == "2024-05-01"


def test_alias_bomb_is_refused_quickly():
    laughs = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    laughs += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]
    text = "\n".join(laughs) + "\n" + TINY.replace("description: a small controller", "description: *a9", 1)
    t0 = time.monotonic()
    e = err(text)
    assert time.monotonic() - t0 < 10
    assert "aliases count at every use" in e.message and e.line is not None


def test_deep_nesting_and_long_integers():
    e = err(TINY + "x: " + "[" * 5000 + "]" * 5000 + "\n")
    assert "nesting deeper" in e.message and e.line == TINY.count("\n") + 1
    e = err(TINY.replace("check_points: 200", "check_points: " + "9" * 5000))
    assert "too long" in e.message and e.field.endswith("check_points")


def test_file_size_is_checked_before_reading(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text(TINY + "#" + "x" * limits.MAX_FILE_BYTES + "\n")
    with pytest.raises(FuzzygenError, match="the limit is"):
        load_system(p)


@pytest.mark.parametrize("old, new, field, pattern", [
    ("check_points: 200", "check_points: 9223372036854775808", "check_points", "at most"),
    ("points: [17, 17], dtype: [float32, q15]", "points: [4097, 4097], dtype: [float32, q15]", "points", "at most 513"),
    ("scale: 2.4", "scale: 1.0e-46", "scale", "smallest normal float32"),
    ("scale: 2.4", "scale: 3.5e+38", "scale", "float32 range"),
    ("universe: {min: -1.0, max: 1.0, points: 101}", "universe: {min: -1.0e+39, max: 1.0e+39, points: 101}",
     "min", "float32 range"),
    ("Z: {mf: gaussmf, params: [0.0, 0.3]}", "Z: {mf: gaussmf, params: [0.0, 1.0e-30]}", "params", "sigma"),
    ("points: 101}\n        terms:\n          N: {mf: trimf, params: [-1.0, -1.0, 0.0]}",
     "points: 100001}\n        terms:\n          N: {mf: trimf, params: [-1.0, -1.0, 0.0]}", "points", "at most"),
])
def test_numeric_fields_the_c_cannot_hold(old, new, field, pattern):
    assert old in TINY
    text = TINY.replace(old, new, 1)
    e = err(text)
    assert e.field.endswith(field) and re.search(pattern, e.message), str(e)
    assert e.line == line_of(text, new)


@pytest.mark.parametrize("old, new, field, pattern", [
    ("    min_us: 1000", "    min_us: -500", "pwm", "must lie in"),
    ("    psi_ref_deg: 90.0", "    psi_ref_deg: 1.0e+30", "psi_ref_deg", "psi_ref_deg must be in"),
])
def test_vehicle_fields(old, new, field, pattern):
    assert old in OPENROV
    text = OPENROV.replace(old, new, 1)
    e = err(text)
    assert field in e.field and re.search(pattern, e.message), str(e)


def test_colliding_c_names_name_both_lines():
    text = OPENROV.replace("      T_N2_LM:", "      t_n2_rm:", 1).replace("T_N2_RM/T_N2_LM", "T_N2_RM/t_n2_rm")
    text = text.replace("[T_N2_RM, T_N2_LM]", "[T_N2_RM, t_n2_rm]")
    e = err(text, "o.yaml")
    first = line_of(text, "      T_N2_RM:")
    assert f"o.yaml:{first}" in e.message and "fz_openrov_orientation_t_n2_rm" in e.message, str(e)
    assert e.line == line_of(text, "      t_n2_rm:")


def test_a_name_that_mangles_into_the_core_is_refused():
    # system pwm + controller pulse + output us -> fz_pwm_pulse_us, a core function
    text = TINY.replace("name: tiny", "name: pwm").replace("  dist:", "  pulse:").replace("      T:", "      us:")
    text = text.replace("then: {T:", "then: {us:")
    e = err(text)
    assert "fz_pwm_pulse_us" in e.message and "core" in e.message


def test_scenario_errors_have_lines(tmp_path):
    from fuzzygen.sim import scenario as sc

    base = (ROOT / "fuzzygen" / "sim" / "scenarios" / "fig14.yaml").read_text()
    for old, new, pattern in (("name: fig14", "name: ../../x", "file-name stem"),
                              ("duration_s: 40.0", "duration_s: abc", "expected a number"),
                              ("duration_s: 40.0", "duration_s: 1.0e+9", "must be in"),
                              ("  seed: 14", "  seed: [14", "invalid YAML"),
                              ("  seed: 14", "  sede: 14", "did you mean 'seed'")):
        p = tmp_path / "s.yaml"
        text = base.replace(old, new, 1)
        p.write_text(text)
        with pytest.raises(FuzzygenError) as info:
            sc.load_scenario(p)
        assert info.value.line is not None and re.search(pattern, info.value.message), str(info.value)


def test_cli_maps_everything_to_one_line(tmp_path, capsys):
    cases = {
        "gap.yaml": TINY.replace("          P: [NM, F, F]\n", "          P: [NM, F, F]\n", 1)
                        .replace("      list:\n        - {if: {e: P, de: not N}, then: {T: F}, weight: 0.5}\n"
                                 "        - {if: {e: Z, de: Z}, connective: or, then: {T: NM}}\n", "")
                        .replace("N: {mf: trimf, params: [-1.0, -1.0, 0.0]}", "N: {mf: trimf, params: [-1.0, -0.9, -0.8]}", 1)
                        .replace("P: {mf: trimf, params: [0.0, 1.0, 1.0]}", "P: {mf: trimf, params: [0.8, 0.9, 1.0]}", 1)
                        .replace("Z: {mf: trimf, params: [-1.0, 0.0, 1.0]}", "Z: {mf: trimf, params: [-0.1, 0.0, 0.1]}", 1),
        "ctrl.yaml": TINY.replace("a small controller", "a\x1b[31m controller"),
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        rc = main(["generate", str(p), "-o", str(tmp_path / "out"), "-q"])
        out = capsys.readouterr().err
        assert rc == 1 and "Traceback" not in out and re.match(rf"{re.escape(str(p))}:\d+: error: ", out), out
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_fis_counts_are_bounded_before_allocating(tmp_path, capsys):
    text = (ROOT / "tests" / "data" / "openrov_orientation.fis").read_text()
    for old, new in (("NumMFs=5", "NumMFs=1000000000"), ("NumOutputs=2", "NumOutputs=99999999")):
        p = tmp_path / "x.fis"
        p.write_text(text.replace(old, new, 1))
        t0 = time.monotonic()
        assert main(["import", str(p)]) == 1
        assert time.monotonic() - t0 < 10
        out = capsys.readouterr().err
        assert re.match(rf"{re.escape(str(p))}:\d+: error: .*at most", out), out


def test_fcl_pragma_with_a_bad_escape(tmp_path, capsys):
    text = (ROOT / "tests" / "data" / "openrov_orientation.fcl").read_text()
    p = tmp_path / "x.fcl"
    p.write_text('(* fuzzygen: description="\\u12" *)\n' + text)
    assert main(["import", str(p)]) == 1
    out = capsys.readouterr().err
    assert re.match(rf"{re.escape(str(p))}:1: error: .*quoted string", out), out


def test_banner_and_fcl_comment_escape_the_source_name(tmp_path):
    from fuzzygen import interop

    p = tmp_path / "evil\u202e*).yaml"
    p.write_text(TINY.replace("Z: {mf: gaussmf, params: [0.0, 0.3]}", "Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}"))
    out = tmp_path / "out"
    assert main(["generate", str(p), "-o", str(out), "-q"]) == 0
    for f in out.iterdir():
        text = f.read_text()
        assert "\u202e" not in text
    system = load_system(p)
    fcl = interop.export_controller(system, None, "fcl")
    assert "\u202e" not in fcl
    head = fcl.split("\n", 1)[0]
    assert "evil\\u202e" in head and "*)" not in head   # escaped, and the comment does not end early


def test_frames_directory_continues_past_a_bomb(tmp_path):
    import json

    from lvs.cli import main as lvs_main

    good = fuzzing.image_seed()
    d = tmp_path / "frames"
    d.mkdir()
    (d / "a.png").write_bytes(good)
    (d / "b.png").write_bytes(fuzzing.png_header_only(100000, 100000))
    (d / "c.png").write_bytes(good[:200])              # corrupt
    (d / "d.png").write_bytes(fuzzing.png_bomb(9000, 9000))
    (d / "e.png").write_bytes(good)
    out = tmp_path / "r.jsonl"
    rc = lvs_main(["measure", str(d), "--format", "jsonl", "-o", str(out), "-q"])
    recs = {Path(r["source"]).name: r["status"] for r in map(json.loads, out.read_text().splitlines())}
    assert rc == 1
    assert recs == {"a.png": "ok", "b.png": "bad_size", "c.png": "unreadable", "d.png": "bad_size", "e.png": "ok"}


def test_frames_directory_continues_past_a_tiff_bomb_and_a_corrupt_header(tmp_path):
    """A 4 KB TIFF that decodes to 288 MB (it was decoded, 614 MB peak, before its size was refused),
    a PNG whose IHDR is overwritten, and one whose IHDR claims 0 x 0: each reported with its status
    before decoding or by the decoder, every other frame measured."""
    import json
    import resource
    import struct

    from lvs.cli import main as lvs_main

    good = fuzzing.image_seed()
    d = tmp_path / "frames"
    d.mkdir()
    (d / "a.png").write_bytes(good)
    (d / "b.tif").write_bytes(fuzzing.tiff_bomb(12000, 12000, 16))
    (d / "c.png").write_bytes(good[:16] + b"\xff" * 17 + good[33:])            # IHDR and its CRC overwritten
    (d / "d.png").write_bytes(good[:16] + struct.pack(">II", 0, 0) + good[24:])  # 0 x 0, CRC now wrong
    (d / "e.png").write_bytes(good)
    assert len((d / "b.tif").read_bytes()) < 16384
    out = tmp_path / "r.jsonl"
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rc = lvs_main(["measure", str(d), "--format", "jsonl", "-o", str(out), "-q"])
    recs = {Path(r["source"]).name: r for r in map(json.loads, out.read_text().splitlines())}
    assert rc == 1
    assert {k: r["status"] for k, r in recs.items()} == {
        "a.png": "ok", "b.tif": "bad_size", "c.png": "bad_size", "d.png": "unreadable", "e.png": "ok"}
    assert "header claims 12000 x 12000" in recs["b.tif"]["message"] and "not decoded" in recs["b.tif"]["message"]
    # the bomb was not decoded: this process grew by far less than its 288 MB of pixels
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 150 * 1024


def test_opencv_refuses_formats_whose_header_lvs_does_not_parse(tmp_path):
    """A 120-byte PFM claiming 8000 x 8000 (64 M pixels): OpenCV's own limit is lvs's, so the
    decoder refuses it before allocating (status bad_size), in a process that imports lvs first."""
    import json
    import subprocess
    import sys

    f = tmp_path / "big.pfm"
    f.write_bytes(b"PF\n8000 8000\n-1.0\n" + b"\0" * 100)
    code = ("import sys, json; import lvs; from lvs import frames; img, fail = frames.read_image(sys.argv[1]); "
            "print(json.dumps(fail))")
    proc = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    status, message = json.loads(proc.stdout.strip().splitlines()[-1])
    assert status == "bad_size", message
    assert "LVS_MAX_PIXELS" in message
