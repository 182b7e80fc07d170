"""export, report, plot and lint on controllers of 1, 3 and 4 inputs.

Developed on tests/data/heldout/washer4.fis (4 inputs) and tipper3.fis (3 inputs); held out, run
only once the code was written: tests/data/heldout_nd/kiln4.yaml (4 inputs), still3.yaml
(3 inputs) and tests/data/heldout/blender1.yaml (1 input)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli

from fuzzygen import interop, model, reference
from fuzzygen.interop.common import ImportOptions

DATA = Path(__file__).resolve().parent / "data"
DEV = [DATA / "heldout" / "washer4.fis", DATA / "heldout" / "tipper3.fis"]
HELDOUT = [DATA / "heldout_nd" / "kiln4.yaml", DATA / "heldout_nd" / "still3.yaml", DATA / "heldout" / "blender1.yaml"]


def canonical(c) -> dict:
    """What a controller of any number of inputs computes (no lines, descriptions, units)."""
    def var(v):
        return {"name": v.name, "universe": (v.universe.min, v.universe.max, v.universe.points), "scale": v.scale,
                "terms": [(t.name, t.mf.kind, tuple(t.mf.params)) for t in v.terms],
                "defuzzify": v.defuzzify, "default": getattr(v, "default", None)}
    rules = sorted((tuple(sorted((a.variable, a.term, a.negated) for a in r.antecedents)),
                    tuple(sorted((k.variable, k.term) for k in r.consequents)),
                    r.connective if len(r.antecedents) > 1 else "and", r.weight) for r in c.rules)
    return {"name": c.name, "inputs": [var(v) for v in c.inputs], "outputs": [var(o) for o in c.outputs],
            "rules": rules, "operators": c.operators}


def load_any(path: Path):
    """The controller of a .yaml file, or of a .fis file through the importer."""
    if path.suffix == ".fis":
        text, _ = interop.import_file(path)
        return model.loads_system(text, str(path))
    return model.load_system(path)


def points_of(c, n=4000):
    rng = np.random.default_rng(16)
    return {v.name: rng.uniform(v.universe.min, v.universe.max, n) for v in c.inputs}


@pytest.mark.parametrize("path", DEV + HELDOUT, ids=lambda p: p.name)
def test_fis_round_trip_of_n_input_controllers(path, tmp_path):
    """controller -> .fis -> import -> .fis: the same controller (every variable's points kept, the
    numbers exact: shortest round-trip text) and the same evaluator outputs, bit for bit; from the
    second export on, the text is stable byte for byte."""
    system = load_any(path)
    (c,) = system.controllers.values()
    assert c.dims in (1, 3, 4)
    text = interop.export_controller(system, None, "fis")
    assert f"NumInputs={c.dims}\n" in text
    for v in c.inputs:
        assert f"% fuzzygen: points={v.universe.points} " in text
    yaml_back, _ = interop.import_text(text, "fis", "a.fis", ImportOptions())
    back = model.loads_system(yaml_back, "a.yaml")
    (c2,) = back.controllers.values()
    assert canonical(c2) == canonical(c)
    x = points_of(c)
    y1 = reference.evaluate_fast_at(c, x)
    y2 = reference.evaluate_fast_at(c2, x)
    for o in c.outputs:
        np.testing.assert_array_equal(y1[o.name], y2[o.name])
    text2 = interop.export_controller(back, None, "fis")   # (the importer adds a control period a YAML may lack)
    again = model.loads_system(interop.import_text(text2, "fis", "b.fis", ImportOptions())[0], "b.yaml")
    assert interop.export_controller(again, None, "fis") == text2


def test_cli_export_of_an_imported_four_input_file(tmp_path):
    """`fuzzygen import` of a 4-input MATLAB file, then `fuzzygen export` back to .fis."""
    y, f = tmp_path / "w.yaml", tmp_path / "w.fis"
    assert run_cli("import", str(DEV[0]), "-o", str(y)).returncode == 0
    proc = run_cli("export", str(y), "-o", str(f))
    assert proc.returncode == 0, proc.stderr
    assert "NumInputs=4" in f.read_text()
    assert canonical(load_any(f).controllers["washer"]) == canonical(model.load_system(y).controllers["washer"])


ND_FCL = """fuzzygen: 1
name: nd
controllers:
  mix:
    inputs:
{inputs}
    outputs:
      u:
        scale: 1.0
        universe: {{min: -1.0, max: 1.0, points: 201}}
        terms:
          neg: {{mf: trimf, params: [-1.0, -1.0, 0.0]}}
          zero: {{mf: trimf, params: [-0.5, 0.0, 0.5]}}
          pos: {{mf: trapmf, params: [0.0, 0.6, 1.0, 1.0]}}
    rules:
      list:
{rules}
"""


def nd_fcl_text(dims: int, table: str = "") -> str:
    names = ["a", "b", "c", "d"][:dims]
    inputs = "".join(f"      {n}:\n        scale: 1.0\n        universe: {{min: 0.0, max: {k + 1}.0, points: {101 + 20 * k}}}\n"
                     f"        terms:\n          lo: {{mf: trapmf, params: [0.0, 0.0, {0.2 * (k + 1):.1f}, {0.7 * (k + 1):.1f}]}}\n"
                     f"          hi: {{mf: trimf, params: [{0.3 * (k + 1):.1f}, {k + 1}.0, {k + 1}.0]}}\n"
                     for k, n in enumerate(names))
    rules = "".join(f"        - {{if: {{{n}: {t}}}, then: {{u: {o}}}}}\n" for n in names
                    for t, o in (("lo", "neg"), ("hi", "pos")))
    rules += "        - {if: {" + ", ".join(f"{n}: lo" for n in names) + "}, then: {u: zero}, weight: 0.5}\n"
    return ND_FCL.format(inputs=inputs, rules=rules) + (f"    table: {table}\n" if table else "")


@pytest.mark.parametrize("dims", [1, 3, 4])
def test_fcl_round_trip_of_n_input_controllers(dims, tmp_path):
    src = tmp_path / "nd.yaml"
    src.write_text(nd_fcl_text(dims))
    system = model.load_system(src)
    c = system.controllers["mix"]
    assert c.dims == dims
    out = tmp_path / "nd.fcl"
    proc = run_cli("export", str(src), "-q", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    yaml_back, _ = interop.import_file(out)
    c2 = model.loads_system(yaml_back, "b.yaml").controllers["mix"]
    assert canonical(c2) == canonical(c) and c2.table.points == c.table.points
    x = points_of(c)
    np.testing.assert_array_equal(reference.evaluate_fast_at(c, x)["u"], reference.evaluate_fast_at(c2, x)["u"])


def test_fcl_export_refuses_what_it_cannot_write(tmp_path):
    """FCL terms are point lists and fuzzygen's FCL has AND MIN / OR MAX only: a clear error, not a
    silently different controller."""
    y = tmp_path / "w.yaml"
    assert run_cli("import", str(DEV[0]), "-o", str(y)).returncode == 0
    proc = run_cli("export", str(y), "--to", "fcl")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert f"{y}:" in proc.stderr and "error: controllers.washer.operators.and: operator and: prod" in proc.stderr
    y.write_text(y.read_text().replace("and: prod", "and: min"))
    proc = run_cli("export", str(y), "--to", "fcl")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "is a zmf, which IEC 61131-7 FCL cannot express" in proc.stderr
    assert proc.stderr.startswith(f"{y}:")


# ------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------

def test_report_three_inputs_met(tmp_path):
    src = tmp_path / "nd3.yaml"
    src.write_text(nd_fcl_text(3, "{points: [9, 9, 9]}"))
    proc = run_cli("report", str(src), "-q", "--tolerance-pct", "5")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    conf = next(x for x in lines if x.startswith("mix.u") and "11x11x11" in x)   # 9 points + 2 breakpoints
    f = conf.split()
    assert f[2] == "5576" and f[3] == "2842"      # values + axes: 1331*4 + 33*8, 1331*2 + 30*6 bytes
    c = model.load_system(src).controllers["mix"]
    from fuzzygen import ndtable
    g = ndtable.NdGrid.of(c, c.table.points)
    assert (g.bytes(4), g.bytes(2)) == (5576, 2842)
    row = [x for x in lines if x.startswith("mix.u")][-1].split()
    assert row[-1] == "met" and float(row[2]) == 5.0 and float(row[-2]) <= 5.0   # bound % range <= tolerance


def test_report_four_inputs_not_met_exits_3(tmp_path):
    src = tmp_path / "nd4.yaml"
    src.write_text(nd_fcl_text(4, "{points: [5, 5, 5, 5]}"))
    proc = run_cli("report", str(src), "-q", "--tolerance-pct", "5", "--budget", "6000", "--dtype", "float32")
    assert proc.returncode == 3, proc.stderr
    row = [x for x in proc.stdout.splitlines() if x.startswith("mix.u")][-1].split()
    assert row[-2:] == ["NOT", "MET"]
    assert int(row[-5]) <= 6000 and float(row[-3]) > 5.0     # bytes within the budget, bound above 5 % of range
    assert "tolerance not met within the budget for: mix.u" in proc.stderr


def test_report_nd_errors_are_clear(tmp_path):
    src = tmp_path / "nd3.yaml"
    src.write_text(nd_fcl_text(3, "{points: [9, 9, 9]}"))
    proc = run_cli("report", str(src), "-q", "--tolerance-us", "2")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr and proc.stdout == ""
    assert proc.stderr.startswith(f"{src}:") and "error: controllers.mix.table.tolerance: table.tolerance in us needs " \
        "outputs that drive thrusters" in proc.stderr
    proc = run_cli("report", str(src), "-q", "--budget", "100")
    assert proc.returncode == 1 and proc.stdout == ""
    assert "error: controllers.mix.table.budget_bytes: budget 100 bytes is below the smallest table" in proc.stderr


# ------------------------------------------------------------------------------------------
# plot
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("dims", [1, 3, 4])
def test_plot_n_inputs_writes_its_figures(dims, tmp_path):
    src = tmp_path / "nd.yaml"
    src.write_text(nd_fcl_text(dims, "{points: [" + ", ".join(["5"] * dims) + "]}"))
    at = ["--at", "b=1.5"] if dims > 1 else []
    proc = run_cli("plot", str(src), "-o", str(tmp_path / "fig"), "--points", "9", *at)
    assert proc.returncode == 0, proc.stderr
    for kind in ("mfs", "surfaces"):
        f = tmp_path / "fig" / f"nd_mix_{kind}.png"
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000
        assert f"wrote {f}" in proc.stdout


def test_held_values_default_to_the_middle_and_take_physical_units():
    from fuzzygen import ndplot
    c = model.loads_system(nd_fcl_text(3), "nd.yaml").controllers["mix"]
    assert ndplot.held_values(c, {}) == {"a": 0.5, "b": 1.0, "c": 1.5}
    assert ndplot.held_values(c, {"b": 0.25})["b"] == 0.25


def test_plot_at_errors(tmp_path):
    src = tmp_path / "nd.yaml"
    src.write_text(nd_fcl_text(3, "{points: [5, 5, 5]}"))
    for at, msg in (("b=9", "b=9 is outside the input's range [0, 2]"), ("q=1", "no input 'q'"),
                    ("b", "expected INPUT=VALUE")):
        proc = run_cli("plot", str(src), "-o", str(tmp_path / "fig"), "--at", at)
        assert proc.returncode == 1 and "Traceback" not in proc.stderr and msg in proc.stderr, proc.stderr
        assert "error: " in proc.stderr
    assert not (tmp_path / "fig").exists()


# ------------------------------------------------------------------------------------------
# lint
# ------------------------------------------------------------------------------------------

HOLE_RULES = """        - {if: {a: lo, b: lo, c: lo}, then: {u: neg}}
        - {if: {a: hi, b: hi, c: hi}, then: {u: pos}}
"""


def hole_text() -> str:
    """3 inputs, two rules: nothing fires where a is only 'lo' and b only 'hi'; 6 of the 8 term
    combinations uncovered; output term 'zero' unused."""
    text = nd_fcl_text(3)
    head, _, _ = text.partition("      list:\n")
    return head + "      list:\n" + HOLE_RULES


def test_lint_n_inputs_finds_holes_gaps_and_unused_terms(tmp_path):
    src = tmp_path / "hole.yaml"
    src.write_text(hole_text())
    proc = run_cli("lint", str(src))
    assert proc.returncode == 3 and "Traceback" not in proc.stderr
    out = proc.stdout
    c = model.load_system(src).controllers["mix"]
    fzl005 = next(x for x in out.splitlines() if " FZL005 " in x)
    assert fzl005.startswith(f"{src}:{c.output('u').line}: error: FZL005 mix: no rule concluding on 'u' fires at ")
    assert "there is nothing to defuzzify" in fzl005
    # the example point it names really fires no rule: the evaluator refuses it
    import re
    eg = dict(re.findall(r"(\w) = ([-\d.e]+)", fzl005.split("(e.g. ")[1]))
    from fuzzygen.errors import FuzzygenError
    with pytest.raises(FuzzygenError, match="no rule fires for output 'u'"):
        reference.evaluate_fast_at(c, {k: np.array([float(v)]) for k, v in eg.items()})
    assert "FZL001 mix: no rule concludes on 'u' for 6 of 8 combinations of one term per input" in out
    assert "warning: FZL010 mix: term 'zero' of output 'u' is in no rule's conclusion" in out
    assert "info: FZL018 mix: controller 'mix' has 3 input(s)" in out and " FZL006 " not in out


@pytest.mark.parametrize("dims", [1, 4])
def test_lint_n_inputs_complete_rule_base_has_no_errors(dims, tmp_path):
    src = tmp_path / "nd.yaml"
    src.write_text(nd_fcl_text(dims))
    proc = run_cli("lint", str(src))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert ": error: " not in proc.stdout and "FZL018" in proc.stdout
    assert " FZL005 " not in proc.stdout and " FZL001 " not in proc.stdout


def test_lint_symmetry_on_n_inputs_is_a_clear_error(tmp_path):
    src = tmp_path / "nd.yaml"
    src.write_text(nd_fcl_text(3))
    proc = run_cli("lint", str(src), "--point-symmetric", "u")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"{src}:5: error: controllers.mix: --point-symmetric u: controller 'mix' has 3 input(s)")
