"""fuzzygen generate: byte-identical output, hash in the banner, --check, strict C."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from test_model_errors import GOOD

from conftest import ROOT, run_cli, uniform_text

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow",
          "-Wdouble-promotion", "-Wfloat-equal", "-Wcast-align"]


def _gen(path, out, *extra):
    """``fuzzygen generate PATH -o OUT -q EXTRA...`` in this process (conftest.run_cli)."""
    return run_cli("generate", path, "-o", out, "-q", *extra)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("gen")
    src = d / "tiny.yaml"
    src.write_text(GOOD)
    r = _gen(src, d / "a")
    assert r.returncode == 0, r.stderr
    return d, src


def test_regeneration_is_byte_identical(tiny):
    d, src = tiny
    assert _gen(src, d / "b").returncode == 0
    names = sorted(p.name for p in (d / "a").iterdir())
    assert names == ["tiny.json", "tiny_tables.c", "tiny_tables.h"]
    for n in names:
        assert (d / "a" / n).read_bytes() == (d / "b" / n).read_bytes(), n


def test_comments_and_layout_do_not_change_the_hash_but_values_do(tiny):
    d, src = tiny
    text_a = (d / "a" / "tiny_tables.h").read_text()
    (d / "c.yaml").write_text("# a comment\n" + GOOD.replace("scale: 2.4", "scale:    2.4   # k_e"))
    assert _gen(d / "c.yaml", d / "c").returncode == 0
    assert (d / "c" / "tiny_tables.h").read_text().replace("c.yaml", "tiny.yaml") == text_a
    (d / "e.yaml").write_text(GOOD.replace("scale: 2.4", "scale: 2.5"))
    assert _gen(d / "e.yaml", d / "e").returncode == 0
    text_e = (d / "e" / "tiny_tables.h").read_text()
    sha = lambda t: t.split("Source SHA-256 (canonicalised YAML): ")[1].split()[0]  # noqa: E731
    assert sha(text_e) != sha(text_a) and len(sha(text_a)) == 64


def test_check_mode(tiny):
    d, src = tiny
    assert _gen(src, d / "a", "--check").returncode == 0
    c = d / "a" / "tiny_tables.c"
    c.write_text(c.read_text() + "\n")
    r = _gen(src, d / "a", "--check")
    assert r.returncode == 3 and "tiny_tables.c: out of date" in r.stderr
    assert _gen(src, d / "a").returncode == 0
    assert _gen(src, d / "a", "--check").returncode == 0


@pytest.mark.parametrize("fmt", ["1", "2"])
def test_generated_c_is_strict_clean_without_vehicle(tiny, fmt):
    d, _ = tiny
    r = subprocess.run(["cc", *STRICT, f"-DFZ_TABLE_FORMAT={fmt}", f"-I{ROOT / 'firmware' / 'include'}",
                        f"-I{d / 'a'}", "-c", str(d / "a" / "tiny_tables.c"), "-o", str(d / f"t{fmt}.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_abi_handshake(tiny, tmp_path):
    from fuzzygen import TABLE_ABI

    d, _ = tiny
    hdr = (d / "a" / "tiny_tables.h").read_text()
    assert f"FZ_TABLE_ABI != {TABLE_ABI}" in hdr
    hdr = hdr.replace(f"FZ_TABLE_ABI != {TABLE_ABI}", "FZ_TABLE_ABI != 99")
    (tmp_path / "tiny_tables.h").write_text(hdr)
    (tmp_path / "t.c").write_text('#include "tiny_tables.h"\n')
    r = subprocess.run(["cc", "-std=c99", f"-I{ROOT / 'firmware' / 'include'}", f"-I{tmp_path}", "-c",
                        str(tmp_path / "t.c"), "-o", str(tmp_path / "t.o")], capture_output=True, text=True)
    assert r.returncode != 0 and "regenerate" in r.stderr


def test_cli_version_and_help():
    from fuzzygen import __version__

    r = subprocess.run([sys.executable, "-m", "fuzzygen", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"fuzzygen {__version__}"
    r = subprocess.run([sys.executable, "-m", "fuzzygen", "generate", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--output" in r.stdout and "--check" in r.stdout


def test_a_config_the_fixed_point_step_cannot_take_is_reported(tmp_path):
    """hold_steps above fixed.MAX_GAP_MAPS: the float files are generated, the Q15 configuration is
    an #error, and the generator says so with the file, the vehicle section's line and the field."""
    src = uniform_text()        # the tables do not matter here: uniform ones are generated at once
    bad = src.replace("hold_steps: 10 ", "hold_steps: 65 ")
    assert bad != src
    path = tmp_path / "openrov.yaml"
    path.write_text(bad)
    r = _gen(path, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    line = next(i for i, t in enumerate(bad.splitlines(), 1) if "hold_steps: 65" in t)
    assert f"openrov.yaml:{line}: warning: vehicle: no fixed-point configuration" in r.stderr
    assert "hold_steps = 65" in r.stderr and "at most 64" in r.stderr
    assert "#error" in (tmp_path / "out" / "openrov_q15.c").read_text()
    assert "Traceback" not in r.stderr


def test_cached_generation_is_keyed_by_the_generator(tmp_path, monkeypatch):
    """Files generated outside firmware/generated are cached per controller hash and generator
    sources: another generator does not reuse them."""
    from fuzzygen import model, sil

    system = model.loads_system(GOOD, "tiny.yaml")
    a = sil.generated_sources(system, generated_dir=tmp_path / "none")
    assert a.exists() and sil.generator_fingerprint()[:12] in a.parent.name
    assert sil.generated_sources(system, generated_dir=tmp_path / "none") == a      # reused
    monkeypatch.setattr(sil, "generator_fingerprint", lambda: "0" * 64)
    b = sil.generated_sources(system, generated_dir=tmp_path / "none")
    assert b.exists() and b.parent != a.parent


def _listed_sources(header: str, key: str) -> list[str]:
    """The sources the generated header's comment lists for ``key`` (e.g. 'fz_fpd_step')."""
    line = next(line for line in header.splitlines() if line.startswith(" *   ") and key in line.split(":")[0])
    return line.split(":", 1)[1].split()


def _compile(tmp_path, main_c: str, sources: list[str], gen_dir, name: str, flags=()):
    fw = ROOT / "firmware"
    paths = [str(fw / "src" / s) if (fw / "src" / s).exists() else str(gen_dir / s) for s in sources]
    (tmp_path / f"{name}.c").write_text(main_c)
    exe = tmp_path / name
    r = subprocess.run(["cc", *STRICT, *flags, "-O1", f"-I{fw / 'include'}", f"-I{gen_dir}", str(tmp_path / f"{name}.c"),
                        *paths, "-o", str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, f"linking {sources} failed:\n{r.stderr}"
    return exe


def test_header_without_vehicle_has_scales_and_fpd_config_and_its_sources_link(tiny, tmp_path):
    """A controller file without a vehicle section: the header carries k_e, k_de, k_tau and an
    fz_fpd_config_t per controller; the sources its comment lists for fz_fpd_step link on their
    own, and the step gives k_tau * table(e / k_e, de / k_de) (float32 vs the Python float64
    lookup: within the README's 1e-6 bound, times k_tau)."""
    import numpy as np

    from fuzzygen import model, tables

    d, src = tiny
    header = (d / "a" / "tiny_tables.h").read_text()
    assert "#define FZ_TINY_DIST_K_E 2.4" in header and "#define FZ_TINY_DIST_K_DE 0.6" in header
    assert "#define FZ_TINY_DIST_T_K_TAU 0.5f" in header
    assert "extern const fz_fpd_config_t fz_tiny_dist_fpd;" in header
    assert "fz_vehicle_config_t" not in header
    srcs = _listed_sources(header, "fz_fpd_step")
    assert srcs == ["fz_table.c", "fz_mesh.c", "fz_mixer.c", "fz_step.c", "tiny_tables.c"]
    es = [-3.0, -1.0, -0.3, 0.0, 0.25, 0.7, 1.9, 5.0]
    main_c = ('#include <stdio.h>\n#include "tiny_tables.h"\nint main(void) {\n'
              f'    static const float es[{len(es)}] = {{{", ".join(f"{e}f" for e in es)}}};\n'
              '    unsigned i;\n    for (i = 0; i < sizeof es / sizeof es[0]; i++) {\n'
              '        fz_fpd_state_t s; float out[2] = {0.0f, 0.0f};\n        fz_fpd_reset(&s);\n'
              '        fz_fpd_step(&fz_tiny_dist_fpd, &s, 0.2f, FZ_TINY_PERIOD_S, out);\n'
              '        fz_fpd_step(&fz_tiny_dist_fpd, &s, es[i], FZ_TINY_PERIOD_S, out);\n'
              '        printf("%.9g\\n", (double)out[0]);\n    }\n    return 0;\n}\n')
    exe = _compile(tmp_path, main_c, srcs, d / "a", "fpd")
    got = np.array([float(x) for x in subprocess.run([str(exe)], capture_output=True, text=True,
                                                    check=True).stdout.split()])
    system = model.load_system(src)
    (rep,) = tables.tabulate(system)
    c = system.controllers["dist"]
    (s,) = rep.surfaces
    e = np.array(es)
    de = (e - 0.2) / system.control_period_s
    want = s.surface.output.scale * tables.lookup_f32(s.surface, e / c.error.scale, de / c.rate.scale)
    assert np.max(np.abs(got - want)) <= 1e-6 * s.surface.output.scale
    assert np.ptp(got) > 0.1                         # the inputs reach different cells


def test_shipped_header_lists_sources_that_link(tmp_path):
    """The sources the shipped header lists for fz_step and for fz_step_q15 link without others."""
    gen = ROOT / "firmware" / "generated"
    header = (gen / "openrov_tables.h").read_text()
    cases = {
        "fz_fpd_step": ('#include "openrov_tables.h"\nint main(void) {\n    fz_state_t s; fz_output_t o;\n'
                        '    fz_input_t in = {0.8f, 80.0f, 1u, 2.0f, 2.5f, 30.0f, 1u};\n    fz_state_init(&s, &fz_openrov_vehicle);\n'
                        '    return fz_step(&fz_openrov_vehicle, &s, &in, &o) == FZ_OK ? 0 : 1;\n}\n'),
        "fz_step_q15": ('#include "openrov_q15.h"\nint main(void) {\n    fz_state_q15_t s; fz_output_q15_t o;\n'
                        '    fz_input_q15_t in;\n    unsigned char *p = (unsigned char *)&in; unsigned i;\n'
                        '    for (i = 0; i < sizeof in; i++) p[i] = 0u;\n'
                        '    fz_state_q15_init(&s, &fz_openrov_vehicle_q15);\n'
                        '    return fz_step_q15(&fz_openrov_vehicle_q15, &s, &in, &o) == FZ_OK ? 0 : 1;\n}\n'),
    }
    for key, main_c in cases.items():
        line = next(x for x in header.splitlines() if x.startswith(" *   ") and key in x.split(":")[0])
        flags = re.findall(r"-DFZ_TABLE_FORMAT=\w+", line.split(":")[0])
        exe = _compile(tmp_path, main_c, _listed_sources(header, key), gen, key, flags)
        assert subprocess.run([str(exe)]).returncode == 0, key
