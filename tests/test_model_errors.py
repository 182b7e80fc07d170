"""Malformed controller files: each gets its own clear `file:line: error:` and a non-zero exit."""

from __future__ import annotations

import textwrap

import pytest

from conftest import run_cli

from fuzzygen.errors import FuzzygenError
from fuzzygen.model import load_system, loads_system

GOOD = textwrap.dedent("""\
    fuzzygen: 1
    name: tiny
    control_period_s: 0.2
    controllers:
      dist:
        inputs:
          e:
            role: error
            unit: m
            scale: 2.4
            universe: {min: -1.0, max: 1.0, points: 101}
            terms:
              N: {mf: trimf, params: [-1.0, -1.0, 0.0]}
              Z: {mf: trimf, params: [-1.0, 0.0, 1.0]}
              P: {mf: trimf, params: [0.0, 1.0, 1.0]}
          de:
            role: rate
            scale: 0.6
            universe: {min: -1.0, max: 1.0, points: 101}
            terms:
              N: {mf: trapmf, params: [-1.0, -1.0, -0.5, 0.0]}
              Z: {mf: gaussmf, params: [0.0, 0.3]}
              P: {mf: trapmf, params: [0.0, 0.5, 1.0, 1.0]}
        outputs:
          T:
            scale: 0.5
            universe: {min: -1.0, max: 1.0, points: 101}
            terms:
              R: {mf: trimf, params: [-1.0, -1.0, 0.0]}
              NM: {mf: trimf, params: [-1.0, 0.0, 1.0]}
              F: {mf: trimf, params: [0.0, 1.0, 1.0]}
        rules:
          table:
            rows: de
            columns: e
            cells:
              N: [R, R, NM]
              Z: [R, NM, F]
              P: [NM, F, F]
        table: {points: [17, 17], check_points: 200}
    """)


def test_good_file_loads():
    s = loads_system(GOOD, "tiny.yaml")
    assert len(s.controllers["dist"].rules) == 9


# (description, text replacement (old, new) or full text, a text on the line the error must name
#  (its first occurrence in the modified file), expected message fragments)
CASES = [
    ("invalid YAML", ("scale: 2.4", "scale: [2.4"), None, ["invalid YAML"]),
    ("duplicate key", ("      de:\n", "      e:\n"), "      e:\n        role: rate", ["duplicate key 'e'", "first defined on line 7"]),
    ("unknown field", ("unit: m\n", "units: m\n"), "units: m", ["unknown field 'units'", "did you mean 'unit'"]),
    ("missing field", ("        scale: 0.5\n", ""), "      T:", ["missing required field 'scale'"]),
    ("wrong type", ("scale: 2.4", "scale: big"), "scale: big", ["expected a number", "'big'"]),
    ("unknown MF", ("N: {mf: trimf, params: [-1.0, -1.0, 0.0]}\n          Z: {mf: trimf",
                    "N: {mf: trinf, params: [-1.0, -1.0, 0.0]}\n          Z: {mf: trimf"), "trinf",
     ["unknown membership function 'trinf'"]),
    ("MF parameter count", ("Z: {mf: trimf, params: [-1.0, 0.0, 1.0]}\n          P: {mf: trimf, params: [0.0, 1.0, 1.0]}\n      de",
                            "Z: {mf: trimf, params: [-1.0, 0.0]}\n          P: {mf: trimf, params: [0.0, 1.0, 1.0]}\n      de"),
     "params: [-1.0, 0.0]}", ["trimf takes 3 parameters, got 2"]),
    ("unsorted MF", ("P: {mf: trapmf, params: [0.0, 0.5, 1.0, 1.0]}", "P: {mf: trapmf, params: [0.0, 1.0, 0.5, 1.0]}"),
     "[0.0, 1.0, 0.5, 1.0]", ["must be sorted"]),
    ("term outside universe", ("N: {mf: trapmf, params: [-1.0, -1.0, -0.5, 0.0]}", "N: {mf: trapmf, params: [-3.0, -2.5, -2.0, -1.5]}"),
     "[-3.0, -2.5", ["outside its universe [-1, 1]"]),
    ("gauss sigma", ("Z: {mf: gaussmf, params: [0.0, 0.3]}", "Z: {mf: gaussmf, params: [0.0, -0.3]}"), "-0.3]",
     ["sigma must be > 0"]),
    ("unknown term in rule cell", ("Z: [R, NM, F]", "Z: [R, NM, FF]"), "NM, FF]",
     ["unknown term 'FF' of output 'T'", "row 'Z' column 'P'"]),
    ("missing rule row", ("          P: [NM, F, F]\n", ""), "          N: [R, R, NM]", ["missing rule rows for 'de' = P"]),
    ("short rule row", ("N: [R, R, NM]", "N: [R, R]"), "N: [R, R]", ["row 'N' has 2 cells, expected 3"]),
    ("unknown row term", ("          P: [NM, F, F]\n", "          Q: [NM, F, F]\n"), "Q: [NM", ["unknown row term 'Q'"]),
    ("rows not an input", ("rows: de", "rows: dx"), "rows: dx", ["'dx' is not an input"]),
    ("universe reversed", ("universe: {min: -1.0, max: 1.0, points: 101}\n        terms:\n          N: {mf: trimf",
                           "universe: {min: 1.0, max: -1.0, points: 101}\n        terms:\n          N: {mf: trimf"), "min: 1.0, max: -1.0",
     ["max (-1.0) must be greater than min (1.0)"]),
    ("negative scale", ("scale: 0.6", "scale: -0.6"), "scale: -0.6", ["scale must be > 0"]),
    ("q15 grid not 2^k+1", ("points: [17, 17]", "points: [17, 20]"), "[17, 20]", ["q15 tables need 2^k + 1 points"]),
    ("bad role", ("role: rate", "role: speed"), "role: speed", ["role must be 'error' or 'rate'"]),
    ("bad period", ("control_period_s: 0.2", "control_period_s: 0"), "control_period_s: 0", ["must be > 0 seconds"]),
    ("format version", ("fuzzygen: 1", "fuzzygen: 7"), "fuzzygen: 7", ["unsupported format version 7"]),
    ("bad defuzzify", ("        scale: 0.5\n", "        scale: 0.5\n        defuzzify: middle\n"), "defuzzify: middle",
     ["unknown defuzzification 'middle'"]),
    ("boolean for number", ("points: 101}\n        terms:\n          N: {mf: trimf",
                            "points: true}\n        terms:\n          N: {mf: trimf"), "points: true", ["expected an integer", "boolean"]),
    ("empty file", "", None, ["the file is empty"]),
    ("top level list", "- 1\n- 2\n", "- 1", ["expected a mapping at the top level"]),
]


def _apply(case):
    _, change, _, _ = case
    if isinstance(change, str):
        return change
    old, new = change
    assert old in GOOD, f"test case does not apply: {old!r}"
    return GOOD.replace(old, new, 1)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_file_gets_clear_error(tmp_path, case):
    name, _, marker, fragments = case
    path = tmp_path / "ctrl.yaml"
    text_in = _apply(case)
    path.write_text(text_in)
    line = None if marker is None else text_in[:text_in.index(marker)].count("\n") + 1 + marker[:1].count("\n")
    with pytest.raises(FuzzygenError) as info:
        load_system(path)
    err = info.value
    text = str(err)
    assert text.startswith(f"{path}:"), text
    assert err.file == str(path)
    if line is not None:
        assert err.line == line, f"{name}: reported line {err.line}, expected {line}: {text}"
    for frag in fragments:
        assert frag in text, f"{name}: {frag!r} not in {text!r}"


def test_distinct_messages():
    """At least 15 distinct malformed cases, each with its own message."""
    assert len({c[3][0] for c in CASES}) >= 15


@pytest.mark.parametrize("case", [CASES[1], CASES[10], CASES[23]], ids=["dup", "cell", "empty"])
def test_cli_reports_without_traceback(tmp_path, case):
    path = tmp_path / "ctrl.yaml"
    path.write_text(_apply(case))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("user data")
    r = run_cli("generate", str(path), "-o", str(out))
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert r.stderr.startswith(f"{path}:") and ": error: " in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_missing_file(tmp_path):
    r = run_cli("generate", str(tmp_path / "nope.yaml"))
    assert r.returncode == 1 and "no such file" in r.stderr and "Traceback" not in r.stderr


def test_list_rules_and_negation():
    table = """      table:
        rows: de
        columns: e
        cells:
          N: [R, R, NM]
          Z: [R, NM, F]
          P: [NM, F, F]
"""
    assert table in GOOD
    text = GOOD.replace(table, """      list:
        - {if: {e: N}, then: {T: R}}
        - {if: {e: P, de: not N}, then: {T: F}, weight: 0.5}
        - {if: {e: Z, de: Z}, connective: or, then: {T: NM}}
""")
    s = loads_system(text, "t.yaml")
    rules = s.controllers["dist"].rules
    assert rules[1].antecedents[1].negated and rules[1].weight == 0.5 and rules[2].connective == "or"
    with pytest.raises(FuzzygenError, match="unknown input 'x' in rule 1"):
        loads_system(text.replace("{if: {e: N}", "{if: {x: N}"), "t.yaml")
    with pytest.raises(FuzzygenError, match="weight must be in"):
        loads_system(text.replace("weight: 0.5", "weight: 2"), "t.yaml")


@pytest.mark.parametrize("value, fragment", [("1.5", "vertical_trim is a fraction of full thrust in [-1, 1], got 1.5"),
                                             ("down", "expected a number")])
def test_bad_vertical_trim_names_its_line(tmp_path, value, fragment):
    from conftest import CONTROLLER

    text = CONTROLLER.read_text()
    assert "  vertical_trim: 0.112\n" in text
    bad = text.replace("  vertical_trim: 0.112\n", f"  vertical_trim: {value}\n")
    path = tmp_path / "openrov.yaml"
    path.write_text(bad)
    with pytest.raises(FuzzygenError) as info:
        load_system(path)
    line = bad[:bad.index("  vertical_trim:")].count("\n") + 1
    assert info.value.line == line and fragment in str(info.value), str(info.value)


@pytest.mark.parametrize("value, fragment", [
    ("0", "brake_decel_mps2 is the deceleration of full braking in [0.01, 100] m/s^2, got 0"),
    ("-1", "got -1"), ("1000", "got 1000"), ("fast", "expected a number")])
def test_bad_brake_decel_names_its_line(tmp_path, value, fragment):
    from conftest import CONTROLLER

    text = CONTROLLER.read_text()
    assert "    brake_decel_mps2: 0.86\n" in text
    bad = text.replace("    brake_decel_mps2: 0.86\n", f"    brake_decel_mps2: {value}\n")
    path = tmp_path / "openrov.yaml"
    path.write_text(bad)
    with pytest.raises(FuzzygenError) as info:
        load_system(path)
    line = bad[:bad.index("    brake_decel_mps2:")].count("\n") + 1
    assert info.value.line == line and fragment in str(info.value), str(info.value)
    assert str(info.value).startswith(f"{path}:{line}: error: vehicle.supervisor.brake_decel_mps2"), str(info.value)


def test_brake_decel_out_of_the_q16_constant_names_its_line(tmp_path):
    """A deceleration the step's brake_k (2^16 / (2 a T^2 in mm)) cannot hold, at a long period."""
    from conftest import CONTROLLER

    text = CONTROLLER.read_text()
    bad = text.replace("control_period_s: 0.2 ", "control_period_s: 50.0 ")
    assert bad != text
    path = tmp_path / "openrov.yaml"
    path.write_text(bad)
    with pytest.raises(FuzzygenError) as info:
        load_system(path)
    assert info.value.line == bad[:bad.index("    brake_decel_mps2:")].count("\n") + 1
    assert "brake_k = 0" in str(info.value) and "[1, 65535]" in str(info.value), str(info.value)
