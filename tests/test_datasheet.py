"""The datasheet `make firmware` prints: every image and step figure present, the goals held to the
counted worst cases, exit 3 when one is not met (make firmware accepts 0 and 3)."""

from __future__ import annotations

import contextlib
import io
import re
import shutil

import pytest

from conftest import CONTROLLER, ROOT
from fuzzygen import datasheet, sizing
from fuzzygen.targets import golden

pytestmark = pytest.mark.skipif(not (shutil.which("avr-gcc") and shutil.which("simavr")
                                     and shutil.which("arm-none-eabi-gcc")),
                                reason="cross toolchains not installed")


@pytest.mark.slow      # builds and runs every image (~15 s)
def test_datasheet_reports_every_image_and_holds_the_lookup_goal_to_its_counted_worst(tmp_path):
    import subprocess

    build = tmp_path / "build"
    for target in ("atmega2560", "cortex-m4f", "cortex-m0plus"):
        subprocess.run(["make", "-s", f"BUILD={build}", target], cwd=ROOT, check=True, capture_output=True)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = datasheet.main([str(CONTROLLER), "--build", str(build), "--quick"])
    text = out.getvalue()
    for target in ("ATmega2560", "Cortex-M4F", "Cortex-M0+"):
        assert re.search(rf"^  {re.escape(target)} +fz_step_q15 +[\d,]+ B", text, re.M), target
    g = golden.load()
    counted = {s: sizing.avr_lookup_cycles(g.q15[s].x, g.q15[s].y) for s in g.surfaces
               if isinstance(g.q15.get(s), sizing.MeshTableQ15)}
    for name, n in counted.items():
        assert f"{name.removeprefix(f'fz_{g.prefix}_')} " in text and f", counted {n})" in text, name
    # the goal line follows the worst of the sampled and the counted figures
    sampled = [int(m) for m in re.findall(r"\(max (\d+), counted", text)]
    worst = max(sampled + list(counted.values()))
    met = worst <= datasheet.GOAL_AVR_LOOKUP
    assert f"lookup <= {datasheet.GOAL_AVR_LOOKUP}: {'met' if met else 'NOT MET'}" in text
    assert rc == (0 if "goals not met" not in text else 3)
    assert (f"ATmega2560 lookup {worst} cycles" in text) == (not met)
