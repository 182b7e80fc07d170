"""ATmega2560 under simavr: the golden vectors through fz_step_q15 and fz_step (soft float, Q15 tables
in PROGMEM), and the Q15 lookup probes; every result word must equal the Python mirror / host build."""

from __future__ import annotations

import statistics

import pytest

from fuzzygen import fixed
from fuzzygen.targets import avr, golden, vectors

from conftest import FIGURES

pytestmark = pytest.mark.skipif(not avr.available(), reason="simavr / avr-gcc not installed (make test installs them)")


@pytest.fixture(scope="module")
def g():
    return golden.load()


@pytest.fixture(scope="module")
def gu(uniform_controller):
    """The golden context of the shipped controller with uniform tables (the grid paths of the
    lookup assembly; the shipped tables are meshes)."""
    return golden.load(str(uniform_controller))


@pytest.fixture(scope="module")
def run(g):
    return avr.run(g.generated_c, [v.words() for v in g.vectors], g.probes, g.surfaces)


def test_every_golden_vector_matches(g, run):
    assert len(run.results) == len(g.vectors)
    assert set(run.status) == {0}
    mismatches = vectors.diff(g.expected_q15, run.results)
    assert not mismatches, "\n".join(mismatches[:20])


def test_lookup_probes_match(g, run):
    assert run.lookups == g.expected_lookup_q15()


def test_tables_are_in_the_low_64k_of_flash(g, run):
    """lpm reaches the low 64 KB: every array of every table (the meshes' data last of each) is there."""
    import numpy as np

    from fuzzygen.targets import cortexm

    syms = cortexm.Elf.read(run.elf).symbols
    for s in g.surfaces:
        t = g.q15[s]
        arrays = [k for k in syms if k.startswith(f"{s}_") and k != f"{s}_mesh"]   # the struct is in RAM
        assert arrays, s
        if isinstance(t, np.ndarray):
            assert syms[f"{s}_data"] + t.nbytes <= 0x10000
        else:
            assert syms[f"{s}_mdata"] + t.data.nbytes <= 0x10000
        assert all(syms[k] < 0x10000 for k in arrays)


def test_cycle_counts_are_recorded(run):
    assert min(run.cycles_lookup) > 0 and min(run.cycles_q15) > 0
    avoid = [c for c, r in zip(run.cycles_q15, run.results) if r[10] == 1]
    FIGURES.append(f"ATmega2560 (simavr, Timer1): fz_lookup_q15 {statistics.mean(run.cycles_lookup):.0f} cycles; "
                   f"fz_step_q15 mean {statistics.mean(run.cycles_q15):.0f}, avoid mode mean "
                   f"{statistics.mean(avoid):.0f}, max {max(run.cycles_q15)}; fz_step (soft float) mean "
                   f"{statistics.mean(run.cycles_float):.0f} cycles")


def test_portable_c_on_avr_matches_too(g):
    """-DFZ_NO_ASM: the portable C of fz_lookup_q15 and of the whole fz_step_q15, compiled by avr-gcc."""
    run = avr.run(g.generated_c, [v.words() for v in g.vectors], g.probes, g.surfaces, extra_flags=("-DFZ_NO_ASM",))
    assert not vectors.diff(g.expected_q15, run.results)
    assert run.lookups == g.expected_lookup_q15()


def _variant(g, tmp_path, q15_edit=None, tables_edit=None):
    """A copy of the generated files with one edit of the configuration or of the table headers,
    without <name>_q15_avr.inc: the AVR step then reads the configuration from cfg (its general
    paths, which the specialised step of the shipped configuration does not take)."""
    import shutil
    from pathlib import Path

    src = Path(g.generated_c).parent
    for f in src.glob(f"{g.prefix}_*"):
        if not f.name.endswith("_q15_avr.inc"):
            shutil.copy(f, tmp_path / f.name)
    for name, edit in ((f"{g.prefix}_q15.c", q15_edit), (f"{g.prefix}_tables.c", tables_edit)):
        if edit:
            p = tmp_path / name
            p.write_text(edit(p.read_text()))
    return tmp_path / Path(g.generated_c).name


def test_specialised_step_refuses_another_configuration(g, tmp_path):
    """The shipped build specialises the AVR step to the generated configuration
    (<name>_q15_avr.inc, FZ_Q15_AVR_INC): given a copy of it at another address the step returns
    FZ_ERR_CONFIG and writes no output; without the include the same copy steps as the original."""
    words = [v.words() for v in g.vectors[:40]]
    spec = avr.run(g.generated_c, words, g.probes, g.surfaces, work=tmp_path / "spec",
                   extra_flags=("-DFZT_OTHER_CFG",))
    assert spec.status == [0xFFFFFFFE] * len(words)   # FZ_ERR_CONFIG (-2) | fz_step's FZ_OK
    assert all(r[:11] == [0] * 11 for r in spec.results)   # fzt_output_q15 never written (static, zero)
    (tmp_path / "general").mkdir()
    gen = _variant(g, tmp_path / "general")
    plain = avr.run(gen, words, g.probes, g.surfaces, work=tmp_path / "plain", extra_flags=("-DFZT_OTHER_CFG",))
    assert plain.status == [0] * len(words)
    assert not vectors.diff(g.expected_q15[:len(words)], plain.results)


def test_a_stale_avr_include_does_not_build(g, tmp_path):
    """<name>_q15.c checks at compile time that the include the step is specialised with holds its
    values: an include of another configuration (here one clamp changed) stops the build."""
    import shutil
    from pathlib import Path

    from fuzzygen.errors import FuzzygenError
    from fuzzygen.targets import build

    for f in Path(g.generated_c).parent.glob(f"{g.prefix}_*"):
        shutil.copy(f, tmp_path / f.name)
    inc = tmp_path / f"{g.prefix}_q15_avr.inc"
    text = inc.read_text()
    assert text.count("fzq_d_e_lo, -2400") == 1 and text.count("fzq_d_e_lo (-2400L)") == 1
    inc.write_text(text.replace("fzq_d_e_lo, -2400", "fzq_d_e_lo, -2399").replace("fzq_d_e_lo (-2400L)",
                                                                                 "fzq_d_e_lo (-2399L)"))
    header = tmp_path / "data" / "fzt_data.h"
    header.parent.mkdir()
    build.write_avr_data(header, g.prefix, [v.words() for v in g.vectors[:2]], g.probes, g.surfaces)
    with pytest.raises(FuzzygenError, match="avr_inc_check"):
        build.build("atmega2560", tmp_path / Path(g.generated_c).name, data_header=header, out_root=tmp_path / "img")


def _orientation_outputs(n, mirror=False):
    """n_out of the orientation FPD (generated: 2 | FZ_FPD_Q15_MIRROR); without the flag and with
    two outputs the LM table is put back, for the joint lookup."""
    import re

    def edit(text):
        parts = text.split("    { /* ")  # [1] distance, [2] orientation, [3] depth
        flag = " | FZ_FPD_Q15_MIRROR" if mirror else ""
        parts[2], k = re.subn(r"        2u \| FZ_FPD_Q15_MIRROR,[^\n]*\n", f"        {n}u{flag},\n", parts[2])
        assert k == 1
        if n >= 2 and not mirror:
            old = "{ &fz_openrov_orientation_t_n2_rm, 0 }"
            assert old in parts[2]
            parts[2] = parts[2].replace(old, "{ &fz_openrov_orientation_t_n2_rm, &fz_openrov_orientation_t_n2_lm }")
        return "    { /* ".join(parts)
    return edit


def _orientation_grids(rm, lm):
    def edit(text):
        for sym, head in (("rm", rm), ("lm", lm)):
            key = f"const fz_surface_t fz_openrov_orientation_t_n2_{sym} = {{\n    65u, 65u, 10u, 10u,"
            assert key in text
            text = text.replace(key, key.replace("65u, 65u, 10u, 10u", head))
        return text
    return edit


def _k_tau(distance, orientation, depth):
    def edit(text):
        for old, new in (("{ 8192u, 0u }, /* k_tau", f"{{ {distance}u, 0u }}, /* k_tau"),
                         ("{ 8192u, 8192u }, /* k_tau", f"{{ {orientation[0]}u, {orientation[1]}u }}, /* k_tau"),
                         ("{ 16384u, 0u }, /* k_tau", f"{{ {depth}u, 0u }}, /* k_tau")):
            assert text.count(old) == 1
            text = text.replace(old, new)
        return text
    return edit


def _vertical_trim(q15):
    def edit(text):
        import re
        new, n = re.subn(r"-?\d+, /\* vertical_trim, Q15 \*/", f"{q15}, /* vertical_trim, Q15 */", text)
        assert n == 1
        return new
    return edit


@pytest.mark.parametrize("case", ["orientation-1-output", "orientation-0-outputs", "orientation-not-mirrored",
                                  "mirror-flag-1-output", "mirror-flag-0-outputs", "lm-other-grid",
                                  "orientation-257-columns", "orientation-257-columns-joint", "k-tau-other-values", "k-tau-near-half", "vertical-trim-max",
                                  "vertical-trim-min"])
def test_hand_written_paths_match_the_portable_c(gu, tmp_path, case):
    """The branches the OpenROV configuration never takes (fewer orientation outputs, with or without
    the mirror flag, the joint lookup of two tables, on two different grids or on tables above 129 points, output scales whose 4 k_tau has a nonzero
    low byte or is a small multiple of 256, or that are next to 2^13, a vertical trim that saturates
    T_z): the AVR assembly against -DFZ_NO_ASM."""
    g = gu
    if g.prefix != "openrov":
        pytest.skip("the edits assume the OpenROV files")
    edits = {"orientation-1-output": {"q15_edit": _orientation_outputs(1)},
             "orientation-0-outputs": {"q15_edit": _orientation_outputs(0)},
             "orientation-not-mirrored": {"q15_edit": _orientation_outputs(2)},
             "mirror-flag-1-output": {"q15_edit": _orientation_outputs(1, mirror=True)},
             "mirror-flag-0-outputs": {"q15_edit": _orientation_outputs(0, mirror=True)},
             "lm-other-grid": {"q15_edit": _orientation_outputs(2),
                               "tables_edit": _orientation_grids("65u, 65u, 10u, 10u", "33u, 65u, 11u, 10u")},
             "orientation-257-columns": {"tables_edit": _orientation_grids("257u, 9u, 8u, 13u", "257u, 9u, 8u, 13u")},
             "orientation-257-columns-joint": {"q15_edit": _orientation_outputs(2),
                                               "tables_edit": _orientation_grids("257u, 9u, 8u, 13u", "257u, 9u, 8u, 13u")},
             "k-tau-other-values": {"q15_edit": _k_tau(12345, (16320, 100), 64)},
             # next to 2^13 (k_tau * span = 1/2, a shift): the general paths with the same high byte
             "k-tau-near-half": {"q15_edit": _k_tau(8193, (8256, 8200), 8191)},
             # T_z + trim saturating at both ends of int16
             "vertical-trim-max": {"q15_edit": _vertical_trim(32767)},
             "vertical-trim-min": {"q15_edit": _vertical_trim(-32768)}}
    gen = _variant(g, tmp_path, **edits[case])
    words = [v.words() for v in g.vectors]
    asm = avr.run(gen, words, g.probes, g.surfaces, work=tmp_path / "asm")
    c = avr.run(gen, words, g.probes, g.surfaces, work=tmp_path / "c", extra_flags=("-DFZ_NO_ASM",))
    assert asm.results == c.results
    assert asm.lookups == c.lookups


@pytest.mark.slow
def test_random_extremes_and_dropouts_match_the_portable_c(g, tmp_path):
    """Random steps with extreme measurements and setpoints and LVS dropouts of 1 to 12 periods (the
    rate over the gap with saturating differences, HOLD expiring into CRUISE, depth dropouts): the
    AVR assembly against -DFZ_NO_ASM, word for word."""
    out = vectors.random_extremes(400, seed=5)
    words = [v.words() for v in out]
    asm = avr.run(g.generated_c, words, g.probes, g.surfaces, work=tmp_path / "asm")
    c = avr.run(g.generated_c, words, g.probes, g.surfaces, work=tmp_path / "c", extra_flags=("-DFZ_NO_ASM",))
    assert set(asm.status) == {0}
    assert asm.results == c.results
    assert {r[10] for r in asm.results} == {0, 1, 2}


def _dropout_vectors(cases, rng):
    """From a reset: one measured step, `gap` lost ones, then a step where psi_hat moved by delta (d_hat by
    delta / 3)."""
    out = []
    for gap, delta in cases:
        psi, d = int(rng.integers(-30000, 30001)), int(rng.integers(200, 900))
        ok, lost = fixed.LVS_D_PSI, fixed.LVS_NO_FRAME
        out.append(vectors.Vector(True, d, psi, 2000, 2000, ok, True, 500, 9000))   # each case from init
        out += [vectors.Vector(False, d, psi, 2000, 2000, lost, True, 500, 9000)] * gap
        out.append(vectors.Vector(False, max(-vectors.INT32 - 1, min(900, d + delta // 3)),
                                  max(-vectors.INT32 - 1, min(vectors.INT32, psi + delta)), 2000, 2000, ok, True,
                                  500, 9000))
    assert len(out) <= 2 * 540  # the vectors of each of the two images stay below 32 KB (60 bytes each)
    return out


def test_long_dropouts_and_gap_rate_edges_match(tmp_path):
    """The rate over a dropout gap on the paths the golden vectors and the random steps do not
    reach, with hold_steps at its cap (fixed.MAX_GAP_MAPS = 64): gaps up to 64 periods, the maps
    that drop low bits first (shift > 0: the orientation rate after 9 or more lost periods),
    differences on both sides of each map's saturation point and of int32, both signs. The AVR
    assembly, -DFZ_NO_ASM and the Python mirror agree word for word."""
    import numpy as np

    from fuzzygen import fixed

    src = (golden.cbind.firmware_dir() / "controllers" / "openrov.yaml").read_text()
    assert src.count("hold_steps: 10 ") == 1
    path = tmp_path / "openrov.yaml"
    path.write_text(src.replace("hold_steps: 10 ", f"hold_steps: {fixed.MAX_GAP_MAPS} "))
    g64 = golden.load(str(path))
    gaps = g64.fv.orientation.gap_de
    assert len(gaps) == fixed.MAX_GAP_MAPS and {m.shift for m in gaps} >= {0, 1, 2, 3}
    rng = np.random.default_rng(7)
    cases = []
    for n in (1, 2, 8, 9, 10, 17, 33, 63, 64):
        sat = gaps[n - 1].map.hi << gaps[n - 1].shift   # the first d whose shifted value saturates
        edges = [sat - 1, sat + (1 << gaps[n - 1].shift), -sat - 7]
        cases += [(n, x) for x in (edges if n < 20 else edges[1:] if n == 33 else edges[::2])]
    big = [0, 1, -1, 7, 100, 65535, 65536, 1 << 20, vectors.INT32, -vectors.INT32 - 1]
    cases += [(int(n), int(x)) for n, x in zip(rng.integers(1, 13, 8), rng.choice(big, 8))]
    out = _dropout_vectors(cases, rng)
    # two images (one vector array must stay under the 32 KB object limit of AVR), split where a
    # vector resets the states
    cut = next(k for k in range(len(out) // 2, len(out)) if out[k].reset)
    asm_results, c_results = [], []
    for part, vs in enumerate((out[:cut], out[cut:])):
        words = [v.words() for v in vs]
        asm = avr.run(g64.generated_c, words, g64.probes, g64.surfaces, work=tmp_path / f"asm{part}")
        c = avr.run(g64.generated_c, words, g64.probes, g64.surfaces, work=tmp_path / f"c{part}",
                    extra_flags=("-DFZ_NO_ASM",))
        assert set(asm.status) == {0}
        asm_results += asm.results
        c_results += c.results
    assert asm_results == c_results
    asm.results = asm_results
    assert [r[10] for r in asm.results] == [1 if v.usable else 2 for v in out]
    expected = [vectors.fixed_words(r) for r in vectors.expected_fixed(g64.fv, g64.q15, out)]
    assert [r[:11] for r in asm.results] == expected


def _dropouts_on_edited_config(g, tmp_path, edit, rng):
    """30 random dropouts (1-10 lost frames) through a hand-edited Q15 configuration (``edit`` of
    its text): the assembly's results, checked equal to -DFZ_NO_ASM's, and the generated
    configuration's results on the same vectors."""
    out = _dropout_vectors([(int(n), int(x)) for n, x in zip(rng.integers(1, 11, 30),
                                                             rng.integers(-20000, 20001, 30))], rng)
    gen = _variant(g, tmp_path, q15_edit=edit)
    words = [v.words() for v in out]
    asm = avr.run(gen, words, g.probes, g.surfaces, work=tmp_path / "asm")
    c = avr.run(gen, words, g.probes, g.surfaces, work=tmp_path / "c", extra_flags=("-DFZ_NO_ASM",))
    assert set(asm.status) == {0}
    assert asm.results == c.results
    normal = avr.run(g.generated_c, words, g.probes, g.surfaces, work=tmp_path / "normal")
    return asm, normal


def test_no_gap_maps_rate_the_last_period(g, tmp_path):
    """gap_de NULL (a hand-made configuration): after a dropout de spans only the last period, the
    same in the assembly and in -DFZ_NO_ASM."""
    import numpy as np

    if g.prefix != "openrov":
        pytest.skip("the edit assumes the OpenROV files")

    def edit(text):
        old = "{ fz_openrov_distance_gap_de, fz_openrov_orientation_gap_de }"
        assert text.count(old) == 1
        return text.replace(old, "{ 0, fz_openrov_orientation_gap_de }")

    asm, normal = _dropouts_on_edited_config(g, tmp_path, edit, np.random.default_rng(11))
    # the distance output differs from the generated configuration's after some dropouts
    assert [r[6] for r in asm.results] != [r[6] for r in normal.results]


def test_hold_steps_zero_takes_no_gap_map(g, tmp_path):
    """hold_steps 0 with the rate maps present (a hand-made configuration): a dropout of any length is
    rated over the last period only (the gap is cut to 0, no map entry is read), the same in the
    assembly (which keeps the map entry's offset, 13 (gap - 1), with a flag bit) and in -DFZ_NO_ASM."""
    import numpy as np

    if g.prefix != "openrov":
        pytest.skip("the edit assumes the OpenROV files")

    def edit(text):
        old = "    10u, /* hold_steps */"
        assert text.count(old) == 1
        return text.replace(old, "    0u, /* hold_steps */")

    asm, normal = _dropouts_on_edited_config(g, tmp_path, edit, np.random.default_rng(13))
    # the outputs after a dropout differ from those of the generated configuration (its maps)
    assert [r[:11] for r in asm.results] != [r[:11] for r in normal.results]
