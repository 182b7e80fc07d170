"""Symmetry properties of a controller, computed on the model (no evaluation): the reflection of
a membership function about 0, and whether one output is another's negation by construction.

``fuzzygen.fixed`` uses :func:`antisymmetric_outputs` to let ``fz_step_q15`` read one table for a
mirrored pair; ``fuzzygen lint`` reports the same properties (FZL012-FZL017).
"""

from __future__ import annotations

from .model import MF, Controller, Term, Variable


def mirror_mf(mf: MF) -> MF:
    """``mf`` reflected about 0 (x -> -x), in the same or the mirrored kind."""
    p = mf.params
    if mf.kind == "gaussmf":
        return MF("gaussmf", (-p[0], p[1]))
    if mf.kind == "gbellmf":
        return MF("gbellmf", (p[0], p[1], -p[2]))
    if mf.kind == "gauss2mf":
        return MF("gauss2mf", (-p[2], p[3], -p[0], p[1]))
    if mf.kind == "sigmf":
        return MF("sigmf", (-p[0], -p[1]))
    if mf.kind in ("dsigmf", "psigmf"):
        return MF(mf.kind, (-p[0], -p[1], -p[2], -p[3]))
    if mf.kind in ("smf", "zmf"):
        return MF("zmf" if mf.kind == "smf" else "smf", (-p[1], -p[0]))
    return MF(mf.kind, tuple(-v for v in reversed(p)))     # trimf, trapmf, pimf


def same_mf(a: MF, b: MF, tol: float = 1e-12) -> bool:
    return a.kind == b.kind and all(abs(x - y) <= tol * max(1.0, abs(x)) for x, y in zip(a.params, b.params))


def mirror_term(term: Term, into: Variable) -> Term | None:
    """The term of ``into`` whose membership function is ``term``'s reflected about 0."""
    want = mirror_mf(term.mf)
    return next((t for t in into.terms if same_mf(t.mf, want)), None)


#: Defuzzification methods that commute with reflecting the output about 0 (som and lom swap).
MIRROR_DEFUZZ = ("centroid", "bisector", "mom")


def antisymmetric_outputs(c: Controller, a: str, b: str) -> bool:
    """Whether the rule base makes ``b(e, de) = -a(e, de)`` everywhere, by construction.

    True when ``b`` is ``a`` reflected about 0 (universe mirrored point for point, same
    defuzzification, one that commutes with the reflection) and every rule concludes either
    on neither output or on ``a`` with some term and on ``b`` with exactly that term's mirror
    image (same weight, as one rule). The firing strengths are then the same for both outputs,
    ``b``'s aggregated set is ``a``'s reflected, and so is its defuzzified value (up to the
    floating-point order of the sums). No reference evaluation is needed.
    """
    try:
        va, vb = c.output(a), c.output(b)
    except StopIteration:
        return False
    ua, ub = va.universe, vb.universe
    if va.defuzzify != vb.defuzzify or va.defuzzify not in MIRROR_DEFUZZ:
        return False
    if not (ub.points == ua.points and ub.min == -ua.max and ub.max == -ua.min):
        return False
    for r in c.rules:
        ca = [k for k in r.consequents if k.variable == a]
        cb = [k for k in r.consequents if k.variable == b]
        if not ca and not cb:
            continue
        if len(ca) != 1 or len(cb) != 1 or ca[0].negated or cb[0].negated:
            return False
        ta = va.term(ca[0].term)
        m = mirror_term(ta, vb) if ta is not None else None
        if m is None or m.name != cb[0].term:
            return False
    return True


__all__ = ["mirror_mf", "same_mf", "mirror_term", "MIRROR_DEFUZZ", "antisymmetric_outputs"]
