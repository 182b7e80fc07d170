"""Every bad-input case gets a status and a clear message, never a traceback."""

import dataclasses

import cv2
import numpy as np
import pytest

from lvs import status as st
from lvs.cli import main
from lvs.config import Rig, load_config
from lvs.frames import read_image
from lvs.measure import Measurer
from lvs.render import Spot, render

CFG = load_config()


@pytest.fixture(scope="module")
def good():
    return render(distance_m=0.6, psi_deg=90, seed=3)


@pytest.fixture(scope="module")
def meas():
    return Measurer(CFG)


def test_good_frame_is_ok(good, meas):
    m = meas.measure(good.image)
    assert m.status == st.OK and m.message == ""
    assert m.d == pytest.approx(0.6, rel=0.01)


def test_missing_file(tmp_path):
    img, fail = read_image(tmp_path / "nope.jpg")
    assert img is None and fail[0] == st.MISSING and "not found" in fail[1]


@pytest.mark.parametrize("content,needle", [
    (b"", "empty"),
    (b"this is not an image", "not a decodable image"),
    (b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, "not a decodable image"),
])
def test_unreadable_files(tmp_path, content, needle):
    p = tmp_path / "bad.png"
    p.write_bytes(content)
    img, fail = read_image(p)
    assert img is None and fail[0] == st.UNREADABLE and needle in fail[1]


def test_truncated_jpeg(tmp_path, good):
    p = tmp_path / "cut.jpg"
    p.write_bytes(good.encoded[: len(good.encoded) // 2])
    img, fail = read_image(p)
    assert fail[0] == st.UNREADABLE and "truncated" in fail[1]


def test_directory_as_file_is_unreadable(tmp_path):
    img, fail = read_image(tmp_path)
    assert fail[0] == st.UNREADABLE and "not a regular file" in fail[1]


def test_grey_single_channel(good, meas):
    grey = cv2.cvtColor(good.image, cv2.COLOR_BGR2GRAY)
    m = meas.measure(grey)
    assert m.status == st.GREY and "single-channel" in m.message


def test_grey_three_equal_channels(good, meas):
    grey = cv2.cvtColor(good.image, cv2.COLOR_BGR2GRAY)
    m = meas.measure(cv2.merge([grey, grey, grey]))
    assert m.status == st.GREY and "channels equal" in m.message


def test_bad_size_and_rescale(meas):
    small_cam = CFG.camera.scaled(1280, 720)
    fr = render(distance_m=0.6, psi_deg=90, seed=4, camera=small_cam)
    m = meas.measure(fr.image)
    assert m.status == st.BAD_SIZE
    assert "1280x720" in m.message and "1920x1080" in m.message and "--rescale" in m.message
    m2 = Measurer(CFG, rescale=True).measure(fr.image)
    assert m2.status == st.OK and m2.d == pytest.approx(0.6, rel=0.01)
    other = np.full((500, 500, 3), (10, 30, 30), np.uint8)
    m3 = Measurer(CFG, rescale=True).measure(other)
    assert m3.status == st.BAD_SIZE and "--rescale" not in m3.message


def test_unsupported_pixel_type(meas):
    m = meas.measure(np.zeros((1080, 1920, 3), np.float32))
    assert m.status == st.UNREADABLE and "pixel type" in m.message


def test_sixteen_bit_and_alpha_are_accepted(good, meas):
    rgba = cv2.cvtColor(good.image, cv2.COLOR_BGR2BGRA)
    assert meas.measure(rgba).status == st.OK
    assert meas.measure(good.image.astype(np.uint16) * 257).status == st.OK


def test_saturated(meas):
    img = np.full((1080, 1920, 3), 255, np.uint8)
    img[..., 0] = 254               # not grey
    m = meas.measure(img)
    assert m.status == st.SATURATED and "saturated" in m.message


def test_dark(meas):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 3, (1080, 1920, 3), dtype=np.uint8)
    m = meas.measure(img)
    assert m.status == st.DARK and "dark" in m.message


def test_no_dots(meas):
    fr = render(distance_m=0.6, psi_deg=90, seed=5, brightness=0.0)
    m = meas.measure(fr.image)
    assert m.status == st.NO_DOTS and "no laser-coloured blob" in m.message


def test_one_dot_when_a_dot_leaves_the_image(meas):
    # Render with the port laser far out to the side: its dot is off-image.
    rig = Rig(CFG.rig.right, (-1.5, CFG.rig.left[1]))
    fr = render(distance_m=0.6, psi_deg=90, seed=6, rig=rig)
    assert fr.truth["expected_status"] == "one_dot"
    m = meas.measure(fr.image)
    assert m.status == st.ONE_DOT and "starboard (L1)" in m.message
    assert m.L1 == pytest.approx(0.6, rel=0.01) and np.isnan(m.d)


def test_one_dot_at_oblique_angle_handled():
    # At psi = 45 deg with a wide rig one hit is beyond the frame edge.
    wide = dataclasses.replace(CFG, rig=Rig((0.6, 0.03), (-0.6, 0.03)))
    fr = render(distance_m=0.4, psi_deg=45, seed=7, rig=wide.rig)
    m = Measurer(wide).measure(fr.image)
    assert fr.truth["expected_status"] == m.status == st.ONE_DOT


def test_reflections_off_the_laser_lines_are_ignored(meas):
    cam = CFG.camera
    extras = (Spot(cam.cx + 300, cam.cy + 200, 3.0, peak_dn=600),
              Spot(cam.cx - 250, cam.cy + 80, 2.0, peak_dn=400),
              Spot(cam.cx + 40, cam.cy + 300, 2.5, peak_dn=500))
    fr = render(distance_m=0.6, psi_deg=100, seed=8, extras=extras)
    m = meas.measure(fr.image)
    # the line search never looks off the lines; the paper's front end
    # finds the reflections and the pairing ignores them
    assert m.status == st.OK and m.n_blobs == 2
    paper = Measurer(load_config(overrides={"detection": {"front_end": "paper"}}))
    mp = paper.measure(fr.image)
    assert mp.status == st.OK and mp.n_blobs >= 5
    assert mp.psi == pytest.approx(m.psi, abs=0.05)
    assert m.d == pytest.approx(0.6, rel=0.01)
    assert m.psi == pytest.approx(100, abs=3 * m.sigma_psi)


def test_dim_bubble_on_the_beam_loses_to_the_wall_dot(meas):
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    r = 0.45                       # a lit bubble on the starboard beam
    bubble = Spot(cam.cx + cam.fx * y1 / r, cam.cy + cam.fy * z1 / r, 2.5, peak_dn=500)
    fr = render(distance_m=0.6, psi_deg=90, seed=9, extras=(bubble,))
    m = meas.measure(fr.image)
    assert m.status == st.OK and m.d == pytest.approx(0.6, rel=0.01)


def test_bright_bubble_on_the_beam_is_ambiguous(meas):
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    # Wall at 0.3 m, bubble at 0.2 m on the starboard beam: both pairs are
    # geometrically plausible (psi 90 vs 153 deg) and the nearer blob is far
    # brighter, so neither the farthest-hit rule nor brightness decides.
    r = 0.2
    bubble = Spot(cam.cx + cam.fx * y1 / r, cam.cy + cam.fy * z1 / r, 8.0, peak_dn=6000)
    fr = render(distance_m=0.3, psi_deg=90, seed=10, extras=(bubble,))
    m = meas.measure(fr.image)
    assert m.status == st.AMBIGUOUS and "two dot pairs" in m.message


def test_too_many_blobs_is_ambiguous():
    cfg = dataclasses.replace(CFG, detection=dataclasses.replace(CFG.detection, max_blobs=4))
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    extras = tuple(Spot(cam.cx + cam.fx * y1 / r, cam.cy + cam.fy * z1 / r, 1.5, peak_dn=300)
                   for r in (0.2, 0.25, 0.3, 0.35, 0.4))
    fr = render(distance_m=0.8, psi_deg=90, seed=11, extras=extras)
    m = Measurer(cfg).measure(fr.image)
    # five lit bubbles and the dot on one beam: more than max_line_dots (3)
    assert m.status == st.AMBIGUOUS and "laser-like spots on the starboard" in m.message
    paper = dataclasses.replace(cfg, detection=dataclasses.replace(cfg.detection, front_end="paper"))
    m = Measurer(paper).measure(fr.image)
    assert m.status == st.AMBIGUOUS and "candidate blobs" in m.message


def test_out_of_range():
    cfg = load_config(overrides={"limits": {"max_range_m": 0.4}})
    fr = render(distance_m=0.6, psi_deg=90, seed=12)
    m = Measurer(cfg).measure(fr.image)
    assert m.status == st.OUT_OF_RANGE and "outside" in m.message


def test_every_status_is_documented():
    assert set(st.ALL) == st.HARD | st.SOFT | {st.OK}


# --- through the CLI: a directory run continues past bad files -------------

def test_cli_directory_with_bad_files(tmp_path, good, capsys):
    d = tmp_path / "frames"
    d.mkdir()
    good.save(d / "a_good.jpg")
    (d / "b_corrupt.jpg").write_bytes(b"\xff\xd8garbage\xff\xd9")
    (d / "c_empty.png").write_bytes(b"")
    cv2.imwrite(str(d / "d_grey.png"), cv2.cvtColor(good.image, cv2.COLOR_BGR2GRAY))
    (d / "notes.txt").write_text("not an image")
    out = tmp_path / "out.csv"
    rc = main(["measure", str(d), str(tmp_path / "missing.jpg"), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    lines = out.read_text().splitlines()
    assert len(lines) == 1 + 5                      # header + every frame
    rows = [dict(zip(lines[0].split(","), ln.split(","))) for ln in lines[1:]]
    by = {r["source"].rsplit("/", 1)[-1]: r["status"] for r in rows}
    assert by == {"a_good.jpg": "ok", "b_corrupt.jpg": "unreadable", "c_empty.png": "unreadable",
                  "d_grey.png": "grey", "missing.jpg": "missing"}
    assert "4 of 5 frame(s)" in err and "missing.jpg: missing" in err
    assert "Traceback" not in err


def test_cli_soft_failures_exit_zero(tmp_path):
    fr = render(distance_m=0.6, psi_deg=90, seed=13, brightness=0.0)
    fr.save(tmp_path / "nodots.jpg")
    assert main(["measure", str(tmp_path / "nodots.jpg"), "-q", "-o",
                 str(tmp_path / "o.csv")]) == 0


@pytest.mark.parametrize("value,status", [(0, st.DARK), (3, st.DARK), (255, st.SATURATED),
                                          (252, st.SATURATED)])
def test_constant_frames_are_dark_or_saturated(meas, value, status):
    img = np.full((CFG.camera.height, CFG.camera.width, 3), value, np.uint8)
    m = meas.measure(img)
    assert m.status == status and m.message


def _erase_dot(image, dot, half=25):
    """Paint a dot over with the wall just beside it."""
    out = image.copy()
    u, v = int(round(dot["u_true"])), int(round(dot["v_true"]))
    patch = out[v - half:v + half + 1, u + 3 * half:u + 5 * half + 1].copy()
    out[v - half:v + half + 1, u - half:u + half + 1] = patch
    return out


@pytest.mark.parametrize("side", [0, 1])
def test_one_visible_dot_is_one_dot(meas, side):
    fr = render(distance_m=0.7, psi_deg=80, seed=21)
    img = _erase_dot(fr.image, fr.truth["dots"][1 - side])
    m = meas.measure(img)
    assert m.status == st.ONE_DOT
    rng = m.L1 if side == 0 else m.L2
    assert rng == pytest.approx(fr.truth["L1" if side == 0 else "L2"], rel=0.01)


def test_psi_outside_the_limits_is_never_ok():
    cfg = load_config(overrides={"limits": {"psi_min_deg": 75.0}})
    fr = render(distance_m=0.4, psi_deg=60, seed=5)
    assert Measurer(CFG).measure(fr.image).status == st.OK
    m = Measurer(cfg).measure(fr.image)
    assert m.status == st.OUT_OF_RANGE and "psi" in m.message


def test_red_laser_on_a_red_wall():
    # a rust-red wall under white light lifts the red channel everywhere;
    # the paper's thresholds see the wall as laser-coloured
    fr = render(distance_m=0.5, psi_deg=100, seed=4, wall_rgb=(1.8, 0.7, 0.4),
                ambient_rgb=(60.0, 60.0, 60.0), texture_contrast=0.5)
    m = Measurer(CFG).measure(fr.image)
    assert m.status == st.OK
    # the textured wall under the dots limits them: the errors stay within
    # what the reported sigmas say
    ax = 0.5 * (fr.truth["L1"] + fr.truth["L2"])
    assert abs(m.d_axis - ax) <= 3 * m.sigma_d_axis
    assert abs(m.psi - 100) <= 3 * m.sigma_psi
    paper = Measurer(load_config(overrides={"detection": {"front_end": "paper"}}))
    assert paper.measure(fr.image).status != st.OK


@pytest.mark.parametrize("colour", ["green", "blue"])
def test_green_and_blue_lasers(colour):
    cfg = load_config(overrides={"lasers": {"colour": colour}})
    fr = render(distance_m=0.5, psi_deg=75, seed=6, laser_rgb=colour)
    m = Measurer(cfg).measure(fr.image)
    assert m.status == st.OK
    assert m.d == pytest.approx(0.5, rel=0.01) and m.psi == pytest.approx(75, abs=1.0)


def test_white_highlight_on_a_laser_line_is_not_a_dot():
    cam, rig = CFG.camera, CFG.rig
    # a clipped white highlight where the starboard dot of a 0.3 m wall would be
    u, v = cam.cx + cam.fx * rig.right[0] / 0.3, cam.cy + cam.fy * rig.right[1] / 0.3
    fr = render(distance_m=0.8, psi_deg=90, seed=9,
                extras=(Spot(u, v, 3.0, (1.0, 1.0, 1.0), 3000.0),))
    m = Measurer(CFG).measure(fr.image)
    assert m.status == st.OK and m.d_axis == pytest.approx(0.8, rel=0.01)


#: The pair checks and their sigma terms off (the previous behaviour).
_UNCHECKED = load_config(overrides={
    "detection": {"max_outward_skew_px": 99.0, "max_asymmetry_px": 99.0, "max_width_ratio": 99.0,
                  "beam_stops_at_wall": False},
    "uncertainty": {"skew_scale": 0.0, "width_scale": 0.0, "shift_scale": 0.0}})


def _bubble_before_wall(D, frac, peak):
    """A lit bubble on the starboard beam at frac x the wall's range: in the
    image it overlaps the wall's dot, just outwards along the line."""
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    rb = frac * D
    spot = Spot(cam.cx + cam.fx * y1 / rb, cam.cy + cam.fy * z1 / rb, 2.0, peak_dn=peak)
    return render(distance_m=D, psi_deg=90, seed=3, extras=(spot,))


def test_bubble_just_before_the_wall_is_refused_with_the_reason():
    fr = _bubble_before_wall(0.6, 0.9, 300)
    m = Measurer(CFG).measure(fr.image)
    assert m.status == st.AMBIGUOUS and "skewed outwards along its line" in m.message
    assert "starboard" in m.message
    # without the checks the merged dot gives a wrong angle, reported as
    # sure of itself
    off = Measurer(_UNCHECKED).measure(fr.image)
    assert off.status == st.OK and abs(off.psi - 90) > 4 * off.sigma_psi


def test_bubble_just_before_the_wall_with_little_skew_raises_sigma():
    """A smaller skew is not refused but its sigma term makes sigma_psi cover
    the error, and psi is not valid for the controller."""
    fr = _bubble_before_wall(1.0, 0.93, 600)
    m = Measurer(CFG).measure(fr.image)
    assert m.status == st.OK
    assert abs(m.psi - 90) <= 2 * m.sigma_psi
    assert m.sigma_psi > CFG.control.max_sigma_psi_deg
    assert m.d_axis == pytest.approx(1.0, rel=0.02)
    off = Measurer(_UNCHECKED).measure(fr.image)
    assert off.status == st.OK and abs(off.psi - 90) > 4 * off.sigma_psi


def test_spot_farther_along_the_beam_than_the_dot_is_refused():
    """A beam stops at the wall: with a laser-coloured spot farther along the
    starboard line (where the beam cannot reach) the nearer spot's pairing
    is not eligible, and the farther one gives an impossible angle."""
    cam, (y1, z1) = CFG.camera, CFG.rig.right
    far = Spot(cam.cx + cam.fx * y1 / 1.2, cam.cy + cam.fy * z1 / 1.2, 2.0, peak_dn=800)
    fr = render(distance_m=0.6, psi_deg=90, seed=3, extras=(far,))
    m = Measurer(CFG).measure(fr.image)
    assert m.status == st.AMBIGUOUS and "farther along a beam" in m.message
    off = Measurer(load_config(overrides={"detection": {"beam_stops_at_wall": False}})).measure(fr.image)
    assert off.status == st.OK


@pytest.mark.parametrize("key,value", [("max_width_ratio", 0.9), ("max_outward_skew_px", "x"),
                                       ("beam_stops_at_wall", 1), ("crowd_fraction", -1),
                                       ("twin_rescue", "yes"), ("twin_white_margin", 0),
                                       ("twin_prominence_ratio", 0.5), ("twin_window_margin", -1),
                                       ("twin_window_margin", "x"), ("max_symmetric_offline_px", -1),
                                       ("offline_asymmetry_ratio", "x"), ("beyond_reserve_pair", 1)])
def test_pair_check_settings_are_validated(key, value):
    from lvs.errors import ConfigError
    with pytest.raises(ConfigError, match=key):
        load_config(overrides={"detection": {key: value}})


def test_size_scale_is_validated():
    from lvs.errors import ConfigError
    with pytest.raises(ConfigError, match="uncertainty.size_scale"):
        load_config(overrides={"uncertainty": {"size_scale": "big"}})
    for bad in ("big", -1e-4):
        with pytest.raises(ConfigError, match="uncertainty.wide_scale"):
            load_config(overrides={"uncertainty": {"wide_scale": bad}})


def _family_frame(family, colour, D, seed, **over):
    """A scene-family frame and a Measurer with its rig written in (and
    *over* merged into the configuration)."""
    from lvs import families as fam
    from lvs.evaluate import _family_config
    sc, cam, rig = fam.scene(family, colour, D, seed, CFG.camera, CFG.rig)
    cfg = _family_config(cam, rig)
    if over:
        cfg = load_config(overrides={**{"camera": dataclasses.asdict(cam),
                                        "lasers": {"right": {"y": rig.right[0], "z": rig.right[1]},
                                                   "left": {"y": rig.left[0], "z": rig.left[1]},
                                                   "colour": colour}}, **over})
    return render(sc), Measurer(cfg)


def test_clipped_green_dot_whose_colour_fails_is_found_as_the_twin():
    """A tuning frame (walls, green laser on a yellow wall, 0.7 m): JPEG
    smears the white of the clipped port dot's core over its rim and the
    colour test fails; the port line's strongest peak is taken as the twin
    of the starboard dot, and the pair is ok and right.  Without the rescue
    the frame is one_dot."""
    fr, meas = _family_frame("walls", "green", 0.7, 4)
    m = meas.measure(fr.image)
    assert m.status == st.OK, m.message
    t = fr.truth
    assert abs(m.d_axis - 0.5 * (t["L1"] + t["L2"])) < 0.01 * t["d"]
    assert abs(m.psi - t["psi_deg"]) <= 4 * m.sigma_psi
    fr2, off = _family_frame("walls", "green", 0.7, 4, detection={"twin_rescue": False})
    assert off.measure(fr2.image).status == st.ONE_DOT


def test_twin_pass_reuses_the_refined_blobs(monkeypatch):
    """A tuning frame rescued by the twin (walls, green, 0.7 m): the twin
    pass refines again only the candidates whose refining window the twin
    changes; each (candidate, window) is refined once, fewer than the two
    passes' sum, and the measurement is the same."""
    from lvs.detect import Detector
    fr, meas = _family_frame("walls", "green", 0.7, 4)
    plain = meas.measure(fr.image)
    assert plain.status == st.OK, plain.message
    calls = []
    refine = Detector.refine

    def counted(self, bgr, cand, max_half=None):
        calls.append((cand.u, cand.v, cand.radius, self.window_half(cand, max_half)))
        return refine(self, bgr, cand, max_half)
    monkeypatch.setattr(Detector, "refine", counted)
    m = meas.measure(fr.image)
    n_first = len(meas.last_detection.candidates)
    assert len(calls) == len(set(calls)) < n_first + (n_first + 1)
    assert (m.status, m.psi, m.d, m.sigma_psi) == (plain.status, plain.psi, plain.d, plain.sigma_psi)


def test_faint_dot_whose_colour_fails_is_found_as_a_twin_in_the_pair_window():
    """A tuning frame (walls, blue laser, 2 m): JPEG washes the colour of the
    faint starboard dot (it lifts the laser channel 2.98 times what a white
    excess would, under the twin_white_margin of 3 asked of a line's
    strongest peak anywhere); inside the range window of the port dot and
    far from white, it is the twin, and the pair is ok and right.  Without twin_window_margin the frame is one_dot."""
    fr, meas = _family_frame("walls", "blue", 2.0, 4)
    m = meas.measure(fr.image)
    assert m.status == st.OK, m.message
    t = fr.truth
    assert abs(m.d_axis - 0.5 * (t["L1"] + t["L2"])) < 0.01 * t["d"]
    assert abs(m.psi - t["psi_deg"]) <= 4 * m.sigma_psi
    fr2, off = _family_frame("walls", "blue", 2.0, 4, detection={"twin_window_margin": 0})
    assert off.measure(fr2.image).status == st.ONE_DOT


def test_symmetric_light_off_the_laser_line_is_not_paired_as_a_dot():
    """A tuning frame of line_lights (red, 0.5 m): the port dot, with two
    lights beside it, is no candidate, and a red light 2.7 px off the port
    laser's line, nearer than the wall, is paired instead; without the
    off-line check the frame is ok with d 53 % off (psi untrusted).  The
    light's profile is symmetric, so it is no dot pulled off the line by a
    spot: refused, ambiguous."""
    fr, meas = _family_frame("line_lights", "red", 0.5, 1)
    m = meas.measure(fr.image)
    assert m.status == st.AMBIGUOUS and "off its laser's line" in m.message, m.message
    fr2, off = _family_frame("line_lights", "red", 0.5, 1,
                             detection={"max_symmetric_offline_px": 0},
                             limits={"psi_margin_sigma": 0.0})
    m2 = off.measure(fr2.image)
    assert m2.status == st.OK and abs(m2.d - fr.truth["d"]) > 0.05 * fr.truth["d"]


def test_wide_dot_term_covers_a_wide_dot_close_up():
    """A tuning frame (lighting, green, 0.3 m; beam 3 mm, dots 4.3 px wide,
    JPEG quality 71): without the wide-dot term sigma_psi (0.19 deg) is 4.2
    times smaller than the psi error, a wrong value reported ok; with it
    the error is within 4 sigma_psi."""
    fr, meas = _family_frame("lighting", "green", 0.3, 6)
    m = meas.measure(fr.image)
    t = fr.truth
    assert m.status == st.OK, m.message
    assert abs(m.psi - t["psi_deg"]) <= 4 * m.sigma_psi
    fr2, off = _family_frame("lighting", "green", 0.3, 6, uncertainty={"wide_scale": 0})
    m2 = off.measure(fr2.image)
    assert m2.status == st.OK and abs(m2.psi - t["psi_deg"]) > 4 * m2.sigma_psi
    assert m.sigma_psi > m2.sigma_psi


def test_white_highlight_on_a_blocked_beams_line_is_not_a_twin(meas):
    """One beam blocked and a clipped white highlight on its line at the
    wall's range: the highlight lifts every channel alike, so it is no twin
    and the frame stays one_dot."""
    clean = render(distance_m=0.6, psi_deg=90, seed=4, laser_gain=(1.0, 0.0))
    t = clean.truth["dots"][0]
    cam, (ly, lz) = CFG.camera, CFG.rig.left
    u, v = cam.cx + cam.fx * ly / t["L"], cam.cy + cam.fy * lz / t["L"]
    fr = render(distance_m=0.6, psi_deg=90, seed=4, laser_gain=(1.0, 0.0),
                extras=(Spot(u, v, 2.0, (1.0, 1.0, 1.0), 2000.0),))
    m = meas.measure(fr.image)
    assert m.status == st.ONE_DOT, m.message
    assert meas.last_detection.reserve[1] is None


def test_dot_whose_fine_centroid_does_not_settle_is_refused():
    """A tuning frame of line_lights (red, 0.3 m): a light on the port line
    nearer than the wall was paired as its dot (psi 20 deg off, sigma_psi
    0.4 deg) before; its fine centroid leaves the coarse one, so the frame
    is refused with the reason."""
    fr, meas = _family_frame("line_lights", "red", 0.3, 1)
    m = meas.measure(fr.image)
    assert m.status == st.AMBIGUOUS and "fine centroid did not settle" in m.message


def test_washed_out_peak_farther_along_a_beam_makes_its_dot_ambiguous():
    """The starboard beam's dot is drawn as a spot whose colour the JPEG
    washes out (refused by the colour test alone, far from white) at the
    wall's range, and a red lit bubble on the same line nearer the camera
    (0.5 m, wall 0.6 m).  The beam stops at the wall: the bubble is no wall
    dot, and the frame is ambiguous with that reason; without the check
    (``beyond_reserve_fraction`` 0) the reason is another one."""
    cam, (ly, lz) = CFG.camera, CFG.rig.right

    def on_line(L):
        return cam.cx + cam.fx * ly / L, cam.cy + cam.fy * lz / L
    fr = render(distance_m=0.6, psi_deg=90, seed=4, laser_gain=(0.0, 1.0),
                extras=(Spot(*on_line(0.5), 1.2, (1.0, 0.1, 0.05), 800.0),
                        Spot(*on_line(0.6), 2.0, (1.0, 0.8, 0.75), 300.0)))
    meas = Measurer(CFG)
    m = meas.measure(fr.image)
    assert m.status == st.AMBIGUOUS and "farther along that beam" in m.message, m.message
    (rc, ratio), = meas.last_detection.reserves[0]
    assert rc.range_m == pytest.approx(0.6, rel=0.02) and ratio >= CFG.detection.twin_window_margin
    m0 = Measurer(load_config(overrides={"detection": {"beyond_reserve_fraction": 0}})).measure(fr.image)
    assert "farther along that beam" not in m0.message


def test_beyond_reserve_fraction_is_validated():
    from lvs.errors import ConfigError
    for bad in ("many", -0.1):
        with pytest.raises(ConfigError, match="detection.beyond_reserve_fraction"):
            load_config(overrides={"detection": {"beyond_reserve_fraction": bad}})


def test_psi_reaching_a_limit_within_sigma_is_not_ok():
    """A frame of the used acceptance set (mixed, blue, 2 m, seed 220018;
    diagnostic material, no dot visible): two spots on the beams give psi =
    156 +- 6 deg (true 116), inside [20, 160] but not by one sigma.  With
    limits.psi_margin_sigma 0 it is a wrong value reported ok."""
    fr, meas = _family_frame("mixed", "blue", 2.0, 220018)
    t = fr.truth
    m = meas.measure(fr.image)
    assert m.status == st.OUT_OF_RANGE and "reaches the limits" in m.message, m.message
    fr2, off = _family_frame("mixed", "blue", 2.0, 220018, limits={"psi_margin_sigma": 0.0})
    m2 = off.measure(fr2.image)
    assert m2.status == st.OK and abs(m2.d - t["d"]) > 0.05 * t["d"]


def test_washed_out_pair_farther_along_both_beams_makes_the_pair_ambiguous():
    """A frame of the used acceptance set (mixed, green, 0.5 m, seed 230001;
    diagnostic material): both wall dots have clipped cores whose colour the
    JPEG washes out (refused by the colour test alone), and a green lit
    bubble in each beam nearer the camera is paired instead (d 0.32 m
    against 0.5).  The two washed-out peaks lie farther along both beams at
    ranges one wall fits: ambiguous, with that reason.  Without the check
    (``beyond_reserve_pair`` false) the frame is ok with the wrong d."""
    fr, meas = _family_frame("mixed", "green", 0.5, 230001)
    t = fr.truth
    m = meas.measure(fr.image)
    assert m.status == st.AMBIGUOUS and "farther along both beams" in m.message, m.message
    fr2, off = _family_frame("mixed", "green", 0.5, 230001, detection={"beyond_reserve_pair": False})
    m2 = off.measure(fr2.image)
    assert m2.status == st.OK and abs(m2.d - t["d"]) > 0.05 * t["d"]


@pytest.mark.parametrize("value", [-1.0, "x"])
def test_psi_margin_is_validated(value):
    from lvs.errors import ConfigError
    with pytest.raises(ConfigError, match="psi_margin_sigma"):
        load_config(overrides={"limits": {"psi_margin_sigma": value}})
