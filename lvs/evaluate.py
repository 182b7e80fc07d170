"""Accuracy study on rendered frames (the tables of ``docs/lvs.md``).

Renders a grid of distances and angles with the default scene (noise, blur,
wall texture, JPEG), measures every frame with the default configuration
and prints Markdown tables of the errors against the ground truth, next to
the first-order prediction of sigma_psi.

Run: ``python -m lvs.evaluate [--seeds N] [--first-seed K] [--spacing-mm B]
[--fx F]`` (seeds K to K + N - 1; the constants of the uncertainty model were
fitted on seeds 0-3, so ``--first-seed 4`` evaluates on frames they have not
seen; ``--spacing-mm`` and ``--fx`` evaluate another laser spacing or focal
length, to size a rig).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from .config import load_config
from .measure import Measurer
from .render import Spot, render

DISTANCES = (0.3, 0.4, 0.5, 0.6, 0.7, 1.0, 1.5, 2.0, 3.0)
ANGLES = (45, 60, 75, 90, 105, 120, 135)


def predicted_sigma_psi_deg(distance_m, config, sigma_px=None):
    """First-order sigma_psi at psi = 90 deg.

    ``sigma_L = L^2 sigma_px / (f r)`` per laser (r = |(y_i, z_i)|, the dot
    moving along its image line), the two lasers independent, and
    ``dpsi = dDelta / d_H`` at 90 deg.

    Parameters
    ----------
    distance_m : float
    config : lvs.config.Config
    sigma_px : float, optional
        Centroid sigma (default: the configured floor).

    Returns
    -------
    float
        Degrees.
    """
    s = config.uncertainty.sigma_px_floor if sigma_px is None else sigma_px
    r = math.hypot(*config.rig.right)
    f = config.camera.fx
    sig_L = distance_m ** 2 * s / (f * r)
    return math.degrees(math.sqrt(2.0) * sig_L / config.rig.d_h)


def run_grid(distances=DISTANCES, angles=ANGLES, seeds=3, config=None, first_seed=0,
             **scene):
    """Render and measure a grid; return one dict per frame.

    Frame seeds are ``1000 s + 100 D + 7 psi`` for ``s`` in
    ``first_seed .. first_seed + seeds - 1``.
    """
    cfg = config or load_config()
    # frames rendered with the rig and camera being evaluated
    scene.setdefault("camera", cfg.camera)
    scene.setdefault("rig", cfg.rig)
    meas = Measurer(cfg)
    rows = []
    for D in distances:
        for psi in angles:
            for s in range(first_seed, first_seed + seeds):
                seed = 1000 * s + int(round(100 * D)) + 7 * int(psi)
                fr = render(distance_m=D, psi_deg=psi, seed=seed, **scene)
                m = meas.measure(fr.image)
                rows.append({"D": D, "psi": psi, "seed": seed, "status": m.status,
                             "m": m, "truth": fr.truth})
    return rows


def bubble_grid(seed=3, distances=(0.4, 0.5, 0.6, 0.7, 1.0), offsets=(1.0, 2.0, 3.0, 4.0, 6.0, 8.0),
                radii=(1.5, 2.5, 4.0), peaks=(150, 400, 1200), config=None):
    """Frames with a lit bubble merged into the starboard dot; one dict per frame.

    For each (distance, offset, radius, peak) a bubble (:class:`lvs.render.Spot`)
    is placed ``offset`` px from the dot's true centroid in a random direction,
    on a wall at a random angle of 60-120 deg (the figures of docs/lvs.md,
    "Known limitation").  Each record has the dot's centroid error per
    coordinate (``err``, px), its reported ``sigma_px``, and the psi error and
    sigma_psi (deg); ``m`` is None when the frame was not measured ``ok``.
    """
    cfg = config or load_config()
    meas = Measurer(cfg)
    rng = np.random.default_rng(seed)
    rows = []
    for D in distances:
        for off in offsets:
            for rad in radii:
                for peak in peaks:
                    psi = float(rng.choice([60, 75, 90, 105, 120]))
                    s = int(rng.integers(1 << 30))
                    clean = render(distance_m=D, psi_deg=psi, seed=s, jpeg_quality=None, read_noise_dn=0,
                                   shot_gain=0, texture_contrast=0, camera=cfg.camera, rig=cfg.rig)
                    t = clean.truth["dots"][0]
                    a = rng.uniform(0, 2 * math.pi)
                    spot = Spot(t["u_true"] + off * math.cos(a), t["v_true"] + off * math.sin(a), rad, peak_dn=peak)
                    fr = render(distance_m=D, psi_deg=psi, seed=s, extras=(spot,), camera=cfg.camera, rig=cfg.rig)
                    m = meas.measure(fr.image)
                    row = {"D": D, "offset": off, "radius": rad, "peak": peak, "m": None}
                    if m.status == "ok":
                        t = fr.truth["dots"][0]
                        row.update(m=m, err=math.hypot(m.s1_x - t["u_true"], m.s1_y - t["v_true"]) / math.sqrt(2),
                                   sigma_px=m.sigma_px1, psi_err=m.psi - psi, sigma_psi=m.sigma_psi)
                    rows.append(row)
    return rows


def bubble_line(rows, config=None):
    """One line: how well the reported sigmas cover merged-bubble errors."""
    cfg = config or load_config()
    ok = [r for r in rows if r["m"] is not None]
    if not ok:
        return "merged bubbles: no frame measured"
    err = np.array([r["err"] for r in ok])
    sig = np.array([r["sigma_px"] for r in ok])
    pe = np.abs([r["psi_err"] for r in ok])
    sp = np.array([r["sigma_psi"] for r in ok])
    valid_off = np.mean((pe > 1.0) & (sp <= cfg.control.max_sigma_psi_deg))
    return (f"merged bubbles over {len(ok)} of {len(rows)} frames measured ok: dot error within 2 sigma_px "
            f"{np.mean(err <= 2 * sig) * 100:.0f} %, psi error within 2 sigma_psi {np.mean(pe <= 2 * sp) * 100:.0f} %, "
            f"psi valid (sigma_psi <= {cfg.control.max_sigma_psi_deg:g} deg) but more than 1 deg off "
            f"{valid_off * 100:.0f} %")


def table(rows, config=None):
    """Markdown table of errors per distance.

    The predicted sigma_psi uses the median centroid sigma reported for the
    frames at that distance (see :meth:`lvs.measure.Measurer._sigma`).
    """
    cfg = config or load_config()
    out = ["| D (m) | ok | max abs d_axis err, psi=90 | max abs d err, psi=90 | "
           "rms d err, all psi | max abs d err, all psi | rms psi err | "
           "max abs psi err | median sigma_psi | predicted sigma_psi | "
           "abs err <= 2 sigma | rms err/sigma | max err/sigma | abs psi err <= 1 deg |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for D in sorted({r["D"] for r in rows}):
        rs = [r for r in rows if r["D"] == D]
        ok = [r for r in rs if r["status"] == "ok"]
        if not ok:
            out.append(f"| {D:g} | 0/{len(rs)} | | | | | | | | | | | | |")
            continue
        p90 = [r for r in ok if r["psi"] == 90]
        ax = [abs(r["m"].d_axis - D) / D * 100 for r in p90] or [math.nan]
        dd = [abs(r["m"].d - D) / D * 100 for r in p90] or [math.nan]
        d_all = np.array([(r["m"].d - D) / D * 100 for r in ok])
        pe = np.array([r["m"].psi - r["psi"] for r in ok])
        sp = np.array([r["m"].sigma_psi for r in ok])
        spx = float(np.median([math.hypot(r["m"].sigma_px1, r["m"].sigma_px2) / math.sqrt(2)
                               for r in ok]))
        out.append(
            f"| {D:g} | {len(ok)}/{len(rs)} | {max(ax):.2f} % | {max(dd):.2f} % | "
            f"{np.sqrt((d_all ** 2).mean()):.2f} % | {np.abs(d_all).max():.2f} % | "
            f"{np.sqrt((pe ** 2).mean()):.2f} deg | "
            f"{np.abs(pe).max():.2f} deg | {np.median(sp):.2f} deg | "
            f"{predicted_sigma_psi_deg(D, cfg, spx):.2f} deg | "
            f"{np.mean(np.abs(pe) <= 2 * sp) * 100:.0f} % | "
            f"{np.sqrt(np.mean((pe / sp) ** 2)):.2f} | {np.abs(pe / sp).max():.2f} | "
            f"{np.mean(np.abs(pe) <= 1.0) * 100:.0f} % |")
    return "\n".join(out)


def centroid_table(rows):
    """Markdown line with the RMS centroid error per coordinate."""
    e = []
    for r in rows:
        if r["status"] != "ok":
            continue
        t, m = r["truth"]["dots"], r["m"]
        e.append([m.s1_x - t[0]["u_true"], m.s1_y - t[0]["v_true"],
                  m.s2_x - t[1]["u_true"], m.s2_y - t[1]["v_true"]])
    e = np.array(e)
    return (f"centroid error over {len(e)} frames: RMS per coordinate "
            f"{np.sqrt((e ** 2).mean()):.3f} px, mean {e.mean():+.3f} px, "
            f"99th percentile of |error| {np.percentile(np.abs(e), 99):.3f} px")


def coverage_line(rows, max_distance=None):
    """Markdown line with the normalised psi error ``(psi - psi_true) / sigma_psi``."""
    ok = [r for r in rows if r["status"] == "ok"
          and (max_distance is None or r["D"] <= max_distance)]
    z = np.array([(r["m"].psi - r["psi"]) / r["m"].sigma_psi for r in ok])
    where = "" if max_distance is None else f" up to {max_distance:g} m"
    return (f"psi error / sigma_psi over {len(z)} frames{where}: "
            f"RMS {np.sqrt(np.mean(z ** 2)):.2f}, "
            f"{np.mean(np.abs(z) <= 2) * 100:.1f} % within 2 sigma, worst {np.abs(z).max():.2f}")


def _family_config(cam, rig, base=None):
    """The measuring configuration of a family frame: the rig written in."""
    over = {"camera": {"width": cam.width, "height": cam.height, "fx": cam.fx, "fy": cam.fy,
                       "cx": cam.cx, "cy": cam.cy},
            "lasers": {"right": {"y": rig.right[0], "z": rig.right[1]},
                       "left": {"y": rig.left[0], "z": rig.left[1]}, "colour": rig.colour}}
    return load_config(path=base, overrides=over)


def family_frames(families, seeds, colours=None, distances=None, cache=None):
    """Render (or read from *cache*) the frames of scene families.

    Yields ``(key, encoded JPEG bytes, truth, camera, rig)``; with *cache*
    (a directory) each frame is written there once and read back later, so
    that several detector versions are measured on the same bytes.
    """
    import json
    from pathlib import Path
    from . import families as fam
    base = load_config()
    colours = colours or fam.COLOURS
    distances = distances or fam.DISTANCES
    for f, col, D, s in fam.frames(families, colours, distances, seeds):
        sc, cam, rig = fam.scene(f, col, D, s, base.camera, base.rig)
        key = f"{f}_{col}_{D:g}_{s}"
        if cache is not None:
            jp, tp = Path(cache) / f"{key}.jpg", Path(cache) / f"{key}.json"
            if jp.exists() and tp.exists():
                yield key, jp.read_bytes(), json.loads(tp.read_text()), cam, rig
                continue
        fr = render(sc)
        if cache is not None:
            fr.save(jp)
        yield key, fr.encoded, fr.truth, cam, rig


def family_study(families, seeds, colours=None, distances=None, cache=None, config_path=None):
    """Measure family frames; one dict per frame (see :func:`family_table`)."""
    import cv2
    from . import families as fam
    rows, meas = [], {}
    for key, enc, truth, cam, rig in family_frames(families, seeds, colours, distances, cache):
        ck = (cam, rig)
        img = cv2.imdecode(np.frombuffer(enc, np.uint8), cv2.IMREAD_COLOR)
        if ck not in meas:
            meas[ck] = Measurer(_family_config(cam, rig, config_path))
            meas[ck].measure(img)       # warm-up (first-call imports), not timed
        c0 = time.thread_time()
        m = meas[ck].measure(img, source=key)
        cpu_ms = 1e3 * (time.thread_time() - c0)
        f, col, D, s = key.rsplit("_", 3)
        D = float(D)
        wrong = strict = False
        if m.status == "ok":
            d_err = abs(m.d - truth["d"])
            ax_true = 0.5 * (truth["L1"] + truth["L2"])
            ax_err = abs(m.d_axis - ax_true) / ax_true
            p_bad = abs(m.psi - truth["psi_deg"]) > fam.psi_error_limit(m.sigma_psi)
            # strict: the literal test; wrong: d judged against its
            # own sigma too (beyond ~1.5 m d inherits the unresolved psi,
            # which sigma_d reports; the controller then gets d_axis).
            strict = d_err > 0.05 * truth["d"] or p_bad
            wrong = (ax_err > 0.05 or p_bad
                     or d_err > max(0.05 * truth["d"], 4.0 * m.sigma_d))
        rows.append({"family": f, "colour": col, "D": D, "key": key, "m": m, "truth": truth,
                     "status": m.status, "expected": truth["expected_status"], "wrong": wrong,
                     "strict": strict, "cpu_ms": cpu_ms})
    return rows


def row_record(r):
    """A JSON-able summary of one :func:`family_study` row."""
    m, t = r["m"], r["truth"]
    return {"key": r["key"], "family": r["family"], "colour": r["colour"], "D": r["D"],
            "status": r["status"], "expected": r["expected"], "wrong": bool(r["wrong"]),
            "strict": bool(r["strict"]), "cpu_ms": r.get("cpu_ms", math.nan), "message": m.message,
            "d": m.d, "d_axis": m.d_axis, "psi": m.psi, "sigma_psi": m.sigma_psi,
            "sigma_d": m.sigma_d, "true_d": t["d"], "true_psi": t["psi_deg"],
            "true_axis": 0.5 * (t["L1"] + t["L2"])}


def band_of(D):
    """The range band (``lvs.families.BANDS``) of distance *D*, as a label."""
    from . import families as fam
    for lo, hi in fam.BANDS:
        if lo - 1e-9 <= D <= hi + 1e-9:
            return f"{lo:g}-{hi:g} m"
    return f"{D:g} m"


def breakdown_table(recs, by):
    """Markdown table of :func:`row_record` dicts grouped by *by* (a key,
    or ``band`` for the range band): both visible ok and right, wrong value
    ok (strict), one visible one_dot, none visible not ok."""
    def key(r):
        return band_of(r["D"]) if by == "band" else r[by]
    groups = []
    for r in recs:
        if key(r) not in groups:
            groups.append(key(r))
    out = [f"| {by} | frames | both visible: ok and right | wrong value ok (strict) | "
           "one visible: one_dot | none visible: not ok |", "|---|---|---|---|---|---|"]
    for g in groups + ["all"]:
        rs = [r for r in recs if g == "all" or key(r) == g]
        vis = [r for r in rs if r["expected"] == "ok"]
        okr = sum(1 for r in vis if r["status"] == "ok" and not r["wrong"])
        one = [r for r in rs if r["expected"] == "one_dot"]
        none = [r for r in rs if r["expected"] == "no_dots"]
        pct = f" ({100.0 * okr / len(vis):.1f} %)" if vis else ""
        out.append(f"| {g} | {len(rs)} | {okr}/{len(vis)}{pct} | {sum(r['wrong'] for r in rs)} "
                   f"({sum(r['strict'] for r in rs)}) | "
                   f"{sum(1 for r in one if r['status'] == 'one_dot')}/{len(one)} | "
                   f"{sum(1 for r in none if r['status'] != 'ok')}/{len(none)} |")
    return "\n".join(out)


def family_table(rows):
    """Markdown table per family and colour: ok rate where both dots are
    visible, wrong values reported ok, one-dot behaviour, accuracy."""
    out = ["| family | colour | frames | both visible: ok and right | wrong value ok (strict) | one visible: one_dot | "
           "none visible: not ok | max abs d_axis err (ok) | abs psi err <= 1 deg, 0.3-0.7 m (ok) | "
           "psi err within 2 sigma (ok) |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    groups = sorted({(r["family"], r["colour"]) for r in rows},
                    key=lambda g: (g[0], ["red", "green", "blue"].index(g[1])))
    for g in groups + [("all", "all")]:
        rs = [r for r in rows if g == ("all", "all") or (r["family"], r["colour"]) == g]
        vis = [r for r in rs if r["expected"] == "ok"]
        one = [r for r in rs if r["expected"] == "one_dot"]
        none = [r for r in rs if r["expected"] == "no_dots"]
        ok = [r for r in rs if r["status"] == "ok" and not r["wrong"]]
        ax = [abs(r["m"].d_axis - 0.5 * (r["truth"]["L1"] + r["truth"]["L2"]))
              / (0.5 * (r["truth"]["L1"] + r["truth"]["L2"])) * 100 for r in ok]
        near = [abs(r["m"].psi - r["truth"]["psi_deg"]) for r in ok if r["D"] <= 0.7]
        z = [abs(r["m"].psi - r["truth"]["psi_deg"]) / r["m"].sigma_psi for r in ok]

        def frac(sel, pred):
            return f"{sum(1 for r in sel if pred(r))}/{len(sel)}" if sel else "-"
        out.append(
            f"| {g[0]} | {g[1]} | {len(rs)} | {frac(vis, lambda r: r['status'] == 'ok' and not r['wrong'])} | "
            f"{sum(r['wrong'] for r in rs)} ({sum(r['strict'] for r in rs)}) | {frac(one, lambda r: r['status'] == 'one_dot')} | "
            f"{frac(none, lambda r: r['status'] != 'ok')} | "
            f"{(max(ax) if ax else math.nan):.2f} % | "
            f"{(np.mean(np.array(near) <= 1.0) * 100 if near else math.nan):.0f} % | "
            f"{(np.mean(np.array(z) <= 2.0) * 100 if z else math.nan):.0f} % |")
    return "\n".join(out)


def main(argv=None):
    """Print the accuracy tables."""
    ap = argparse.ArgumentParser(description="LVS accuracy study on rendered frames")
    ap.add_argument("--seeds", type=int, default=3, help="frames per (distance, angle)")
    ap.add_argument("--first-seed", type=int, default=0, help="first seed index")
    ap.add_argument("--jpeg-quality", type=int, default=90)
    ap.add_argument("--texture", type=float, default=0.3, help="wall texture contrast")
    ap.add_argument("--distances", type=float, nargs="+", default=list(DISTANCES), metavar="M",
                    help="wall distances (m)")
    ap.add_argument("--angles", type=float, nargs="+", default=list(ANGLES), metavar="DEG",
                    help="wall angles psi (deg)")
    ap.add_argument("--spacing-mm", type=float, default=None,
                    help="laser spacing d_H (default: the configuration's, 50 mm), to size a rig")
    ap.add_argument("--fx", type=float, default=None, help="focal length in px (default: the configuration's)")
    ap.add_argument("--bubbles", action="store_true",
                    help="instead: frames with a lit bubble merged into a dot (bubble_grid) and how the "
                         "reported sigmas cover their errors")
    ap.add_argument("--families", nargs="+", metavar="NAME",
                    help="instead: the scene families (lvs.families; 'held-out' or 'tuning' for "
                         "those sets), --seeds frames per (family, colour, distance)")
    ap.add_argument("--cache", metavar="DIR", help="with --families: keep the rendered frames here")
    ap.add_argument("--list-wrong", action="store_true", help="with --families: list the "
                    "frames reported ok with a wrong value, and the visible pairs not ok")
    args = ap.parse_args(argv)
    if args.families:
        from . import families as fam
        names = []
        for n in args.families:
            names += list({"held-out": fam.HELD_OUT, "tuning": fam.TUNING}.get(n, [n]))
        bad = [n for n in names if n not in fam.FAMILIES]
        if bad:
            ap.error(f"unknown families {', '.join(bad)}; known: {', '.join(fam.FAMILIES)}")
        held = all(n in fam.HELD_OUT for n in names)
        first = args.first_seed + (fam.HELD_OUT_FIRST_SEED if held else 0)
        rows = family_study(names, range(first, first + args.seeds),
                            distances=tuple(args.distances) if args.distances != list(DISTANCES)
                            else None, cache=args.cache)
        print(f"seeds {first}-{first + args.seeds - 1}")
        print(family_table(rows))
        print("statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(
            {s: sum(1 for r in rows if r["status"] == s) for s in {r["status"] for r in rows}}.items())))
        if args.list_wrong:
            for r in rows:
                if r["strict"] or (r["expected"] == "ok" and r["status"] != "ok"):
                    m = r["m"]
                    print(f"  {r['key']}: {'WRONG ' if r['wrong'] else ('d-off ' if r['strict'] else '')}{m.status} d={m.d:.3f} "
                          f"(true {r['truth']['d']:.3f}) psi={m.psi:.1f}+-{m.sigma_psi:.1f} "
                          f"(true {r['truth']['psi_deg']:.1f}) {m.message}")
        return 0
    overrides = {}
    base = load_config()
    if args.spacing_mm is not None:
        if not args.spacing_mm > 0:
            ap.error("--spacing-mm must be positive")
        h = args.spacing_mm / 2000.0
        (_, zr), (_, zl) = base.rig.right, base.rig.left
        overrides["lasers"] = {"right": {"y": h, "z": zr}, "left": {"y": -h, "z": zl}}
    if args.fx is not None:
        if not args.fx > 0:
            ap.error("--fx must be positive")
        overrides["camera"] = {"fx": args.fx, "fy": args.fx * base.camera.fy / base.camera.fx}
    cfg = load_config(overrides=overrides) if overrides else base
    if args.bubbles:
        print(bubble_line(bubble_grid(config=cfg), cfg))
        return 0
    if not all(d > 0 for d in args.distances) or not all(0 < a < 180 for a in args.angles):
        ap.error("distances must be positive and angles within (0, 180) deg")
    rows = run_grid(distances=tuple(args.distances), angles=tuple(args.angles), seeds=args.seeds,
                    first_seed=args.first_seed, config=cfg, jpeg_quality=args.jpeg_quality,
                    texture_contrast=args.texture)
    print(table(rows, config=cfg))
    print()
    print(centroid_table(rows))
    print(coverage_line(rows))
    print(coverage_line(rows, 0.7))
    bad = [r for r in rows if r["status"] != "ok"]
    for r in bad:
        print(f"  D={r['D']:g} psi={r['psi']:g} seed={r['seed']}: {r['status']}: "
              f"{r['m'].message}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
