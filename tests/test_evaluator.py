"""fuzzygen.evaluator against scikit-fuzzy's own ControlSystemSimulation.

The controllers are built as skfuzzy ControlSystems by the factories in ``FACTORIES`` (name ->
zero-argument callable). ``sample_points`` makes a point set for any system (a grid, random points,
universe samples, edges, corners and out-of-range values), ``skfuzzy_outputs`` runs scikit-fuzzy
in array mode on it, and ``max_differences`` compares. The controllers of
``firmware/controllers/openrov.yaml`` are added to ``FACTORIES`` when the model and the reference
builder can load them.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl
    from skfuzzy.control.controlsystem import CrispValueCalculator
    from skfuzzy.control.exceptions import EmptyMembershipError as SkfuzzyEmptyMembership
    from skfuzzy.defuzzify.exceptions import EmptyMembershipError as SkfuzzyDefuzzEmpty

from conftest import FIGURES
from fuzzygen.evaluator import (
    Evaluator,
    EvaluatorError,
    InputOutOfBoundsError,
    InvalidInputError,
    NoRuleFiredError,
    _InputVar,
    _LevelSearcher,
    _Searcher,
    _cumsum_rows,
)

# scikit-fuzzy 0.5 calls np.maximum(a, b, out) positionally, which numpy 2 deprecates
pytestmark = pytest.mark.filterwarnings(
    "ignore:Passing more than 2 positional arguments:DeprecationWarning")

#: Largest |evaluator - skfuzzy| accepted.
TOL = 1e-9
#: Points compared per controller.
N_POINTS = 20_500

OPENROV_YAML = Path(__file__).resolve().parents[1] / "firmware" / "controllers" / "openrov.yaml"


# ----------------------------------------------------------------------------------------
# Controllers
# ----------------------------------------------------------------------------------------

def partition(var, names, kind="trapmf"):
    """Evenly spaced triangles over the variable's universe, the outer two as shoulders
    (``trapmf`` plateaus reaching past the edge, or ``trimf`` half-triangles)."""
    x = var.universe
    lo, hi = float(x.min()), float(x.max())
    step = (hi - lo) / (len(names) - 1)
    for k, name in enumerate(names):
        c = lo + k * step
        if k == 0:
            mf = (fuzz.trapmf(x, [lo - 2 * step, lo - step, lo, lo + step]) if kind == "trapmf"
                  else fuzz.trimf(x, [lo, lo, lo + step]))
        elif k == len(names) - 1:
            mf = (fuzz.trapmf(x, [hi - step, hi, hi + step, hi + 2 * step]) if kind == "trapmf"
                  else fuzz.trimf(x, [hi - step, hi, hi]))
        else:
            mf = fuzz.trimf(x, [c - step, c, c + step])
        var[name] = mf


def table_rules(rows_var, cols_var, table, outputs):
    """Rules from a table: rows index ``rows_var`` terms, columns ``cols_var`` terms, a cell
    lists one term per output separated by '/'."""
    rules = []
    lines = [line.split() for line in table.strip().splitlines()]
    row_terms = list(rows_var.terms)
    col_terms = list(cols_var.terms)
    for i, cells in enumerate(lines):
        for j, cell in enumerate(cells):
            cons = [out[t] for out, t in zip(outputs, cell.split("/"))]
            rules.append(ctrl.Rule(rows_var[row_terms[i]] & cols_var[col_terms[j]], cons))
    return rules


def distance_controller() -> ctrl.ControlSystem:
    """(a) 3x3 distance controller; rows de, columns e."""
    u = np.linspace(-1, 1, 201)
    e, de = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "de")
    thrust = ctrl.Consequent(u, "T")
    partition(e, ["N", "Z", "P"])
    partition(de, ["N", "Z", "P"])
    partition(thrust, ["R", "NM", "F"])
    table = """
        R   R   NM
        R   NM  F
        NM  F   F
    """
    return ctrl.ControlSystem(table_rules(de, e, table, [thrust]))


def orientation_controller() -> ctrl.ControlSystem:
    """(b) 5x5 orientation controller with two outputs; rows de, columns e, cells RM/LM."""
    u = np.linspace(-1, 1, 201)
    e, de = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "de")
    rm, lm = ctrl.Consequent(u, "RM"), ctrl.Consequent(u, "LM")
    names = ["VN", "N", "Z", "P", "VP"]
    partition(e, names)
    partition(de, names)
    for out in (rm, lm):
        partition(out, ["R", "SR", "NM", "SF", "F"])
    table = """
        R/F    R/F    SR/SF  SR/SF  NM/NM
        R/F    SR/SF  SF/SF  NM/NM  SR/SR
        SR/SF  SR/SF  NM/NM  SF/SR  SF/SR
        SR/SF  NM/NM  SF/SR  SF/SR  F/R
        NM/NM  SF/SR  SF/SR  F/R    F/R
    """
    return ctrl.ControlSystem(table_rules(de, e, table, [rm, lm]))


def logic_controller() -> ctrl.ControlSystem:
    """(c) gaussmf terms, OR, NOT, weighted consequents, non-uniform universes.

    ``power`` has Gaussian terms on a non-uniform universe (general path); ``valve`` has
    triangles on a non-uniform universe (fast path, driven by arbitrary cut combinations).
    """
    s = np.linspace(-1, 1, 161)
    temp = ctrl.Antecedent(np.sign(s) * np.abs(s) ** 1.5, "temp")        # dense near 0
    rate = ctrl.Antecedent(np.linspace(-2, 2, 201), "rate")
    p = np.linspace(0, 1, 151)
    power = ctrl.Consequent(-1 + 2 * p ** 1.3, "power")                 # denser at -1
    valve = ctrl.Consequent(np.concatenate([np.linspace(0, 4, 41)[:-1],
                                            np.linspace(4, 10, 121)]), "valve")
    for k, name in enumerate(["NN", "N", "Z", "P", "PP"]):
        temp[name] = fuzz.gaussmf(temp.universe, -1 + 0.5 * k, 0.22)
    rate["N"] = fuzz.gaussmf(rate.universe, -1.5, 0.6)
    rate["Z"] = fuzz.gaussmf(rate.universe, 0.0, 0.5)
    rate["P"] = fuzz.trapmf(rate.universe, [0.2, 1.0, 2.0, 3.0])
    for k, name in enumerate(["VL", "L", "M", "H", "VH"]):
        power[name] = fuzz.gaussmf(power.universe, -1 + 0.5 * k, 0.18 + 0.03 * k)
    valve["closed"] = fuzz.trapmf(valve.universe, [-1, 0, 1, 3])
    valve["half"] = fuzz.trimf(valve.universe, [1, 3, 6])
    valve["open"] = fuzz.trimf(valve.universe, [3, 6, 8])
    valve["full"] = fuzz.trapmf(valve.universe, [6, 8, 10, 11])
    rules = [
        ctrl.Rule(temp["NN"] | rate["N"], (power["VL"], valve["full"])),
        ctrl.Rule(temp["N"] & ~rate["P"], (power["L"] % 0.7, valve["open"])),
        ctrl.Rule(~temp["Z"] & rate["Z"], (power["M"], valve["half"] % 0.5)),
        ctrl.Rule(temp["Z"], power["M"]),
        ctrl.Rule((temp["P"] | temp["PP"]) & rate["P"], (power["H"], valve["closed"])),
        ctrl.Rule(temp["PP"] & ~(rate["N"] | rate["Z"]), power["VH"] % 0.9),
        ctrl.Rule(~temp["NN"] & ~temp["PP"], valve["half"] % 0.8),
        ctrl.Rule(temp["P"] | (rate["P"] & ~temp["N"]), valve["open"] % 0.6),
    ]
    return ctrl.ControlSystem(rules)


def methods_controller() -> ctrl.ControlSystem:
    """Every defuzzification method on the same rule base (triangles and Gaussians)."""
    u = np.linspace(-1, 1, 101)
    a, b = ctrl.Antecedent(u, "a"), ctrl.Antecedent(np.linspace(-1, 1, 61) ** 3, "b")
    partition(a, ["N", "Z", "P"], kind="trimf")
    partition(b, ["N", "Z", "P"])
    outs = []
    for method in ("bisector", "mom", "som", "lom"):
        tri = ctrl.Consequent(np.linspace(0, 1, 121), f"tri_{method}", defuzzify_method=method)
        partition(tri, ["lo", "mid", "hi"], kind="trimf")
        gau = ctrl.Consequent(np.linspace(0, 1, 81) ** 1.4, f"gau_{method}",
                              defuzzify_method=method)
        for k, name in enumerate(["lo", "mid", "hi"]):
            gau[name] = fuzz.gaussmf(gau.universe, 0.5 * k, 0.2)
        outs += [tri, gau]
    table = """
        lo   lo   mid
        lo   mid  hi
        mid  hi   hi
    """
    rules = []
    for i, row in enumerate(table.strip().splitlines()):
        for j, cell in enumerate(row.split()):
            rules.append(ctrl.Rule(b[list(b.terms)[i]] & a[list(a.terms)[j]],
                                   [o[cell] for o in outs]))
    return ctrl.ControlSystem(rules)


FACTORIES = {
    "distance": distance_controller,
    "orientation": orientation_controller,
    "logic": logic_controller,
}


def _openrov_factories() -> dict:
    """The controllers of openrov.yaml, if the model loader and reference builder work."""
    try:
        from fuzzygen.model import load_system
        from fuzzygen.reference import build
        system = load_system(OPENROV_YAML)
        factories = {f"openrov.{name}": (lambda c=c: build(c))
                     for name, c in system.controllers.items()}
        for f in factories.values():
            f()
    except Exception:           # not available (yet): the other controllers still run
        return {}
    return factories


FACTORIES.update(_openrov_factories())


# ----------------------------------------------------------------------------------------
# Points and references
# ----------------------------------------------------------------------------------------

def sample_points(system: ctrl.ControlSystem, n: int = N_POINTS, seed: int = 0) -> dict:
    """About ``n`` input points for ``system``: a grid and random points reaching 30% past the
    universes, exact universe samples, and, per input, edge values (the bounds, their float
    neighbours, +-inf, huge values, term peaks) combined with each other (corners) and with
    ordinary values."""
    rng = np.random.default_rng(seed)
    names = [a.label for a in system.antecedents]
    unis = {a.label: np.asarray(a.universe, dtype=float) for a in system.antecedents}
    k = len(names)

    def specials(x):
        lo, hi = x.min(), x.max()
        w = hi - lo
        vals = [lo, hi, 0.5 * (lo + hi), np.nextafter(lo, -np.inf), np.nextafter(lo, np.inf),
                np.nextafter(hi, -np.inf), np.nextafter(hi, np.inf), lo - 1e-9 * w,
                hi + 1e-9 * w, lo - 0.2 * w, hi + 0.2 * w, -1e6, 1e6, -np.inf, np.inf]
        vals += list(x[np.linspace(0, x.size - 1, 17).astype(int)])
        vals += list(rng.uniform(lo, hi, 6))
        return np.unique(np.array(vals))

    cols = {name: [] for name in names}
    # edges and corners
    sp = [specials(unis[name]) for name in names]
    if k <= 2:
        for combo in itertools.product(*sp):
            for name, v in zip(names, combo):
                cols[name].append(v)
    else:
        for _ in range(2000):
            for name, s in zip(names, sp):
                cols[name].append(rng.choice(s))
    used = len(cols[names[0]])
    # grid
    g = max(2, int(round((0.35 * n) ** (1 / k))))
    axes = []
    for name in names:
        x = unis[name]
        w = x.max() - x.min()
        axes.append(np.linspace(x.min() - 0.15 * w, x.max() + 0.15 * w, g))
    for combo in itertools.product(*axes):
        for name, v in zip(names, combo):
            cols[name].append(v)
    used = len(cols[names[0]])
    # exact universe samples
    n_samples = n // 5
    for name in names:
        cols[name].extend(rng.choice(unis[name], n_samples))
    used += n_samples
    # random, mostly inside
    rest = max(n - used, 0)
    for name in names:
        x = unis[name]
        w = x.max() - x.min()
        cols[name].extend(rng.uniform(x.min() - 0.3 * w, x.max() + 0.3 * w, rest))
    return {name: np.array(cols[name], dtype=float) for name in names}


def skfuzzy_outputs(system: ctrl.ControlSystem, points: dict, clip_to_bounds: bool = True,
                    batch: int = 50_000) -> dict:
    """scikit-fuzzy's array-mode results at ``points``."""
    size = next(iter(points.values())).size
    out = {}
    for start in range(0, size, batch):
        sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=clip_to_bounds)
        for name, v in points.items():
            sim.input[name] = v[start:start + batch]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sim.compute()
        for name, v in sim.output.items():
            out.setdefault(name, []).append(np.asarray(v, dtype=float))
    return {name: np.concatenate(v) for name, v in out.items()}


def max_differences(got: dict, want: dict) -> dict:
    assert set(got) == set(want)
    for name in want:
        assert got[name].shape == want[name].shape
        assert np.all(np.isfinite(got[name])), name
    return {name: float(np.max(np.abs(got[name] - want[name]))) for name in want}


_REFERENCE_CACHE: dict = {}


def reference(name: str):
    """(system, points, skfuzzy outputs) for a factory, computed once per test session."""
    if name not in _REFERENCE_CACHE:
        system = FACTORIES[name]()
        points = sample_points(system)
        _REFERENCE_CACHE[name] = (system, points, skfuzzy_outputs(system, points))
    return _REFERENCE_CACHE[name]


# ----------------------------------------------------------------------------------------
# Agreement with scikit-fuzzy
# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(FACTORIES))
@pytest.mark.slow
def test_matches_skfuzzy(name):
    system, points, want = reference(name)
    ev = Evaluator.from_control_system(system)
    got = ev.evaluate(points)
    diff = max_differences(got, want)
    n = next(iter(points.values())).size
    line = (f"evaluator {name}: {n} points, max |evaluator - skfuzzy| = "
            + ", ".join(f"{k} {v:.3g}" for k, v in diff.items()))
    print("\n" + line)
    FIGURES.append(line)
    assert n >= 20_000
    assert max(diff.values()) <= TOL


@pytest.mark.parametrize("name", list(FACTORIES))
@pytest.mark.slow
def test_general_path_matches_skfuzzy(name):
    """With the fast centroid path off, the results follow skfuzzy operation by operation."""
    system, points, want = reference(name)
    ev = Evaluator.from_control_system(system, fast=False)
    got = ev.evaluate(points, chunk=2048)
    diff = max_differences(got, want)
    same = {k: float(np.mean(got[k] == want[k])) for k in want}
    line = (f"evaluator {name}, general path: max |diff| = "
            + ", ".join(f"{k} {v:.3g}" for k, v in diff.items())
            + "; bit-identical to skfuzzy: " + ", ".join(f"{k} {v:.2%}" for k, v in same.items()))
    print("\n" + line)
    FIGURES.append(line)
    assert max(diff.values()) <= TOL


def test_fast_path_is_used_for_partitions():
    ev = Evaluator.from_control_system(orientation_controller())
    assert all(o.chain is not None for o in ev._outputs)
    ev = Evaluator.from_control_system(logic_controller())
    kinds = {o.name: o.chain is not None for o in ev._outputs}
    assert kinds == {"power": False, "valve": True}


def test_defuzzification_methods():
    system = methods_controller()
    points = sample_points(system, n=6000, seed=1)
    want = skfuzzy_outputs(system, points)
    got = Evaluator.from_control_system(system).evaluate(points)
    diff = max_differences(got, want)
    line = ("evaluator methods (6000 points): max |diff| = "
            + ", ".join(f"{k} {v:.3g}" for k, v in diff.items()))
    print("\n" + line)
    FIGURES.append(line)
    assert max(diff.values()) <= TOL


def _skfuzzy_defuzz_at_cuts(var: ctrl.Consequent, system: ctrl.ControlSystem,
                            cuts: np.ndarray, labels) -> np.ndarray:
    """skfuzzy's own CrispValueCalculator, fed the given cut level of every term."""
    out = np.empty(cuts.shape[1])
    sim = ctrl.ControlSystemSimulation(system)
    for p in range(cuts.shape[1]):
        for t, label in enumerate(labels):
            var.terms[label].membership_value[sim] = float(cuts[t, p])
        out[p] = CrispValueCalculator(var, sim).defuzz()
    return out


def _arbitrary_cuts(rng, out, P: int, levels, ties: bool = False) -> np.ndarray:
    """Cut vectors no two-input AND rule base produces, for ``out``'s used terms: half of them
    drawn from its sampled membership values and ``levels``, half uniform; 30 % of the points
    with about half their terms at 0; with ``ties`` 20 % with the first two terms equal; points
    that fire nothing dropped."""
    L = len(out.labels)
    pool = np.concatenate([np.unique(out.m), levels])
    cuts = np.where(rng.uniform(size=(L, P)) < 0.5, rng.choice(pool, (L, P)), rng.uniform(0, 1, (L, P)))
    cuts[:, rng.uniform(size=P) < 0.3] *= rng.uniform(size=(L, 1)) < 0.5
    if ties:
        tie = rng.uniform(size=P) < 0.2
        cuts[1, tie] = cuts[0, tie]
    return cuts[:, ~out.empty(cuts)]


def crowded_output_system() -> ctrl.ControlSystem:
    """A partition on a coarse universe with a term one sample wide: three cut crossings can
    fall into one universe segment."""
    u = np.arange(0, 11, dtype=float)
    a = ctrl.Antecedent(u, "a")
    partition(a, ["lo", "hi"], kind="trimf")
    y = ctrl.Consequent(u, "y")
    y["A"] = fuzz.trimf(u, [-1, 0, 2])
    y["B"] = fuzz.trimf(u, [0, 2, 5])
    y["C"] = fuzz.trimf(u, [3.5, 4, 4.5])
    y["D"] = fuzz.trimf(u, [4, 6, 8])
    y["E"] = fuzz.trapmf(u, [6, 8, 10, 12])
    rules = [ctrl.Rule(a["lo"], (y["A"], y["B"], y["C"])), ctrl.Rule(a["hi"], (y["D"], y["E"]))]
    return ctrl.ControlSystem(rules)


@pytest.mark.parametrize("factory, output", [(orientation_controller, "RM"),
                                             (logic_controller, "valve"),
                                             (crowded_output_system, "y")])
def test_centroid_fast_path_on_arbitrary_cuts(factory, output):
    """Cut vectors no two-input AND rule base produces: several terms at once, cuts equal to
    sampled membership values, exact 0 and 1, tiny and above-1 (weighted) levels."""
    rng = np.random.default_rng(7)
    system = factory()
    var = next(c for c in system.consequents if c.label == output)
    ev = Evaluator.from_control_system(system)
    out = next(o for o in ev._outputs if o.name == output)
    assert out.chain is not None
    labels = out.labels
    cuts = _arbitrary_cuts(rng, out, 2500, [0.0, 1.0, 0.5, 1e-12, 1 - 1e-12, 1.2])
    want = _skfuzzy_defuzz_at_cuts(var, system, cuts, labels)
    fast = out.defuzz(cuts)
    general = out.defuzz(cuts, force_general=True)
    d_fast, d_gen = np.max(np.abs(fast - want)), np.max(np.abs(general - want))
    line = (f"evaluator arbitrary cuts on {output}: {cuts.shape[1]} points, max |fast - skfuzzy| "
            f"= {d_fast:.3g}, max |general - skfuzzy| = {d_gen:.3g}")
    print("\n" + line)
    FIGURES.append(line)
    assert d_fast <= TOL and d_gen <= TOL


# ----------------------------------------------------------------------------------------
# Behaviour at the edges of what scikit-fuzzy does
# ----------------------------------------------------------------------------------------

def sparse_controller() -> ctrl.ControlSystem:
    """Rules cover a <= -0.5 and a >= 0.5 only: nothing fires in between."""
    u = np.linspace(-1, 1, 101)
    a = ctrl.Antecedent(u, "a")
    a["L"] = fuzz.trimf(u, [-1, -1, -0.5])
    a["H"] = fuzz.trimf(u, [0.5, 1, 1])
    y = ctrl.Consequent(u, "y")
    partition(y, ["lo", "hi"], kind="trimf")
    return ctrl.ControlSystem([ctrl.Rule(a["L"], y["lo"]), ctrl.Rule(a["H"], y["hi"])])


def test_no_rule_fires():
    system = sparse_controller()
    values = np.array([-0.9, -0.6, 0.25, 0.0, 0.7])
    # scikit-fuzzy: array mode raises, scalar mode leaves the output out
    sim = ctrl.ControlSystemSimulation(system)
    sim.input["a"] = values
    with pytest.raises(SkfuzzyDefuzzEmpty):
        sim.compute()
    sim = ctrl.ControlSystemSimulation(system)
    sim.input["a"] = 0.25
    sim.compute()
    assert "y" not in sim.output

    ev = Evaluator.from_control_system(system)
    with pytest.raises(NoRuleFiredError) as info:
        ev.evaluate({"a": values})
    err = info.value
    assert isinstance(err, ValueError) and isinstance(err, SkfuzzyEmptyMembership)
    assert err.output == "y" and err.index == 2 and err.point == {"a": 0.25} and err.count == 2
    assert "a=0.25" in str(err) and "'y'" in str(err)

    got = ev.evaluate({"a": values}, on_empty="nan")["y"]
    fired = np.array([True, True, False, False, True])
    assert np.all(np.isnan(got[~fired]))
    want = skfuzzy_outputs(system, {"a": values[fired]})["y"]
    assert np.max(np.abs(got[fired] - want)) <= TOL


@pytest.mark.parametrize("method", ["centroid", "bisector", "mom", "som", "lom"])
def test_no_rule_fires_for_every_method(method):
    """scikit-fuzzy only notices for centroid and bisector (mom/som/lom return the mean/min/max
    of the universe); the evaluator raises for all."""
    system = sparse_controller()
    next(iter(system.consequents)).defuzzify_method = method
    ev = Evaluator.from_control_system(system)
    with pytest.raises(NoRuleFiredError):
        ev.evaluate({"a": np.array([0.9, 0.0])})
    assert np.isnan(ev.evaluate({"a": 0.0}, on_empty="nan")["y"])


def tipping_controller() -> ctrl.ControlSystem:
    """scikit-fuzzy's tipping example: integer universes, automf terms, OR."""
    quality = ctrl.Antecedent(np.arange(0, 11, 1), "quality")
    service = ctrl.Antecedent(np.arange(0, 11, 1), "service")
    tip = ctrl.Consequent(np.arange(0, 26, 1), "tip")
    quality.automf(3)
    service.automf(3)
    tip["low"] = fuzz.trimf(tip.universe, [0, 0, 13])
    tip["medium"] = fuzz.trimf(tip.universe, [0, 13, 25])
    tip["high"] = fuzz.trimf(tip.universe, [13, 25, 25])
    return ctrl.ControlSystem([
        ctrl.Rule(quality["poor"] | service["poor"], tip["low"]),
        ctrl.Rule(service["average"], tip["medium"]),
        ctrl.Rule(service["good"] | quality["good"], tip["high"]),
    ])


def test_integer_universes():
    system = tipping_controller()
    points = sample_points(system, n=4000, seed=2)
    want = skfuzzy_outputs(system, points)
    diff = max_differences(Evaluator.from_control_system(system).evaluate(points), want)
    assert diff["tip"] <= TOL


def test_empty_inputs():
    ev = Evaluator.from_control_system(distance_controller())
    got = ev.evaluate({"e": np.zeros((0, 3)), "de": np.zeros((0, 3))})
    assert got["T"].shape == (0, 3)


def test_no_rule_fires_names_unclipped_point():
    u = np.linspace(-1, 1, 101)
    a = ctrl.Antecedent(u, "a")
    a["Z"] = fuzz.trimf(u, [-0.5, 0, 0.5])
    y = ctrl.Consequent(u, "y")
    partition(y, ["lo", "hi"], kind="trimf")
    ev = Evaluator.from_control_system(ctrl.ControlSystem([ctrl.Rule(a["Z"], y["hi"])]))
    with pytest.raises(NoRuleFiredError, match=r"a=3\b") as info:
        ev.evaluate({"a": np.array([0.1, 3.0])})      # 3.0 is clipped to 1.0: nothing fires
    assert info.value.point == {"a": 3.0} and info.value.index == 1


def test_nan_input_is_rejected():
    ev = Evaluator.from_control_system(distance_controller())
    with pytest.raises(InvalidInputError, match=r"NaN.*'e': nan.*flat index 1"):
        ev.evaluate({"e": np.array([0.1, np.nan]), "de": np.array([0.0, 0.2])})
    assert issubclass(InvalidInputError, ValueError)


def test_without_clipping():
    system = distance_controller()
    rng = np.random.default_rng(3)
    points = {"e": rng.uniform(-1, 1, 3000), "de": rng.uniform(-1, 1, 3000)}
    points["e"][:3] = [-1.0, 1.0, 0.0]
    ev = Evaluator.from_control_system(system, clip_to_bounds=False)
    want = skfuzzy_outputs(system, points, clip_to_bounds=False)
    assert max(max_differences(ev.evaluate(points), want).values()) <= TOL

    bad = {"e": np.array([0.0, 1.5]), "de": np.array([0.0, 0.0])}
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=False)
    with pytest.raises(IndexError):
        sim.input["e"] = bad["e"]
    with pytest.raises(InputOutOfBoundsError, match=r"'e' = 1\.5.*flat index 1") as info:
        ev.evaluate(bad)
    assert isinstance(info.value, IndexError) and isinstance(info.value, ValueError)


def test_scalars_and_broadcasting():
    system = orientation_controller()
    ev = Evaluator.from_control_system(system)
    e = np.linspace(-1.2, 1.2, 7)
    got = ev.evaluate({"e": e, "de": 0.3})
    assert got["RM"].shape == (7,)
    grid = ev.evaluate({"e": e[None, :], "de": e[:, None]})
    assert grid["LM"].shape == (7, 7)
    for i, v in enumerate(e):
        sim = ctrl.ControlSystemSimulation(system)
        sim.input["e"] = float(v)
        sim.input["de"] = 0.3
        sim.compute()
        one = ev.evaluate({"e": float(v), "de": 0.3})
        assert one["RM"].shape == ()
        for k in ("RM", "LM"):
            assert abs(float(one[k]) - sim.output[k]) <= TOL
            assert abs(got[k][i] - sim.output[k]) <= TOL
            # grid[k][r, i] is de = e[r], e = e[i]
            assert abs(grid[k][2, i] - float(ev.evaluate({"e": v, "de": e[2]})[k])) <= 1e-15


def test_input_errors():
    ev = Evaluator.from_control_system(distance_controller())
    assert set(ev.input_names) == {"e", "de"} and ev.output_names == ("T",)
    with pytest.raises(InvalidInputError, match="missing"):
        ev.evaluate({"e": 0.0})
    with pytest.raises(InvalidInputError, match="unknown"):
        ev.evaluate({"e": 0.0, "de": 0.0, "x": 1.0})
    with pytest.raises(InvalidInputError, match="broadcast"):
        ev.evaluate({"e": np.zeros(3), "de": np.zeros(4)})
    with pytest.raises(ValueError, match="on_empty"):
        ev.evaluate({"e": 0.0, "de": 0.0}, on_empty="ignore")
    assert issubclass(NoRuleFiredError, EvaluatorError)


def test_unused_consequent_term_is_ignored():
    """skfuzzy's scalar mode skips terms no rule uses (its array mode fails on them)."""
    system = distance_controller()
    thrust = next(iter(system.consequents))
    thrust["extra"] = fuzz.trimf(thrust.universe, [0.2, 0.6, 1.0])
    ev = Evaluator.from_control_system(system)
    for e, de in [(-0.7, 0.1), (0.33, 0.8), (0.05, -0.45)]:
        sim = ctrl.ControlSystemSimulation(system)
        sim.input["e"], sim.input["de"] = e, de
        sim.compute()
        assert abs(float(ev.evaluate({"e": e, "de": de})["T"]) - sim.output["T"]) <= TOL


def test_intermediary_variables_are_not_supported():
    u = np.linspace(0, 1, 11)
    a, mid, out = ctrl.Antecedent(u, "a"), ctrl.Consequent(u, "mid"), ctrl.Consequent(u, "out")
    for v in (a, mid, out):
        partition(v, ["lo", "hi"], kind="trimf")
    system = ctrl.ControlSystem([ctrl.Rule(a["lo"], mid["hi"]), ctrl.Rule(mid["hi"], out["lo"])])
    with pytest.raises(NotImplementedError, match="intermediary"):
        Evaluator.from_control_system(system)


def test_chunk_sizes_agree():
    # the system and points of reference("orientation"); its scikit-fuzzy outputs are not used
    # here, so they are not computed for this test alone
    if "orientation" in _REFERENCE_CACHE:
        system, points, _ = reference("orientation")
    else:
        system = FACTORIES["orientation"]()
        points = sample_points(system)
    ev = Evaluator.from_control_system(system)
    small = {k: v[:3000] for k, v in points.items()}
    one = ev.evaluate({k: v[:200] for k, v in small.items()}, chunk=1)
    odd = ev.evaluate(small, chunk=7)
    big = ev.evaluate(small, chunk=100_000)
    for k in ev.output_names:
        np.testing.assert_allclose(one[k], big[k][:200], rtol=0, atol=1e-15)
        np.testing.assert_allclose(odd[k], big[k], rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------------------
# Building blocks
# ----------------------------------------------------------------------------------------

def test_searcher_matches_searchsorted():
    rng = np.random.default_rng(5)
    arrays = [np.linspace(0, 1, 201), np.sort(rng.uniform(size=50)), np.r_[0, 0, 0, 0.5, 1, 1],
              np.ones(30), np.r_[0.3], np.exp(-np.linspace(-3, 0, 100) ** 2),
              np.sort(rng.uniform(size=9) ** 8)]
    for group in (arrays[:5], arrays):           # stepping and binary-search variants
        s = _Searcher(group)
        for k, v in enumerate(group):
            q = np.concatenate([rng.uniform(-0.2, 1.2, 5000), v, np.nextafter(v, 2),
                                np.nextafter(v, -2), [np.inf, -np.inf, 0.0, 1.0, -0.0]])
            for side in ("left", "right"):
                assert np.array_equal(s.search1(k, q, side), np.searchsorted(v, q, side))


def test_cumsum_rows_is_bit_identical_to_cumsum():
    rng = np.random.default_rng(7)
    for shape in ((4096, 16), (513, 13), (7, 1), (0, 5), (3, 2)):
        # magnitudes spread over many binades, so another summation order would show
        a = rng.uniform(size=shape) * 10.0 ** rng.integers(-12, 3, size=shape)
        want = np.cumsum(a, axis=1)
        got = _cumsum_rows(a.copy())
        assert np.array_equal(got, want)
        assert got.view(np.uint64).tolist() == want.view(np.uint64).tolist()


def test_level_searcher_matches_searchsorted():
    rng = np.random.default_rng(6)
    linear = [np.linspace(0, 1, 51), np.linspace(0, 1, 101)[1:], np.ones(20), np.r_[0.0, 0.5, 1.0]]
    clustered = linear + [np.sort(rng.uniform(size=40) ** 6), np.r_[0.3, 0.3 + 1e-15, 0.9]]
    for group in (linear, clustered):            # stepping and binary-search variants
        s = _LevelSearcher(group)
        for k, v in enumerate(group):
            q = np.concatenate([rng.uniform(0, 1.3, 5000), v, np.nextafter(v, 2),
                                np.maximum(np.nextafter(v, -2), 0), [0.0, 1.0, 7.5]])
            q = q[None, :]
            for side in ("left", "right"):
                got = s.search(np.array([k]), s.buckets(q), q, side)[0]
                assert np.array_equal(got, np.searchsorted(v, q[0], side))
    assert _LevelSearcher(linear).span <= 4 < _LevelSearcher(clustered).span


def test_membership_is_bit_identical_to_np_interp():
    rng = np.random.default_rng(11)
    for universe in (np.linspace(-1, 1, 201), np.sort(rng.uniform(-3, 5, 77)),
                     np.arange(0, 11)):
        a = ctrl.Antecedent(universe, "a")
        a["t"] = rng.uniform(0, 1, universe.size)
        var = _InputVar(a)
        x = var.x
        v = np.concatenate([rng.uniform(x[0], x[-1], 20000), x, np.nextafter(x, np.inf),
                            np.nextafter(x, -np.inf)])
        v = np.clip(v, x[0], x[-1])
        got = var.membership("t", v, var.segment(v), None, v == x[-1])
        assert np.array_equal(got, np.interp(v, universe, a["t"].mf, left=0.0, right=0.0))


def gaussian_centroid_system() -> ctrl.ControlSystem:
    """Gaussian output terms (every term overlaps every other: no chain) on a non-uniform
    universe, with centroid."""
    u = np.linspace(-1, 1, 41)
    a = ctrl.Antecedent(u, "a")
    partition(a, ["lo", "mid", "hi"], kind="trimf")
    y = ctrl.Consequent(np.linspace(0, 1, 97) ** 1.3, "y")
    for k, name in enumerate(["lo", "mid", "hi"]):
        y[name] = fuzz.gaussmf(y.universe, 0.5 * k, 0.18)
    return ctrl.ControlSystem([ctrl.Rule(a[t], y[t]) for t in ("lo", "mid", "hi")])


def crowded_bisector_system() -> ctrl.ControlSystem:
    """The crowded output (three cut crossings can share a universe segment) by bisector."""
    system = crowded_output_system()
    for c in system.consequents:
        c.defuzzify_method = "bisector"
    return system


def gappy_bisector_system() -> ctrl.ControlSystem:
    """Output terms with gaps between them on a coarse universe: the half-area point often lies
    in a piece right after a segment with no membership (skfuzzy then counts no area before)."""
    u = np.linspace(0, 10, 41)
    a = ctrl.Antecedent(u, "a")
    a["lo"], a["hi"] = fuzz.trimf(u, [0, 0, 10]), fuzz.trimf(u, [0, 10, 10])
    y = ctrl.Consequent(np.linspace(0, 10, 21), "y", defuzzify_method="bisector")
    y["A"] = fuzz.trimf(y.universe, [0, 1, 2])
    y["D"] = fuzz.trimf(y.universe, [2.2, 2.6, 3.1])
    y["B"] = fuzz.trimf(y.universe, [4, 5, 6])
    y["C"] = fuzz.trapmf(y.universe, [7, 8, 9, 10])
    return ctrl.ControlSystem([ctrl.Rule(a["lo"], (y["A"], y["D"])), ctrl.Rule(a["hi"], (y["B"], y["C"]))])


@pytest.mark.parametrize("factory", [methods_controller, gaussian_centroid_system, crowded_bisector_system,
                                     gappy_bisector_system])
def test_segment_path_on_arbitrary_cuts(factory):
    """The segment path (outputs that are not a chain, every method) against skfuzzy's own
    CrispValueCalculator on cut vectors no rule base produces (exact 0 and 1, sampled membership
    values, several terms at once), and against the operation-by-operation general path."""
    rng = np.random.default_rng(11)
    system = factory()
    ev = Evaluator.from_control_system(system)
    lines = []
    for out in ev._outputs:
        # the chains among them (triangles with mom / som / lom) take the maxima path by
        # default: the segment path is called directly for every output here
        assert out.chain is None or out.method in ("mom", "som", "lom")
        var = next(c for c in system.consequents if c.label == out.name)
        cuts = _arbitrary_cuts(rng, out, 1500, [0.0, 1.0, 0.5, 1e-12, 1 - 1e-12])
        want = _skfuzzy_defuzz_at_cuts(var, system, cuts, out.labels)
        seg = np.concatenate([out._segmented(cuts[:, s:s + 512]) for s in range(0, cuts.shape[1], 512)])
        gen = out.defuzz(cuts, force_general=True)
        if out.method == "bisector":
            # the half-area segment holds extra points for part of them (resolved per piece)
            F, Z, fin = out._knots(cuts)
            assert np.isfinite(Z).any()
        d_seg, d_gen = float(np.max(np.abs(seg - want))), float(np.max(np.abs(gen - want)))
        lines.append(f"{out.name} {d_seg:.2g}")
        assert d_seg <= TOL and d_gen <= TOL, out.name
    line = f"evaluator segment path, arbitrary cuts on {factory.__name__}: max |segment - skfuzzy| = " + ", ".join(lines)
    print("\n" + line)
    FIGURES.append(line)


def _with_method(factory, method):
    system = factory()
    for c in system.consequents:
        c.defuzzify_method = method
    return system


@pytest.mark.parametrize("factory, method", [(methods_controller, None)]
                         + [(crowded_output_system, m) for m in ("mom", "som", "lom")]
                         + [(orientation_controller, m) for m in ("mom", "som", "lom")])
def test_maxima_path_on_arbitrary_cuts(factory, method):
    """mom / som / lom of a chain of terms (the maxima path: level searches and prefix sums,
    no membership on the universe) against skfuzzy's own CrispValueCalculator on cut vectors no
    rule base produces: ties between terms, cuts equal to sampled membership values (plateaus
    that start on a universe point), exact 0 and 1, levels above 1; and against the general
    path."""
    rng = np.random.default_rng(13)
    system = factory() if method is None else _with_method(factory, method)
    ev = Evaluator.from_control_system(system)
    outs = [o for o in ev._outputs if o.method in ("mom", "som", "lom") and o.chain is not None]
    assert outs
    lines = []
    for out in outs:
        var = next(c for c in system.consequents if c.label == out.name)
        cuts = _arbitrary_cuts(rng, out, 1500, [0.0, 1.0, 0.5, 1e-12, 1 - 1e-12, 1.2], ties=True)
        want = _skfuzzy_defuzz_at_cuts(var, system, cuts, out.labels)
        fast = out.defuzz(cuts)
        gen = out.defuzz(cuts, force_general=True)
        d_fast, d_gen = float(np.max(np.abs(fast - want))), float(np.max(np.abs(gen - want)))
        lines.append(f"{out.name} ({out.method}) {d_fast:.2g}")
        assert d_fast <= TOL and d_gen <= TOL, out.name
    line = f"evaluator maxima path, arbitrary cuts on {factory.__name__}: max |fast - skfuzzy| = " + ", ".join(lines)
    print("\n" + line)
    FIGURES.append(line)


@pytest.mark.parametrize("factory", [crowded_bisector_system, gappy_bisector_system])
def test_bisector_segment_path_on_ties(factory):
    """Bisector on cut vectors made of exact zeros and sampled membership values (symmetric humps
    whose half-area point falls on a gap of zero membership, ends equal but for rounding):
    where skfuzzy's answer jumps with the rounding of its cumulative sums, the segment path must
    leave the point to the general path (bit-identical to skfuzzy, tests above): the two agree
    on every point, NaN where skfuzzy gives NaN."""
    rng = np.random.default_rng(21)
    system = factory()
    (out,) = Evaluator.from_control_system(system)._outputs
    L, P = len(out.labels), 20000
    pool = np.concatenate([np.unique(out.m), [0.0] * 6, [1.0, 0.5]])
    cuts = np.where(rng.uniform(size=(L, P)) < 0.7, rng.choice(pool, (L, P)), rng.uniform(0, 1, (L, P)))
    cuts = cuts[:, ~out.empty(cuts)]
    with np.errstate(invalid="ignore"):
        seg = np.concatenate([out._segmented(cuts[:, s:s + 512]) for s in range(0, cuts.shape[1], 512)])
        gen = out.defuzz(cuts, force_general=True)
    assert np.array_equal(np.isnan(seg), np.isnan(gen))
    ok = ~np.isnan(gen)
    assert np.max(np.abs(seg[ok] - gen[ok])) <= TOL


# ----------------------------------------------------------------------------------------
# Segment path internals: firing terms only, memberships at crossings, bisector ties
# ----------------------------------------------------------------------------------------

def singleton_output_system(method: str = "centroid") -> ctrl.ControlSystem:
    """Gaussian output terms beside a singleton (a zero-width triangle, one sample) and a
    triangle whose support ends between universe samples; ``method`` for the output."""
    u = np.linspace(0, 1, 21)
    a = ctrl.Antecedent(u, "a")
    partition(a, ["lo", "mid", "hi"], kind="trimf")
    y = ctrl.Consequent(np.linspace(-1, 1, 101), "y", defuzzify_method=method)
    y["G1"] = fuzz.gaussmf(y.universe, -0.6, 0.2)
    y["S"] = fuzz.trimf(y.universe, [0.2, 0.2, 0.2])
    y["N"] = fuzz.trimf(y.universe, [0.31, 0.5, 0.69])
    y["G2"] = fuzz.gaussmf(y.universe, 0.8, 0.1)
    rules = [ctrl.Rule(a["lo"], y["G1"]), ctrl.Rule(a["mid"], (y["S"], y["N"])),
             ctrl.Rule(a["hi"], y["G2"])]
    return ctrl.ControlSystem(rules)


def _dense_membership(out, cuts):
    F = np.zeros((cuts.shape[1], out.n))
    for t in range(out.m.shape[0]):
        F = np.maximum(F, np.minimum(cuts[t][:, None], out.m[t]))
    return F


@pytest.mark.parametrize("factory", [gaussian_centroid_system, crowded_bisector_system,
                                     gappy_bisector_system, singleton_output_system])
def test_output_membership_from_firing_terms_is_exact(factory):
    """The output membership built from the terms with a positive cut only, in runs of points
    (sorted by firing terms, unsorted, and more runs than _MAX_RUNS), row- and samples-first,
    is bit-identical to the max over every term; so are the memberships at crossings by
    np.interp's formula from the known segment."""
    from fuzzygen import evaluator as E
    rng = np.random.default_rng(31)
    (out,) = Evaluator.from_control_system(factory())._outputs
    cuts = _arbitrary_cuts(rng, out, 3000, [0.0, 1.0, 0.5])
    cuts[:, :40] = 0.0
    cuts[0, :40] = 0.3                        # a run where only the first term fires
    want = _dense_membership(out, cuts)
    perm = out._by_firing_terms(cuts)
    assert perm is not None and out._by_firing_terms(cuts[:, perm]) is None
    P = cuts.shape[1]
    # unsorted: some term fires on more runs than _MAX_RUNS, so it is applied to all points
    assert any(r == [(0, P)] and not np.all(cuts[t] > 0) for t, r in enumerate(out._firing_runs(cuts)))
    assert max(len(r) for r in out._firing_runs(cuts[:, perm])) <= E._MAX_RUNS
    assert np.array_equal(out._output_membership(cuts), want)
    assert np.array_equal(out._output_membership(cuts[:, perm]), want[perm])
    FT, cb = out._block_areas(cuts[:, perm])
    assert np.array_equal(FT.T, want[perm])
    total = want[perm] @ out._trapezoid_weights[:, 0]
    np.testing.assert_allclose(cb[:, -1], total, rtol=1e-13, atol=1e-15)
    assert np.all(np.diff(cb, axis=1) >= -1e-15)
    # memberships at points inside segments, as np.interp gives them
    rows = rng.integers(0, P, 5000)
    j = rng.integers(0, out.n - 1, 5000)
    z = out.x[j] + rng.uniform(0, 1, 5000) * (out.x[j + 1] - out.x[j])
    z = np.minimum(z, np.nextafter(out.x[j + 1], -np.inf))
    f0, f1, fz = out._segment_memberships(cuts, rows, j, z)
    want_z = np.zeros(5000)
    for t in range(out.m.shape[0]):
        u = np.interp(z, out.x, out.m[t], left=0.0, right=0.0)
        want_z = np.maximum(want_z, np.minimum(cuts[t, rows], u))
    assert np.array_equal(fz, want_z)
    assert np.array_equal(f0, want[rows, j]) and np.array_equal(f1, want[rows, j + 1])
    # the bisector's variant: both ends read from the samples-first membership
    g0, g1, gz = out._segment_memberships(cuts, rows, j, z, out._block_areas(cuts)[0])
    assert np.array_equal(g0, f0) and np.array_equal(g1, f1) and np.array_equal(gz, fz)


@pytest.mark.parametrize("method", ["centroid", "bisector"])
def test_singleton_terms_on_segment_path(method):
    """A singleton output term and a triangle with off-sample support ends beside gaussian
    terms, on the segment path (sorted by firing terms), against skfuzzy's CrispValueCalculator
    on arbitrary cuts (exact 0 and 1, only the singleton firing, only the triangle firing,
    equal cuts)."""
    rng = np.random.default_rng(33)
    system = singleton_output_system(method)
    ev = Evaluator.from_control_system(system)
    (out,) = ev._outputs
    assert out.chain is None
    (var,) = system.consequents
    cuts = _arbitrary_cuts(rng, out, 1200, [0.0, 1.0, 0.5, 1e-12])
    special = np.zeros((4, 6))
    special[1, 0] = 1.0                       # only the singleton
    special[1, 1] = 0.25
    special[[0, 1], 2] = [0.4, 1.0]
    special[2, 3] = 0.5                       # only the triangle
    special[[2, 3], 4] = [0.5, 0.5]
    special[:, 5] = 1.0
    cuts = np.concatenate([special, cuts], axis=1)
    cuts = cuts[:, ~out.empty(cuts)]
    want = _skfuzzy_defuzz_at_cuts(var, system, cuts, out.labels)
    got = out.defuzz(cuts)
    assert np.max(np.abs(got - want)) <= TOL


def orientation_bisector_system() -> ctrl.ControlSystem:
    system = orientation_controller()
    for c in system.consequents:
        c.defuzzify_method = "bisector"
    return system


def test_bisector_ties_at_universe_points_stay_on_segment_path(monkeypatch):
    """On a symmetric grid the half-area point often falls on a universe point within
    rounding: where the membership there is positive and linear on both sides, either
    segment gives the same point (the segment path keeps it); where it is 0 the general path
    decides. Both against scikit-fuzzy's array mode on the grid; the segment path must keep
    most of the ties (with no tie allowance every one goes to the general path)."""
    from fuzzygen import evaluator as E
    system = orientation_bisector_system()
    ev = Evaluator.from_control_system(system)
    assert all(o.chain is None and o.method == "bisector" for o in ev._outputs)
    g = np.linspace(-1, 1, 33)
    mesh = np.meshgrid(g, g, indexing="ij")
    points = {a.label: m.ravel() for a, m in zip(system.antecedents, mesh)}
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True)
    for k, v in points.items():
        sim.input[k] = v
    sim.compute()
    counted = []
    general = E._OutputVar._general

    def counting(self, cuts):
        counted.append(cuts.shape[1])
        return general(self, cuts)

    monkeypatch.setattr(E._OutputVar, "_general", counting)
    got = ev.evaluate(points)
    kept = sum(counted)
    counted.clear()
    monkeypatch.setattr(E, "_BISECTOR_TIE_SHIFT", 0.0)
    strict = ev.evaluate(points)
    all_ties = sum(counted)
    for k in ev.output_names:
        want = np.asarray(sim.output[k])
        assert np.max(np.abs(got[k] - want)) <= TOL
        assert np.max(np.abs(strict[k] - want)) <= TOL
    assert all_ties >= 50 and kept <= all_ties // 4, (kept, all_ties)


@pytest.mark.parametrize("factory", [crowded_output_system, singleton_output_system,
                                     gappy_bisector_system, methods_controller])
def test_zero_cut_crossings_on_universe_points_are_not_computed(factory):
    """A term cut at exactly 0 adds skfuzzy's extra point where its sampled mf > 0 starts or
    ends; where that is a universe point np.union1d drops it, so the evaluator does not compute
    it. Against the crossings computed for every run: the ones left out are exactly those on
    universe points (results against skfuzzy: the arbitrary-cut tests above)."""
    rng = np.random.default_rng(41)
    skipped = 0
    for out in Evaluator.from_control_system(factory())._outputs:
        cuts = _arbitrary_cuts(rng, out, 400, [0.0, 1.0, 0.5])
        cuts[:, rng.uniform(size=cuts.shape[1]) < 0.5] *= rng.uniform(size=(len(out.labels), 1)) < 0.5
        got = out._raw_crossings(cuts)
        flags = out.run_zero_on_grid
        out.run_zero_on_grid = np.zeros_like(flags)
        try:
            full = out._raw_crossings(cuts)
        finally:
            out.run_zero_on_grid = flags
        key = lambda r: set(zip(r[0].tolist(), r[1].tolist(), r[2].tolist()))  # noqa: E731
        g, f = key(got), key(full)
        assert g <= f
        left_out = f - g
        assert all(z in set(out.x.tolist()) for _, _, z in left_out)
        assert all(cuts[out.run_term[k], p] == 0.0 for p, k, _ in left_out)
        skipped += len(left_out)
    assert skipped > 0


def _block_end_areas(out, F):
    """Trapezoid areas of F (points x n) from x[0] to the end of each block of _AREA_BLOCK
    segments, summed plainly."""
    from fuzzygen import evaluator as E
    seg = 0.5 * np.diff(out.x) * (F[:, :-1] + F[:, 1:])
    cum = np.cumsum(seg, axis=1)
    ends = np.minimum(np.arange(1, -(-(out.n - 1) // E._AREA_BLOCK) + 1) * E._AREA_BLOCK, out.n - 1)
    return cum[:, ends - 1]


def tiny_bisector_system() -> ctrl.ControlSystem:
    """A bisector output on 11 samples (fewer segments than one block of _AREA_BLOCK)."""
    u = np.linspace(0, 1, 21)
    a = ctrl.Antecedent(u, "a")
    partition(a, ["lo", "hi"], kind="trimf")
    y = ctrl.Consequent(np.linspace(0, 1, 11), "y", defuzzify_method="bisector")
    y["L"] = fuzz.trimf(y.universe, [0, 0, 0.6])
    y["H"] = fuzz.trimf(y.universe, [0.3, 1, 1])
    return ctrl.ControlSystem([ctrl.Rule(a["lo"], y["L"]), ctrl.Rule(a["hi"], y["H"])])


@pytest.mark.parametrize("factory", [gaussian_centroid_system, crowded_bisector_system,
                                     gappy_bisector_system, singleton_output_system,
                                     orientation_bisector_system, tiny_bisector_system])
def test_block_areas_fresh_samples_and_negative_cuts(factory):
    """The bisector's samples-first membership writes min(cut, mf) in one pass where no
    earlier term reaches (F still 0): bit-identical to the max over every term, also with
    negative cuts (custom rule functions; then every sample is built by max from 0); its
    block-end areas agree with plain trapezoid sums; with a tiny universe too."""
    rng = np.random.default_rng(37)
    for out in Evaluator.from_control_system(factory())._outputs:
        fresh = [f for parts in out.support_parts for _, _, f in parts]
        assert any(fresh)
        if factory in (crowded_bisector_system, orientation_bisector_system):
            assert not all(fresh)             # overlapping terms: max where they overlap
        cuts = _arbitrary_cuts(rng, out, 2000, [0.0, 1.0, 0.5])
        perm = out._by_firing_terms(cuts)
        perm = np.arange(cuts.shape[1]) if perm is None else perm
        # sorted by firing terms and unsorted (some term on more runs than _MAX_RUNS is
        # applied to every point); then a quarter of the cuts negative
        for c in (cuts[:, perm], cuts, cuts - 0.25, cuts[:, perm] - 0.25):
            want = _dense_membership(out, c)
            FT, cb = out._block_areas(c)
            assert np.array_equal(FT.T, want)
            np.testing.assert_allclose(cb, _block_end_areas(out, want), rtol=1e-13, atol=1e-15)
    # the bisector itself on the tiny universe, against skfuzzy
    system = tiny_bisector_system()
    ev = Evaluator.from_control_system(system)
    a = np.linspace(0, 1, 201)
    got = ev.evaluate({"a": a})["y"]
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True)
    sim.input["a"] = a
    sim.compute()
    assert np.max(np.abs(got - np.asarray(sim.output["y"]))) <= 1e-9


@pytest.mark.parametrize("factory", [gaussian_centroid_system, crowded_bisector_system,
                                     gappy_bisector_system, singleton_output_system,
                                     methods_controller])
def test_crossing_list_matches_crossings(factory):
    """The segment path's list of extra points (finite ones only, the universe searched for
    them alone) is what _crossings gives, entry for entry and in its order, each with the
    universe segment that holds it, including cuts of exactly 0 and 1 and ties between terms."""
    rng = np.random.default_rng(41)
    for out in Evaluator.from_control_system(factory())._outputs:
        cuts = _arbitrary_cuts(rng, out, 3000, [0.0, 1.0, 0.5], ties=True)
        Z, fin = out._crossings(cuts)
        rows, cols = np.nonzero(fin)
        got_rows, got_z, got_j = out._crossing_list(cuts)
        assert rows.size > 0
        assert np.array_equal(got_rows, rows) and np.array_equal(got_z, Z[rows, cols])
        assert np.array_equal(got_j, np.searchsorted(out.x, got_z, side="right") - 1)
