"""Atomic writes: a write that fails half-way leaves the previous file whole."""

import os

import pytest

from lvs import calibrate, fileio
from lvs.config import load_config
from lvs.errors import LvsError
from lvs.render import render

CFG = load_config()


@pytest.fixture
def failing_flush(monkeypatch):
    """Make every flush to disk fail, after the data was handed to the file."""
    def boom(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "fsync", boom)


def _only(tmp_path):
    return sorted(p.name for p in tmp_path.iterdir())


def test_write_replaces_the_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    fileio.write_text(p, "new contents")
    assert p.read_text() == "new contents"
    assert _only(tmp_path) == ["a.txt"]
    mask = os.umask(0)
    os.umask(mask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask


def test_failed_write_keeps_the_old_file(tmp_path, failing_flush):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(OSError):
        fileio.write_text(p, "new contents")
    assert p.read_text() == "old"
    assert _only(tmp_path) == ["a.txt"]


def test_failed_calibration_write_keeps_the_old_calibration(tmp_path, failing_flush):
    p = tmp_path / "calib.yaml"
    p.write_text("old calibration\n")
    res = calibrate.Result(CFG, 0.1, {}, False)
    with pytest.raises(LvsError, match="cannot write calibration"):
        calibrate.write(p, res)
    assert p.read_text() == "old calibration\n"
    assert _only(tmp_path) == ["calib.yaml"]


@pytest.mark.parametrize("name", ["f.jpg", "f.png"])
def test_failed_frame_save_keeps_the_old_frame(tmp_path, name, failing_flush):
    small = CFG.camera.scaled(320, 180)
    fr = render(distance_m=0.5, psi_deg=90, seed=1, camera=small)
    (tmp_path / name).write_bytes(b"old image")
    (tmp_path / "f.json").write_text("old truth")
    with pytest.raises(LvsError, match="cannot write"):
        fr.save(tmp_path / name)
    assert (tmp_path / name).read_bytes() == b"old image"
    assert (tmp_path / "f.json").read_text() == "old truth"
    assert _only(tmp_path) == sorted([name, "f.json"])
