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


def run_cli(*argv: str, prog: str = "fuzzygen", cwd: str | Path | None = None):
    """``prog ARGV...`` run in this process (saves the 2-3 s of imports a subprocess pays; the
    console entry points themselves run as subprocesses in test_cli, test_generate and the README
    walk-through): a CompletedProcess-like object with ``returncode``, ``stdout`` and ``stderr``.
    An exception the command does not handle propagates, failing the test."""
    import contextlib
    import io
    import types

    if prog == "fuzzygen":
        from fuzzygen.cli import main
    else:
        from lvs.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        rc = main([str(a) for a in argv])
    return types.SimpleNamespace(returncode=rc, stdout=out.getvalue(), stderr=err.getvalue(), args=list(argv))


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


# --- scheduling under pytest-xdist (make test runs -n auto --dist loadgroup) ---------------------
#
# The suite's wall time on a few cores is set by its longest tests and by work done twice. Two
# rules, applied at collection (they change where and when tests run, never what they assert):
#
# 1. Longest first: the modules below run first, in this order (measured with --durations on a
#    fresh clone), so the long ones start at once on their own worker instead of ending the run
#    alone; every other module keeps its place after them.
# 2. One worker per module with a costly module-scoped fixture: each of GROUPED runs all its tests
#    on one worker (an xdist_group), so its fixture (a sizing run, a reference sweep, a simavr
#    image, ...) is computed once, not once per worker that happens to get one of its tests.
LONG_FIRST = (
    "test_readme.py",                  # the README walk-through (slow): the longest test by far
    "test_sizing.py", "test_targets_avr.py", "test_mesh_avr.py", "test_evaluator.py", "test_ndtable.py",
    "test_reference_equivalence.py", "test_sim_scenario.py", "test_verify.py", "test_lvs_accuracy.py",
    "test_general_controllers.py", "test_generate.py", "test_targets_unicorn.py", "test_sim_campaign.py",
    "test_output_sets.py", "test_lint.py", "test_step.py", "test_sim_controllers.py", "test_packaging.py",
    "test_fuzz.py", "test_sanitize.py",
)
GROUPED = (
    "test_sizing.py",                  # sized: the shipped controller sized, per mesh order
    "test_targets_avr.py",             # run: the golden vectors on simavr
    "test_mesh_avr.py",                # the mesh-lookup probe images on simavr
    "test_targets_unicorn.py",         # machine: one image per target
    "test_evaluator.py",               # the scikit-fuzzy outputs per factory (_REFERENCE_CACHE)
    "test_reference_equivalence.py",   # truth: scikit-fuzzy on the check sets
    "test_verify.py",                  # generated: two controllers generated
    "test_lvs_accuracy.py",            # grid: the rendered and measured frames
    "test_sim_campaign.py",            # result: a 12-run campaign
    "test_sim_scenario.py",            # fig14 / fig14_c
    "test_step.py",                    # pair: C step and its mirror
    "test_packaging.py",               # wheel: pip wheel of the tree
    "test_sanitize.py", "test_arduino.py", "test_generate.py", "test_lvs_control.py", "test_lvs_status.py",
    "test_lvs_detect.py", "test_sim_controllers.py",
)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config, items):
    def module(item):
        return item.nodeid.split("::", 1)[0].rsplit("/", 1)[-1]

    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda it: rank.get(module(it), len(rank)))   # stable: module order kept after them
    for it in items:
        if module(it) in GROUPED:
            it.add_marker(pytest.mark.xdist_group(module(it)))
