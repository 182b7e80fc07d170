"""Plots (matplotlib, Agg backend, PNG): scenario waveforms, trajectory, MFs, surfaces, campaign.

* :func:`waveforms` -- time waveforms like the paper's Figs. 12-15: d with d_hat and d_ref and
  the supervisor mode; T_N1; psi with psi_hat and psi_ref; T_N2 of RM and LM; the corrected
  (mixed, desaturated) thrusts; the ESC pulse widths; depth.
* :func:`trajectory` -- top-down view with the wall and the hull at a few instants.
* :func:`compare` -- C and reference runs of one scenario overlaid, with their difference.
* :func:`membership` -- the membership functions of every controller (Figs. 8-9).
* :func:`surfaces` -- the control surfaces (Fig. 11): scikit-fuzzy reference, the generated
  table (float32 bilinear lookup) and their difference, side by side.
* :func:`campaign` -- distributions of a randomised campaign.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 100
MODE_COLOURS = {0: "#dddddd", 1: "#cfe8cf", 2: "#f6d5a8"}   # cruise, avoid, hold
MODE_NAMES = ("cruise", "avoid", "hold")


#: PNGs larger than this are re-encoded with a 256-colour palette (the docs keep them small)
MAX_PNG_BYTES = 200_000


def _save(fig, path: Path) -> Path:
    """Render ``fig`` as PNG in memory and write it atomically (an interrupted plot leaves the
    previous file whole)."""
    import io

    from ..output import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    data = buf.getvalue()
    if len(data) > MAX_PNG_BYTES:
        from PIL import Image
        with Image.open(io.BytesIO(data)) as im:
            q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        buf = io.BytesIO()
        q.save(buf, format="png", optimize=True)
        data = buf.getvalue()
    atomic_write(path, data)
    return path


def _mode_bands(ax, t, mode):
    """Shade the supervisor modes behind a panel."""
    if t.size < 2:
        return
    dt = t[1] - t[0]
    start = 0
    for k in range(1, t.size + 1):
        if k == t.size or mode[k] != mode[start]:
            ax.axvspan(t[start] - dt / 2, t[k - 1] + dt / 2, color=MODE_COLOURS.get(int(mode[start]), "w"),
                       lw=0, zorder=0)
            start = k


def waveforms(res, path, i: int = 0, title: str | None = None) -> Path:
    """Waveforms of run ``i`` of a :class:`~fuzzygen.sim.scenario.Result`."""
    S = {k: v[i] for k, v in res.signals.items()}
    t = res.t
    has_depth = np.isfinite(S["depth_meas"]).any()
    n_rows = 7 if has_depth else 6
    fig, axes = plt.subplots(n_rows, 1, figsize=(8.5, 1.55 * n_rows + 0.8), sharex=True)
    mode = S["mode"].astype(int)
    for ax in axes[:2]:
        _mode_bands(ax, t, mode)
    ax = axes[0]
    ax.plot(t, S["d_true"], "k-", lw=1.4, label="d (true)")
    ax.plot(t, S["d_hat"], ".", color="tab:blue", ms=2.5, label=r"$\hat d$ (LVS)")
    ax.axhline(res.d_ref_m, color="tab:red", ls="--", lw=1, label=r"$d_{ref}$")
    band = res.scenario.settle_band_m
    ax.axhspan(res.d_ref_m - band, res.d_ref_m + band, color="tab:red", alpha=0.12, lw=0)
    ts = res.metric("settle_s", i)
    if np.isfinite(ts):
        ax.axvline(ts, color="tab:red", lw=0.8, ls=":")
    ax.set_ylabel("d [m]")
    top = np.nanmax(S["d_true"][np.isfinite(S["d_true"])]) if np.isfinite(S["d_true"]).any() else 1
    ax.set_ylim(min(0.0, np.nanmin(S["d_true"])) - 0.05, min(top, 3.5) + 0.1)
    handles = ax.get_legend_handles_labels()
    from matplotlib.patches import Patch
    extra = [Patch(color=MODE_COLOURS[k], label=MODE_NAMES[k]) for k in sorted(set(mode.tolist()))]
    ax.legend(handles[0] + extra, handles[1] + [p.get_label() for p in extra], loc="upper right",
              fontsize=7, ncol=3)
    ax = axes[1]
    ax.step(t, S["t_n1"], where="post", color="tab:green", lw=1.2)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel(r"$T_{N1}$")
    ax = axes[2]
    ax.plot(t, S["psi_true"], "k-", lw=1.2, label=r"$\psi$ (true)")
    ax.plot(t, S["psi_hat"], ".", color="tab:blue", ms=2.5, label=r"$\hat\psi$ (LVS)")
    ax.step(t, S["psi_ref"], where="post", color="tab:red", ls="--", lw=1, label=r"$\psi_{ref}$")
    lo = np.nanmin(np.r_[S["psi_true"], S["psi_ref"]])
    hi = np.nanmax(np.r_[S["psi_true"], S["psi_ref"]])
    ax.set_ylim(max(lo, -10) - 5, min(hi, 200) + 5)
    ax.set_ylabel(r"$\psi$ [deg]")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax = axes[3]
    ax.step(t, S["t_n2_rm"], where="post", color="tab:orange", lw=1.1, label=r"$T_{N2}$ RM")
    ax.step(t, S["t_n2_lm"], where="post", color="tab:purple", lw=1.1, label=r"$T_{N2}$ LM")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel(r"$T_{N2}$")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax = axes[4]
    ax.step(t, S["thrust_rm"], where="post", color="tab:orange", lw=1.1, label=r"$T_{RM}$")
    ax.step(t, S["thrust_lm"], where="post", color="tab:purple", lw=1.1, label=r"$T_{LM}$")
    ax.step(t, S["thrust_v"], where="post", color="tab:cyan", lw=0.9, label=r"$T_z$")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("corrected T")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax = axes[5]
    ax.step(t, S["pulse_rm"], where="post", color="tab:orange", lw=1.1, label="RM")
    ax.step(t, S["pulse_lm"], where="post", color="tab:purple", lw=1.1, label="LM")
    ax.step(t, S["pulse_v"], where="post", color="tab:cyan", lw=0.9, label="V")
    ax.axhspan(1450, 1550, color="k", alpha=0.08, lw=0)
    ax.set_ylim(980, 2020)
    ax.set_ylabel(r"pulse [$\mu$s]")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    if has_depth:
        ax = axes[6]
        ax.plot(t, S["z"], "k-", lw=1.2, label="depth")
        ref = res.scenario.depth_ref_m
        if ref is not None:
            ax.axhline(ref, color="tab:red", ls="--", lw=1, label=r"$z_{ref}$")
        ax.invert_yaxis()
        ax.set_ylabel("depth [m]")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, lw=0.3, alpha=0.6)
    m = res.summary(i)
    ctrl = f", {Path(res.scenario.controller).name}" if res.scenario.controller else ""
    head = title or f"{res.scenario.name} ({res.kind}{ctrl}): {res.scenario.description}"
    sub = (f"min d {m['min_distance_m']:.3f} m, settle {m['settle_s']:.1f} s, final error "
           f"{1e3 * m['final_error_m']:+.1f} mm" + (", COLLISION" if m["collided"] else ""))
    fig.suptitle(head + "\n" + sub, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)


def _hull(ax, vehicle, x, y, psi, **kw):
    c, s = np.cos(psi), np.sin(psi)
    pts = np.array([(vehicle.length / 2, vehicle.width / 2), (vehicle.length / 2, -vehicle.width / 2),
                    (-vehicle.length / 2, -vehicle.width / 2), (-vehicle.length / 2, vehicle.width / 2),
                    (vehicle.length / 2, vehicle.width / 2)])
    nx = x + c * pts[:, 0] - s * pts[:, 1]
    ey = y + s * pts[:, 0] + c * pts[:, 1]
    ax.plot(ey, nx, **kw)
    ax.plot([y, y + 0.6 * vehicle.length * s], [x, x + 0.6 * vehicle.length * c], lw=kw.get("lw", 1),
            color=kw.get("color", "k"))


def trajectory(res, path, vehicle=None, i: int = 0, every_s: float = 2.0) -> Path:
    """Top-down view (east right, north up) of run ``i`` with the wall."""
    from .scenario import load_vehicle
    vehicle = vehicle or load_vehicle(res.scenario)
    S = {k: v[i] for k, v in res.signals.items()}
    x, y, psi = S["x"], S["y"], np.radians(S["heading_deg"])
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    wall = res.scenario.wall
    n0, n1 = wall.normal
    # centred on the path's extent (not its mean, which a long hold pulls away from the start), with
    # room for the hull at both ends; the wall's point nearest the final position too, when near
    gap = x[-1] * n0 + y[-1] * n1 - wall.offset_m
    gap = gap if abs(gap) <= 3.0 else 0.0
    ex, ey = np.append(x, x[-1] - gap * n0), np.append(y, y[-1] - gap * n1)
    span = max(np.ptp(ey), np.ptp(ex), 1.0) + 1.0
    cy, cx = (np.min(ey) + np.max(ey)) / 2, (np.min(ex) + np.max(ex)) / 2
    # wall line: points p = offset n + s t
    s = np.linspace(-3 * span, 3 * span, 2)
    wx = wall.offset_m * n0 - s * n1
    wy = wall.offset_m * n1 + s * n0
    ax.plot(wy, wx, color="saddlebrown", lw=3, label="wall")
    mode = S["mode"].astype(int)
    colours = {0: "tab:gray", 1: "tab:green", 2: "tab:orange"}
    for k in range(len(x) - 1):
        ax.plot(y[k:k + 2], x[k:k + 2], color=colours[mode[k]], lw=1.5)
    step = max(1, int(round(every_s / (res.t[1] - res.t[0])))) if res.t.size > 1 else 1
    for k in range(0, len(x), step):
        _hull(ax, vehicle, x[k], y[k], psi[k], color="k", lw=0.6, alpha=0.5)
    _hull(ax, vehicle, x[-1], y[-1], psi[-1], color="tab:red", lw=1.2)
    ax.plot(y[0], x[0], "o", color="tab:blue", label="start")
    for m_, name in ((0, "cruise"), (1, "avoid"), (2, "hold")):
        if (mode == m_).any():
            ax.plot([], [], color=colours[m_], label=name)
    ax.set_xlim(cy - span / 2, cy + span / 2)
    ax.set_ylim(cx - span / 2, cx + span / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ctrl = f", {Path(res.scenario.controller).name}" if res.scenario.controller else ""
    ax.set_title(f"{res.scenario.name} ({res.kind}{ctrl}): top view, hull every {every_s:g} s", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def compare(res_a, res_b, path, i: int = 0) -> Path:
    """Two runs of the same scenario (e.g. C and reference) overlaid."""
    t = res_a.t
    fig, axes = plt.subplots(4, 1, figsize=(8.5, 8), sharex=True)
    for res, style in ((res_a, "-"), (res_b, "--")):
        S = {k: v[i] for k, v in res.signals.items()}
        axes[0].plot(t, S["d_true"], style, lw=1.2, label=f"d ({res.kind})")
        axes[1].plot(t, S["psi_true"], style, lw=1.2, label=f"psi ({res.kind})")
        axes[2].step(t, S["thrust_rm"], style, where="post", lw=1, label=f"T_RM ({res.kind})")
        axes[2].step(t, S["thrust_lm"], style, where="post", lw=1, label=f"T_LM ({res.kind})")
    diff = res_a.signals["d_true"][i] - res_b.signals["d_true"][i]
    axes[3].plot(t, 1e3 * diff, "k-", lw=1)
    axes[3].set_ylabel(r"$\Delta d$ [mm]")
    axes[0].axhline(res_a.d_ref_m, color="tab:red", ls=":", lw=1)
    axes[0].set_ylabel("d [m]")
    axes[1].set_ylabel(r"$\psi$ [deg]")
    axes[2].set_ylabel("corrected T")
    for ax in axes:
        ax.grid(True, lw=0.3)
        if ax is not axes[3]:
            ax.legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{res_a.scenario.name}: {res_a.kind} vs {res_b.kind}, max |d difference| "
                 f"{1e3 * np.max(np.abs(diff)):.2f} mm", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)


def membership(system, path) -> Path:
    """Membership functions of every variable of every controller (physical units)."""
    from .. import reference
    ctrls = list(system.controllers.values())
    fig, axes = plt.subplots(len(ctrls), 3, figsize=(11, 2.6 * len(ctrls)))
    axes = np.atleast_2d(axes)
    for r, c in enumerate(ctrls):
        for col, var in enumerate((c.error, c.rate) + tuple(c.outputs[:1])):
            ax = axes[r, col]
            x = reference.universe_array(var)
            for term in var.terms:
                ax.plot(x * var.scale, reference.membership(term.mf, x), lw=1.4, label=term.name)
            unit = "" if var.unit in ("1", "") else f" [{var.unit}]"
            ax.set_title(f"{c.name}: {var.name}{unit} (scale {var.scale:g})", fontsize=9)
            ax.set_ylim(-0.05, 1.3)
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=7, ncol=len(var.terms), loc="upper center")
        if len(c.outputs) > 1:
            axes[r, 2].set_title(axes[r, 2].get_title() + f"; {', '.join(o.name for o in c.outputs[1:])} alike",
                                 fontsize=8)
    fig.suptitle(f"{system.name}: membership functions (Figs. 8-9 reconstruction)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)


def surfaces(system, path, points: int = 61) -> Path:
    """Every output surface: scikit-fuzzy reference | generated table | difference.

    The reference is :func:`fuzzygen.reference.evaluate_fast`, the scikit-fuzzy system the
    generator samples (the same values as ``ControlSystemSimulation`` to ~1e-14,
    tests/test_evaluator.py), evaluated once per controller on the table grid and the plot grid.
    """
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401

    from .. import reference, sampling, tables
    items = [(c, o) for c in system.controllers.values() for o in c.outputs]
    # the figure generate reports (max over its check set, float32 table), for the caption; the
    # check-set statistics do not depend on the domain bounds, which are not computed here
    checked = {(r.controller.name, sr.surface.output.name): sr.f32.max
               for r in tables.tabulate(system, bounds=False) for sr in r.surfaces}
    fig = plt.figure(figsize=(12, 3.3 * len(items)))
    on_grid, on_plot = {}, {}
    for r, (c, o) in enumerate(items):
        xe = np.linspace(c.error.universe.min, c.error.universe.max, points)
        xd = np.linspace(c.rate.universe.min, c.rate.universe.max, points)
        E, D = np.meshgrid(xe, xd)
        if c.name not in on_grid:
            on_grid[c.name] = reference.evaluate_fast(c, *sampling.grid(c))
            on_plot[c.name] = reference.evaluate_fast(c, E, D)
        surf = sampling.Surface(c, o, on_grid[c.name][o.name])
        ref = on_plot[c.name][o.name]
        tab = tables.lookup_f32(surf, E, D)
        for col, (z, name) in enumerate(((ref, "scikit-fuzzy reference"),
                                         (tab, f"table {c.table.points[0]}x{c.table.points[1]} (float32 lookup)"))):
            ax = fig.add_subplot(len(items), 3, 3 * r + col + 1, projection="3d")
            ax.plot_surface(E * c.error.scale, D * c.rate.scale, z * o.scale, cmap="viridis", lw=0,
                            antialiased=False, rstride=2, cstride=2)
            ax.set_xlabel(f"{c.error.name} [{c.error.unit}]", fontsize=7)
            ax.set_ylabel(f"{c.rate.name} [{c.rate.unit}]", fontsize=7)
            ax.set_zlabel(o.name, fontsize=7)
            ax.tick_params(labelsize=6)
            ax.set_title(f"{o.name}: {name}", fontsize=8)
        ax = fig.add_subplot(len(items), 3, 3 * r + 3)
        diff = (tab - ref) * o.scale
        lim = max(float(np.max(np.abs(diff))), 1e-12)
        im = ax.imshow(diff, origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto",
                       extent=(xe[0] * c.error.scale, xe[-1] * c.error.scale, xd[0] * c.rate.scale,
                               xd[-1] * c.rate.scale))
        fig.colorbar(im, ax=ax, shrink=0.8)
        cs = checked[(c.name, o.name)]
        ax.set_title(f"table - reference (x k_tau): max {lim:.2g} on this {points}x{points} grid;\n"
                     f"{cs * o.scale:.3g} on generate's check set ({cs:.3g} normalised)", fontsize=7)
        ax.set_xlabel(c.error.name, fontsize=7)
        ax.set_ylabel(c.rate.name, fontsize=7)
        ax.tick_params(labelsize=6)
    fig.suptitle(f"{system.name}: control surfaces (Fig. 11), physical units", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return _save(fig, path)


def campaign(cres, path) -> Path:
    """Distributions of a campaign: min distance, settling time, initial conditions."""
    m = cres.metrics
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    ax = axes[0, 0]
    ax.hist(m["min_distance_m"], bins=40, color="tab:blue")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("min distance laser midpoint - wall [m]")
    ax.set_ylabel("runs")
    ax = axes[0, 1]
    st = m["settle_after_detect_s"]
    ok = np.isfinite(st)
    ax.hist(st[ok], bins=30, color="tab:green")
    ax.set_xlabel(f"settling time after detection [s] ({ok.sum()} of {st.size} settled)")
    ax = axes[1, 0]
    d0 = np.array([s.distance_m for s in cres.setups])
    p0 = np.array([s.psi_hat_deg for s in cres.setups])
    sc = ax.scatter(d0, p0, c=m["min_distance_m"], s=8, cmap="viridis_r")
    col = m["collided"].astype(bool)
    ax.scatter(d0[col], p0[col], marker="x", color="red", s=30, label="collision")
    fig.colorbar(sc, ax=ax, label="min distance [m]")
    ax.set_xlabel("initial distance [m]")
    ax.set_ylabel(r"initial $\hat\psi$ [deg]")
    if col.any():
        ax.legend(fontsize=8)
    ax = axes[1, 1]
    cur = np.array([s.current_mps * np.cos(np.radians(s.current_dir_deg)) for s in cres.setups])
    sc2 = ax.scatter(cur, m["final_error_m"], s=8, c=np.array([s.sigma_px for s in cres.setups]), cmap="plasma")
    fig.colorbar(sc2, ax=ax, label="LVS centroid noise sigma [px]")
    ax.scatter(cur[col], m["final_error_m"][col], marker="x", color="red", s=30)
    ax.set_xlabel("current component towards the wall [m/s]")
    ax.set_ylabel("final d - d_ref [m] (colour: noise px)")
    ax.set_ylim(-0.6, 0.6)
    for a in axes.flat:
        a.grid(True, lw=0.3)
    fig.suptitle(f"campaign '{cres.scenario.name}': {cres.seeds.size} runs, "
                 f"{int(np.sum(col))} collisions", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return _save(fig, path)
