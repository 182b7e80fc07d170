"""The host build under -fsanitize=address,undefined (every report fatal): the golden vectors give the
same result words as the plain host build, and a seeded stream of arbitrary steps runs clean.
cppcheck finds nothing in the core, the targets and the generated files."""

from __future__ import annotations

import shutil

import pytest

from fuzzygen import cbind
from fuzzygen.targets import golden, sanitize, vectors

from conftest import FIGURES


@pytest.fixture(scope="module")
def g():
    return golden.load()


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_golden_vectors_under_asan_ubsan(g, fmt, tmp_path):
    exe = sanitize.build_check(g.generated_c, fmt)
    got = sanitize.run_vectors(exe, [v.words() for v in g.vectors], tmp_path)
    mismatches = vectors.diff(g.expected_q15 if fmt == "q15" else g.expected_f32, got)
    assert not mismatches, "\n".join(mismatches[:20])


@pytest.mark.parametrize("fmt", ["q15", "f32"])
@pytest.mark.slow
def test_random_steps_under_asan_ubsan(g, fmt):
    exe = sanitize.build_check(g.generated_c, fmt)
    steps = sanitize.run_random(exe, 100_000, seed=3 if fmt == "q15" else 4)
    assert steps >= 100_000
    FIGURES.append(f"ASan+UBSan host build ({fmt}): {steps} random steps (raw float/int bits), 0 failures")


@pytest.mark.skipif(shutil.which("cppcheck") is None, reason="cppcheck not installed (make test installs it)")
@pytest.mark.parametrize("fmt", ["1", "2"])
def test_cppcheck_clean(g, fmt):
    fw = cbind.firmware_dir()
    files = sorted((fw / "src").glob("*.c")) + sorted((fw / "targets").glob("*/*.c")) + [g.generated_c]
    if fmt == "2":
        files.append(g.generated_c.with_name(f"{g.prefix}_q15.c"))
    proc = sanitize.cppcheck(files, [fw / "include", g.generated_c.parent, fw / "targets" / "common"],
                             defines=(f"FZ_TABLE_FORMAT={fmt}",))
    assert proc.returncode == 0 and not proc.stdout.strip() and not proc.stderr.strip(), proc.stdout + proc.stderr
