"""The controller model: the YAML format, its validation, and the dataclasses the rest reads.

A controller file describes a *system* (one vehicle) made of FPD (fuzzy proportional-
derivative) *controllers*. Each controller has exactly two inputs, an error ``e`` (role
``error``) and its rate ``de`` (role ``rate``), one or more outputs, a Mamdani rule base and a
table spec. The format is documented in README.md ("The controller format"); every field
is checked here and every problem is a :class:`~fuzzygen.errors.FuzzygenError` that names the
file, line and field.

The model is immutable and contains no skfuzzy objects: :mod:`fuzzygen.reference` builds
those, :mod:`fuzzygen.sampling` samples them, :mod:`fuzzygen.codegen` renders C.
"""

from __future__ import annotations

import hashlib

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from . import limits, yamlio
from .errors import FuzzygenError
from .yamlio import Node

FORMAT_VERSION = 1

#: Membership function types and their parameter counts (MATLAB's and scikit-fuzzy's names,
#: scikit-fuzzy's parameter order: ``sigmf [center, slope]`` where MATLAB writes ``[slope center]``).
MF_PARAMS = {"trimf": 3, "trapmf": 4, "gaussmf": 2, "gbellmf": 3, "gauss2mf": 4, "sigmf": 2,
             "dsigmf": 4, "psigmf": 4, "pimf": 4, "smf": 2, "zmf": 2}
#: Parameter names per membership function, for messages and docs.
MF_PARAM_NAMES = {"trimf": "a b c", "trapmf": "a b c d", "gaussmf": "mean sigma", "gbellmf": "a b c",
                  "gauss2mf": "mean1 sigma1 mean2 sigma2", "sigmf": "center slope",
                  "dsigmf": "center1 slope1 center2 slope2", "psigmf": "center1 slope1 center2 slope2",
                  "pimf": "a b c d", "smf": "a b", "zmf": "a b"}
#: Rule operators (``operators`` of a controller) scikit-fuzzy's Mamdani inference can run.
OPERATORS = {"and": ("min", "prod"), "or": ("max", "probor"), "implication": ("min",),
             "accumulation": ("max", "sum", "probor")}
DEFUZZ_METHODS = ("centroid", "bisector", "mom", "som", "lom")
DTYPES = ("float32", "q15")
THRUSTERS = ("right", "left", "vertical")
ROLES = ("distance", "orientation", "depth")


@dataclass(frozen=True)
class MF:
    """A membership function: ``kind`` is a scikit-fuzzy name, ``params`` its arguments.

    ``trimf``: (a, b, c) with a <= b <= c; ``trapmf``: (a, b, c, d) sorted;
    ``gaussmf``: (mean, sigma) with sigma > 0.
    """

    kind: str
    params: tuple[float, ...]

    def breakpoints(self) -> tuple[float, ...]:
        """Where the function has a corner or changes formula (empty for the smooth ones)."""
        p = self.params
        if self.kind in ("trimf", "trapmf"):
            return tuple(sorted(set(p)))
        if self.kind in ("smf", "zmf"):
            return tuple(sorted({p[0], (p[0] + p[1]) / 2, p[1]}))
        if self.kind == "pimf":
            return tuple(sorted({*p, (p[0] + p[1]) / 2, (p[2] + p[3]) / 2}))
        if self.kind == "gauss2mf":
            return tuple(sorted({p[0], p[2]}))
        return ()


@dataclass(frozen=True)
class Universe:
    """A sampled universe of discourse: ``points`` evenly spaced values from ``min`` to ``max``."""

    min: float
    max: float
    points: int

    @property
    def step(self) -> float:
        return (self.max - self.min) / (self.points - 1)


@dataclass(frozen=True)
class Term:
    name: str
    mf: MF
    line: int


@dataclass(frozen=True)
class Variable:
    """An input or output of a controller, on a normalised universe.

    The physical value is ``scale * normalised`` (inputs are divided by ``scale`` before the
    lookup: the paper's k_e / k_de; outputs are multiplied by it: k_tau).
    """

    name: str
    unit: str
    scale: float
    universe: Universe
    terms: tuple[Term, ...]
    description: str = ""
    role: str = ""               # inputs: "error" or "rate"
    defuzzify: str = "centroid"  # outputs only
    thrusters: tuple[str, ...] = ()  # outputs only
    line: int = 0
    #: outputs only: the value where no rule gives the output any membership (None: an error)
    default: float | None = None

    def term(self, name: str) -> Term | None:
        return next((t for t in self.terms if t.name == name), None)

    @property
    def term_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.terms)


@dataclass(frozen=True)
class Clause:
    """``variable is [not] term``."""

    variable: str
    term: str
    negated: bool = False


@dataclass(frozen=True)
class Rule:
    """``if a1 and/or a2 ... then out1 is t1, out2 is t2`` with an optional weight."""

    antecedents: tuple[Clause, ...]
    consequents: tuple[Clause, ...]
    connective: str = "and"
    weight: float = 1.0
    line: int = 0
    origin: str = ""   # "row 'Z' column 'P'" or "rule 3", for messages


@dataclass(frozen=True)
class TableSpec:
    """The dense interpolation table: ``points`` = (along error/columns, along rate/rows)."""

    points: tuple[int, int]
    dtypes: tuple[str, ...]
    check_points: int = 10000
    line: int = 0
    #: error-bounded sizing (fuzzygen.sizing): "uniform" (the fixed grid above), "mesh" or "auto"
    scheme: str = "uniform"
    #: ("us", µs of ESC pulse), ("percent", of the output range) or ("value", normalised output
    #: units); None: not sized
    tolerance: tuple[str, float] | None = None
    budget_bytes: int | None = None


@dataclass(frozen=True)
class Operators:
    """How a controller's rules combine (scikit-fuzzy's Mamdani inference).

    ``and`` / ``or``: the antecedent connectives (min / prod, max / probor = a + b - ab);
    ``implication``: how a rule's activation cuts its consequent term (min only: scikit-fuzzy's
    control API has no other); ``accumulation``: how several rules concluding on the same term
    combine (max / sum / probor; scikit-fuzzy's ``accumulation_method``). The output membership
    is then always the max over the cut terms.
    """

    and_: str = "min"
    or_: str = "max"
    implication: str = "min"
    accumulation: str = "max"

    @property
    def is_default(self) -> bool:
        return self == Operators()


@dataclass(frozen=True)
class Controller:
    name: str
    description: str
    error: Variable
    rate: Variable
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    table: TableSpec
    line: int = 0
    operators: Operators = Operators()
    #: the inputs have roles error / rate (needed where the controller is a vehicle's FPD)
    roles_given: bool = True
    source: str = field(default="", compare=False)   # the file it was read from, for messages
    #: every input, for controllers of 1, 3 or 4 inputs (empty: the two are error, rate)
    input_vars: tuple[Variable, ...] = ()

    @property
    def inputs(self) -> tuple[Variable, ...]:
        return self.input_vars or (self.error, self.rate)

    @property
    def dims(self) -> int:
        """Number of inputs: 2 for the FPD case (bilinear tables), else 1, 3 or 4 (N-D tables)."""
        return len(self.inputs)

    def output(self, name: str) -> Variable:
        return next(o for o in self.outputs if o.name == name)


@dataclass(frozen=True)
class PwmSpec:
    """ESC pulse mapping of one thruster (microseconds; modifiers are dimensionless).

    A thrust command u in [-1, 1] (fraction of full forward thrust) becomes
    ``m = u * (forward_modifier if u > 0 else reverse_modifier)``, clamped to [-1, 1]; then
    ``|u| < zero_band`` gives ``neutral_us``, otherwise
    ``neutral_us ± (deadband_us + |m| * (span - deadband_us))`` where span is
    ``max_us - neutral_us`` forward and ``neutral_us - min_us`` in reverse.
    """

    min_us: float = 1000.0
    max_us: float = 2000.0
    neutral_us: float = 1500.0
    deadband_us: float = 50.0
    forward_modifier: float = 1.0
    reverse_modifier: float = 2.0
    zero_band: float = 1e-3


@dataclass(frozen=True)
class SupervisorSpec:
    """The supervisor of the paper's Fig. 10 (see fz_step.h for the state machine)."""

    detect_range_m: float = 1.0
    d_ref_m: float = 0.5
    psi_ref_deg: float = 90.0
    cruise_thrust: float = 0.3
    hold_steps: int = 10
    #: deceleration the distance FPD's full reverse gives (m/s^2): a usable frame beyond
    #: detect_range right after a far sighting enters AVOID within the stopping distance of the
    #: closing speed seen (fz_step.h); None: no such entry (brake_k 0)
    brake_decel_mps2: float | None = None

    def brake_k(self, period_s: float) -> int:
        """``brake_k`` of the generated configurations: 2^16 / (2 a T^2 in mm), rounded (0: off)."""
        if self.brake_decel_mps2 is None:
            return 0
        return int(math.floor(65536.0 / (2.0 * self.brake_decel_mps2 * 1000.0 * period_s * period_s) + 0.5))


@dataclass(frozen=True)
class VehicleSpec:
    roles: dict[str, str]          # role -> controller name
    pwm: dict[str, PwmSpec]        # thruster -> pwm
    supervisor: SupervisorSpec
    line: int = 0
    vertical_trim: float = 0.0     # thrust added to the depth output while depth is valid


@dataclass(frozen=True)
class System:
    name: str
    description: str
    control_period_s: float | None     # required with a vehicle section
    controllers: dict[str, Controller]
    vehicle: VehicleSpec | None
    source: str                   # path as given
    sha256: str                   # of the canonicalised YAML
    data: dict = field(default_factory=dict, compare=False, repr=False)
    #: design properties the file asks ``fuzzygen lint`` to check (its ``lint:`` section)
    lint: "LintSpec | None" = field(default=None, compare=False)

    @property
    def basename(self) -> str:
        return Path(self.source).name


# ----------------------------------------------------------------------------------------
# Parsing
# ----------------------------------------------------------------------------------------

_C_IDENT_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_")


def _check_name(node_or_key: Node, name: str, what: str, line: int | None = None) -> None:
    if not name or name[0].isdigit() or not set(name) <= _C_IDENT_OK:
        raise node_or_key.error(
            f"{what} '{name}' must be a C identifier (letters, digits, '_', not starting with a digit)",
            line=line)


def load_system(path: str | Path) -> System:
    """Read and validate a controller file.

    Raises
    ------
    FuzzygenError
        With file, line and field, for any problem in the file.
    """
    root = yamlio.load(path)
    return parse_system(root, str(path))


def loads_system(text: str, name: str = "<string>") -> System:
    """Parse controller YAML from a string (tests, importers)."""
    return parse_system(yamlio.loads(text, name), name)


def parse_system(root: Node, source: str) -> System:
    root.expect_map("a mapping at the top level (fuzzygen, name, controllers, ...)")
    limits.check_document(root)
    root.check_keys({"fuzzygen", "name", "description", "control_period_s", "controllers", "vehicle", "lint"})
    version = root.require("fuzzygen").as_int()
    if version != FORMAT_VERSION:
        raise root.require("fuzzygen").error(
            f"unsupported format version {version}; this fuzzygen reads version {FORMAT_VERSION}")
    name_node = root.require("name")
    name = name_node.as_str()
    _check_name(name_node, name, "system name")
    description = _opt_str(root, "description")
    period_node = root.get("control_period_s")
    period = None
    if period_node is not None:
        period = period_node.as_number()
        if not period > 0:
            raise period_node.error(f"must be > 0 seconds, got {period}")
    ctrl_node = root.require("controllers")
    ctrls = ctrl_node.expect_map("a mapping of controller name -> controller")
    if not ctrls:
        raise ctrl_node.error("at least one controller is required")
    controllers = {}
    for cname, cnode in ctrls.items():
        _check_name(cnode, cname, "controller name", line=ctrl_node.key_lines[cname])
        controllers[cname] = _parse_controller(cname, cnode)
    vehicle = None
    if root.get("vehicle") is not None:
        vnode = root.require("vehicle")
        vehicle = _parse_vehicle(vnode, controllers)
        if period is None:
            raise root.error("control_period_s is required with a vehicle section: the FPD controllers "
                             "rate their error over it", path="control_period_s")
        k = vehicle.supervisor.brake_k(period)
        if vehicle.supervisor.brake_decel_mps2 is not None and not 1 <= k <= 65535:
            bad = vnode.require("supervisor").require("brake_decel_mps2")
            raise bad.error(f"brake_decel_mps2 = {vehicle.supervisor.brake_decel_mps2:g} m/s^2 with control_period_s "
                            f"{period:g} gives brake_k = {k}: the step's Q16 constant 2^16 / (2 a T^2 in mm) must be "
                            f"in [1, 65535]")
    lint_spec = _parse_lint(root.require("lint")) if root.get("lint") is not None else None
    # the lint section changes no generated byte, so it is not part of the hash
    plain = {k: v for k, v in root.plain().items() if k != "lint"}
    system = System(name=name, description=description, control_period_s=period,
                    controllers=controllers, vehicle=vehicle, source=source,
                    sha256=hashlib.sha256(yamlio.canonical_json(plain).encode("ascii")).hexdigest(),
                    data=root.plain(), lint=lint_spec)
    limits.check_system(root, system)
    return system


@dataclass(frozen=True)
class LintSpec:
    """The ``lint:`` section: symmetries ``fuzzygen lint`` checks on this file as if they were given
    with ``--antisymmetric`` / ``--point-symmetric`` (``[CONTROLLER.]A=-B``, ``[CONTROLLER.]OUT``),
    each with its line."""

    antisymmetric: tuple[tuple[str, int], ...] = ()
    point_symmetric: tuple[tuple[str, int], ...] = ()


def _parse_lint(node: Node) -> LintSpec:
    node.expect_map("a mapping with antisymmetric and/or point_symmetric lists")
    node.check_keys({"antisymmetric", "point_symmetric"})
    out = {}
    for key in ("antisymmetric", "point_symmetric"):
        sub = node.get(key)
        items = []
        if sub is not None:
            for item in sub.expect_seq(f"a list of {'[CONTROLLER.]A=-B' if key == 'antisymmetric' else '[CONTROLLER.]OUTPUT'}"):
                items.append((item.as_str(), item.line))
        out[key] = tuple(items)
    return LintSpec(**out)


def _opt_str(node: Node, key: str, default: str = "") -> str:
    sub = node.get(key)
    return default if sub is None else sub.as_str()


def _opt_number(node: Node, key: str, default: float) -> float:
    sub = node.get(key)
    return default if sub is None else sub.as_number()


def _parse_universe(node: Node) -> Universe:
    node.check_keys({"min", "max", "points"})
    lo = node.require("min").as_number()
    hi_node = node.require("max")
    hi = hi_node.as_number()
    if not lo < hi:
        raise hi_node.error(f"max ({hi}) must be greater than min ({lo})")
    pts_node = node.require("points")
    pts = pts_node.as_int()
    if pts < 3 or pts > 100001:
        raise pts_node.error(f"must be between 3 and 100001, got {pts}")
    return Universe(lo, hi, pts)


def _fmt(params) -> str:
    return "[" + ", ".join(f"{p:g}" for p in params) + "]"


def _parse_mf(node: Node, universe: Universe, term_name: str) -> MF:
    node.check_keys({"mf", "params"})
    kind_node = node.require("mf")
    kind = kind_node.as_str()
    if kind not in MF_PARAMS:
        raise kind_node.error(f"unknown membership function '{kind}'; supported: {', '.join(MF_PARAMS)}")
    pnode = node.require("params")
    items = pnode.expect_seq(f"a list of {MF_PARAMS[kind]} numbers")
    if len(items) != MF_PARAMS[kind]:
        raise pnode.error(f"{kind} takes {MF_PARAMS[kind]} parameters, got {len(items)} ({kind} [{MF_PARAM_NAMES[kind]}])")
    params = tuple(p.as_number() for p in items)
    if not all(math.isfinite(p) for p in params):
        raise pnode.error(f"{kind} parameters must be finite numbers, got {_fmt(params)}")
    lo, hi = universe.min, universe.max
    if kind in ("trimf", "trapmf"):
        if list(params) != sorted(params):
            raise pnode.error(f"{kind} parameters must be sorted (a <= b <= ...), got {list(params)}")
        core = (params[1], params[-2])
        if core[1] < lo or core[0] > hi:
            raise pnode.error(
                f"term '{term_name}' peaks at {core[0]:g}..{core[1]:g}, outside its universe [{lo:g}, {hi:g}]")
        if params[0] == params[-1]:
            # a singleton: scikit-fuzzy's trimf / trapmf are 1 exactly at x == b, 0 elsewhere
            import numpy as np

            if not np.any(np.linspace(lo, hi, universe.points) == params[0]):
                raise pnode.error(
                    f"term '{term_name}' has zero width ({_fmt(params)}): a singleton, which scikit-fuzzy "
                    f"samples as 1 at x = {params[0]:g} only, but {params[0]:g} is not a sample of the universe "
                    f"[{lo:g}, {hi:g}] with {universe.points} points; choose points so that it is "
                    f"(step {universe.step:g})")
        return MF(kind, params)
    if kind == "gaussmf":
        mean, sigma = params
        if sigma <= 0:
            raise pnode.error(f"gaussmf sigma must be > 0, got {sigma:g}")
        if not lo <= mean <= hi:
            raise pnode.error(f"term '{term_name}' is centred at {mean:g}, outside its universe [{lo:g}, {hi:g}]")
        return MF(kind, params)
    problem = mf_problem(MF(kind, params), universe, term_name)
    if problem:
        raise pnode.error(problem)
    return MF(kind, params)


def mf_problem(mf: MF, universe: Universe, term_name: str) -> str | None:
    """What is wrong with a smooth membership function (gbellmf ... zmf) on ``universe``, or None."""
    import numpy as np

    from .reference import membership

    kind, p = mf.kind, mf.params
    ok, why = {
        "gbellmf": (lambda: p[0] > 0 and p[1] > 0, "width a and slope b must be > 0"),
        "gauss2mf": (lambda: p[1] > 0 and p[3] > 0 and p[0] <= p[2], "sigmas must be > 0 and mean1 <= mean2"),
        "sigmf": (lambda: p[1] != 0, "the slope must not be 0"),
        "dsigmf": (lambda: p[1] != 0 and p[3] != 0, "the slopes must not be 0"),
        "psigmf": (lambda: p[1] != 0 and p[3] != 0, "the slopes must not be 0"),
        "pimf": (lambda: p[0] < p[1] <= p[2] < p[3], "needs a < b <= c < d"),
        "smf": (lambda: p[0] < p[1], "needs a < b (foot, then shoulder)"),
        "zmf": (lambda: p[0] < p[1], "needs a < b (shoulder, then foot)"),
    }[kind]
    if not ok():
        return f"{kind} {_fmt(p)} ({MF_PARAM_NAMES[kind]}): {why}"
    x = np.linspace(universe.min, universe.max, universe.points)
    with np.errstate(all="ignore"):
        m = membership(mf, x)
    where = f"term '{term_name}' ({kind} {_fmt(p)})"
    if not np.all(np.isfinite(m)):
        return f"{where} is not finite on the universe"
    if m.min() < -1e-12 or m.max() > 1 + 1e-12:
        i = int(np.argmin(m)) if m.min() < -1e-12 else int(np.argmax(m))
        return f"{where} is {m[i]:.3g} at {x[i]:g}: a membership must stay within [0, 1]"
    if m.max() <= 0:
        return f"{where} is 0 at every sample of its universe [{universe.min:g}, {universe.max:g}]"
    return None


def _parse_variable(name: str, node: Node, line: int, *, is_output: bool) -> Variable:
    allowed = {"description", "unit", "scale", "universe", "terms"}
    allowed |= {"defuzzify", "thrusters", "default"} if is_output else {"role"}
    node.expect_map()
    node.check_keys(allowed)
    scale_node = node.require("scale")
    scale = scale_node.as_number()
    if scale <= 0:
        raise scale_node.error(f"scale must be > 0, got {scale:g}")
    universe = _parse_universe(node.require("universe"))
    terms_node = node.require("terms")
    tmap = terms_node.expect_map("a mapping of term name -> {mf, params}")
    if len(tmap) < 2:
        raise terms_node.error("at least two terms are required")
    terms = []
    for tname, tnode in tmap.items():
        tline = terms_node.key_lines[tname]
        _check_name(terms_node, tname, "term name", line=tline)
        terms.append(Term(tname, _parse_mf(tnode, universe, tname), tline))
    role = ""
    defuzz = "centroid"
    thrusters: tuple[str, ...] = ()
    default = None
    if is_output:
        dfn = node.get("default")
        if dfn is not None:
            default = dfn.as_number()
            if not (math.isfinite(default) and universe.min <= default <= universe.max):
                raise dfn.error(f"default {default:g} (the output where no rule fires) must lie in the "
                                f"universe [{universe.min:g}, {universe.max:g}]")
        dnode = node.get("defuzzify")
        if dnode is not None:
            defuzz = dnode.as_str()
            if defuzz not in DEFUZZ_METHODS:
                raise dnode.error(f"unknown defuzzification '{defuzz}'; supported: {', '.join(DEFUZZ_METHODS)}")
        tnode = node.get("thrusters")
        if tnode is not None:
            items = tnode.expect_seq("a list of thruster names")
            thrusters = tuple(i.as_str() for i in items)
            for i, t in zip(items, thrusters):
                if t not in THRUSTERS:
                    raise i.error(f"unknown thruster '{t}'; known: {', '.join(THRUSTERS)}")
    else:
        rnode = node.get("role")
        if rnode is not None:
            role = rnode.as_str()
            if role not in ("error", "rate"):
                raise rnode.error(f"role must be 'error' or 'rate', got '{role}'")
    return Variable(name=name, unit=_opt_str(node, "unit", "1"), scale=scale, universe=universe,
                    terms=tuple(terms), description=_opt_str(node, "description"), role=role,
                    defuzzify=defuzz, thrusters=thrusters, line=line, default=default)


def _parse_controller(name: str, node: Node) -> Controller:
    node.expect_map()
    node.check_keys({"description", "inputs", "outputs", "rules", "table", "operators"})
    in_node = node.require("inputs")
    inputs = [_parse_variable(k, v, in_node.key_lines[k], is_output=False)
              for k, v in in_node.expect_map("a mapping of input name -> input").items()]
    for v in inputs:
        _check_name(in_node, v.name, "input name", line=v.line)
    if not 1 <= len(inputs) <= MAX_INPUTS:
        raise in_node.error(
            f"the controller has {len(inputs)} input(s) ({', '.join(v.name for v in inputs) or 'none'}); "
            f"fuzzygen's tables have 1 to {MAX_INPUTS} inputs")
    if len(inputs) != 2:
        return _parse_nd_controller(name, node, inputs)
    roles = [v.role for v in inputs]
    roles_given = any(roles)
    if roles_given and sorted(roles) != ["error", "rate"]:
        raise in_node.error(
            "give both inputs a role (one 'error', one 'rate') or neither; "
            f"got roles {[r or '(none)' for r in roles]}")
    if not roles_given:
        # not an FPD controller: the first input is the table's columns, the second its rows
        inputs = [replace(inputs[0], role="error"), replace(inputs[1], role="rate")]
    error = next(v for v in inputs if v.role == "error")
    rate = next(v for v in inputs if v.role == "rate")
    out_node = node.require("outputs")
    outputs = tuple(_parse_variable(k, v, out_node.key_lines[k], is_output=True)
                    for k, v in out_node.expect_map("a mapping of output name -> output").items())
    if not outputs:
        raise out_node.error("at least one output is required")
    for v in outputs:
        _check_name(out_node, v.name, "output name", line=v.line)
        if v.name in (error.name, rate.name):
            raise out_node.error(f"output '{v.name}' has the same name as an input", line=v.line)
    rules = _parse_rules(node.require("rules"), error, rate, outputs)
    table = _parse_table(node.get("table"), node)
    operators = _parse_operators(node.get("operators"))
    return Controller(name=name, description=_opt_str(node, "description"), error=error, rate=rate,
                      outputs=outputs, rules=rules, table=table, line=node.line, operators=operators,
                      roles_given=roles_given, source=node.file)


def _parse_operators(node: Node | None) -> Operators:
    if node is None:
        return Operators()
    node.expect_map("a mapping {and: min|prod, or: max|probor, implication: min, accumulation: max|sum|probor}")
    node.check_keys(set(OPERATORS))
    vals = {}
    for key, allowed in OPERATORS.items():
        sub = node.get(key)
        if sub is None:
            continue
        v = sub.as_str()
        if key == "implication" and v == "prod":
            raise sub.error("implication 'prod' (scaling each consequent by its rule's activation) cannot be "
                            "expressed in scikit-fuzzy, fuzzygen's reference: its control API cuts every "
                            "consequent with min; use implication: min")
        if v not in allowed:
            raise sub.error(f"unknown {key} operator '{v}'; supported: {', '.join(allowed)}")
        vals[{"and": "and_", "or": "or_"}.get(key, key)] = v
    return Operators(**vals)


#: Inputs a controller may have: 2 (the FPD case, bilinear tables) or 1, 3, 4 (N-D tables, fz_ndtable.h).
MAX_INPUTS = 4
#: Default points per axis of an N-D table (2^k + 1, so that Q15 works): 1, 3 or 4 inputs.
ND_DEFAULT_POINTS = {1: 257, 3: 17, 4: 9}


def _parse_nd_controller(name: str, node: Node, inputs: list[Variable]) -> Controller:
    """A controller of 1, 3 or 4 inputs: no roles, list rules, an N-D table spec."""
    in_node = node.require("inputs")
    for v in inputs:
        if v.role:
            raise in_node.error(f"input '{v.name}' has a role: roles (error, rate) belong to FPD controllers, "
                                f"which have two inputs; this one has {len(inputs)}", line=v.line)
    out_node = node.require("outputs")
    outputs = tuple(_parse_variable(k, v, out_node.key_lines[k], is_output=True)
                    for k, v in out_node.expect_map("a mapping of output name -> output").items())
    if not outputs:
        raise out_node.error("at least one output is required")
    names = {v.name for v in inputs}
    for v in outputs:
        _check_name(out_node, v.name, "output name", line=v.line)
        if v.name in names:
            raise out_node.error(f"output '{v.name}' has the same name as an input", line=v.line)
    rnode = node.require("rules")
    rnode.expect_map("a mapping with 'list'")
    rnode.check_keys({"table", "list"})
    if rnode.get("table") is not None:
        raise rnode.require("table").error(f"a rule table has rows and columns, for two inputs; this controller "
                                          f"has {len(inputs)}: give the rules as a 'list'")
    if rnode.get("list") is None:
        raise rnode.error("no rules: give a 'list'")
    rules = tuple(_parse_rule_list(rnode.require("list"), inputs[0], inputs[0], outputs, inputs))
    table = _parse_table(node.get("table"), node, dims=len(inputs))
    rate = inputs[1] if len(inputs) > 1 else inputs[0]
    return Controller(name=name, description=_opt_str(node, "description"), error=inputs[0], rate=rate,
                      outputs=outputs, rules=rules, table=table, line=node.line,
                      operators=_parse_operators(node.get("operators")), roles_given=False, source=node.file,
                      input_vars=tuple(inputs))


def _parse_table(node: Node | None, parent: Node, dims: int = 2) -> TableSpec:
    if dims not in (0, 2):
        n0 = ND_DEFAULT_POINTS[dims]
        if node is None:
            return TableSpec(points=(n0,) * dims, dtypes=DTYPES, line=parent.line)
        pnode = node.get("points")
        if pnode is not None:
            items = pnode.value if pnode.is_seq else [pnode] * dims
            if len(items) != dims:
                raise pnode.error(f"points is one number per input ({dims}), got {len(items)} values")
            pts = tuple(i.as_int() for i in items)
            for n in pts:
                if n < 3 or (n - 1) & (n - 2) or n > 4097:
                    raise pnode.error(f"an N-D table needs 2^k + 1 points per axis (3, 5, 9, 17, 33, ...), got {n}")
        else:
            pts = (n0,) * dims
        spec = _parse_table(node, parent, dims=0)    # the rest of the spec, points aside
        if spec.scheme != "uniform":
            raise node.error(f"scheme '{spec.scheme}': tables of {dims} input(s) are uniform", path=f"{node.path}.scheme")
        return replace(spec, points=pts)
    if node is None:
        return TableSpec(points=(65, 65), dtypes=DTYPES, line=parent.line)
    node.check_keys({"points", "dtype", "check_points", "scheme", "tolerance", "budget_bytes"})
    points = (65, 65)
    pnode = node.get("points") if dims == 2 else None
    if pnode is not None:
        if pnode.is_seq:
            items = pnode.value
            if len(items) != 2:
                raise pnode.error(f"points is [along error, along rate], got {len(items)} values")
            points = (items[0].as_int(), items[1].as_int())
        else:
            n = pnode.as_int()
            points = (n, n)
        for n in points:
            if n < 2 or n > 4097:
                raise pnode.error(f"points per axis must be between 2 and 4097, got {n}")
    dtypes = DTYPES
    dnode = node.get("dtype")
    if dnode is not None:
        items = dnode.value if dnode.is_seq else [dnode]
        dtypes = tuple(i.as_str() for i in items)
        for i, d in zip(items, dtypes):
            if d not in DTYPES:
                raise i.error(f"unknown table dtype '{d}'; supported: {', '.join(DTYPES)}")
        if not dtypes:
            raise dnode.error("at least one dtype is required")
    if "q15" in dtypes:
        for n in points:
            if n < 3 or (n - 1) & (n - 2):
                raise (pnode or node).error(
                    f"q15 tables need 2^k + 1 points per axis (17, 33, 65, 129, 257, ...) so the "
                    f"index is a shift; got {n}")
    check = 10000
    cnode = node.get("check_points")
    if cnode is not None:
        check = cnode.as_int()
        if check < 100:
            raise cnode.error(f"check_points must be at least 100, got {check}")
    scheme, tolerance, budget = _parse_sizing(node)
    return TableSpec(points=points, dtypes=tuple(dict.fromkeys(dtypes)), check_points=check, line=node.line,
                     scheme=scheme, tolerance=tolerance, budget_bytes=budget)


TABLE_SCHEMES = ("uniform", "mesh", "auto")


def _parse_sizing(node: Node) -> tuple[str, tuple[str, float] | None, int | None]:
    """``scheme``, ``tolerance: {us: X} | {value: X}`` and ``budget_bytes`` of a table spec."""
    scheme = "uniform"
    snode = node.get("scheme")
    if snode is not None:
        scheme = snode.as_str()
        if scheme not in TABLE_SCHEMES:
            raise snode.error(f"unknown table scheme '{scheme}'; supported: {', '.join(TABLE_SCHEMES)}")
    tolerance = None
    tnode = node.get("tolerance")
    if tnode is not None:
        items = tnode.expect_map("a mapping {us: X}, {percent: X} or {value: X}")
        tnode.check_keys({"us", "value", "percent"})
        if len(items) != 1:
            raise tnode.error("tolerance takes exactly one of 'us' (µs of ESC pulse), 'percent' (of the "
                              "output range) or 'value' (output units)")
        (kind, vnode), = items.items()
        value = vnode.as_number()
        if value <= 0:
            raise vnode.error(f"tolerance must be positive, got {value:g}")
        tolerance = (kind, float(value))
    budget = None
    bnode = node.get("budget_bytes")
    if bnode is not None:
        budget = bnode.as_int()
        if budget < 256:
            raise bnode.error(f"budget_bytes must be at least 256, got {budget}")
    if scheme != "uniform" and tolerance is None:
        raise (snode or node).error(f"scheme '{scheme}' sizes the table to a tolerance: add tolerance: {{us: X}} "
                                    f"or {{value: X}}")
    return scheme, tolerance, budget


def _parse_term_ref(node: Node, var: Variable, where: str) -> tuple[str, bool]:
    text = node.as_str().strip()
    negated = False
    if text.startswith("not "):
        negated, text = True, text[4:].strip()
    if var.term(text) is None:
        raise node.error(f"unknown term '{text}' of '{var.name}' in {where}; "
                         f"'{var.name}' has terms {', '.join(var.term_names)}")
    return text, negated


def _parse_rules(node: Node, error: Variable, rate: Variable,
                 outputs: tuple[Variable, ...]) -> tuple[Rule, ...]:
    node.expect_map("a mapping with 'table' and/or 'list'")
    node.check_keys({"table", "list"})
    rules: list[Rule] = []
    if node.get("table") is not None:
        rules += _parse_rule_table(node.require("table"), error, rate, outputs)
    if node.get("list") is not None:
        rules += _parse_rule_list(node.require("list"), error, rate, outputs)
    if not rules:
        raise node.error("no rules: give a 'table' or a 'list'")
    return tuple(rules)


def _parse_rule_table(node: Node, error: Variable, rate: Variable,
                      outputs: tuple[Variable, ...]) -> list[Rule]:
    node.check_keys({"rows", "columns", "outputs", "cells"})
    by_name = {error.name: error, rate.name: rate}
    rows_node, cols_node = node.require("rows"), node.require("columns")
    row_var, col_var = by_name.get(rows_node.as_str()), by_name.get(cols_node.as_str())
    for n, v in ((rows_node, row_var), (cols_node, col_var)):
        if v is None:
            raise n.error(f"'{n.as_str()}' is not an input of this controller "
                          f"(inputs: {', '.join(by_name)})")
    if row_var is col_var:
        raise cols_node.error("rows and columns must be different inputs")
    outs = list(outputs)
    onode = node.get("outputs")
    if onode is not None:
        names = [i.as_str() for i in onode.expect_seq("a list of output names")]
        omap = {o.name: o for o in outputs}
        for i, n in zip(onode.value, names):
            if n not in omap:
                raise i.error(f"unknown output '{n}' (outputs: {', '.join(omap)})")
        outs = [omap[n] for n in names]
    cells_node = node.require("cells")
    cells = cells_node.expect_map(f"a mapping of '{row_var.name}' term -> list of cells")
    rules = []
    for rname, rnode in cells.items():
        rline = cells_node.key_lines[rname]
        if row_var.term(rname) is None:
            raise FuzzygenError(f"unknown row term '{rname}' of '{row_var.name}' "
                                f"(terms: {', '.join(row_var.term_names)})",
                                file=node.file, line=rline, field=rnode.path)
        items = rnode.expect_seq(f"a list of {len(col_var.terms)} cells, one per '{col_var.name}' term")
        if len(items) != len(col_var.terms):
            raise rnode.error(f"row '{rname}' has {len(items)} cells, expected {len(col_var.terms)} "
                              f"(columns {', '.join(col_var.term_names)})")
        for cname, cnode in zip(col_var.term_names, items):
            where = f"rule table row '{rname}' column '{cname}'"
            parts = [p.strip() for p in cnode.as_str().split("/")]
            if len(parts) != len(outs):
                raise cnode.error(f"{where}: expected {len(outs)} term(s) "
                                  f"({'/'.join(o.name for o in outs)}), got '{cnode.as_str()}'")
            cons = []
            for out, part in zip(outs, parts):
                if out.term(part) is None:
                    raise cnode.error(f"unknown term '{part}' of output '{out.name}' in {where}; "
                                      f"'{out.name}' has terms {', '.join(out.term_names)}")
                cons.append(Clause(out.name, part))
            rules.append(Rule(antecedents=(Clause(row_var.name, rname), Clause(col_var.name, cname)),
                              consequents=tuple(cons), line=cnode.line, origin=where))
    missing = [t for t in row_var.term_names if t not in cells]
    if missing:
        raise cells_node.error(f"missing rule rows for '{row_var.name}' = {', '.join(missing)} "
                               f"(every cell of the table must be given)")
    return rules


def _parse_rule_list(node: Node, error: Variable, rate: Variable,
                     outputs: tuple[Variable, ...], inputs: list[Variable] | None = None) -> list[Rule]:
    by_name = {v.name: v for v in (inputs or (error, rate))}
    omap = {o.name: o for o in outputs}
    rules = []
    for idx, rnode in enumerate(node.expect_seq("a list of rules")):
        rnode.expect_map("a rule: {if: {...}, then: {...}}")
        rnode.check_keys({"if", "then", "connective", "weight"})
        where = f"rule {idx + 1}"
        conn = "and"
        cn = rnode.get("connective")
        if cn is not None:
            conn = cn.as_str()
            if conn not in ("and", "or"):
                raise cn.error(f"connective must be 'and' or 'or', got '{conn}'")
        weight = 1.0
        wn = rnode.get("weight")
        if wn is not None:
            weight = wn.as_number()
            if not 0.0 < weight <= 1.0:
                raise wn.error(f"weight must be in (0, 1], got {weight:g}")
        ifn = rnode.require("if")
        ants = []
        for vname, tnode in ifn.expect_map("a mapping of input -> term").items():
            var = by_name.get(vname)
            if var is None:
                raise FuzzygenError(f"unknown input '{vname}' in {where} (inputs: {', '.join(by_name)})",
                                    file=node.file, line=ifn.key_lines[vname], field=tnode.path)
            term, neg = _parse_term_ref(tnode, var, where)
            ants.append(Clause(vname, term, neg))
        if not ants:
            raise ifn.error(f"{where} has no condition")
        thn = rnode.require("then")
        cons = []
        for oname, tnode in thn.expect_map("a mapping of output -> term").items():
            out = omap.get(oname)
            if out is None:
                raise FuzzygenError(f"unknown output '{oname}' in {where} (outputs: {', '.join(omap)})",
                                    file=node.file, line=thn.key_lines[oname], field=tnode.path)
            term, neg = _parse_term_ref(tnode, out, where)
            if neg:
                raise tnode.error(f"{where}: 'not' is not allowed in a consequent")
            cons.append(Clause(oname, term))
        if not cons:
            raise thn.error(f"{where} has no consequent")
        rules.append(Rule(tuple(ants), tuple(cons), conn, weight, rnode.line, where))
    return rules


def _parse_pwm(node: Node | None, base: PwmSpec) -> PwmSpec:
    if node is None:
        return base
    fields = PwmSpec.__dataclass_fields__
    node.check_keys(set(fields))
    vals = {k: (node.require(k).as_number() if node.get(k) is not None else getattr(base, k)) for k in fields}
    spec = PwmSpec(**vals)
    if not spec.min_us < spec.neutral_us < spec.max_us:
        raise node.error(f"need min_us < neutral_us < max_us, got {spec.min_us:g}, "
                         f"{spec.neutral_us:g}, {spec.max_us:g}")
    span = min(spec.max_us - spec.neutral_us, spec.neutral_us - spec.min_us)
    if not 0 <= spec.deadband_us < span:
        raise node.error(f"deadband_us must be in [0, {span:g}), got {spec.deadband_us:g}")
    for k in ("forward_modifier", "reverse_modifier"):
        if getattr(spec, k) <= 0:
            raise node.error(f"{k} must be > 0, got {getattr(spec, k):g}", path=f"{node.path}.{k}")
    if not 0 <= spec.zero_band < 1:
        raise node.error(f"zero_band must be in [0, 1), got {spec.zero_band:g}")
    return spec


def _parse_vehicle(node: Node, controllers: dict[str, Controller]) -> VehicleSpec:
    node.check_keys({"controllers", "pwm", "thrusters", "supervisor", "vertical_trim"})
    rnode = node.require("controllers")
    rnode.check_keys(set(ROLES))
    roles = {}
    for role in ROLES:
        cn = rnode.require(role)
        cname = cn.as_str()
        if cname not in controllers:
            raise cn.error(f"no controller named '{cname}' (controllers: {', '.join(controllers)})")
        roles[role] = cname
        if not controllers[cname].roles_given:
            raise cn.error(f"the {role} controller '{cname}' is an FPD controller of the vehicle: give its "
                           f"inputs the roles 'error' and 'rate'")
    _check_role_outputs(rnode, roles, controllers)
    base = _parse_pwm(node.get("pwm"), PwmSpec())
    pwm = {t: base for t in THRUSTERS}
    tnode = node.get("thrusters")
    if tnode is not None:
        tnode.check_keys(set(THRUSTERS))
        for t, sub in tnode.expect_map().items():
            sub.check_keys({"pwm"})
            pwm[t] = _parse_pwm(sub.get("pwm"), base)
    snode = node.get("supervisor")
    sup = SupervisorSpec()
    if snode is not None:
        fields = SupervisorSpec.__dataclass_fields__
        snode.check_keys(set(fields))
        vals = {}
        for k in fields:
            sub = snode.get(k)
            if sub is None:
                vals[k] = getattr(sup, k)
            elif k == "hold_steps":
                vals[k] = sub.as_int()
                if not 0 <= vals[k] <= 65535:
                    raise sub.error(f"hold_steps must be in [0, 65535], got {vals[k]}")
            else:
                vals[k] = sub.as_number()
                if k in ("detect_range_m", "d_ref_m") and vals[k] <= 0:
                    raise sub.error(f"{k} must be > 0, got {vals[k]:g}")
                if k == "cruise_thrust" and not -1 <= vals[k] <= 1:
                    raise sub.error(f"cruise_thrust is a fraction of full thrust in [-1, 1], got {vals[k]:g}")
                if k == "brake_decel_mps2" and not 0.01 <= vals[k] <= 100:
                    raise sub.error(f"brake_decel_mps2 is the deceleration of full braking in [0.01, 100] m/s^2, "
                                    f"got {vals[k]:g}")
        sup = SupervisorSpec(**vals)
        if sup.d_ref_m >= sup.detect_range_m:
            raise snode.error(f"d_ref_m ({sup.d_ref_m:g}) must be below detect_range_m ({sup.detect_range_m:g})")
    trim = 0.0
    tr = node.get("vertical_trim")
    if tr is not None:
        trim = tr.as_number()
        if not -1 <= trim <= 1:
            raise tr.error(f"vertical_trim is a fraction of full thrust in [-1, 1], got {trim:g}")
    return VehicleSpec(roles=roles, pwm=pwm, supervisor=sup, line=node.line, vertical_trim=trim)


def _check_role_outputs(node: Node, roles: dict[str, str], controllers: dict[str, Controller]) -> None:
    want = {"distance": [("right", "left")], "orientation": [("right",), ("left",)], "depth": [("vertical",)]}
    for role, cname in roles.items():
        c = controllers[cname]
        got = sorted(tuple(sorted(o.thrusters)) for o in c.outputs)
        exp = sorted(tuple(sorted(t)) for t in want[role])
        if got != exp:
            desc = "; ".join(f"{o.name}: [{', '.join(o.thrusters)}]" for o in c.outputs)
            need = {"distance": "one output with thrusters [right, left]",
                    "orientation": "two outputs, one with thrusters [right] and one with [left]",
                    "depth": "one output with thrusters [vertical]"}[role]
            raise node.require(role).error(
                f"the {role} controller '{cname}' needs {need}; it has {desc}")


def output_for(controller: Controller, thruster: str) -> Variable:
    """The output of ``controller`` that drives ``thruster``."""
    return next(o for o in controller.outputs if thruster in o.thrusters)


def is_finite(x: float) -> bool:
    return math.isfinite(x)
