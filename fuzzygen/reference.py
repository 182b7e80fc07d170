"""The scikit-fuzzy reference: a :class:`skfuzzy.control.ControlSystem` built from the model.

This is the controller the designer means. Everything fuzzygen emits (tables, C) is measured
against :func:`evaluate`, which runs ``ControlSystemSimulation`` in array mode with
``clip_to_bounds=True`` (inputs outside a universe are clamped to its edge, which the C lookup
mirrors by clamping to the table edges).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from .errors import FuzzygenError
from .model import Controller, MF, Variable

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl


def universe_array(var: Variable) -> np.ndarray:
    """The sampled universe of ``var`` (``points`` values from min to max)."""
    u = var.universe
    return np.linspace(u.min, u.max, u.points)


def membership(mf: MF, x: np.ndarray) -> np.ndarray:
    """Evaluate a membership function with scikit-fuzzy's own implementation."""
    p = mf.params
    if mf.kind == "trimf":
        return fuzz.trimf(x, list(p))
    if mf.kind == "trapmf":
        return fuzz.trapmf(x, list(p))
    if mf.kind in _SKFUZZY_MF:
        return getattr(fuzz, mf.kind)(x, *p)
    raise FuzzygenError(f"unsupported membership function '{mf.kind}'")


#: Membership functions scikit-fuzzy takes as ``f(x, *params)`` (its parameter order).
_SKFUZZY_MF = ("gaussmf", "gbellmf", "gauss2mf", "sigmf", "dsigmf", "psigmf", "pimf", "smf", "zmf")


def probor(a, b):
    """Probabilistic OR (MATLAB's ``probor``): a + b - a b."""
    return np.subtract(np.add(a, b), np.multiply(a, b))


#: Operator names of the model -> the functions scikit-fuzzy calls.
AND_FUNCS = {"min": np.fmin, "prod": np.multiply}
OR_FUNCS = {"max": np.fmax, "probor": probor}
ACCUMULATION_FUNCS = {"max": np.fmax, "sum": np.add, "probor": probor}


class ControlSystem(ctrl.ControlSystem):
    """scikit-fuzzy's ``ControlSystem`` with the rules' calculation order derived once.

    ``ControlSystem.rules`` returns a new ``RuleOrderGenerator`` on every access, and that
    generator's cache dies with it, so every ``ControlSystemSimulation.compute()`` derives the
    order again by composing one networkx graph per rule, several times per call (about 0.14 s
    of the 0.15 s a call takes for the shipped 49-rule controllers). The order depends only on
    the system's graph, which does not change once the rules are added; this class keeps it per
    graph. The rules, their order and every computation stay scikit-fuzzy's own.
    """

    def __init__(self, rules=None):
        # While the rules are added, scikit-fuzzy walks ``rules`` only to check that labels are
        # unique, once per rule added: the rules in the graph serve that without the order.
        self._adding = True
        try:
            super().__init__(rules)
        finally:
            self._adding = False

    @property
    def rules(self):
        if self.__dict__.get("_adding"):
            return iter([n for n in self.graph.nodes() if isinstance(n, ctrl.Rule)])
        cached = self.__dict__.get("_rule_order")
        if cached is None or cached[0] is not self.graph:
            cached = (self.graph, tuple(ctrl.controlsystem.RuleOrderGenerator(self)))
            self.__dict__["_rule_order"] = cached
        return iter(cached[1])


def _variable(var: Variable, cls, accumulation: str = "max"):
    kwargs = {"defuzzify_method": var.defuzzify} if cls is ctrl.Consequent else {}
    v = cls(universe_array(var), var.name, **kwargs)
    if cls is ctrl.Consequent and accumulation != "max":
        v.accumulation_method = ACCUMULATION_FUNCS[accumulation]
    x = v.universe
    for term in var.terms:
        v[term.name] = membership(term.mf, x)
    return v


def build(controller: Controller, outputs: tuple[str, ...] | None = None) -> ctrl.ControlSystem:
    """Build the scikit-fuzzy control system of one controller (``outputs``: only the rules'
    conclusions on these outputs, and the rules that have some)."""
    ops = controller.operators
    variables = {v.name: _variable(v, ctrl.Antecedent) for v in controller.inputs}
    variables.update({v.name: _variable(v, ctrl.Consequent, ops.accumulation) for v in controller.outputs
                      if outputs is None or v.name in outputs})
    and_func, or_func = AND_FUNCS[ops.and_], OR_FUNCS[ops.or_]
    rules = []
    for rule in controller.rules:
        if outputs is not None and not any(c.variable in outputs for c in rule.consequents):
            continue
        ante = None
        for clause in rule.antecedents:
            t = variables[clause.variable][clause.term]
            if clause.negated:
                t = ~t
            ante = t if ante is None else (ante & t if rule.connective == "and" else ante | t)
        cons = []
        for clause in rule.consequents:
            if outputs is not None and clause.variable not in outputs:
                continue
            t = variables[clause.variable][clause.term]
            cons.append(t % rule.weight if rule.weight != 1.0 else t)
        rules.append(ctrl.Rule(antecedent=ante, consequent=cons, label=rule.origin or None,
                               and_func=and_func, or_func=or_func))
    return ControlSystem(rules)


def no_rule_error(controller: Controller, output: Variable, inputs: Mapping[str, np.ndarray],
                  empty: np.ndarray) -> FuzzygenError:
    """The error for points where no rule fires and the output has no ``default``."""
    return FuzzygenError(
        f"no rule fires for output '{output.name}' {region(controller, inputs, empty)}, so it has no "
        f"value there; add rules that cover it, or give the output a 'default:' (the value used where "
        f"no rule fires; MATLAB uses the middle of the range, "
        f"{(output.universe.min + output.universe.max) / 2:g})",
        file=controller.source or None, line=output.line or None,
        field=f"controllers.{controller.name}.outputs.{output.name}")


def region(controller: Controller, inputs: Mapping[str, np.ndarray], mask: np.ndarray) -> str:
    """Words for the points of ``mask``: how many, and the box of inputs that holds them."""
    mask = np.asarray(mask, dtype=bool).ravel()
    n = int(mask.sum())
    box = ", ".join(f"{v.name} in [{np.min(np.ravel(inputs[v.name])[mask]):.4g}, "
                    f"{np.max(np.ravel(inputs[v.name])[mask]):.4g}]" for v in controller.inputs)
    return f"at {n} of {mask.size} point(s), within {box}"


def empty_masks(controller: Controller, e: np.ndarray, de: np.ndarray) -> dict[str, np.ndarray]:
    """Per output, the points where no rule gives it any membership (its ``default`` applies)."""
    return empty_masks_at(controller, _by_name(controller, (e, de)))


def empty_masks_at(controller: Controller, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:func:`empty_masks` with inputs by name (any number of inputs)."""
    out = _evaluator(controller).evaluate({k: np.asarray(v, dtype=float) for k, v in inputs.items()},
                                          on_empty="nan")
    return {k: np.isnan(v) for k, v in out.items()}


def _by_name(controller: Controller, arrays) -> dict[str, np.ndarray]:
    names = [v.name for v in controller.inputs]
    if len(arrays) != len(names):
        raise ValueError(f"controller '{controller.name}' has {len(names)} inputs, got {len(arrays)} arrays")
    return {n: np.asarray(a, dtype=float) for n, a in zip(names, arrays)}


def evaluate(controller: Controller, e: np.ndarray, de: np.ndarray, *,
             system: ctrl.ControlSystem | None = None, chunk: int = 2048) -> dict[str, np.ndarray]:
    """Run the scikit-fuzzy reference on normalised inputs.

    Where no rule gives an output any membership, the output is its ``default`` (scikit-fuzzy
    itself raises there, or for mom / som / lom returns a statistic of the whole universe): such
    points are found with :func:`empty_masks` and each output with some is computed by a
    system of only the rules that conclude on it, on its other points. Without a ``default``
    that is a :class:`FuzzygenError` naming the region.

    Parameters
    ----------
    controller:
        The model (two inputs; :func:`evaluate_at` takes any number).
    e, de:
        Normalised error and rate (same shape). Values outside the universe are clipped.
    system:
        A system from :func:`build`, to avoid rebuilding it.
    chunk:
        Points per ``ControlSystemSimulation.compute`` call (bounds memory).

    Returns
    -------
    dict
        Output name -> normalised output values, shaped like ``e``.
    """
    e = np.asarray(e, dtype=float)
    de = np.asarray(de, dtype=float)
    if e.shape != de.shape:
        raise ValueError("e and de must have the same shape")
    return evaluate_at(controller, _by_name(controller, (e, de)), system=system, chunk=chunk)


def evaluate_at(controller: Controller, inputs: Mapping[str, np.ndarray], *,
                system: ctrl.ControlSystem | None = None, chunk: int = 2048) -> dict[str, np.ndarray]:
    """:func:`evaluate` with the inputs by name (1 to 4 inputs, arrays of one shape)."""
    inputs = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
    shape = next(iter(inputs.values())).shape
    if any(v.shape != shape for v in inputs.values()):
        raise ValueError("the inputs must have the same shape")
    size = int(np.prod(shape))
    masks = empty_masks_at(controller, inputs) if size else {}
    if not any(m.any() for m in masks.values()):
        return _simulate(controller, system or build(controller), inputs, chunk,
                         [o.name for o in controller.outputs])
    out = {}
    for o in controller.outputs:
        m = masks[o.name]
        if not m.any():
            sub = build(controller, (o.name,))
            out[o.name] = _simulate(controller, sub, inputs, chunk, [o.name])[o.name]
            continue
        if o.default is None:
            raise no_rule_error(controller, o, inputs, m)
        v = np.full(shape, float(o.default))
        keep = ~m
        if keep.any():
            sub = build(controller, (o.name,))
            v[keep] = _simulate(controller, sub, {k: a[keep] for k, a in inputs.items()}, chunk, [o.name])[o.name]
        out[o.name] = v
    return out


def _simulate(controller: Controller, system: ctrl.ControlSystem, inputs: Mapping[str, np.ndarray],
              chunk: int, names: list[str]) -> dict[str, np.ndarray]:
    shape = next(iter(inputs.values())).shape
    flat = {k: v.ravel() for k, v in inputs.items()}
    size = next(iter(flat.values())).size
    out = {n: np.empty(size) for n in names}
    for start in range(0, size, chunk):
        sl = slice(start, start + chunk)
        sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
        for k, v in flat.items():
            sim.input[k] = v[sl]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sim.compute()
        except (ValueError, AssertionError) as exc:
            raise FuzzygenError(f"controller '{controller.name}': scikit-fuzzy could not evaluate "
                                f"the rule base ({exc}); check that the rules cover every input") from None
        for n in names:
            out[n][sl] = np.asarray(sim.output[n], dtype=float)
    return {k: v.reshape(shape) for k, v in out.items()}


_EVALUATORS: dict[int, tuple[Controller, object]] = {}


def _evaluator(controller: Controller):
    from .evaluator import Evaluator

    hit = _EVALUATORS.get(id(controller))
    if hit is None or hit[0] is not controller:
        hit = (controller, Evaluator.from_control_system(build(controller)))
        _EVALUATORS[id(controller)] = hit
    return hit[1]


def evaluate_fast(controller: Controller, e: np.ndarray, de: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`evaluate` through :class:`fuzzygen.evaluator.Evaluator`: the same values (it
    reproduces ``ControlSystemSimulation`` to ~1e-14; ``tests/test_evaluator.py``), a few
    hundred times faster. The generator samples and measures with this; tests compare the C
    with :func:`evaluate` itself. Where no rule fires an output is its ``default``."""
    return evaluate_fast_at(controller, _by_name(controller, (e, de)))


def evaluate_fast_at(controller: Controller, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:func:`evaluate_fast` with the inputs by name (1 to 4 inputs; shapes broadcast)."""
    inputs = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
    out = _evaluator(controller).evaluate(inputs, on_empty="nan")
    res = {}
    for o in controller.outputs:
        v = np.asarray(out[o.name], dtype=float)
        bad = np.isnan(v)
        if bad.any():
            if o.default is None:
                b = np.broadcast_arrays(*inputs.values())
                raise no_rule_error(controller, o, dict(zip(inputs, b)), bad)
            v = np.where(bad, float(o.default), v)
        res[o.name] = v
    return res


def evaluate_inputs(controller: Controller, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """:func:`evaluate` with inputs given by name."""
    return evaluate_at(controller, inputs)
