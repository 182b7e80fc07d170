"""IEC 61131-7 FCL import and export: every construct, evaluation against scikit-fuzzy, malformed files."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from fuzzygen import interop, model, reference
from fuzzygen.cli import main
from fuzzygen.errors import FuzzygenError
from fuzzygen.interop import fcl
from fuzzygen.interop.common import FuzzyTerm, ImportOptions

from test_interop_support import canonical, grid, polygon, simulate

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
SHIPPED = ROOT / "firmware" / "controllers" / "openrov.yaml"
CONSTRUCTS = (DATA / "constructs.fcl").read_text()
ORIENTATION = DATA / "openrov_orientation.fcl"


def imported(text: str, name: str = "t.fcl", **opts):
    yaml_text, fs = interop.import_text(text, "fcl", name, ImportOptions(**opts))
    return model.loads_system(yaml_text, name), yaml_text, fs


def constructs_by_hand(u_method: str = "centroid", v_method: str = "bisector"):
    """constructs.fcl transcribed by hand into scikit-fuzzy (point lists as polygons)."""
    err = ctrl.Antecedent(np.linspace(-2, 2, 201), "err")
    rate = ctrl.Antecedent(np.linspace(-1, 1, 201), "rate")
    u = ctrl.Consequent(np.linspace(-1, 1, 201), "u", defuzzify_method=u_method)
    v = ctrl.Consequent(np.linspace(0, 10, 201), "v", defuzzify_method=v_method)
    err["neg"] = polygon([(-2, 1), (-1.2, 1), (0, 0)], err.universe)
    err["zero"] = polygon([(-1, 0), (0, 1), (1, 0)], err.universe)
    err["pos"] = polygon([(0, 0), (1, 1), (1.5, 1), (2, 0)], err.universe)
    err["far"] = polygon([(1, 0), (2, 1)], err.universe)
    rate["neg"] = fuzz.trimf(rate.universe, [-1, -1, 0])
    rate["zero"] = fuzz.gaussmf(rate.universe, 0, 0.4)
    rate["pos"] = polygon([(0, 0), (0.6, 1)], rate.universe)
    u["low"] = polygon([(-1, 1), (0, 0)], u.universe)
    u["mid"] = polygon([(-0.5, 0), (0, 1), (0.5, 0)], u.universe)
    u["high"] = polygon([(0, 0), (0.5, 1), (1, 1)], u.universe)
    v["small"] = polygon([(0, 1), (10, 0)], v.universe)
    v["large"] = polygon([(0, 0), (10, 1)], v.universe)
    rules = [
        ctrl.Rule(err["neg"] & rate["neg"], [u["low"], v["small"]]),
        ctrl.Rule(err["neg"] & ~rate["zero"], u["low"] % 0.5),
        ctrl.Rule(rate["zero"], [u["mid"], v["small"]]),
        ctrl.Rule(err["pos"] | rate["zero"], [u["high"] % 0.8, v["large"] % 0.8]),
        ctrl.Rule(~err["far"] & ~rate["neg"], u["mid"]),
        ctrl.Rule(err["zero"] & rate["pos"], [u["high"] % 0.25, v["large"] % 0.25]),
        ctrl.Rule(err["far"], v["large"]),
    ]
    return ctrl.ControlSystem(rules)


# ------------------------------------------------------------------------------------------
# The paper's orientation controller
# ------------------------------------------------------------------------------------------

def test_orientation_fcl_surfaces_match_the_shipped_controller(system):
    text, fs = interop.import_file(ORIENTATION)
    got = model.loads_system(text).controllers["orientation"]
    want = system.controllers["orientation"]
    assert canonical(got) == canonical(want)
    axis = np.concatenate([np.linspace(-1, 1, 17), np.linspace(-0.97, 0.97, 8)])
    E, D = np.meshgrid(axis, axis)
    a, b = reference.evaluate(got, E, D), reference.evaluate(want, E, D)
    for out in ("T_N2_RM", "T_N2_LM"):
        assert np.max(np.abs(a[out] - b[out])) <= 1e-9
    # DEFAULT := 0 is reported, not silently dropped
    assert [w.line for w in fs.warnings] == [38, 49]
    assert all("DEFAULT := 0 is not kept" in w.message for w in fs.warnings)


# ------------------------------------------------------------------------------------------
# Every construct
# ------------------------------------------------------------------------------------------

def test_constructs_are_read_as_written():
    fs = fcl.parse(CONSTRUCTS, "constructs.fcl")
    assert fs.name == "constructs_fcl"
    err, rate = fs.inputs
    u, v = fs.outputs
    assert [(t.name, t.kind, t.params) for t in err.terms] == [
        ("neg", "trapmf", (-2.0, -2.0, -1.2, 0.0)),
        ("zero", "trimf", (-1.0, 0.0, 1.0)),
        ("pos", "trapmf", (0.0, 1.0, 1.5, 2.0)),
        ("far", "trimf", (1.0, 2.0, 2.0))]
    assert [(t.name, t.kind, t.params) for t in rate.terms] == [
        ("neg", "trimf", (-1.0, -1.0, 0.0)),
        ("zero", "gaussmf", (0.0, 0.4)),
        ("pos", "trapmf", (0.0, 0.6, 1.0, 1.0))]
    assert [(t.name, t.kind, t.params) for t in u.terms] == [
        ("low", "trimf", (-1.0, -1.0, 0.0)), ("mid", "trimf", (-0.5, 0.0, 0.5)),
        ("high", "trapmf", (0.0, 0.5, 1.0, 1.0))]
    assert (u.defuzzify, v.defuzzify) == ("centroid", "bisector")
    assert (v.lo, v.hi) == (0.0, 10.0)
    r = fs.rules
    assert len(r) == 7 and [x.line for x in r] == [54, 55, 56, 57, 58, 59, 65]
    assert [(c.var, c.term, c.negated) for c in r[1].antecedents] == [("err", "neg", False), ("rate", "zero", True)]
    assert r[1].weight == 0.5
    assert r[3].connective == "or" and r[3].weight == 0.8
    # NOT (far OR neg) = NOT far AND NOT neg
    assert r[4].connective == "and" and all(c.negated for c in r[4].antecedents)
    assert r[5].weight == 0.25 and r[5].connective == "and"
    assert [w.line for w in fs.warnings] == [37, 45]


def test_constructs_evaluate_like_scikit_fuzzy():
    E, R = grid(-2, 2, -1, 1, 15)
    want = simulate(constructs_by_hand(), {"err": E, "rate": R}, ["u", "v"])
    s, _, _ = imported(CONSTRUCTS)
    got = reference.evaluate(s.controllers["constructs_fcl"], E, R)
    for o in ("u", "v"):
        assert np.max(np.abs(got[o] - want[o])) <= 1e-9, o


@pytest.mark.parametrize("keyword,method", [("LM", "som"), ("RM", "lom"), ("MM", "mom"), ("COA", "bisector")])
def test_defuzzification_methods(keyword, method):
    text = CONSTRUCTS.replace("METHOD : COG;", f"METHOD : {keyword};")
    s, _, _ = imported(text)
    c = s.controllers["constructs_fcl"]
    assert c.outputs[0].defuzzify == method
    E, R = grid(-2, 2, -1, 1, 9)
    want = simulate(constructs_by_hand(u_method=method), {"err": E, "rate": R}, ["u"])
    assert np.max(np.abs(reference.evaluate(c, E, R)["u"] - want["u"])) <= 1e-9


def test_keywords_are_case_insensitive_and_rule_numbers_optional():
    text = CONSTRUCTS.replace("FUZZIFY err", "fuzzify err").replace("RULE 7 :", "rule r7 :")
    s, _, _ = imported(text)
    assert len(s.controllers["constructs_fcl"].rules) == 7


def test_range_is_taken_from_the_points_when_missing():
    text = CONSTRUCTS.replace("    RANGE := (-2 .. 2);\n", "")
    fs = fcl.parse(text)
    assert (fs.inputs[0].lo, fs.inputs[0].hi) == (-2.0, 2.0)


# ------------------------------------------------------------------------------------------
# Point lists <-> membership functions
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,params", [
    ("trimf", (-1.0, -1.0, -0.5)), ("trimf", (-1.0, -0.5, 0.0)), ("trimf", (0.5, 1.0, 1.0)),
    ("trimf", (-0.5, -0.5, 0.0)), ("trimf", (0.0, 0.5, 0.5)), ("trimf", (-1.5, -1.0, -0.5)),
    ("trapmf", (-1.0, -1.0, -0.6, 0.0)), ("trapmf", (-0.8, -0.5, 0.2, 0.4)), ("trapmf", (0.0, 0.2, 0.2, 0.6)),
    ("trapmf", (0.2, 0.6, 1.0, 1.0)), ("trapmf", (-1.0, -1.0, 1.0, 1.0)), ("trapmf", (-0.3, -0.3, 0.3, 0.3)),
])
def test_points_round_trip(kind, params):
    t = FuzzyTerm("T", kind, params, 1, "T")
    pts = fcl.mf_to_points(t, -1.0, 1.0, "x")
    assert fcl.points_to_mf(pts, -1.0, 1.0, "x", 1, "T") == (kind, params)
    x = np.linspace(-1, 1, 400)   # no sample on a vertical edge, where a point list is ambiguous
    mf = fuzz.trimf(x, list(params)) if kind == "trimf" else fuzz.trapmf(x, list(params))
    assert np.max(np.abs(polygon(pts, x) - mf)) < 1e-12


@pytest.mark.parametrize("pts,expect", [
    ([(-0.5, 1), (0, 0)], ("trapmf", (-1.0, -1.0, -0.5, 0.0))),     # shoulder inside the range
    ([(0.2, 0), (0.6, 1)], ("trapmf", (0.2, 0.6, 1.0, 1.0))),
    ([(-1, 0), (-1, 0), (0, 1), (1, 0), (1, 0)], ("trimf", (-1.0, 0.0, 1.0))),   # repeated end points
    ([(-2, 1), (-1.5, 1), (0, 0)], ("trapmf", (-2.0, -2.0, -1.5, 0.0))),
])
def test_points_to_mf_shapes(pts, expect):
    assert fcl.points_to_mf(pts, -1.0, 1.0, "x", 1, "T") == expect


@pytest.mark.parametrize("pts,why", [
    ([(0, 0), (0.5, 0.7), (1, 0)], "not a triangle, trapezoid or shoulder"),
    ([(0, 0), (0.3, 1), (0.5, 0), (0.7, 1), (1, 0)], "not a triangle, trapezoid or shoulder"),
    ([(0, 1), (1, 1)], "not a triangle, trapezoid or shoulder"),
    ([(0.5, 0), (0.2, 1), (1, 0)], "must not decrease"),
    ([(0, 0), (0.5, 1.5), (1, 0)], "in [0, 1]"),
    ([(0, 1)], "at least two points"),
])
def test_points_that_cannot_be_represented(pts, why):
    with pytest.raises(FuzzygenError, match=why.replace("[", r"\[").replace("]", r"\]")):
        fcl.points_to_mf(pts, -1.0, 1.0, "x", 1, "T")


# ------------------------------------------------------------------------------------------
# Round trips
# ------------------------------------------------------------------------------------------

def _strip_lines(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _strip_lines(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.compare and f.name != "line"}
    if isinstance(obj, (list, tuple)):
        return [_strip_lines(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _strip_lines(v) for k, v in obj.items()}
    return obj


@pytest.mark.parametrize("name", ["distance", "orientation", "depth"])
def test_yaml_fcl_yaml_keeps_everything_but_the_vehicle(system, name):
    text = interop.export_controller(system, name, "fcl")
    back, _, fs = imported(text, f"{name}.fcl")
    assert fs.warnings == []
    assert _strip_lines(back.controllers[name]) == _strip_lines(system.controllers[name])
    assert (back.name, back.description, back.control_period_s) == (system.name, system.description,
                                                                     system.control_period_s)
    assert back.vehicle is None
    assert interop.export_controller(back, name, "fcl").split("\n", 3)[3] == text.split("\n", 3)[3]


def test_round_trip_of_every_construct():
    s, _, _ = imported(CONSTRUCTS.replace("gauss 0 0.4", "trian -1 0 1"))
    text = interop.export_controller(s, None, "fcl")
    again, _, _ = imported(text)
    assert _strip_lines(again.controllers["constructs_fcl"]) == _strip_lines(s.controllers["constructs_fcl"])
    assert "OR : MAX;" in text and "IS NOT zero" in text and "WITH 0.8" in text and "METHOD : COA;" in text


def test_scales_come_back_from_fuzzygen_comments_and_options_override_them(system):
    text = interop.export_controller(system, "distance", "fcl")
    pts = system.controllers["distance"].error.universe.points
    assert f"(* fuzzygen e_d: role=error scale=2.4 unit=m points={pts} *)" in text
    s, _, _ = imported(text, scales={"e_d": 3.0}, points=101)
    c = s.controllers["distance"]
    assert c.error.scale == 3.0 and c.rate.scale == 0.6 and c.error.universe.points == 101


def test_gaussmf_cannot_be_exported_to_fcl():
    s, _, _ = imported(CONSTRUCTS)
    with pytest.raises(FuzzygenError) as exc:
        interop.export_controller(s, None, "fcl")
    assert "gaussmf" in exc.value.message and "cannot express" in exc.value.message
    assert exc.value.line == s.controllers["constructs_fcl"].rate.term("zero").line


# ------------------------------------------------------------------------------------------
# Malformed files
# ------------------------------------------------------------------------------------------

MALFORMED = [
    ("    AND : MIN;\n    OR", "    AND : PROD;\n    OR", 50, "AND : PROD is not supported"),
    ("    OR : MAX;", "    OR : ASUM;", 51, "OR : ASUM is not supported"),
    ("    ACT : MIN;", "    ACT : PROD;", 52, "ACT : PROD is not supported"),
    ("    ACCU : MAX;\n    RULE 1", "    ACCU : BSUM;\n    RULE 1", 53, "ACCU : BSUM is not supported"),
    ("METHOD : COG;", "METHOD : COGS;", 36, "COGS"),
    ("METHOD : COG;", "METHOD : WAVG;", 36, "METHOD : WAVG is not supported"),
    ("    METHOD : COG;\n", "", 32, "has no METHOD"),
    ("TERM low := (-1, 1) (0, 0);", "TERM low := -1;", 33, "singleton"),
    ("TERM mid := (-0.5, 0) (0, 1) (0.5, 0);", "TERM mid := (-0.5, 0) (0, 0.8) (0.5, 0);", 34,
     "not a triangle, trapezoid or shoulder"),
    ("TERM zero := gauss 0 0.4;", "TERM zero := sigm 2 0;", 27, "'sigm' cannot be represented"),
    ("TERM zero := (-1, 0) (0, 1) (1, 0);", "TERM zero := (lo, 0) (0, 1) (1, 0);", 19, "given by a variable"),
    ("RULE 1 : IF err IS neg AND rate IS neg", "RULE 1 : IF err IS neg AND rate IS neg OR err IS pos", 54,
     "mixes AND and OR"),
    ("RULE 3 : IF rate IS zero THEN u IS mid", "RULE 3 : IF rate IS zero THEN u IS NOT mid", 56, "negated conclusion"),
    ("THEN u IS high WITH 0.25, v IS large WITH 0.25", "THEN u IS high WITH 0.25, v IS large WITH 0.5", 59,
     "different weights"),
    ("RULE 7 : IF err IS far THEN v IS large;", "RULE 7 : IF err IS far THEN v IS huge;", 65, "unknown term 'huge'"),
    ("RULE 7 : IF err IS far THEN v IS large;", "RULE 7 : IF err IS far AND err IS pos THEN v IS large;", 65,
     "appears twice in the condition"),
    ("RULE 7 : IF err IS far THEN v IS large;", "RULE 7 : IF err THEN v IS large;", 65, "boolean variable"),
    ("RULE 7 : IF err IS far THEN v IS large;", "RULE 7 : IF err IS far THEN v IS large WITH 0;", 65,
     "weight 0 is outside (0, 1]"),
    ("RULE 7 : IF err IS far THEN v IS large;", "RULE 7 : IF err IS far THEN v IS large", 66, "expected ';'"),
    ("    rate : REAL;   /* its rate */", "    rate : INT;", 9, "type INT of 'rate' is not supported"),
    ("FUZZIFY rate", "FUZZIFY speed", 25, "not declared in VAR_INPUT"),
    ("    rate : REAL;   /* its rate */", "    rate : REAL;\n    speed : REAL;", 10, "input 'speed' has no FUZZIFY"),
    ("END_FUNCTION_BLOCK", "", 68, "missing END_FUNCTION_BLOCK"),
    ("END_FUNCTION_BLOCK", "END_FUNCTION_BLOCK\nFUNCTION_BLOCK two", 69, "a second FUNCTION_BLOCK"),
    ("RULEBLOCK second", "OPTION\nEND_OPTION\nRULEBLOCK second", 62, "OPTION blocks"),
    ("VAR_OUTPUT", "VAR\n    k : REAL;\nEND_VAR\nVAR_OUTPUT", 12, "VAR blocks are not supported"),
    ("(* A hand-written", "(* unclosed (* A hand-written", 1, None),
    ("END_FUNCTION_BLOCK", "END_FUNCTION_BLOCK\n(* dangling", 69, "never closed"),
    ("    RANGE := (-2 .. 2);", "    RANGE := (2 .. -2);", 22, "must have min < max"),
    ("TERM far := (1, 0) (2, 1);", "TERM zero := (1, 0) (2, 1);", 21, "term 'zero' of 'err' is defined twice"),
    ("function_block constructs_fcl", "function_block 9lives", 5, "expected the function block name"),
    ("TERM neg := (-2, 1) (-1.2, 1) (0, 0);", "TERM neg := (-2, 1) (-1.2, 1) (0, 0)", 19, "expected ';'"),
    ("    err : REAL;    // the error", "    err : REAL;  @", 8, "unexpected character '@'"),
]


@pytest.mark.parametrize("old,new,line,message", MALFORMED, ids=[str(m[3])[:40] for m in MALFORMED])
def test_malformed_fcl(old, new, line, message):
    assert old in CONSTRUCTS
    text = CONSTRUCTS.replace(old, new, 1)
    if message is None:   # a comment nested in a comment just ends at the first *): still valid
        imported(text)
        return
    with pytest.raises(FuzzygenError) as exc:
        imported(text, "bad.fcl")
    assert exc.value.file == "bad.fcl"
    assert exc.value.line == line, str(exc.value)
    assert message in exc.value.message, str(exc.value)


def test_five_inputs_is_an_error_naming_var_input():
    extra = ["x1", "x2", "x3"]
    text = CONSTRUCTS.replace("    rate : REAL;   /* its rate */",
                              "    rate : REAL;\n" + "".join(f"    {n} : REAL;\n" for n in extra)).replace(
        "DEFUZZIFY u", "".join(f"FUZZIFY {n}\n    TERM a := (0, 1) (1, 0);\n    TERM b := (0, 0) (1, 1);\nEND_FUZZIFY\n\n"
                               for n in extra) + "DEFUZZIFY u")
    with pytest.raises(FuzzygenError) as exc:
        imported(text)
    assert "5 input(s) (err, rate, x1, x2, x3)" in exc.value.message and "1 to 4 inputs" in exc.value.message
    assert exc.value.line == 8


def test_empty_file():
    with pytest.raises(FuzzygenError, match="empty"):
        imported("(* nothing *)\n")


def test_fuzzygen_comment_errors():
    with pytest.raises(FuzzygenError, match="unknown fuzzygen comment key 'colour'") as exc:
        imported(CONSTRUCTS.replace("END_FUNCTION_BLOCK", "(* fuzzygen: colour=red *)\nEND_FUNCTION_BLOCK"))
    assert exc.value.line == 68
    with pytest.raises(FuzzygenError, match="scale=-1 must be > 0"):
        imported(CONSTRUCTS + "(* fuzzygen err: scale=-1 *)\n")
    with pytest.raises(FuzzygenError, match="names 'nope'"):
        imported(CONSTRUCTS + "(* fuzzygen nope: scale=1 *)\n")


# ------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------

def test_cli_fcl(tmp_path, capsys):
    out = tmp_path / "c.yaml"
    assert main(["import", str(DATA / "constructs.fcl"), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "constructs.fcl:37: warning: DEFUZZIFY u DEFAULT: DEFAULT := 0 is not kept" in err
    fcl_out = tmp_path / "o.fcl"
    assert main(["export", str(SHIPPED), "--controller", "orientation", "-o", str(fcl_out), "-q"]) == 0
    assert "FUNCTION_BLOCK orientation" in fcl_out.read_text()
    assert main(["import", str(fcl_out), "-o", str(tmp_path / "o.yaml"), "-q"]) == 0
    assert main(["export", str(out), "--to", "fcl"]) == 1
    assert "gaussmf" in capsys.readouterr().err
    assert main(["import", str(tmp_path / "missing.fcl")]) == 1
    assert "missing.fcl: error: no such file" in capsys.readouterr().err
    assert main(["import", str(out)]) == 1
    assert "cannot tell the format" in capsys.readouterr().err
