"""fuzzygen lint: the findings on the OpenROV controller, the paper's Table 2 slip, each check, and
the lint: section a controller file opts into.

The OpenROV tests lint a frozen copy (tests/data/openrov_lint.yaml), not the shipped file: a
designer who changes a cell of firmware/controllers/openrov.yaml gets `fuzzygen lint` findings
(its lint: section; `fuzzygen lint --strict` in .ci/run), not a failing generic test suite."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fuzzygen import lint, model, symmetry
from fuzzygen.cli import main
from fuzzygen.errors import FuzzygenError

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "tests" / "data" / "openrov_lint.yaml"   # frozen copy, see the docstring
SHIPPED_TEXT = SHIPPED.read_text()
Z_ROW = "          Z:  [SR/SF, SR/SF, NM/NM, SF/SR, SF/SR]"
PAPER_Z_ROW = "          Z:  [SR/SF, SR/SF, NM/NM, SF/SR, SR/SR]"   # Table 2 as printed
N_ROW = "          N:  [R/F,   SR/SF, SR/SF, NM/NM, SF/SR]"
PAPER_N_ROW = "          N:  [R/F,   SR/SF, SF/SF, NM/NM, SR/SR]"   # Table 2 as printed
assert Z_ROW in SHIPPED_TEXT and N_ROW in SHIPPED_TEXT
#: The shipped file with Table 2 exactly as the paper prints it (three cells differ).
PAPER_TEXT = SHIPPED_TEXT.replace(Z_ROW, PAPER_Z_ROW).replace(N_ROW, PAPER_N_ROW)


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.fixture(scope="module")
def system():
    """The frozen OpenROV controller (overrides conftest's shipped one in this module)."""
    return model.load_system(SHIPPED)


def codes(findings, code=None):
    return [f for f in findings if code is None or f.code == code]


# ------------------------------------------------------------------------------------------
# The shipped controller
# ------------------------------------------------------------------------------------------

def test_openrov_controller_is_clean(system):
    """The OpenROV controller (Table 2 with its three corrected cells) has no findings, and its
    orientation outputs are exactly antisymmetric and point-symmetric."""
    assert lint.lint(system) == []
    found = lint.lint(system, controllers=["orientation"],
                      antisymmetric=[lint.parse_antisymmetry("orientation.T_N2_RM=-T_N2_LM")],
                      point_symmetric=[lint.parse_point_symmetry("T_N2_LM"), lint.parse_point_symmetry("T_N2_RM")])
    assert {f.code for f in found} == {"FZL017"} and len(found) == 3


def test_table2_as_printed_findings():
    """The list docs/lint.md documents for Table 2 as printed: monotonicity steps of T_N2_RM
    at cells N/Z and N/VP, and the row Z column VP slip."""
    s = model.loads_system(PAPER_TEXT, "paper.yaml")
    found = lint.lint(s)
    row_n = line_of(PAPER_TEXT, PAPER_N_ROW)
    row_z = line_of(PAPER_TEXT, PAPER_Z_ROW)
    assert all(f.code == "FZL006" and f.severity == "warning" and f.controller == "orientation" for f in found)
    assert {f.line for f in found} == {row_n, row_z}
    text = "\n".join(f.message for f in found)
    assert "rule table row 'N': column 'Z' gives SF, column 'P' gives NM" in text
    assert "rule table row 'N': column 'P' gives NM, column 'VP' gives SR" in text
    assert "rule table column 'VP': row 'VN' gives NM, row 'N' gives SR" in text
    assert "row 'Z': column 'P' gives SF, column 'VP' gives SR" in text
    assert lint.exit_status(found) == 0 and lint.exit_status(found, strict=True) == 1


def test_the_papers_table2_slip_is_flagged():
    """Row Z, column VP as printed (SR/SR): a step against the row and the mirror."""
    text = SHIPPED_TEXT.replace(Z_ROW, PAPER_Z_ROW)
    s = model.loads_system(text, "paper.yaml")
    found = lint.lint(s, antisymmetric=[lint.parse_antisymmetry("T_N2_RM=-T_N2_LM")])
    row_z = line_of(text, PAPER_Z_ROW)
    at_z = [f for f in found if f.line == row_z]
    mono = codes(at_z, "FZL006")
    assert {f.subject for f in mono} == {"VP/Z"}      # against its row and against its column
    msgs = "\n".join(f.message for f in mono)
    assert "row 'Z': column 'P' gives SF, column 'VP' gives SR" in msgs
    assert "column 'VP': row 'N' gives SF, row 'Z' gives SR" in msgs
    anti = codes(at_z, "FZL012")
    assert len(anti) == 1 and anti[0].message.startswith("rule table row 'Z' column 'VP'")
    assert "asks for T_N2_LM = SF (the mirror of T_N2_RM = SR), the cell gives T_N2_LM = SR" in anti[0].message


def test_antisymmetry_of_table2_as_printed():
    s = model.loads_system(PAPER_TEXT, "paper.yaml")
    found = lint.lint(s, controllers=["orientation"],
                      antisymmetric=[lint.parse_antisymmetry("orientation.T_N2_RM=-T_N2_LM")])
    cells = sorted(f.subject for f in codes(found, "FZL012"))
    assert cells == ["VP/N", "VP/Z", "Z/N"]          # (e_psi, de_psi)
    numeric = codes(found, "FZL013")
    assert len(numeric) == 1 and "up to 1 at" in numeric[0].message


def test_antisymmetric_outputs_by_construction(system):
    """symmetry.antisymmetric_outputs (what lets the fixed-point step evaluate LM as -RM): true for the
    shipped Table 2, false for each way the construction can break, and the outputs it accepts are
    negations of each other on the reference surface."""
    from fuzzygen.reference import evaluate

    c = system.controllers["orientation"]
    assert symmetry.antisymmetric_outputs(c, "T_N2_RM", "T_N2_LM")
    assert symmetry.antisymmetric_outputs(c, "T_N2_LM", "T_N2_RM")
    assert not symmetry.antisymmetric_outputs(system.controllers["distance"], "T_N1", "T_N1")
    assert not symmetry.antisymmetric_outputs(c, "T_N2_RM", "missing")
    e, de = np.meshgrid(np.linspace(-1, 1, 41), np.linspace(-1, 1, 37))
    res = evaluate(c, e.ravel(), de.ravel())
    assert np.abs(res["T_N2_RM"] + res["T_N2_LM"]).max() < 1e-12
    lm = SHIPPED_TEXT.index("      T_N2_LM:")
    broken = {
        "a cell of Table 2 as printed": SHIPPED_TEXT.replace(Z_ROW, PAPER_Z_ROW),
        "another defuzzification": SHIPPED_TEXT[:lm] + SHIPPED_TEXT[lm:].replace(
            "defuzzify: centroid", "defuzzify: bisector", 1),
        "som, which mirrors to lom": SHIPPED_TEXT.replace("defuzzify: centroid", "defuzzify: som"),
        "an output term not mirrored": SHIPPED_TEXT[:lm] + SHIPPED_TEXT[lm:].replace(
            "SF: {mf: trimf, params: [0.0, 0.5, 1.0]}", "SF: {mf: trimf, params: [0.0, 0.45, 1.0]}", 1),
        "an output universe not mirrored": SHIPPED_TEXT[:lm] + SHIPPED_TEXT[lm:].replace(
            "universe: {min: -1.0, max: 1.0, points: 201}", "universe: {min: -1.0, max: 1.0, points: 101}", 1),
    }
    for why, text in broken.items():
        assert text != SHIPPED_TEXT, why
        s = model.loads_system(text, "x.yaml")
        assert not symmetry.antisymmetric_outputs(s.controllers["orientation"], "T_N2_RM", "T_N2_LM"), why


ED_TERMS = """          N: {mf: trapmf, params: [-1.0, -1.0, -0.1875, 0.0]}
          Z: {mf: trimf, params: [-0.1875, 0.0, 0.5]}"""
SYMMETRIC_ED_TERMS = """          N: {mf: trapmf, params: [-1.0, -1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}"""
assert ED_TERMS in SHIPPED_TEXT


def test_point_symmetry_holds_for_depth_and_symmetric_distance_terms(system):
    found = lint.lint(system, controllers=["depth"], point_symmetric=[lint.parse_point_symmetry("depth.T_z")])
    assert len(codes(found, "FZL017")) == 1 and not codes(found, "FZL014") and not codes(found, "FZL015")
    # Table 1 itself is point-symmetric: with e_d terms mirrored about 0 the surface is too
    sym = model.loads_system(SHIPPED_TEXT.replace(ED_TERMS, SYMMETRIC_ED_TERMS), "symmetric.yaml")
    found = lint.lint(sym, controllers=["distance"], point_symmetric=[lint.parse_point_symmetry("T_N1")])
    assert len(codes(found, "FZL017")) == 1 and not codes(found, "FZL014") and not codes(found, "FZL015")


def test_point_symmetry_reports_the_asymmetric_distance_terms(system):
    """The shipped e_d terms are fitted to the reachable side e_d >= -d_ref (README
    Deviations): the check says which terms have no mirror and how far the surface is off."""
    found = lint.lint(system, controllers=["distance"], point_symmetric=[lint.parse_point_symmetry("T_N1")])
    assert sorted(f.message.split("'")[1] for f in codes(found, "FZL016")) == ["N", "P", "Z"]
    (surface,) = codes(found, "FZL015")
    assert "T_N1(-e, -de) = -T_N1(e, de) fails" in surface.message


def test_point_symmetry_breaks_in_table2_as_printed():
    s = model.loads_system(PAPER_TEXT, "paper.yaml")
    found = lint.lint(s, controllers=["orientation"],
                      point_symmetric=[lint.parse_point_symmetry("T_N2_LM"), lint.parse_point_symmetry("T_N2_RM")])
    broken = codes(found, "FZL014")
    assert {"Z/N", "VP/N"} <= {f.subject for f in broken}
    holds = codes(found, "FZL017")
    assert len(holds) == 1 and "T_N2_LM" in holds[0].message   # as printed, only RM breaks it


# ------------------------------------------------------------------------------------------
# Each check on a small controller
# ------------------------------------------------------------------------------------------

TRI = {"N": "[-1.0, -1.0, 0.0]", "Z": "[-1.0, 0.0, 1.0]", "P": "[0.0, 1.0, 1.0]"}


def tiny(e_terms=None, de_terms=None, out_terms=None, rules=None, de_universe="-1.0, max: 1.0") -> str:
    def terms(d):
        return "\n".join(f"          {k}: {{mf: {v[0]}, params: {v[1]}}}" for k, v in d.items())

    e_terms = e_terms or {k: ("trimf", v) for k, v in TRI.items()}
    de_terms = de_terms or {k: ("trimf", v) for k, v in TRI.items()}
    out_terms = out_terms or {k: ("trimf", v) for k, v in TRI.items()}
    rules = rules or """
      table:
        rows: de
        columns: e
        cells:
          N: [N, N, Z]
          Z: [N, Z, P]
          P: [Z, P, P]"""
    return f"""\
fuzzygen: 1
name: tiny
control_period_s: 0.1
controllers:
  c:
    inputs:
      e:
        role: error
        scale: 1.0
        universe: {{min: -1.0, max: 1.0, points: 101}}
        terms:
{terms(e_terms)}
      de:
        role: rate
        scale: 1.0
        universe: {{min: {de_universe}, points: 101}}
        terms:
{terms(de_terms)}
    outputs:
      u:
        scale: 1.0
        universe: {{min: -1.0, max: 1.0, points: 101}}
        terms:
{terms(out_terms)}
    rules:{rules}
"""


def run(text: str, **kw):
    s = model.loads_system(text, "tiny.yaml")
    return lint.lint(s, **kw), text


def test_a_clean_controller_has_no_findings():
    found, _ = run(tiny())
    assert found == []


def test_gap_in_an_input_universe():
    found, text = run(tiny(e_terms={"N": ("trimf", "[-1.0, -1.0, 0.0]"), "Z": ("trimf", "[-1.0, 0.0, 0.1]"),
                                    "P": ("trimf", "[0.2, 1.0, 1.0]")}))
    gap = codes(found, "FZL002")
    assert len(gap) == 1 and gap[0].severity == "error" and "no term covers on [0.1, 0.2]" in gap[0].message
    assert gap[0].line == line_of(text, "      e:")
    dead = codes(found, "FZL005")
    assert len(dead) == 1 and dead[0].severity == "error" and "e in [0.1, 0.2]" in dead[0].message
    assert lint.exit_status(found) == 1


def test_single_point_gap_between_triangles():
    found, _ = run(tiny(e_terms={"N": ("trimf", "[-1.0, -1.0, -0.5]"), "Z": ("trimf", "[-1.0, -0.5, 0.0]"),
                                 "P": ("trimf", "[0.0, 0.5, 1.0]")}))
    assert "no term covers at 0 " in codes(found, "FZL002")[0].message


def test_weak_coverage():
    found, text = run(tiny(de_terms={"N": ("trimf", "[-1.0, -1.0, -0.4]"), "Z": ("trimf", "[-0.5, 0.0, 0.5]"),
                                     "P": ("trimf", "[0.4, 1.0, 1.0]")}))
    weak = codes(found, "FZL003")
    assert len(weak) == 2 and all(f.severity == "info" for f in weak)
    assert "input 'de'" in weak[0].message and "weak coverage" in weak[0].message


def test_gap_in_an_output_universe():
    found, _ = run(tiny(out_terms={"N": ("trimf", "[-1.0, -1.0, -0.5]"), "Z": ("trimf", "[-0.2, 0.0, 0.2]"),
                                   "P": ("trimf", "[0.5, 1.0, 1.0]")}))
    gaps = codes(found, "FZL004")
    assert [f.severity for f in gaps] == ["warning", "warning"]
    assert "output 'u': no term covers on [-0.5, -0.2]" in gaps[0].message


def test_incomplete_rule_list():
    rules = """
      list:
        - {if: {e: N, de: N}, then: {u: N}}
        - {if: {e: Z}, then: {u: Z}}
        - {if: {e: P, de: not N}, then: {u: P}}"""
    found, text = run(tiny(rules=rules))
    missing = codes(found, "FZL001")
    assert sorted(f.subject for f in missing) == ["N/P", "N/Z", "P/N"]
    assert any("no rule concludes on 'u' for e 'N' and de 'Z'" in f.message for f in missing)
    assert codes(found, "FZL005")[0].severity == "error"


def test_duplicate_and_conflicting_rules():
    rules = """
      table:
        rows: de
        columns: e
        cells:
          N: [N, N, Z]
          Z: [N, Z, P]
          P: [Z, P, P]
      list:
        - {if: {de: Z, e: Z}, then: {u: Z}}
        - {if: {e: P, de: P}, then: {u: N}}"""
    found, text = run(tiny(rules=rules))
    dup, con = codes(found, "FZL008"), codes(found, "FZL009")
    assert len(dup) == 1 and dup[0].line == line_of(text, "{if: {de: Z, e: Z}")
    assert "repeats rule table row 'Z' column 'Z'" in dup[0].message
    assert len(con) == 1 and con[0].line == line_of(text, "{if: {e: P, de: P}")
    assert "'u' is N here and P there" in con[0].message


def test_unused_terms_and_inputs():
    out = {k: ("trimf", v) for k, v in TRI.items()}
    out["X"] = ("trimf", "[-0.2, 0.0, 0.2]")
    rules = """
      list:
        - {if: {e: N}, then: {u: N}}
        - {if: {e: Z}, then: {u: Z}}
        - {if: {e: P}, then: {u: P}}"""
    found, text = run(tiny(out_terms=out, rules=rules))
    unused = codes(found, "FZL010")
    assert [f.subject for f in unused] == ["u.X"] and unused[0].line == line_of(text, "          X:")
    no_input = codes(found, "FZL011")
    assert len(no_input) == 1 and "input 'de': no rule tests it" in no_input[0].message
    assert lint.exit_status(found) == 1


def test_no_monotone_trend_is_an_info():
    rules = """
      table:
        rows: de
        columns: e
        cells:
          N: [N, P, N]
          Z: [P, N, P]
          P: [N, P, N]"""
    found, _ = run(tiny(rules=rules))
    assert {f.code for f in found} == {"FZL007", "FZL010"}    # (Z of u is unused)
    assert any("no monotone trend along e" in f.message for f in codes(found, "FZL007"))


def test_monotonicity_of_a_falling_table():
    rules = """
      table:
        rows: de
        columns: e
        cells:
          N: [P, P, Z]
          Z: [P, Z, N]
          P: [Z, Z, N]"""
    found, _ = run(tiny(rules=rules))
    assert found == []
    found, _ = run(tiny(rules=rules.replace("P: [Z, Z, N]", "P: [Z, P, N]")))
    steps = codes(found, "FZL006")
    assert len(steps) == 2
    assert "rises from Z to P along de, against the table's trend ('u' falls along de" in steps[0].message \
        or "rises from Z to P along de" in steps[1].message


def test_symmetry_without_mirror_terms_or_symmetric_universes():
    out = {"N": ("trimf", "[-1.0, -1.0, 0.0]"), "Z": ("trimf", "[-1.0, 0.1, 1.0]"), "P": ("trimf", "[0.0, 1.0, 1.0]")}
    found, text = run(tiny(out_terms=out), point_symmetric=[lint.parse_point_symmetry("u")])
    nomirror = codes(found, "FZL016")
    assert len(nomirror) == 1 and "term 'Z' of 'u' has no mirror image" in nomirror[0].message
    found, _ = run(tiny(de_universe="-1.0, max: 2.0"), point_symmetric=[lint.parse_point_symmetry("u")])
    assert "not symmetric about 0" in codes(found, "FZL014")[0].message


def test_symmetry_spec_errors(system):
    for bad in ("T_N2_RM=T_N2_LM", "T_N2_RM", "=-T_N2_LM"):
        with pytest.raises(FuzzygenError, match="expected"):
            lint.parse_antisymmetry(bad)
    with pytest.raises(FuzzygenError, match="no controller\\(s\\) with output"):
        lint.lint(system, antisymmetric=[lint.parse_antisymmetry("A=-B")])
    with pytest.raises(FuzzygenError, match="controller 'distance' has no output 'T_z'"):
        lint.lint(system, point_symmetric=[lint.parse_point_symmetry("distance.T_z")])
    with pytest.raises(FuzzygenError, match="no controller named 'nope'"):
        lint.lint(system, controllers=["nope"])


# ------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------

def test_cli_text_and_exit_status(capsys, tmp_path):
    assert main(["lint", str(SHIPPED)]) == 0
    out, err = capsys.readouterr()
    assert out == "" and "0 errors, 0 warnings, 0 infos" in err
    assert main(["lint", str(SHIPPED), "--strict"]) == 0
    paper = tmp_path / "paper.yaml"
    paper.write_text(PAPER_TEXT)
    capsys.readouterr()
    assert main(["lint", str(paper)]) == 0
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert len(lines) >= 4 and all(line.startswith(f"{paper}:") and ": warning: FZL006 orientation: " in line
                                   for line in lines)
    assert f"0 errors, {len(lines)} warnings, 0 infos" in err
    assert main(["lint", str(paper), "--strict"]) == 3
    capsys.readouterr()
    assert main(["lint", str(paper), "--controller", "depth", "--strict"]) == 0


def test_cli_json(capsys, tmp_path):
    p = tmp_path / "gap.yaml"
    p.write_text(tiny(e_terms={"N": ("trimf", "[-1.0, -1.0, 0.0]"), "Z": ("trimf", "[-1.0, 0.0, 0.1]"),
                               "P": ("trimf", "[0.2, 1.0, 1.0]")}))
    assert main(["lint", str(p), "--format", "json"]) == 3
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == 3
    assert {f["code"] for f in data["findings"]} == {"FZL002", "FZL003", "FZL005"}
    assert all({"severity", "code", "controller", "message", "line", "subject"} <= set(f) for f in data["findings"])


def test_cli_symmetry_options(capsys, tmp_path):
    paper = tmp_path / "paper.yaml"
    paper.write_text(PAPER_TEXT)
    assert main(["lint", str(paper), "--controller", "orientation", "--antisymmetric", "T_N2_RM=-T_N2_LM",
                 "--point-symmetric", "T_N2_LM", "-q"]) == 0
    out = capsys.readouterr().out
    assert "FZL012" in out and "FZL013" in out and "FZL017" not in out   # -q hides infos
    assert main(["lint", str(SHIPPED), "--antisymmetric", "T_N2_RM"]) == 1
    assert "expected [CONTROLLER.]A=-B" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------
# The lint: section of a controller file
# ------------------------------------------------------------------------------------------

DECLARED = """
lint:
  antisymmetric: [orientation.T_N2_RM=-T_N2_LM]
  point_symmetric: [orientation.T_N2_RM, depth.T_z]
"""


def _write(tmp_path, text, name="c.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_declared_symmetries_are_checked_and_not_hashed(tmp_path, capsys):
    plain = model.loads_system(SHIPPED_TEXT, "a.yaml")
    with_lint = model.loads_system(SHIPPED_TEXT + DECLARED, "b.yaml")
    assert plain.lint is None and with_lint.lint is not None
    assert with_lint.sha256 == plain.sha256          # the section changes no generated byte
    assert [t for t, _ in with_lint.lint.point_symmetric] == ["orientation.T_N2_RM", "depth.T_z"]
    assert main(["lint", _write(tmp_path, SHIPPED_TEXT + DECLARED), "--strict"]) == 0
    out = capsys.readouterr().out
    assert out.count("FZL017") == 3 and "T_N2_RM = -T_N2_LM holds" in out and "depth: T_z(-e, -de)" in out
    assert main(["lint", _write(tmp_path, SHIPPED_TEXT + DECLARED), "--no-declared"]) == 0
    assert "FZL017" not in capsys.readouterr().out
    # --controller restricts the declared checks too
    assert main(["lint", _write(tmp_path, SHIPPED_TEXT + DECLARED), "--controller", "depth"]) == 0
    out = capsys.readouterr().out
    assert out.count("FZL017") == 1 and "depth:" in out


def test_a_changed_cell_fails_the_declared_check_not_the_file(tmp_path, capsys):
    """Table 2's Z/VP cell as printed breaks the declared antisymmetry: warnings (exit 0), and
    exit 1 under --strict, at the cell's line."""
    text = SHIPPED_TEXT.replace(Z_ROW, PAPER_Z_ROW) + DECLARED
    path = _write(tmp_path, text)
    assert main(["lint", path]) == 0
    out = capsys.readouterr().out
    row_z = line_of(text, PAPER_Z_ROW)
    assert f"c.yaml:{row_z}: warning: FZL012 orientation" in out
    assert "FZL013" in out and "FZL014" in out
    assert main(["lint", path, "--strict"]) == 3


@pytest.mark.parametrize("section, field, message", [
    ("lint:\n  antisymmetric: [T_N2_RM]\n", "lint.antisymmetric[0]", "expected [CONTROLLER.]A=-B"),
    ("lint:\n  point_symmetric: [depth.T_N1]\n", "lint.point_symmetric[0]", "controller 'depth' has no output 'T_N1'"),
    ("lint:\n  point_symmetric: [nowhere.T_z]\n", "lint.point_symmetric[0]", "no controller named 'nowhere'"),
    ("lint:\n  symmetric: [T_z]\n", "lint.symmetric", "unknown field 'symmetric'"),
    ("lint:\n  point_symmetric: T_z\n", "lint.point_symmetric", "list"),
])
def test_declared_section_errors_name_file_and_line(tmp_path, capsys, section, field, message):
    text = SHIPPED_TEXT + "\n" + section
    path = _write(tmp_path, text)
    assert main(["lint", path]) == 1
    err = capsys.readouterr().err
    line = len(text.splitlines())                    # every entry sits on the section's last line
    assert err.startswith(f"{path}:{line}: error: ") and "error:" in err and field in err and message in err, err
    assert "Traceback" not in err
