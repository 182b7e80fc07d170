"""The wheel carries the C core; an installed fuzzygen finds it and caches outside site-packages."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT


def test_firmware_and_cache_resolution(monkeypatch, tmp_path):
    from fuzzygen import cbind

    monkeypatch.delenv("FUZZYGEN_FIRMWARE", raising=False)
    monkeypatch.delenv("FUZZYGEN_CACHE", raising=False)
    if cbind.source_tree() is not None:
        assert cbind.firmware_dir() == cbind.source_tree() / "firmware"
        assert cbind.cache_root() == cbind.source_tree() / "build"
    else:  # the suite pointed at an installed package
        assert cbind.firmware_dir() == cbind.PACKAGE / "_firmware"
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        assert cbind.cache_root() == tmp_path / "xdg" / "fuzzygen"
    monkeypatch.setenv("FUZZYGEN_CACHE", str(tmp_path / "c"))
    assert cbind.cache_dir() == tmp_path / "c" / "cffi"
    monkeypatch.setenv("FUZZYGEN_FIRMWARE", str(tmp_path / "nothing"))
    from fuzzygen.errors import FuzzygenError

    with pytest.raises(FuzzygenError, match="C core was not found"):
        cbind.firmware_dir()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "--disable-pip-version-check",
                           "-w", str(out), str(ROOT)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"pip wheel failed (no network for the build backend?): {proc.stderr[-400:]}")
    (whl,) = out.glob("fuzzygen-*.whl")
    return whl


@pytest.mark.slow
def test_wheel_holds_the_c_core(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    fw = "fuzzygen/_firmware/"
    for sub in ("include", "src"):
        for f in (ROOT / "firmware" / sub).iterdir():
            if f.suffix in (".h", ".c", ".S"):
                assert f"{fw}{sub}/{f.name}" in names, f"{sub}/{f.name} missing from the wheel"
    for f in (ROOT / "firmware" / "targets").rglob("*"):
        if f.is_file():
            assert fw + f.relative_to(ROOT / "firmware").as_posix() in names
    for f in (ROOT / "firmware" / "generated").iterdir():
        assert f"{fw}generated/{f.name}" in names
    assert f"{fw}controllers/openrov.yaml" in names
    assert "fuzzygen/templates/tables.c.j2" in names and "fuzzygen/templates/arduino/library.properties.j2" in names
    assert any(n.endswith("licenses/LICENSE") for n in names)
    assert not any("/build/" in n or n.endswith((".so", ".o")) for n in names)


@pytest.mark.slow
def test_installed_package_runs_the_c_from_another_directory(wheel, tmp_path):
    """Installed (not editable) into a bare directory, imported from elsewhere: the cffi bindings
    are built from the packaged C core into the user cache, nothing is written into the package."""
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--disable-pip-version-check",
                    "--target", str(target), str(wheel)], check=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("FUZZYGEN_")}
    env.update(PYTHONPATH=str(target), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    code = ("import fuzzygen, fuzzygen.cbind as c, fuzzygen.sil as s\n"
            "ctl = s.CController.from_yaml(c.firmware_dir() / 'controllers' / 'openrov.yaml')\n"
            "out = ctl.step(0.8, 80.0, 3, 2.0, 2.5)\n"
            "print(fuzzygen.__file__); print(c.firmware_dir()); print(c.cache_root()); print(list(out))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    pkg, fw, cache, pulses = proc.stdout.splitlines()
    assert Path(pkg).resolve().is_relative_to(target.resolve())
    assert Path(fw) == Path(pkg).parent / "_firmware"
    assert Path(cache) == tmp_path / "xdg" / "fuzzygen"
    assert list((Path(cache) / "cffi").glob("_fz_openrov_f32_*.so"))
    before = {p for p in target.rglob("*") if "__pycache__" not in p.parts}
    assert not [p for p in before if p.suffix == ".so" and "_fz_" in p.name]
    # the same step as the source tree's C (build/host/fz_demo 0.8 80 3 2.0 2.5 in the README)
    from fuzzygen.sil import CController

    ref = CController.from_yaml(ROOT / "firmware" / "controllers" / "openrov.yaml").step(0.8, 80.0, 3, 2.0, 2.5)
    assert pulses == str(list(ref))
