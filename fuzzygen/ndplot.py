"""Figures of controllers of 1, 3 or 4 inputs (``fuzzygen plot``): their membership functions and,
per output, its surface over each pair of inputs with the other inputs held at stated values
(default: the middle of their universes), beside the N-D table's error there."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import numpy as np

from .errors import FuzzygenError
from .model import Controller


def held_values(controller: Controller, at: dict[str, float]) -> dict[str, float]:
    """The normalised value each input is held at where it is not on a plot axis: ``at`` (physical
    units, value = scale x normalised) or the middle of its universe."""
    out = {}
    for v in controller.inputs:
        u = v.universe
        if v.name in at:
            x = at[v.name] / v.scale
            if not u.min <= x <= u.max:
                raise FuzzygenError(f"{v.name}={at[v.name]:g} is outside the input's range "
                                    f"[{u.min * v.scale:g}, {u.max * v.scale:g}] (physical units)",
                                    field="--at")
            out[v.name] = x
        else:
            out[v.name] = (u.min + u.max) / 2
    return out


def membership(controller: Controller, path) -> Path:
    """Every input's and output's membership functions (physical units)."""
    import matplotlib.pyplot as plt

    from . import reference
    from .sim.plots import _save

    vars_ = list(controller.inputs) + list(controller.outputs)
    cols = min(3, len(vars_))
    rows = -(-len(vars_) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 2.6 * rows), squeeze=False)
    for k, var in enumerate(vars_):
        ax = axes[k // cols, k % cols]
        x = reference.universe_array(var)
        for term in var.terms:
            ax.plot(x * var.scale, reference.membership(term.mf, x), lw=1.4, label=term.name)
        kind = "input" if k < controller.dims else "output"
        unit = "" if var.unit in ("1", "") else f" [{var.unit}]"
        ax.set_title(f"{kind} {var.name}{unit} (scale {var.scale:g})", fontsize=9)
        ax.set_ylim(-0.05, 1.3)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, ncol=min(len(var.terms), 4), loc="upper center")
    for k in range(len(vars_), rows * cols):
        axes[k // cols, k % cols].axis("off")
    fig.suptitle(f"{controller.name}: membership functions ({controller.dims} input(s))", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return _save(fig, path)


def surfaces(controller: Controller, path, at: dict[str, float], points: int = 41) -> Path:
    """Per output and pair of inputs: the reference surface (scikit-fuzzy's inference,
    :func:`fuzzygen.reference.evaluate_fast_at`) with the other inputs at ``held_values``, and the
    float32 N-D table's lookup minus it on the same grid. One input: the curve and the error."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401

    from . import ndtable, reference
    from .sim.plots import _save

    held = held_values(controller, at)
    ins = controller.inputs
    grid = ndtable.NdGrid.of(controller, controller.table.points)
    tabs = ndtable.sample(controller, grid)
    n32 = grid.nodes_f32()
    pairs = list(combinations(range(len(ins)), 2)) or [(0,)]
    items = [(o, p) for o in controller.outputs for p in pairs]
    fig = plt.figure(figsize=(10, 3.4 * len(items)))
    held_txt = ", ".join(f"{v.name} = {held[v.name] * v.scale:g}" for v in ins)
    for r, (o, pair) in enumerate(items):
        axes_x = [np.linspace(ins[k].universe.min, ins[k].universe.max, points) for k in pair]
        mesh = np.meshgrid(*axes_x, indexing="xy") if len(pair) == 2 else [axes_x[0]]
        x = {v.name: np.full(mesh[0].shape, held[v.name]) for v in ins}
        for k, m in zip(pair, mesh):
            x[ins[k].name] = m
        ref = reference.evaluate_fast_at(controller, x)[o.name]
        tab = ndtable.lookup(tabs[o.name].astype(np.float32), n32, [x[v.name] for v in ins])
        diff = (tab - ref) * o.scale
        lim = max(float(np.max(np.abs(diff))), 1e-12)
        others = ", ".join(f"{ins[k].name} = {held[ins[k].name] * ins[k].scale:g}"
                           for k in range(len(ins)) if k not in pair) or "none"
        if len(pair) == 1:
            v = ins[0]
            ax = fig.add_subplot(len(items), 2, 2 * r + 1)
            ax.plot(axes_x[0] * v.scale, ref * o.scale, lw=1.4, label="reference")
            ax.plot(axes_x[0] * v.scale, tab * o.scale, lw=0.8, ls="--", label="table (float32)")
            ax.set_xlabel(v.name, fontsize=7)
            ax.set_ylabel(o.name, fontsize=7)
            ax.legend(fontsize=7)
            ax.set_title(f"{o.name} over {v.name}", fontsize=8)
            ax = fig.add_subplot(len(items), 2, 2 * r + 2)
            ax.plot(axes_x[0] * v.scale, diff, lw=1.0)
            ax.set_xlabel(v.name, fontsize=7)
        else:
            a, b = (ins[k] for k in pair)
            ax = fig.add_subplot(len(items), 2, 2 * r + 1, projection="3d")
            ax.plot_surface(mesh[0] * a.scale, mesh[1] * b.scale, ref * o.scale, cmap="viridis", lw=0,
                            antialiased=False)
            ax.set_xlabel(a.name, fontsize=7)
            ax.set_ylabel(b.name, fontsize=7)
            ax.set_zlabel(o.name, fontsize=7)
            ax.set_title(f"{o.name} over {a.name}, {b.name}; held: {others}", fontsize=8)
            ax = fig.add_subplot(len(items), 2, 2 * r + 2)
            im = ax.imshow(diff, origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto",
                           extent=(axes_x[0][0] * a.scale, axes_x[0][-1] * a.scale,
                                   axes_x[1][0] * b.scale, axes_x[1][-1] * b.scale))
            fig.colorbar(im, ax=ax, shrink=0.8)
            ax.set_xlabel(a.name, fontsize=7)
            ax.set_ylabel(b.name, fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_title(f"table {'x'.join(map(str, grid.sizes))} nodes - reference: max {lim:.3g} "
                     f"({100 * lim / ((o.universe.max - o.universe.min) * o.scale):.3g} % of range) on this slice",
                     fontsize=7)
    fig.suptitle(f"{controller.name}: output surfaces; inputs off the axes held at ({held_txt})", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)
