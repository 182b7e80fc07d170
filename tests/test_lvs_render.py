"""The synthetic frame generator is physically consistent."""

import json

import cv2
import numpy as np
import pytest

from lvs.config import load_config
from lvs.measure import Measurer
from lvs.render import hit_ranges, render

CFG = load_config()
CAM, RIG = CFG.camera, CFG.rig


def test_truth_is_the_pinhole_projection_of_the_hit_points():
    fr = render(distance_m=0.5, psi_deg=120, seed=1)
    t = fr.truth
    L1, L2 = hit_ranges(0.5, 120, RIG)
    assert (t["L1"], t["L2"]) == pytest.approx((L1, L2))
    assert t["L1"] < t["L2"] * 1.5 and t["L1"] != t["L2"]
    for dot, (ly, lz), L in zip(t["dots"], (RIG.right, RIG.left), (L1, L2)):
        assert dot["u_hit"] == pytest.approx(CAM.cx + CAM.fx * ly / L)
        assert dot["v_hit"] == pytest.approx(CAM.cy + CAM.fy * lz / L)
        # The centroid of the footprint is the hit point up to perspective.
        assert abs(dot["u_true"] - dot["u_hit"]) < 0.05
    assert fr.image.shape == (1080, 1920, 3) and fr.image.dtype == np.uint8


def _spot_size(D, psi):
    fr = render(distance_m=D, psi_deg=psi, seed=2, jpeg_quality=None, texture_contrast=0,
                read_noise_dn=0, shot_gain=0, blur_px=0, brightness=0.5)
    d = fr.truth["dots"][0]
    u, v = int(round(d["u_true"])), int(round(d["v_true"]))
    win = fr.image[v - 30:v + 31, u - 30:u + 31, 2].astype(float)
    win -= np.median(win)
    win[win < 0] = 0
    m = cv2.moments(win.astype(np.float32))
    return np.sqrt(m["mu20"] / m["m00"]), np.sqrt(m["mu02"] / m["m00"])


def test_dot_size_follows_distance_and_angle():
    near, far = _spot_size(0.3, 90), _spot_size(1.2, 90)
    # Angular size of a beam of FWHM (2 mm + 1 mrad * L) seen from L.
    expect = ((2.0 + 0.3) / 0.3) / ((2.0 + 1.2) / 1.2)
    assert near[0] / far[0] == pytest.approx(expect, rel=0.15)
    # On a wall at 45 deg the footprint is stretched by 1/sin(psi), but the
    # camera looks along the (parallel) beam, which foreshortens it by
    # sin(psi): the dot stays round in the image.
    obl = _spot_size(0.3, 45)
    assert obl[0] / obl[1] == pytest.approx(1.0, abs=0.1)


def test_save_writes_image_and_truth(tmp_path):
    fr = render(distance_m=0.8, psi_deg=100, seed=3, jpeg_quality=75)
    jpath = fr.save(tmp_path / "f.jpg")
    assert (tmp_path / "f.jpg").read_bytes() == fr.encoded
    truth = json.loads(jpath.read_text())
    assert truth["psi_deg"] == 100 and truth["scene"]["jpeg_quality"] == 75
    assert Measurer(CFG).measure(cv2.imread(str(tmp_path / "f.jpg"))).status == "ok"


def test_green_lasers_with_green_config():
    cfg = load_config(overrides={"lasers": {"colour": "green"}})
    fr = render(distance_m=0.6, psi_deg=90, seed=4, laser_rgb="green",
                ambient_rgb=(10, 20, 30))
    m = Measurer(cfg).measure(fr.image)
    assert m.status == "ok" and m.d == pytest.approx(0.6, rel=0.01)


def test_wall_missed_at_the_image_edge_is_water():
    fr = render(distance_m=0.5, psi_deg=40, seed=5, jpeg_quality=None)
    # At 40 deg rays with (u - cx)/fx > tan(40 deg) miss the wall: the right
    # edge of the frame sees open water.
    assert fr.image[:, -1].mean() < 0.5 * fr.image[:, 0].mean()


def test_render_family_cli(tmp_path, capsys):
    import csv
    import json
    from lvs.cli import main
    out = tmp_path / "fam"
    assert main(["render", "--family", "rig_b", "--colour", "green", "--distance", "0.5,1.0",
                 "--seed", "3", "-o", str(out)]) == 0
    rows = list(csv.DictReader((out / "listing.csv").open()))
    assert [float(r["distance_m"]) for r in rows] == [0.5, 1.0]
    truth = json.loads((out / rows[0]["file"]).with_suffix(".json").read_text())
    assert truth["camera"]["fx"] == 1400.0 and truth["lasers"]["right"] == [0.03, 0.02]
    assert truth["psi_deg"] == pytest.approx(float(rows[0]["psi_deg"]), abs=1e-3)
    assert main(["render", "--family", "rig_b", "--psi", "90", "-o", str(tmp_path / "x.jpg")]) == 1
    assert "leave out --psi" in capsys.readouterr().err
    assert main(["render", "--family", "nope", "-o", str(tmp_path / "x.jpg")]) == 1


def test_rig_c_family_draws_long_lens_cameras_and_leaves_the_others_unchanged():
    """rig_c (tuning only) draws a camera and rig per seed and colour within
    its ranges, clear of rig_b's; it is appended to FAMILIES, whose order
    seeds every family's draws, so the held-out frames stay the same."""
    from lvs import families as fam
    assert fam.FAMILIES[:9] == ("base", "walls", "lighting", "bubbles", "water", "distractors",
                                "rig_b", "mixed", "one_beam")
    assert "rig_c" in fam.TUNING and "rig_c" not in fam.HELD_OUT
    fs = set()
    for seed in range(8):
        for col in fam.COLOURS:
            sc, cam, rig = fam.scene("rig_c", col, 0.5, seed, CAM, RIG)
            assert sc.camera == cam and sc.rig == rig and rig.colour == col
            assert fam.RIG_C_F[0] <= cam.fx <= fam.RIG_C_F[1] and cam.fy == cam.fx
            for off, (lo, hi) in zip((cam.cx - 959.5, cam.cy - 539.5), fam.RIG_C_PP):
                assert lo <= abs(off) <= hi
            assert 2 * fam.RIG_C_HALF[0] <= rig.d_h <= 2 * fam.RIG_C_HALF[1]
            assert fam.RIG_C_HEIGHT[0] <= rig.right[1] == rig.left[1] <= fam.RIG_C_HEIGHT[1]
            assert rig.d_h > 0.06 + 1e-9 and rig.right[1] > 0.02 + 1e-9    # not rig_b's
            fs.add(cam.fx)
    assert len(fs) == 24
    # the same (seed, colour) draws the same camera at every distance
    assert fam.scene("rig_c", "red", 2.0, 3, CAM, RIG)[1] == fam.scene("rig_c", "red", 0.3, 3, CAM, RIG)[1]
