"""MATLAB .fis import and export: every construct, evaluation against scikit-fuzzy, malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli

from fuzzygen import interop, model, reference
from fuzzygen.cli import main
from fuzzygen.errors import FuzzygenError
from fuzzygen.interop import fis
from fuzzygen.interop.common import ImportOptions

from test_interop_support import canonical, grid, simulate, skfuzzy_from_fis

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
SHIPPED = ROOT / "firmware" / "controllers" / "openrov.yaml"
CONSTRUCTS = (DATA / "constructs.fis").read_text()
ORIENTATION = DATA / "openrov_orientation.fis"


def imported(text: str, name: str = "t.fis", **opts):
    yaml_text, fs = interop.import_text(text, "fis", name, ImportOptions(**opts))
    return model.loads_system(yaml_text, name), yaml_text, fs


# ------------------------------------------------------------------------------------------
# The paper's orientation controller
# ------------------------------------------------------------------------------------------

def test_orientation_fis_surfaces_match_the_shipped_controller(system):
    """Acceptance: a hand-written .fis of Table 2 imports to the shipped surfaces (<= 1e-9)."""
    sys_fis = model.loads_system(interop.import_file(ORIENTATION)[0], str(ORIENTATION))
    got = sys_fis.controllers["orientation"]
    want = system.controllers["orientation"]
    assert canonical(got) == canonical(want)
    # the table grid's own points (65 per axis, every 4th) plus points between them
    axis = np.concatenate([np.linspace(-1, 1, 17), np.linspace(-0.97, 0.97, 8)])
    E, D = np.meshgrid(axis, axis)
    a, b = reference.evaluate(got, E, D), reference.evaluate(want, E, D)
    for out in ("T_N2_RM", "T_N2_LM"):
        assert np.max(np.abs(a[out] - b[out])) <= 1e-9


def test_orientation_fis_imports_as_a_rule_table():
    text, fs = interop.import_file(ORIENTATION)
    assert "rows: de_psi" in text and "columns: e_psi" in text
    assert "Z:  [SR/SF, SR/SF, NM/NM, SF/SR, SF/SR]" in text
    c = model.loads_system(text).controllers["orientation"]
    assert all(r.origin.startswith("rule table") for r in c.rules) and len(c.rules) == 25
    assert c.error.name == "e_psi" and c.rate.name == "de_psi"
    assert c.error.scale == 1.0 and c.error.universe.points == 201
    assert model.loads_system(text).vehicle is None


# ------------------------------------------------------------------------------------------
# Every construct
# ------------------------------------------------------------------------------------------

def test_constructs_are_read_as_written():
    fs = fis.parse(CONSTRUCTS, "constructs.fis")
    err, rate = fs.inputs
    u, v = fs.outputs
    assert (err.name, err.lo, err.hi) == ("err", -2.0, 2.0)
    assert [(t.name, t.kind, t.params) for t in err.terms] == [
        ("neg", "trapmf", (-2.0, -2.0, -1.2, 0.0)),
        ("zero", "gaussmf", (0.0, 0.5)),           # MATLAB [sigma c] -> (mean, sigma)
        ("pos", "trimf", (0.0, 2.0, 2.0))]
    assert u.term("mid").params == (0.0, 0.3)
    assert u.defuzzify == v.defuzzify == "centroid"
    r = fs.rules
    assert [(c.var, c.term, c.negated) for c in r[1].antecedents] == [("err", "neg", False), ("rate", "zero", True)]
    assert r[1].weight == 0.5 and [c.var for c in r[1].consequents] == ["u"]       # output 0
    assert [c.var for c in r[2].antecedents] == ["err"]                             # input 0
    assert r[3].connective == "or" and r[3].weight == 0.8
    assert r[4].antecedents[0].negated and not r[4].antecedents[1].negated
    assert [c.var for c in r[6].consequents] == ["v"] and r[6].connective == "or"
    assert [x.line for x in r] == list(range(46, 53))


@pytest.mark.parametrize("method", ["centroid", "bisector", "mom", "som", "lom"])
def test_constructs_evaluate_like_scikit_fuzzy(method):
    text = CONSTRUCTS.replace("DefuzzMethod='centroid'", f"DefuzzMethod='{method}'")
    sk, ins, outs = skfuzzy_from_fis(text)
    E, R = grid(-2, 2, -1, 1, 15)
    want = simulate(sk, {"err": E, "rate": R}, outs)
    s, _, _ = imported(text)
    c = s.controllers["constructs"]
    assert all(o.defuzzify == method for o in c.outputs)
    got = reference.evaluate(c, E, R)
    for o in outs:
        assert np.max(np.abs(got[o] - want[o])) <= 1e-9, o


def test_constructs_round_trip_to_the_same_fis():
    """.fis -> YAML -> .fis reproduces the hand-written file byte for byte, plus the '% fuzzygen:'
    comment lines that carry what a .fis has no field for."""
    s, _, _ = imported(CONSTRUCTS, "constructs.fis")
    text = interop.export_controller(s, None, "fis")
    assert "\n".join(x for x in text.split("\n") if not x.startswith("% fuzzygen:")) == CONSTRUCTS
    assert "% fuzzygen: points=201 scale=1 role=error\n" in text
    assert "% fuzzygen: points=201 scale=1 default=0\n" in text


@pytest.mark.parametrize("name", ["distance", "orientation", "depth"])
def test_yaml_fis_yaml_keeps_what_both_express(system, name):
    text = interop.export_controller(system, name, "fis")
    back, yaml_text, _ = imported(text, f"{name}.fis")
    c = back.controllers[name]
    assert canonical(c) == canonical(system.controllers[name])
    # same rule table layout as the shipped file
    assert all(r.origin.startswith("rule table") for r in c.rules)
    assert interop.export_controller(back, name, "fis") == text


def test_round_trip_of_list_rules_with_every_construct():
    yaml_text = (ROOT / "tests" / "data" / "constructs.fis").read_text()
    s, y, _ = imported(yaml_text)
    again, _, _ = imported(interop.export_controller(s, None, "fis"))
    assert canonical(again.controllers["constructs"]) == canonical(s.controllers["constructs"])


# ------------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------------

def test_import_options():
    s, text, _ = imported(CONSTRUCTS, error="rate", rate="err", points=101, period=0.05,
                          scales={"err": 2.5, "u": 0.5}, system_name="rov", rules="list")
    c = s.controllers["constructs"]
    assert (c.error.name, c.rate.name) == ("rate", "err")
    assert c.error.universe.points == c.outputs[0].universe.points == 101
    assert s.control_period_s == 0.05 and s.name == "rov"
    assert c.rate.scale == 2.5 and c.outputs[0].scale == 0.5 and c.error.scale == 1.0
    assert "control_period_s 0.1" not in text and "scale 1.0 for rate, v" in text


def test_rules_table_option_needs_a_complete_table():
    with pytest.raises(FuzzygenError, match="do not form a complete rule table"):
        imported(CONSTRUCTS, rules="table")
    s, text, _ = imported(ORIENTATION.read_text(), rules="list")
    assert "list:" in text and "table:" not in text
    assert len(s.controllers["orientation"].rules) == 25


def test_option_errors():
    with pytest.raises(FuzzygenError, match="--error speed: not an input"):
        imported(CONSTRUCTS, error="speed")
    with pytest.raises(FuzzygenError, match="no variable 'w'"):
        imported(CONSTRUCTS, scales={"w": 2.0})
    with pytest.raises(FuzzygenError, match="--points 2"):
        imported(CONSTRUCTS, points=2)


# ------------------------------------------------------------------------------------------
# Malformed files: each a clear error with the line
# ------------------------------------------------------------------------------------------

MALFORMED = [
    ("Type='mamdani'", "Type='sugeno'", 3, "Mamdani systems only"),
    ("ImpMethod='min'", "ImpMethod='prod'", 10, "ImpMethod='prod' is not supported"),
    ("AggMethod='max'", "AggMethod='sum'", 11, "AggMethod='sum' is not supported"),
    ("DefuzzMethod='centroid'", "DefuzzMethod='wtaver'", 12, "DefuzzMethod='wtaver'"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='pos':'linsmf',[1 2]", 20, "'linsmf' (term 'pos') is a MATLAB type"),
    ("AggMethod='max'", "AggMethod='probor'", 11, "AggMethod='probor' is not supported: MATLAB combines"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='pos':'trimf',[0 2 2 2]", 20, "trimf takes 3 parameters, got 4"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='pos':'trimf',[2 0 2]", 20, "must be sorted"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='pos':'trimf',[2.5 3 3]", 20, "outside the range [-2, 2]"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='pos':'trimf',[0 2 2", 20, "expected MF3='name':'type',[params]"),
    ("MF3='pos':'trimf',[0 2 2]", "MF3='neg':'trimf',[0 2 2]", 20, "term 'neg' of 'err' is defined twice"),
    ("MF2='zero':'gaussmf',[0.5 0]", "MF2='zero':'gaussmf',[0 0]", 19, "sigma must be > 0"),
    ("Range=[-2 2]", "Range=[2 -2]", 16, "must have min < max"),
    ("Range=[-2 2]", "Range=[-2 2 3]", 16, "Range takes [min max]"),
    ("NumMFs=3\nMF1='neg':'trapmf'", "NumMFs=4\nMF1='neg':'trapmf'", 17, "NumMFs=4 but [Input1] defines MF1, MF2, MF3"),
    ("1 1, 1 1 (1) : 1", "1 1, -1 1 (1) : 1", 46, "negated conclusion"),
    ("1 1, 1 1 (1) : 1", "1 4, 1 1 (1) : 1", 46, "index 4 is out of range"),
    ("1 1, 1 1 (1) : 1", "1 1, 1 1 (0) : 1", 46, "weight 0 is outside (0, 1]"),
    ("1 1, 1 1 (1) : 1", "1 1, 1 1 (1.5) : 1", 46, "weight 1.5 is outside (0, 1]"),
    ("1 1, 1 1 (1) : 1", "1 1 1, 1 1 (1) : 1", 46, "3 input indices for 2 inputs"),
    ("1 1, 1 1 (1) : 1", "1 1, 1 (1) : 1", 46, "1 output indices for 2 outputs"),
    ("1 1, 1 1 (1) : 1", "1 1, 1 1 (1) : 3", 46, "connective 3"),
    ("1 1, 1 1 (1) : 1", "1 1 1 1 1 1", 46, "expected '<inputs>, <outputs> (<weight>) : <1|2>'"),
    ("1 1, 1 1 (1) : 1", "0 0, 1 1 (1) : 1", 46, "no condition"),
    ("1 1, 1 1 (1) : 1", "1 1, 0 0 (1) : 1", 46, "no conclusion"),
    ("Version=2.0", "Colour='blue'", 4, "unknown key 'Colour' in [System]"),
    ("[Rules]", "[Rulez]", 45, "unknown section [Rulez]"),
    ("Name='rate'", "Name='err'", 23, "variable 'err' is defined twice"),
    ("Range=[-1 1]\nNumMFs=3\nMF1='neg':'trimf',[-1 -1 0]", "NumMFs=3\nMF1='neg':'trimf',[-1 -1 0]", 22,
     "[Input2] has no Range="),
    ("Name='constructs'", "Name='constructs'\nName='again'", 3, "Name appears twice"),
    ("NumInputs=2", "NumInputs=x", 5, "expected a number, got 'x'"),
]


@pytest.mark.parametrize("old,new,line,message", MALFORMED, ids=[m[3][:40] for m in MALFORMED])
def test_malformed_fis(old, new, line, message):
    assert old in CONSTRUCTS
    text = CONSTRUCTS.replace(old, new, 1)
    with pytest.raises(FuzzygenError) as exc:
        imported(text, "bad.fis")
    assert exc.value.file == "bad.fis"
    assert exc.value.line == line, str(exc.value)
    assert message in exc.value.message, str(exc.value)


def test_three_inputs_import_as_a_three_input_controller():
    text = CONSTRUCTS.replace("NumInputs=2", "NumInputs=3").replace(
        "[Output1]", "[Input3]\nName='extra'\nRange=[0 1]\nNumMFs=2\nMF1='a':'trimf',[0 0 1]\n"
                     "MF2='b':'trimf',[0 1 1]\n\n[Output1]")
    text = "\n".join(line.replace(", ", " 1, ", 1) if line[:1].isdigit() or line[:1] in "-0" else line
                     for line in text.splitlines())
    s, yaml_text, _ = imported(text, "three.fis")
    c = s.controllers["constructs"]
    assert c.dims == 3 and [v.name for v in c.inputs] == ["err", "rate", "extra"] and not c.roles_given
    assert "role:" not in yaml_text and "table:" not in yaml_text.split("rules:")[1]
    five = text.replace("NumInputs=3", "NumInputs=5")
    with pytest.raises(FuzzygenError) as exc:
        imported(five, "five.fis")
    assert exc.value.line == 5 and "NumInputs=5" in exc.value.message


def test_empty_and_non_fis_files():
    with pytest.raises(FuzzygenError, match=r"no \[System\] section"):
        imported("", "empty.fis")
    with pytest.raises(FuzzygenError, match="text before the first section") as exc:
        imported("hello\n[System]\n", "x.fis")
    assert exc.value.line == 1


def test_comment_lines_are_skipped():
    s, _, _ = imported("% written by hand\n" + CONSTRUCTS.replace("[Rules]", "# rules\n[Rules]"))
    assert len(s.controllers["constructs"].rules) == 7


# ------------------------------------------------------------------------------------------
# Export errors
# ------------------------------------------------------------------------------------------

def test_export_needs_a_controller_name_when_there_are_several(system):
    with pytest.raises(FuzzygenError, match="3 controllers .*--fpd NAME"):
        interop.export_controller(system, None, "fis")
    with pytest.raises(FuzzygenError, match="no controller named 'yaw'"):
        interop.export_controller(system, "yaw", "fis")


def test_export_rejects_different_defuzzification_per_output():
    text = SHIPPED.read_text()
    text = text.replace("        thrusters: [left]\n        defuzzify: centroid",
                        "        thrusters: [left]\n        defuzzify: mom")
    s = model.loads_system(text, "two.yaml")
    with pytest.raises(FuzzygenError) as exc:
        interop.export_controller(s, "orientation", "fis")
    assert "one DefuzzMethod" in exc.value.message and exc.value.line == s.controllers["orientation"].outputs[1].line


# ------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------

def test_cli_import_and_export(tmp_path, capsys):
    out = tmp_path / "o.yaml"
    assert main(["import", str(ORIENTATION), "-o", str(out)]) == 0
    assert model.load_system(out).controllers["orientation"]
    fis_out = tmp_path / "d.fis"
    assert main(["export", str(SHIPPED), "--controller", "distance", "-o", str(fis_out)]) == 0
    assert fis_out.read_text().startswith("[System]\nName='distance'")
    assert "not written to .fis: units" in capsys.readouterr().err
    assert "% fuzzygen: points=257 scale=2.4 role=error" in fis_out.read_text()
    assert main(["export", str(SHIPPED), "--controller", "depth", "--to", "fis"]) == 0
    assert "Name='depth'" in capsys.readouterr().out


def test_cli_errors_have_file_and_line_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.fis"
    bad.write_text(CONSTRUCTS.replace("ImpMethod='min'", "ImpMethod='prod'"))
    proc = run_cli("import", str(bad))
    assert proc.returncode == 1
    assert proc.stderr.startswith(f"{bad}:10: error: [System] ImpMethod: ImpMethod='prod' is not supported")
    assert "Traceback" not in proc.stderr
    proc = run_cli("export", str(SHIPPED), "--to", "fis")
    assert proc.returncode == 1 and "--fpd NAME" in proc.stderr and "Traceback" not in proc.stderr


def test_names_yaml_would_read_as_booleans_are_quoted():
    text = (CONSTRUCTS.replace("'neg'", "'on'").replace("'pos'", "'off'").replace("'low'", "'yes'")
            .replace("'high'", "'null'").replace("'small'", "'no'").replace("'large'", "'true'"))
    s, yaml_text, _ = imported(text)
    c = s.controllers["constructs"]
    assert c.error.term_names == ("on", "zero", "off") and c.outputs[0].term_names == ("yes", "mid", "null")
    assert canonical(imported(interop.export_controller(s, None, "fis"))[0].controllers["constructs"]) == canonical(c)
    one = ORIENTATION.read_text().replace("'F'", "'on'").replace("NumOutputs=2", "NumOutputs=1")
    one = one[:one.index("[Output2]")] + one[one.index("[Rules]"):]
    one = "\n".join(line.rsplit(" ", 4)[0] + " (1) : 1" if line[:1].isdigit() else line for line in one.splitlines())
    s1, y1, _ = imported(one)
    assert "cells:" in y1 and '"on"' in y1
    assert {r.consequents[0].term for r in s1.controllers["orientation"].rules} >= {"on"}
