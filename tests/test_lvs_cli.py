"""The ``lvs`` command line: render, measure (formats, annotation, video),
calibrate, and user errors."""

import csv
import json

import cv2
import numpy as np
import pytest
import yaml

from lvs.cli import main
from lvs.config import load_config
from lvs.render import render

CFG = load_config()


def test_render_then_measure_jsonl_and_annotate(tmp_path, capsys):
    img = tmp_path / "f.jpg"
    assert main(["render", "--distance", "0.5", "--psi", "110", "--seed", "3",
                 "-o", str(img)]) == 0
    truth = json.loads((tmp_path / "f.json").read_text())
    assert truth["d"] == 0.5 and truth["psi_deg"] == 110
    out = tmp_path / "o.jsonl"
    ann = tmp_path / "ann"
    assert main(["measure", str(img), "--format", "jsonl", "-o", str(out),
                 "--annotate", str(ann)]) == 0
    rec = json.loads(out.read_text())
    assert rec["status"] == "ok"
    assert abs(rec["d"] - 0.5) <= 3 * rec["sigma_d"]
    assert abs(rec["psi"] - 110) <= 3 * rec["sigma_psi"]
    for k in ("s1_x", "s1_y", "s2_x", "s2_y", "L1", "L2", "x", "y", "z", "sigma_d",
              "sigma_psi", "sigma_L1", "sigma_x", "d_min"):
        assert isinstance(rec[k], float), k
    pic = cv2.imread(str(ann / "f_lvs.jpg"))
    assert pic is not None and pic.shape == (1080, 1920, 3)


def test_csv_has_header_and_blank_nan(tmp_path):
    fr = render(distance_m=0.6, psi_deg=90, seed=4, brightness=0.0)
    fr.save(tmp_path / "n.jpg")
    out = tmp_path / "o.csv"
    main(["measure", str(tmp_path / "n.jpg"), "-q", "-o", str(out)])
    rows = list(csv.DictReader(out.open()))
    assert rows[0]["status"] == "no_dots" and rows[0]["d"] == "" and rows[0]["message"]


def test_video_source(tmp_path):
    cam = CFG.camera.scaled(640, 360)
    conf = tmp_path / "small.yaml"
    conf.write_text(yaml.safe_dump({"camera": {"width": 640, "height": 360, "fx": cam.fx,
                                               "fy": cam.fy, "cx": cam.cx, "cy": cam.cy}}))
    path = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 360))
    assert vw.isOpened()
    for i, D in enumerate((0.3, 0.4, 0.5)):
        vw.write(render(distance_m=D, psi_deg=90, seed=i, camera=cam).image)
    vw.release()
    out = tmp_path / "o.csv"
    assert main(["measure", "--video", str(path), "--config", str(conf), "-o", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [r["frame"] for r in rows] == ["0", "1", "2"]
    # 0.3 -> 0.4 -> 0.5 m from one frame to the next is no wall a vehicle
    # approaches: the track flags the jumps
    assert [r["status"] for r in rows] == ["ok", "jump", "jump"]
    assert rows[0]["innovation"] == "" and float(rows[1]["innovation"]) > 6
    conf.write_text(conf.read_text() + "tracking: {enabled: false}\n")
    assert main(["measure", "--video", str(path), "--config", str(conf), "-o", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert all(r["status"] == "ok" for r in rows)
    for r, D in zip(rows, (0.3, 0.4, 0.5)):
        assert float(r["d"]) == pytest.approx(D, rel=0.02)


def test_calibrate_recovers_the_camera(tmp_path, capsys):
    grid = tmp_path / "cal"
    # True camera differs from the configured defaults.
    true_cfg = load_config(overrides={"camera": {"fx": 980.0, "fy": 980.0, "cx": 965.0,
                                                 "cy": 531.0}})
    true_yaml = tmp_path / "true.yaml"
    true_yaml.write_text(yaml.safe_dump({"camera": {"width": 1920, "height": 1080,
                                                    "fx": 980.0, "fy": 980.0,
                                                    "cx": 965.0, "cy": 531.0}}))
    assert main(["render", "--distance", "0.35,0.5,0.8,1.2", "--psi", "90",
                 "-o", str(grid), "--config", str(true_yaml)]) == 0
    out = tmp_path / "calib.yaml"
    assert main(["calibrate", str(grid / "listing.csv"), "-o", str(out)]) == 0
    cal = load_config(calib=out)
    sig = cal.calibration["sigma"]
    cam = true_cfg.camera
    assert abs(cal.camera.fx - cam.fx) <= max(4 * sig["fx"], 0.002 * cam.fx)
    assert abs(cal.camera.cx - cam.cx) <= max(4 * sig["cx"], 0.05)
    assert abs(cal.camera.cy - cam.cy) <= max(4 * sig["cy"], 0.05)
    assert cal.calib_cov.shape == (7, 7) and not cal.calibration["fit_spacing"]
    assert cal.rig.d_h == pytest.approx(CFG.rig.d_h)
    # The calibration is read back by measure.
    res = tmp_path / "m.csv"
    assert main(["measure", str(grid), "--calib", str(out), "-o", str(res)]) == 0
    rows = list(csv.DictReader(res.open()))
    for r in rows:
        D = float(r["source"].split("_d")[1].split("_psi")[0])
        assert float(r["d_axis"]) == pytest.approx(D, rel=0.01)


@pytest.mark.parametrize("argv,needle", [
    (["measure", "x.jpg", "--calib", "/nonexistent/c.yaml"], "calibration file not found"),
    (["measure"], "give image PATHs"),
    (["measure", "--video", "/nonexistent.avi"], "video file not found"),
    (["render", "--distance", "a,b", "-o", "x.jpg"], "comma-separated numbers"),
    (["render", "--distance", "1,2"], "-o DIR"),
    (["render", "--distance", "1,2", "-o", "x.jpg"], "2 frames are asked for"),
    (["render", "-o", "x.gif"], "give a .jpg or .png file"),
    (["calibrate", "/nonexistent.csv", "-o", "c.yaml"], "listing not found"),
])
def test_user_errors(argv, needle, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("lvs: error: ") and needle in err and "Traceback" not in err


def test_bad_config_and_debug(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: {fx: [1, 2]\n")
    assert main(["measure", "x.jpg", "--config", str(bad)]) == 1
    assert "not valid YAML" in capsys.readouterr().err
    typo = tmp_path / "typo.yaml"
    typo.write_text("detection: {blur_ksize: 4}\n")
    assert main(["--debug", "measure", "x.jpg", "--config", str(typo)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "lvs: error: detection.blur_ksize must be a positive odd" in err


def test_empty_directory_and_too_few_calibration_frames(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["measure", str(tmp_path / "empty")]) == 1
    assert "contains no image files" in capsys.readouterr().err
    render(distance_m=0.5, psi_deg=90, seed=1).save(tmp_path / "a.jpg")
    (tmp_path / "l.csv").write_text("file,distance_m\na.jpg,0.5\n")
    assert main(["calibrate", str(tmp_path / "l.csv"), "-o", str(tmp_path / "c.yaml")]) == 1
    assert "at least 3" in capsys.readouterr().err


def test_render_video_is_a_sample_input_for_measure(tmp_path, capsys):
    """lvs render -o FILE.mp4 writes the grid as a short video that lvs measure --video reads back:
    one record per frame, each measured near its rendered distance."""
    import csv
    import io

    video = tmp_path / "dive.mp4"
    assert main(["render", "--distance", "1.0,0.8,0.6", "--psi", "90", "-o", str(video)]) == 0
    assert "wrote 3 frame(s)" in capsys.readouterr().out and video.stat().st_size > 0
    assert main(["measure", "--video", str(video), "-q"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["frame"] for r in rows] == ["0", "1", "2"]
    for r, d in zip(rows, (1.0, 0.8, 0.6)):
        assert r["status"] == "ok" and abs(float(r["d_axis"]) - d) < 0.02 * d, r
    assert main(["render", "--video", str(tmp_path / "x.mkv")]) == 1   # the old spelling
    assert "give a .mp4 or .avi file" in capsys.readouterr().err
    assert not list(tmp_path.glob(".*tmp*"))      # written beside and renamed


def test_calibrate_refuses_an_uncertain_fit():
    # three frames whose centroids are 1.5 px off: fx would be +- several %
    from lvs import calibrate as calib
    from lvs.errors import CalibrationError
    rng = np.random.default_rng(1)
    cam, rig = CFG.camera, CFG.rig
    samples = []
    for i, D in enumerate((0.9, 1.2, 1.6)):
        (u1, v1), (u2, v2) = ((cam.cx + cam.fx * y / D, cam.cy + cam.fy * z / D)
                              for y, z in (rig.right, rig.left))
        u1, v1, u2, v2 = np.array([u1, v1, u2, v2]) + rng.normal(0, 1.5, 4)
        samples.append(calib.Sample(f"f{i}", D, 90.0, u1, v1, u2, v2))
    with pytest.raises(CalibrationError, match="uncertain.*nothing written"):
        calib.fit(samples, CFG)


def test_calibrate_recovers_a_held_out_rig_from_ten_frames(tmp_path):
    # the other camera and rig of the scene families (f = 1400 px, principal
    # point (1003, 571), lasers 60 mm apart, 20 mm below the axis), fitted
    # from nominal values 7 % off and the image centre
    grid = tmp_path / "cal"
    true = tmp_path / "b.yaml"
    true.write_text(yaml.safe_dump({
        "camera": {"width": 1920, "height": 1080, "fx": 1400.0, "fy": 1400.0,
                   "cx": 1003.0, "cy": 571.0},
        "lasers": {"right": {"y": 0.030, "z": 0.020}, "left": {"y": -0.030, "z": 0.020}}}))
    assert main(["render", "--distance", "0.4,0.6,0.9,1.3,1.8", "--psi", "70,110",
                 "-o", str(grid), "--config", str(true)]) == 0
    nominal = tmp_path / "nominal.yaml"
    nominal.write_text(yaml.safe_dump({
        "camera": {"width": 1920, "height": 1080, "fx": 1300.0, "fy": 1300.0,
                   "cx": 959.5, "cy": 539.5},
        "lasers": {"right": {"y": 0.028, "z": 0.022}, "left": {"y": -0.028, "z": 0.022}}}))
    out = tmp_path / "calib.yaml"
    assert main(["calibrate", str(grid / "listing.csv"), "-o", str(out),
                 "--config", str(nominal)]) == 0
    cal = load_config(calib=out)
    assert cal.calibration["n_frames"] == 10
    assert cal.camera.fx == pytest.approx(1400.0, rel=0.01)
    assert abs(cal.rig.d_h - 0.060) <= 0.001
    assert cal.calibration["sigma"]["fx"] <= 0.02 * cal.camera.fx
