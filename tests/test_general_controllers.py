"""Controllers from elsewhere: every membership function and operator scikit-fuzzy evaluates,
``default`` where no rule fires, controllers that are not FPD controllers.

Every value here is checked against scikit-fuzzy itself (``ControlSystemSimulation`` in array
mode, through :func:`fuzzygen.reference.evaluate`); the exact evaluator must agree to 1e-9 of
the output range (it normally agrees to ~1e-15).
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

import conftest
from fuzzygen import model, reference
from fuzzygen.errors import FuzzygenError

ROOT = Path(__file__).resolve().parent.parent
HELDOUT = Path(__file__).resolve().parent / "data" / "heldout"

#: Every new membership function, on [-1, 1], in scikit-fuzzy's parameter order.
NEW_MFS = {
    "gbellmf": [0.4, 2.5, 0.1],
    "gauss2mf": [-0.3, 0.2, 0.2, 0.35],
    "sigmf": [0.2, 6.0],
    "dsigmf": [-0.5, 8.0, 0.4, 5.0],
    "psigmf": [-0.4, 7.0, 0.5, -9.0],
    "pimf": [-0.7, -0.2, 0.1, 0.8],
    "smf": [-0.6, 0.5],
    "zmf": [-0.5, 0.6],
}


def controller_yaml(in_mf: str = "trimf", in_params=(-1.0, 0.0, 1.0), out_mf: str = "trimf",
                    out_params=(-1.0, 0.0, 1.0), operators: str = "", defuzz: str = "centroid",
                    default: str = "", extra_rules: str = "", roles: bool = True, period: bool = True) -> str:
    """A small 2-input controller whose middle input and output terms are the given functions."""
    r = (lambda role: f"role: {role}\n            ") if roles else (lambda role: "")
    p = lambda v: ", ".join(repr(float(x)) for x in v)  # noqa: E731
    return textwrap.dedent(f"""\
    fuzzygen: 1
    name: probe
    {"control_period_s: 0.2" if period else ""}
    controllers:
      c:
        {operators}
        inputs:
          x:
            {r("error")}scale: 1.0
            universe: {{min: -1.0, max: 1.0, points: 101}}
            terms:
              N: {{mf: trimf, params: [-1.0, -1.0, 0.0]}}
              M: {{mf: {in_mf}, params: [{p(in_params)}]}}
              P: {{mf: trimf, params: [0.0, 1.0, 1.0]}}
          y:
            {r("rate")}scale: 1.0
            universe: {{min: -1.0, max: 1.0, points: 81}}
            terms:
              N: {{mf: trapmf, params: [-1.0, -1.0, -0.4, 0.2]}}
              P: {{mf: trapmf, params: [-0.2, 0.4, 1.0, 1.0]}}
        outputs:
          u:
            scale: 1.0
            defuzzify: {defuzz}
            {default}
            universe: {{min: -1.0, max: 1.0, points: 121}}
            terms:
              L: {{mf: trimf, params: [-1.0, -1.0, 0.0]}}
              M: {{mf: {out_mf}, params: [{p(out_params)}]}}
              H: {{mf: trimf, params: [0.0, 1.0, 1.0]}}
        rules:
          list:
            - {{if: {{x: N, y: N}}, then: {{u: L}}}}
            - {{if: {{x: M}}, then: {{u: M}}}}
            - {{if: {{x: P, y: P}}, then: {{u: H}}, weight: 0.8}}
            - {{if: {{x: N, y: P}}, connective: or, then: {{u: M}}, weight: 0.6}}
            - {{if: {{x: P, y: not N}}, then: {{u: H}}}}
            - {{if: {{x: M, y: P}}, then: {{u: L}}, weight: 0.5}}
            - {{if: {{x: P, y: N}}, then: {{u: M}}, weight: 0.7}}
            {extra_rules}
        table: {{points: [17, 17], check_points: 200}}
    """)


def load(text: str, name: str = "probe.yaml") -> model.Controller:
    return model.loads_system(text, name).controllers["c"]


def probe_points(n: int = 1500, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    e = np.concatenate([rng.uniform(-1.1, 1.1, n), np.linspace(-1, 1, 41), np.full(9, 0.0)])
    d = np.concatenate([rng.uniform(-1.1, 1.1, n), np.full(41, 0.3), np.linspace(-1, 1, 9)])
    return e, d


def assert_evaluator_matches_skfuzzy(c: model.Controller, tol_frac: float = 1e-9) -> float:
    e, d = probe_points()
    want = reference.evaluate(c, e, d)        # scikit-fuzzy's ControlSystemSimulation
    got = reference.evaluate_fast(c, e, d)    # fuzzygen's exact evaluator
    worst = 0.0
    for o in c.outputs:
        span = o.universe.max - o.universe.min
        diff = float(np.max(np.abs(got[o.name] - want[o.name]))) / span
        assert diff <= tol_frac, (o.name, diff)
        worst = max(worst, diff)
    return worst


# ------------------------------------------------------------------------------------------
# Membership functions
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", sorted(NEW_MFS))
def test_membership_is_scikit_fuzzys(kind):
    import skfuzzy as fuzz

    x = np.linspace(-1, 1, 101)
    got = reference.membership(model.MF(kind, tuple(NEW_MFS[kind])), x)
    assert np.array_equal(got, getattr(fuzz, kind)(x, *NEW_MFS[kind]))


@pytest.mark.parametrize("kind", sorted(NEW_MFS))
def test_new_mf_as_input_term_matches_skfuzzy(kind):
    assert_evaluator_matches_skfuzzy(load(controller_yaml(in_mf=kind, in_params=NEW_MFS[kind])))


@pytest.mark.parametrize("kind", sorted(NEW_MFS))
@pytest.mark.parametrize("defuzz", ["centroid", "bisector", "mom"])
def test_new_mf_as_output_term_matches_skfuzzy(kind, defuzz):
    assert_evaluator_matches_skfuzzy(load(controller_yaml(out_mf=kind, out_params=NEW_MFS[kind],
                                                          defuzz=defuzz)))


def test_singleton_triangle_on_a_sample_matches_skfuzzy():
    c = load(controller_yaml(in_mf="trimf", in_params=(0.0, 0.0, 0.0), out_mf="trimf", out_params=(-0.4, -0.4, -0.4)))
    assert c.error.term("M").mf.params == (0.0, 0.0, 0.0)
    assert_evaluator_matches_skfuzzy(c)


def test_singleton_off_the_samples_is_refused():
    with pytest.raises(FuzzygenError) as exc:
        load(controller_yaml(in_mf="trimf", in_params=(0.013, 0.013, 0.013)))
    assert "zero width" in str(exc.value) and "not a sample of the universe" in str(exc.value)
    assert exc.value.line is not None


@pytest.mark.parametrize("kind, params, words", [
    ("gbellmf", (0.0, 2.0, 0.0), "width a and slope b must be > 0"),
    ("gauss2mf", (0.3, 0.2, -0.2, 0.2), "mean1 <= mean2"),
    ("sigmf", (0.2, 0.0), "slope must not be 0"),
    ("pimf", (-0.5, -0.5, 0.1, 0.8), "a < b <= c < d"),
    ("smf", (0.5, -0.5), "needs a < b"),
    ("zmf", (0.5, 0.5), "needs a < b"),
    ("dsigmf", (-0.5, 2.0, -0.6, 9.0), "within [0, 1]"),
    ("zmf", (-3.0, -2.0), "0 at every sample"),
    ("gbellmf", (0.2, 2.0), "takes 3 parameters, got 2 (gbellmf [a b c])"),
])
def test_bad_new_mf_is_a_clear_error(kind, params, words):
    with pytest.raises(FuzzygenError) as exc:
        load(controller_yaml(in_mf=kind, in_params=params))
    msg = str(exc.value)
    assert words in msg and msg.startswith("probe.yaml:") and "terms.M.params" in msg


# ------------------------------------------------------------------------------------------
# Operators
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("ops", [
    "operators: {and: prod}",
    "operators: {or: probor}",
    "operators: {and: prod, or: probor}",
    "operators: {accumulation: sum}",
    "operators: {accumulation: probor, and: prod}",
    "operators: {implication: min, accumulation: max, and: min, or: max}",
])
@pytest.mark.parametrize("defuzz", ["centroid", "lom"])
def test_operators_match_skfuzzy(ops, defuzz):
    c = load(controller_yaml(operators=ops, defuzz=defuzz, out_mf="gaussmf", out_params=(0.0, 0.25)))
    assert not c.operators.is_default or "min, accumulation: max" in ops
    assert_evaluator_matches_skfuzzy(c)


def test_operators_change_the_result():
    e, d = probe_points(300)
    base = reference.evaluate_fast(load(controller_yaml()), e, d)["u"]
    for ops in ("operators: {and: prod}", "operators: {or: probor}", "operators: {accumulation: sum}"):
        other = reference.evaluate_fast(load(controller_yaml(operators=ops)), e, d)["u"]
        assert np.max(np.abs(other - base)) > 1e-3, ops


def test_reference_uses_the_operators():
    import skfuzzy.control as ctrl

    c = load(controller_yaml(operators="operators: {and: prod, or: probor, accumulation: sum}"))
    system = reference.build(c)
    rules = list(system.rules)
    assert all(r.and_func is np.multiply and r.or_func is reference.probor for r in rules)
    out = next(v for v in system.consequents if isinstance(v, ctrl.Consequent))
    assert out.accumulation_method is np.add


@pytest.mark.parametrize("ops, words", [
    ("operators: {implication: prod}", "cannot be expressed in scikit-fuzzy"),
    ("operators: {and: product}", "unknown and operator 'product'; supported: min, prod"),
    ("operators: {aggregation: sum}", "aggregation"),
])
def test_bad_operators_are_clear_errors(ops, words):
    with pytest.raises(FuzzygenError) as exc:
        load(controller_yaml(operators=ops))
    assert words in str(exc.value) and str(exc.value).startswith("probe.yaml:")


# ------------------------------------------------------------------------------------------
# Where no rule fires
# ------------------------------------------------------------------------------------------

#: With x's middle term a narrow triangle, x in (-0.05, 0) and (0, 0.05) ... fire N / P only
#: weakly; with y's terms apart, y in (-0.4, -0.2) has only N and x in M's gap nothing.
HOLE = dict(in_mf="trimf", in_params=(0.3, 0.5, 0.7))


def hole_yaml(default: str = "", defuzz: str = "centroid") -> str:
    text = controller_yaml(default=default, defuzz=defuzz, **HOLE)
    # cut x's outer terms back so that x in (0, 0.3) fires nothing
    return (text.replace("N: {mf: trimf, params: [-1.0, -1.0, 0.0]}", "N: {mf: trimf, params: [-1.0, -1.0, -0.1]}", 1)
                .replace("P: {mf: trimf, params: [0.0, 1.0, 1.0]}", "P: {mf: trimf, params: [0.7, 1.0, 1.0]}", 1))


def test_no_default_is_an_error_naming_the_region():
    c = load(hole_yaml())
    with pytest.raises(FuzzygenError) as exc:
        reference.evaluate_fast(c, np.array([0.1, 0.2, -0.5]), np.array([-0.5, -0.5, -0.5]))
    msg = str(exc.value)
    assert "no rule fires for output 'u' at 2 of 3 point(s), within x in [0.1, 0.2]" in msg
    assert "default:" in msg and msg.startswith("probe.yaml:") and "controllers.c.outputs.u" in msg
    with pytest.raises(FuzzygenError):
        reference.evaluate(c, np.array([0.1]), np.array([-0.5]))


@pytest.mark.parametrize("defuzz", ["centroid", "bisector", "mom", "som", "lom"])
def test_default_where_no_rule_fires(defuzz):
    c = load(hole_yaml(default="default: 0.2345678", defuzz=defuzz))
    assert c.output("u").default == 0.2345678
    e, d = probe_points()
    masks = reference.empty_masks(c, e, d)
    assert 50 < masks["u"].sum() < e.size - 50
    want = reference.evaluate(c, e, d)["u"]
    got = reference.evaluate_fast(c, e, d)["u"]
    assert np.all(want[masks["u"]] == 0.2345678) and np.all(got[masks["u"]] == 0.2345678)
    assert np.max(np.abs(got - want)) <= 2e-9
    assert not np.any(want[~masks["u"]] == 0.2345678)


def test_default_outside_the_universe_is_an_error():
    with pytest.raises(FuzzygenError, match=r"default 3 \(the output where no rule fires\) must lie"):
        load(hole_yaml(default="default: 3.0"))


# ------------------------------------------------------------------------------------------
# Not an FPD controller: no roles, no control period
# ------------------------------------------------------------------------------------------

def test_roles_and_period_are_optional_without_a_vehicle():
    s = model.loads_system(controller_yaml(roles=False, period=False), "probe.yaml")
    c = s.controllers["c"]
    assert s.control_period_s is None and not c.roles_given
    assert (c.error.name, c.rate.name) == ("x", "y")     # first input: columns, second: rows


def test_one_role_only_is_an_error():
    text = re.sub(r"role: rate\n\s*", "", controller_yaml(roles=True), count=1)
    assert "role: rate" not in text and "role: error" in text
    with pytest.raises(FuzzygenError, match="give both inputs a role"):
        model.loads_system(text, "probe.yaml")


def test_vehicle_needs_roles_and_period():
    shipped = (ROOT / "firmware" / "controllers" / "openrov.yaml").read_text()
    no_period = "\n".join(line for line in shipped.splitlines() if not line.startswith("control_period_s"))
    with pytest.raises(FuzzygenError, match="control_period_s is required with a vehicle section"):
        model.loads_system(no_period, "openrov.yaml")
    no_roles = shipped.replace("role: error", "", 1).replace("role: rate", "", 1)
    with pytest.raises(FuzzygenError, match="give its inputs the roles 'error' and 'rate'"):
        model.loads_system(no_roles, "openrov.yaml")


# ------------------------------------------------------------------------------------------
# MATLAB .fis: the new functions and operators, repairs with warnings, points, export
# ------------------------------------------------------------------------------------------

from fuzzygen import interop  # noqa: E402
from fuzzygen.interop import fis  # noqa: E402
from fuzzygen.interop.common import ImportOptions  # noqa: E402

#: MATLAB's definitions (Fuzzy Logic Toolbox documentation), in MATLAB's parameter order.
_sig = lambda x, a, c: 1.0 / (1.0 + np.exp(-a * (x - c)))  # noqa: E731
MATLAB_MFS = {
    "gbellmf": ([0.4, 2.5, 0.1], lambda x, a, b, c: 1.0 / (1.0 + np.abs((x - c) / a) ** (2 * b))),
    "gauss2mf": ([0.2, -0.3, 0.35, 0.2], lambda x, s1, c1, s2, c2: np.where(
        x < c1, np.exp(-(x - c1) ** 2 / (2 * s1 ** 2)), 1.0) * np.where(x > c2, np.exp(-(x - c2) ** 2 / (2 * s2 ** 2)), 1.0)),
    "sigmf": ([6.0, 0.2], _sig),
    "dsigmf": ([8.0, -0.5, 5.0, 0.4], lambda x, a1, c1, a2, c2: _sig(x, a1, c1) - _sig(x, a2, c2)),
    "psigmf": ([7.0, -0.4, -9.0, 0.5], lambda x, a1, c1, a2, c2: _sig(x, a1, c1) * _sig(x, a2, c2)),
    "smf": ([-0.6, 0.5], None),
    "zmf": ([-0.5, 0.6], None),
    "pimf": ([-0.7, -0.2, 0.1, 0.8], None),
}


def fis_text(kind: str, params: list[float], methods: str = "") -> str:
    text = (HELDOUT.parent / "constructs.fis").read_text()
    text = text.replace("MF2='mid':'gaussmf',[0.3 0]", f"MF2='mid':'{kind}',[{' '.join(map(str, params))}]")
    text = text.replace("MF2='zero':'gaussmf',[0.5 0]", f"MF2='zero':'{kind}',[{' '.join(map(str, params))}]")
    for old_new in methods.split(";"):
        if old_new:
            old, new = old_new.split("->")
            text = text.replace(old, new)
    return text


def imported(text: str, name: str = "t.fis", **opts):
    yaml_text, fs = interop.import_text(text, "fis", name, ImportOptions(**opts))
    return model.loads_system(yaml_text, name), yaml_text, fs


@pytest.mark.parametrize("kind", sorted(MATLAB_MFS))
def test_fis_membership_functions_are_matlabs(kind):
    """The importer reorders MATLAB's parameters: the imported term is MATLAB's function."""
    params, formula = MATLAB_MFS[kind]
    s, _, _ = imported(fis_text(kind, params))
    c = s.controllers["constructs"]
    term = c.output("u").term("mid")
    x = np.linspace(c.output("u").universe.min, c.output("u").universe.max, 401)
    got = reference.membership(term.mf, x)
    if formula is not None:
        assert np.max(np.abs(got - formula(x, *params))) <= 1e-12
    assert_evaluator_matches_skfuzzy(c)
    # and back: export writes MATLAB's order again
    out = interop.export_controller(s, None, "fis")
    assert f"MF2='mid':'{kind}',[{' '.join(fis.compact_num(p) for p in params)}]" in out


@pytest.mark.parametrize("methods, ops", [
    ("AndMethod='min'->AndMethod='prod'", {"and_": "prod"}),
    ("OrMethod='max'->OrMethod='probor'", {"or_": "probor"}),
    ("AndMethod='min'->AndMethod='prod';OrMethod='max'->OrMethod='probor'", {"and_": "prod", "or_": "probor"}),
])
def test_fis_operators_import_and_export(methods, ops):
    s, yaml_text, _ = imported(fis_text("gaussmf", [0.3, 0], methods))
    c = s.controllers["constructs"]
    assert c.operators == model.Operators(**ops)
    assert_evaluator_matches_skfuzzy(c)
    out = interop.export_controller(s, None, "fis")
    for m in methods.split(";"):
        assert m.split("->")[1] in out


@pytest.mark.parametrize("methods, words", [
    ("ImpMethod='min'->ImpMethod='prod'", "cuts every consequent with min"),
    ("AggMethod='max'->AggMethod='sum'", "MATLAB adds the implied sets of all rules"),
])
def test_fis_methods_scikit_fuzzy_cannot_express_are_refused(methods, words):
    with pytest.raises(FuzzygenError) as exc:
        imported(fis_text("gaussmf", [0.3, 0], methods))
    assert words in str(exc.value) and str(exc.value).startswith("t.fis:")


def test_fis_export_refuses_an_accumulation_matlab_reads_differently():
    s = model.loads_system(controller_yaml(operators="operators: {accumulation: sum}"), "probe.yaml")
    with pytest.raises(FuzzygenError, match="cannot be written to a .fis"):
        interop.export_controller(s, None, "fis")


def test_points_put_every_breakpoint_on_a_sample():
    text = fis_text("gaussmf", [0.3, 0]).replace("MF3='pos':'trapmf',[0 0.6 1 1]", "MF3='pos':'trapmf',[0 0.123 1 1]")
    s, yaml_text, _ = imported(text)
    c = s.controllers["constructs"]
    assert c.rate.universe.points == 2001     # 0.123 is 0.5615 of [-1, 1]: 2000 cells (1123)
    assert c.error.universe.points == 201                 # -1.2 on [-2, 2]: already on 200 cells
    x = np.linspace(-1, 1, c.rate.universe.points)
    assert np.min(np.abs(x - 0.123)) <= 1e-12
    assert "rate 2001" in yaml_text
    # export keeps the points, the importer reads them back
    again, _, _ = imported(interop.export_controller(s, None, "fis"))
    assert again.controllers["constructs"].rate.universe.points == 2001
    # --points still wins
    s2, _, _ = imported(text, points=101)
    assert s2.controllers["constructs"].rate.universe.points == 101


def test_heldout_quirks_fis_imports_with_a_warning_per_repair():
    path = HELDOUT / "quirks.fis"
    yaml_text, fs = interop.import_file(path)
    msgs = [str(w) for w in fs.warnings]
    want = [
        (2, "system name 'pemanas air' is not a C identifier; imported as 'pemanas_air'"),
        (7, "NumRules=10 but [Rules] has 12 rule line(s); all 12 are imported"),
        (15, "variable name 'suhu air' is not a C identifier; imported as 'suhu_air'"),
        (16, "-1.11022302462516e-16 is 0 up to float noise"),
        (18, "-1.11022302462516e-16 is 0 up to float noise"),
        (19, "term 'rata-rata' of 'suhu_air' is not a C identifier; imported as 'rata_rata'"),
        (20, "10.0000000000001 is 10 up to float noise"),
        (31, "variable name 'very hot' is not a C identifier; imported as 'very_hot'"),
    ]
    for line, words in want:
        assert any(m.startswith(f"{path}:{line}: error: ") and words in m for m in msgs), (line, words, msgs)
    assert len(msgs) == len(want)
    c = model.loads_system(yaml_text, "quirks.yaml").controllers["pemanas_air"]
    assert c.rate.term("tetap").mf.params == (0.0, 0.0, 0.0)          # the singleton
    assert c.error.universe.min == 0.0 and c.operators == model.Operators("prod", "probor")
    assert c.output("very_hot").default == 50.0                       # MATLAB: the middle
    assert len(c.rules) == 12
    assert_evaluator_matches_skfuzzy(c)


def run_cli(*args, cwd=None):
    return conftest.run_cli(*args, cwd=cwd or ROOT)


def test_heldout_quirks_fis_through_the_cli(tmp_path):
    y = tmp_path / "quirks.yaml"
    p = run_cli("import", str(HELDOUT / "quirks.fis"), "-o", str(y))
    assert p.returncode == 0 and p.stderr.count(": warning: ") == 8, p.stderr
    p = run_cli("generate", str(y), "-o", str(tmp_path / "gen"))
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert (tmp_path / "gen" / "pemanas_air_tables.c").exists()


@pytest.mark.parametrize("name, n", [("washer4.fis", 4), ("tipper3.fis", 3)])
def test_heldout_fis_with_more_inputs_imports(name, n, tmp_path):
    y = tmp_path / "out.yaml"
    p = run_cli("import", str(HELDOUT / name), "-o", str(y))
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert model.load_system(y).controllers[name.split("4")[0].split("3")[0]].dims == n


# ------------------------------------------------------------------------------------------
# No traceback where no rule fires: generate, report, plot
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("with_default", [False, True])
def test_commands_where_no_rule_fires(tmp_path, with_default):
    text = hole_yaml(default="default: 0.5" if with_default else "")
    f = tmp_path / "hole.yaml"
    f.write_text(text)
    p = run_cli("generate", str(f), "-o", str(tmp_path / "gen"))
    assert "Traceback" not in p.stderr
    if with_default:
        assert p.returncode == 0, p.stderr
        assert f"{f}:" in p.stderr and "warning: controllers.c.outputs.u.default: no rule fires at" in p.stderr
        assert "the table holds the default 0.5 there" in p.stderr
    else:
        assert p.returncode == 1 and f"\n{f}:24: error: controllers.c.outputs.u: " in p.stderr
        assert "no rule fires for output 'u'" in p.stderr and not (tmp_path / "gen").exists()
    p = run_cli("plot", str(f), "-o", str(tmp_path / "plots"))
    assert "Traceback" not in p.stderr and p.returncode == (0 if with_default else 1), p.stderr


# ------------------------------------------------------------------------------------------
# Units: µs only for outputs that drive a thruster
# ------------------------------------------------------------------------------------------

def test_errors_in_percent_of_range_without_thrusters(tmp_path):
    from fuzzygen import meshgen, tables

    s = model.loads_system(controller_yaml(roles=False, period=False), str(tmp_path / "probe.yaml"))
    (rep,) = tables.tabulate(s)
    (surf,) = rep.surfaces
    assert not surf.thrusters
    assert surf.describe(0.02) == "0.02 (1 % of range)"
    files = __import__("fuzzygen.codegen", fromlist=["render"]).render(s, [rep])
    header = files["probe_tables.h"]
    assert "% of range" in header and " us)" not in header and "PERIOD_S" not in header
    c = s.controllers["c"]
    assert meshgen.resolve_tolerance(s, c, c.output("u"), None, None) == pytest.approx(0.002)  # 0.1 % of 2
    with pytest.raises(FuzzygenError, match="needs outputs that drive thrusters"):
        meshgen.resolve_tolerance(s, c, c.output("u"), 1.0, None)


def test_shipped_controller_keeps_its_us(system):
    from fuzzygen import sampling

    for c in system.controllers.values():
        for o in c.outputs:
            assert sampling.drives_thrusters(system, o)


def test_tolerance_in_percent_of_range():
    text = controller_yaml().replace("table: {points: [17, 17], check_points: 200}",
                                     "table: {points: [17, 17], check_points: 200, scheme: mesh, tolerance: {percent: 0.5}}")
    s = model.loads_system(text, "probe.yaml")
    c = s.controllers["c"]
    from fuzzygen import sizing

    assert sizing.tolerance_of(s, c, c.output("u")) == pytest.approx(0.01)
    bad = text.replace("tolerance: {percent: 0.5}", "tolerance: {us: 1}")
    s2 = model.loads_system(bad, "probe.yaml")
    with pytest.raises(FuzzygenError, match="in us needs outputs that drive thrusters"):
        sizing.tolerance_of(s2, s2.controllers["c"], s2.controllers["c"].output("u"))
