"""Accuracy on rendered frames with noise, blur, wall texture and JPEG.

Tolerances come from the acceptance criteria or from the error model
(first-order propagation of the reported centroid sigma); the figures for
docs/lvs.md come from ``python -m lvs.evaluate`` over a larger grid.
"""

import dataclasses

import numpy as np
import pytest

from lvs.config import load_config
from lvs.detect import fine_centroid
from lvs.evaluate import predicted_sigma_psi_deg
from lvs.measure import Measurer
from lvs.render import Spot, render

CFG = load_config()
DISTANCES = (0.3, 0.4, 0.5, 0.6, 0.7, 1.0, 1.5, 2.0, 3.0)


@pytest.fixture(scope="module")
def grid():
    meas = Measurer(CFG)
    cases = [(D, 90) for D in DISTANCES]
    cases += [(0.3, p) for p in (45, 60, 120, 135)]
    cases += [(D, p) for D in (0.4, 0.5, 0.6, 0.7, 1.0, 1.5) for p in (45, 135)]
    cases += [(D, p) for D in (0.5, 0.7) for p in (60, 75, 105, 120)]
    cases += [(D, p) for D in (1.0, 2.0) for p in (70, 110)]
    out = []
    for i, (D, p) in enumerate(cases):
        fr = render(distance_m=D, psi_deg=p, seed=500 + i)
        out.append((D, p, fr.truth, meas.measure(fr.image)))
    return out


def test_all_frames_measured(grid):
    bad = [(D, p, m.status, m.message) for D, p, _, m in grid if m.status != "ok"]
    assert not bad


def test_axial_distance_within_one_percent_at_perpendicular(grid):
    for D, p, _, m in grid:
        if p == 90:
            assert abs(m.d_axis - D) / D <= 0.01, (D, m.d_axis)


def test_perpendicular_distance_within_one_percent_up_to_1p5m(grid):
    # Beyond ~1.5 m the angle is unresolved and d = d_axis sin(psi) inherits
    # its uncertainty (reported in sigma_d, see the next test).
    for D, p, _, m in grid:
        if p == 90 and D <= 1.5:
            assert abs(m.d - D) / D <= 0.01, (D, m.d)


def test_sigma_d_covers_the_distance_error(grid):
    z = np.array([abs(m.d - D) / m.sigma_d for D, p, _, m in grid])
    assert np.all(z <= 4.0)
    assert np.mean(z <= 2.0) >= 0.8


def test_psi_within_one_degree_up_to_0p6m(grid):
    # A regression check on this grid's seeds: not a guarantee for every wall texture (docs/lvs.md:
    # on held-out evaluate seeds one frame at 0.6 m with a dot on a nearly black patch is 2.6 deg off).
    cases = [(D, p, m) for D, p, _, m in grid if D <= 0.6]
    assert len(cases) >= 15
    for D, p, m in cases:
        assert abs(m.psi - p) <= 1.0, (D, p, m.psi, m.sigma_psi)


def test_psi_rms_within_one_degree_at_0p7m(grid):
    # At 0.7 m the RMS meets 1 deg, single frames may not (docs/lvs.md).
    e = np.array([m.psi - p for D, p, _, m in grid if D == 0.7])
    assert e.size >= 6
    assert np.sqrt(np.mean(e ** 2)) <= 1.0


def test_psi_rms_well_inside_one_degree_up_to_0p6m(grid):
    e = np.array([m.psi - p for D, p, _, m in grid if D <= 0.6])
    assert np.sqrt(np.mean(e ** 2)) <= 0.5


def test_perpendicular_distance_within_one_percent_at_any_angle_up_to_0p4m(grid):
    # d = d_axis sin(psi): at oblique angles its error is cot(psi) dpsi.
    for D, p, _, m in grid:
        if D <= 0.4:
            assert abs(m.d - D) / D <= 0.01, (D, p, m.d)


def _rms_sigma_px(m):
    return float(np.hypot(m.sigma_px1, m.sigma_px2) / np.sqrt(2.0))


def test_sigma_psi_follows_the_error_model(grid):
    for D, p, _, m in grid:
        if p == 90 and D <= 1.0:       # there the prior does not matter
            pred = predicted_sigma_psi_deg(D, CFG, _rms_sigma_px(m))
            assert m.sigma_psi == pytest.approx(pred, rel=0.1)


def test_sigma_psi_covers_the_error_beyond_close_range(grid):
    z = np.array([abs(m.psi - p) / m.sigma_psi for D, p, _, m in grid if D >= 0.5])
    assert z.size >= 15
    assert np.all(z <= 4.0)               # no gross under-estimate
    assert np.mean(z <= 2.0) >= 0.8       # ~95 % expected for a calibrated sigma
    assert np.median(z) >= 0.25           # and sigma is not inflated (~0.67 expected)


def test_sigma_psi_covers_the_error_close_up(grid):
    z = np.array([abs(m.psi - p) / m.sigma_psi for D, p, _, m in grid if D < 0.5])
    assert np.all(z <= 4.0)
    assert np.mean(z <= 2.0) >= 0.8


def test_centroid_error_matches_reported_sigma(grid):
    e, s, close = [], [], []
    for D, _, t, m in grid:
        fe = [m.s1_x - t["dots"][0]["u_true"], m.s1_y - t["dots"][0]["v_true"],
              m.s2_x - t["dots"][1]["u_true"], m.s2_y - t["dots"][1]["v_true"]]
        e += fe
        s += [m.sigma_px1, m.sigma_px1, m.sigma_px2, m.sigma_px2]
        if D <= 0.7:
            close += fe
    rms = float(np.sqrt(np.mean(np.square(e))))
    rms_sigma = float(np.sqrt(np.mean(np.square(s))))
    assert 0.6 * rms_sigma <= rms <= 1.4 * rms_sigma
    # Close up, the centroids are good to a few hundredths of a pixel.
    assert np.sqrt(np.mean(np.square(close))) <= 0.05


def _centroid_errors(cfg, D, psis, seeds):
    meas = Measurer(cfg)
    e = []
    for psi in psis:
        for seed in seeds:
            fr = render(distance_m=D, psi_deg=psi, seed=seed)
            m = meas.measure(fr.image)
            assert m.status == "ok"
            t = fr.truth["dots"]
            e += [m.s1_x - t[0]["u_true"], m.s1_y - t[0]["v_true"],
                  m.s2_x - t[1]["u_true"], m.s2_y - t[1]["v_true"]]
    return np.array(e)


def test_fine_centroid_beats_laser_channel_moments():
    """The luma/laser-channel windowed centroid with the albedo correction
    at least halves the error of plain laser-channel moments (JPEG chroma
    bias and the wall texture under the dot)."""
    coarse = load_config(overrides={"detection": {"fine_centroid": False}})
    args = (0.5, (60, 90, 120), (11, 12, 13))
    fine = _centroid_errors(CFG, *args)
    plain = _centroid_errors(coarse, *args)
    assert np.sqrt(np.mean(fine ** 2)) <= 0.5 * np.sqrt(np.mean(plain ** 2))


def test_albedo_correction_removes_texture_shift():
    off = load_config(overrides={"detection": {"albedo_correction": False}})
    args = (0.4, (75, 105), (21, 22, 23))
    on = _centroid_errors(CFG, *args)
    raw = _centroid_errors(off, *args)
    assert np.sqrt(np.mean(on ** 2)) <= 0.7 * np.sqrt(np.mean(raw ** 2))


def test_bubble_overlapping_a_dot_raises_its_sigma():
    """A lit bubble overlapping the wall dot merges with it into one blob and
    pulls its centroid off the laser's image line: the off-line term, and
    the outward-skew and width terms of the pair checks, raise that dot's
    sigma until sigma_psi covers the psi error, and the controller input
    marks psi invalid.  Without them only the asymmetry term is left, which
    sees little of it (docs/lvs.md)."""
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    D = 0.6
    u, v = cam.cx + cam.fx * y1 / D, cam.cy + cam.fy * z1 / D
    meas = Measurer(CFG)
    clean = meas.measure(render(distance_m=D, psi_deg=90, seed=3).image)
    sym = max(b.asymmetry_px for b in meas.last_blobs)
    fr = render(distance_m=D, psi_deg=90, seed=3,
                extras=(Spot(u + 4, v + 2, 2.5, peak_dn=400),))
    m = meas.measure(fr.image)
    assert m.status == "ok"
    t = fr.truth["dots"][0]
    assert np.hypot(m.s1_x - t["u_true"], m.s1_y - t["v_true"]) > 0.3   # biased
    b1 = max(meas.last_blobs, key=lambda b: b.u)
    assert b1.asymmetry_px > max(0.2, 5 * sym)
    assert abs(m.psi - 90) > 2.0                                         # far off
    assert abs(m.psi - 90) <= 2 * m.sigma_psi                            # and said so
    assert m.sigma_psi > CFG.control.max_sigma_psi_deg                  # psi invalid for the controller
    assert m.sigma_px2 == pytest.approx(clean.sigma_px2, rel=0.05)
    # The off-line term and the pair-check terms (outward skew, width
    # against the other dot) each see the bubble: either alone makes
    # sigma_psi cover the error; without all of them the frame is
    # over-confident.
    new_off = {"skew_scale": 0.0, "width_scale": 0.0, "shift_scale": 0.0}
    line_only = Measurer(load_config(overrides={"uncertainty": new_off})).measure(fr.image)
    checks_only = Measurer(load_config(overrides={"uncertainty": {"line_scale": 0.0}})).measure(fr.image)
    none = Measurer(load_config(overrides={"uncertainty": dict(new_off, line_scale=0.0)})).measure(fr.image)
    for one in (line_only, checks_only):
        assert clean.sigma_px1 < one.sigma_px1 and abs(one.psi - 90) <= 2 * one.sigma_psi
    assert m.sigma_px1 ** 2 > 3 * none.sigma_px1 ** 2
    assert abs(none.psi - 90) > 4 * none.sigma_psi                       # over-confident without them


def test_off_line_term_leaves_lone_dots_and_flags_a_wrong_rig():
    """Lone dots sit on their lines within the lone-dot sigma (no change); a
    configuration whose laser height is 2 mm off the rendered rig puts every
    dot off its line, which raises sigma; a calibration's RMS residual widens
    the tolerance."""
    fr = render(distance_m=0.5, psi_deg=80, seed=21)
    base = Measurer(CFG).measure(fr.image)
    off = Measurer(load_config(overrides={"uncertainty": {"line_scale": 0.0}})).measure(fr.image)
    assert base.status == off.status == "ok"
    assert (base.sigma_px1, base.sigma_px2) == (off.sigma_px1, off.sigma_px2)
    (yr, zr), (yl, zl) = CFG.rig.right, CFG.rig.left
    wrong = {"lasers": {"right": {"y": yr, "z": zr + 0.002}, "left": {"y": yl, "z": zl + 0.002}}}
    m = Measurer(load_config(overrides=wrong)).measure(fr.image)
    assert m.status == "ok" and min(m.sigma_px1, m.sigma_px2) > 10 * max(base.sigma_px1, base.sigma_px2)
    # a calibration whose residual is 5 px RMS tolerates the 2 mm (2.3 px) off the line
    cal = Measurer(dataclasses.replace(load_config(overrides=wrong), calibration={"rms_px": 5.0})).measure(fr.image)
    plain = Measurer(load_config(overrides={**wrong, "uncertainty": {"line_scale": 0.0}})).measure(fr.image)
    assert (cal.sigma_px1, cal.sigma_px2) == (plain.sigma_px1, plain.sigma_px2)


def test_clean_render_centroids_are_exact():
    """Without noise, texture and JPEG the centroid method itself is
    unbiased to a few thousandths of a pixel."""
    fr = render(distance_m=0.7, psi_deg=60, seed=1, jpeg_quality=None, texture_contrast=0,
                read_noise_dn=0, shot_gain=0)
    m = Measurer(CFG).measure(fr.image)
    t = fr.truth["dots"]
    err = np.array([m.s1_x - t[0]["u_true"], m.s1_y - t[0]["v_true"],
                    m.s2_x - t[1]["u_true"], m.s2_y - t[1]["v_true"]])
    assert np.abs(err).max() < 0.02
    # psi error allowed for 0.02 px centroid errors (sigma_psi scales with sigma_px).
    assert m.psi == pytest.approx(60, abs=predicted_sigma_psi_deg(0.7, CFG, 0.02))


def _textured_window(contrast, n=41, width=2.2, peak=180.0):
    """A red dot and the ambient light on a wall whose albedo is a plane
    wave of the given relative contrast (BGR window, dot centre)."""
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
    c = n // 2 + 0.3
    albedo = 1.0 + contrast * np.cos(2 * np.pi * (xx + 0.6 * yy) / 14.0 + 0.7)
    dot = peak * np.exp(-((xx - c) ** 2 + (yy - c) ** 2) / (2 * width ** 2))
    light = np.array([30.0, 32.0, 10.0]) + dot[..., None] * np.array([0.04, 0.06, 1.0])
    return np.clip(np.rint(albedo[..., None] * light), 0, 255).astype(np.uint8), c


def test_albedo_term_grows_with_the_wall_contrast():
    """The albedo term is s_b^4 kappa^2 / R^3: zero on a uniform wall and,
    for the same dot and ring, proportional to the square of the contrast."""
    psf = CFG.detection.psf_sigma_px
    norm = []
    for contrast in (0.0, 0.1, 0.3):
        win, c = _textured_window(contrast)
        fc = fine_centroid(win, c, c, 2.2 ** 2, psf)
        norm.append(fc.albedo / (fc.sigma_dot ** 2 - psf ** 2) ** 2)
    assert norm[0] == 0.0
    # kappa (std / mean of the ambient wall in the ring) is proportional to
    # the contrast; the ring radius R follows the fitted amplitude and width
    # of the dot, which the albedo changes by a few per cent: up to ~8 % in
    # R, ~25 % in R^3.
    assert norm[2] / norm[1] == pytest.approx(9.0, rel=0.25)


def test_dot_on_a_dark_uneven_patch_gets_a_larger_sigma():
    """The frame of docs/lvs.md with the port dot on a nearly black, partly
    cut-off patch of wall (0.6 m, 105 deg, evaluate seed 6, which the model
    was not fitted on): the same dot on a uniform wall is reported with a
    much smaller sigma, and the albedo term shrinks the frame's normalised
    psi error (3.2 sigma with it, 5.3 without)."""
    D, psi, seed = 0.6, 105, 1000 * 6 + 60 + 7 * 105
    fr = render(distance_m=D, psi_deg=psi, seed=seed)
    meas = Measurer(CFG)
    m = meas.measure(fr.image)
    blob = next(b for b in meas.last_blobs if b.u == m.s2_x)
    uniform = meas.measure(render(distance_m=D, psi_deg=psi, seed=seed,
                                  texture_contrast=0.0).image)
    b_uni = next(b for b in meas.last_blobs if b.u == uniform.s2_x)
    assert m.status == uniform.status == "ok"
    assert blob.albedo_px > 10 * b_uni.albedo_px
    assert m.sigma_px2 > 1.5 * uniform.sigma_px2
    no_term = Measurer(load_config(overrides={"uncertainty": {"albedo_scale": 0.0}}))
    m0 = no_term.measure(fr.image)
    assert abs(m.psi - psi) / m.sigma_psi < abs(m0.psi - psi) / m0.sigma_psi


def test_evaluate_sizes_another_rig(capsys):
    """``python -m lvs.evaluate --spacing-mm``: frames rendered and measured with that spacing
    (a wider rig resolves psi better: its predicted sigma_psi is smaller); bad values are refused."""
    from lvs import evaluate

    args = ["--seeds", "1", "--distances", "0.5", "--angles", "90"]
    rows = {}
    for spacing in ("50", "100"):
        assert evaluate.main(args + ["--spacing-mm", spacing]) == 0
        out = capsys.readouterr().out
        row = next(line for line in out.splitlines() if line.startswith("| 0.5 |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == "1/1"                     # the frame was measured
        rows[spacing] = cells
    head = next(line for line in out.splitlines() if line.startswith("| D (m)"))
    k = [c.strip() for c in head.strip("|").split("|")].index("predicted sigma_psi")
    pred = {s: float(c[k].split()[0].rstrip("°")) for s, c in rows.items()}
    assert pred["100"] < 0.7 * pred["50"]
    for bad in (["--spacing-mm", "0"], ["--fx", "-1"], ["--distances", "-1"]):
        with pytest.raises(SystemExit) as exc:
            evaluate.main(args[:2] + bad)
        assert exc.value.code == 2


def test_bubble_study_records_and_summary():
    """``python -m lvs.evaluate --bubbles`` on a one-frame grid: the record and the summary line."""
    from lvs import evaluate

    rows = evaluate.bubble_grid(distances=(0.6,), offsets=(4.0,), radii=(2.5,), peaks=(400,))
    assert len(rows) == 1 and rows[0]["m"] is not None
    r = rows[0]
    assert r["err"] > 0 and r["sigma_px"] > 0 and r["sigma_psi"] > 0
    line = evaluate.bubble_line(rows)
    assert line.startswith("merged bubbles over 1 of 1 frames measured ok")
    assert evaluate.bubble_line([{"m": None}]) == "merged bubbles: no frame measured"


def test_family_study_records_and_breakdown(tmp_path):
    """The acceptance benchmark's pieces: one frame measured and timed, its
    record, and the per-band table that counts it."""
    from lvs.evaluate import breakdown_table, family_study, row_record
    rows = family_study(["base"], [0], colours=("red",), distances=(0.5,), cache=tmp_path)
    assert len(rows) == 1 and (tmp_path / "base_red_0.5_0.jpg").exists()
    rec = row_record(rows[0])
    assert rec["expected"] == "ok" and rec["cpu_ms"] > 0 and rec["true_d"] == 0.5
    table = breakdown_table([rec], "band")
    ok = int(rec["status"] == "ok" and not rec["wrong"])
    assert f"| 0.3-0.7 m | 1 | {ok}/1" in table and table.count("\n") == 3


def test_size_term_grows_the_centroid_sigma_with_the_dot_width():
    """uncertainty.size_scale adds size_scale x the fitted dot width inside
    the scaled bracket; a wider dot (a long lens close up) gets more sigma,
    and the term is off at 0."""
    from lvs.detect import Blob
    unc = CFG.uncertainty
    meas = Measurer(CFG)
    off = Measurer(load_config(overrides={"uncertainty": {"size_scale": 0.0}}))
    for w in (1.5, 4.0, 8.0):
        b = Blob(0.0, 0.0, 2.0, 0.004, 1000.0, 255.0, width_px=w, albedo_px=0.002)
        s, s0 = meas._sigma(CFG, b), off._sigma(off.config, b)
        assert s ** 2 - s0 ** 2 == pytest.approx((unc.scale * unc.size_scale * w) ** 2, rel=1e-9)
    assert unc.size_scale > 0
    # a frame of a long lens close up: the term raises sigma_psi
    cam = {"width": 1920, "height": 1080, "fx": 1800.0, "fy": 1800.0, "cx": 1010.0, "cy": 510.0}
    cfg = load_config(overrides={"camera": cam})
    fr = render(distance_m=0.3, psi_deg=100, seed=31, camera=cfg.camera, rig=cfg.rig)
    m = Measurer(cfg).measure(fr.image)
    m0 = Measurer(load_config(overrides={"camera": cam, "uncertainty": {"size_scale": 0.0}})).measure(fr.image)
    assert m.status == m0.status == "ok"
    assert m.sigma_psi > 1.05 * m0.sigma_psi and m.psi == pytest.approx(m0.psi, abs=0.05)
    assert abs(m.psi - 100) <= 4 * m.sigma_psi


def test_wide_dot_term_does_not_widen_the_off_line_tolerance():
    """The off-line term's tolerance is 3 sigma of the lone-dot model
    without the wide-dot term: a wide dot pulled off its laser's line (a
    merged spot) gets the wide-dot variance on top of the full off-line
    term, never a smaller sigma than with wide_scale 0."""
    from lvs import geometry
    from lvs.detect import Blob
    unc, cam = CFG.uncertainty, CFG.camera
    ly, lz = CFG.rig.right
    off = load_config(overrides={"uncertainty": {"wide_scale": 0.0}})
    w = 6.0
    # a point on the starboard line at 0.3 m, moved 1.5 px across the line
    k = np.array([cam.fx * ly, cam.fy * lz])
    n = np.array([-k[1], k[0]]) / np.hypot(*k)
    u, v = np.array([cam.cx, cam.cy]) + k / 0.3 + 1.5 * n
    b = Blob(float(u), float(v), 6.0, 0.004, 1e5, 255.0, width_px=w, albedo_px=0.002)
    _, e = geometry.inverse_range(b.u - cam.cx, b.v - cam.cy, cam.fx, cam.fy, ly, lz)
    assert abs(float(e)) == pytest.approx(1.5, abs=1e-6)
    meas, meas0 = Measurer(CFG), Measurer(off)
    s, s0 = meas._sigma(CFG, b, 0), meas0._sigma(off, b, 0)
    assert s0 > 1.0      # the off-line term dominates
    assert s ** 2 - s0 ** 2 == pytest.approx((unc.wide_scale * w ** 3) ** 2, rel=1e-9)
    assert unc.wide_scale > 0
