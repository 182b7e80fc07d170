"""libFuzzer (clang, with ASan + UBSan) on fz_step and fz_step_q15 from arbitrary floats, integers and
states: no crash, no undefined behaviour, pulses always within the configured limits, the NaN/Inf
fail-safes hold (firmware/targets/host/fzt_host_check.c checks them after every step).
A bounded budget here (>= 10^5 steps in all); benchmarks/bench_mcu.py runs >= 10^6."""

from __future__ import annotations

import pytest

from fuzzygen.targets import golden, sanitize

from conftest import FIGURES

pytestmark = pytest.mark.skipif(not sanitize.libfuzzer_available(),
                                reason="clang with libFuzzer not installed (make test installs clang, libclang-rt-dev)")

RUNS = {"q15": 4000, "f32": 3000}


@pytest.mark.parametrize("fmt", ["q15", "f32"])
@pytest.mark.slow
def test_libfuzzer_budget_runs_clean(fmt, tmp_path):
    g = golden.load()
    exe = sanitize.build_check(g.generated_c, fmt, fuzzer=True)
    steps = sanitize.run_libfuzzer(exe, RUNS[fmt], tmp_path, seed=11)
    assert steps >= 50_000
    FIGURES.append(f"libFuzzer ({fmt} build, ASan+UBSan): {RUNS[fmt]} inputs, {steps} steps, 0 failures")
