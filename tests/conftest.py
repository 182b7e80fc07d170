"""Shared fixtures: the shipped controller, its generated files and the C bindings."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONTROLLER = ROOT / "firmware" / "controllers" / "openrov.yaml"
GENERATED = ROOT / "firmware" / "generated"


@pytest.fixture(scope="session")
def system():
    from fuzzygen.model import load_system

    return load_system(CONTROLLER)


@pytest.fixture(scope="session")
def manifest():
    return json.loads((GENERATED / "openrov.json").read_text())


@pytest.fixture(scope="session")
def c_f32():
    from fuzzygen import cbind

    return cbind.load(GENERATED / "openrov_tables.c", "f32")


@pytest.fixture(scope="session")
def c_q15():
    from fuzzygen import cbind

    return cbind.load(GENERATED / "openrov_tables.c", "q15")


#: the table spec of a uniform 65 x 65 table (the shipped controller's grid, without the scheme "mesh")
UNIFORM_TABLE = "table: {points: [65, 65], dtype: [float32, q15]}"


def uniform_text(text: str | None = None) -> str:
    """The shipped controller (or ``text``) with uniform bilinear tables instead of meshes: the
    variant the tests of the uniform-table paths (fz_lookup_q15's grid arithmetic, its AVR and
    M4F assembly) run on."""
    import re

    text = CONTROLLER.read_text() if text is None else text
    new, n = re.subn(r"table: \{points: \[65, 65\], dtype: \[float32, q15\][^\n]*\}", UNIFORM_TABLE, text)
    assert n == 3, "the shipped controller's three table specs"
    return new


@pytest.fixture(scope="session")
def uniform_controller(tmp_path_factory) -> Path:
    """A copy of the shipped controller with uniform tables (its files are generated on first use)."""
    path = tmp_path_factory.mktemp("uniform") / "openrov.yaml"
    path.write_text(uniform_text())
    return path


def surface_ptr(lib, system_name: str, c_name: str):
    """Address of a generated surface: fz_<system>_<controller>_<output>."""
    return getattr(lib, f"fzpy_fz_{system_name}_{c_name}")()


#: Figures tests want shown at the end of the run (e.g. measured errors), even under -q. Tests
#: append to it; the lines travel on the test reports, so they reach the summary under
#: pytest-xdist (-n) too.
FIGURES: list[str] = []
_SHOWN: list[str] = []
_sent = 0


def pytest_report_header(config):
    import fuzzygen

    where = "source tree" if Path(fuzzygen.__file__).resolve().parent.parent == ROOT else "installed package"
    return f"fuzzygen {fuzzygen.__version__} under test: {Path(fuzzygen.__file__).parent} ({where})"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    global _sent
    outcome = yield
    rep = outcome.get_result()
    if len(FIGURES) > _sent:
        rep.user_properties = [*rep.user_properties, *(("fuzzygen_figure", f) for f in FIGURES[_sent:])]
        _sent = len(FIGURES)


def pytest_runtest_logreport(report):
    _SHOWN.extend(v for k, v in getattr(report, "user_properties", ()) if k == "fuzzygen_figure")


def pytest_terminal_summary(terminalreporter):
    if _SHOWN:
        terminalreporter.section("measured figures")
        for line in _SHOWN:
            terminalreporter.write_line(line)
