"""Error claims are bounds: fuzzygen.bound on controllers it was not tuned on, and `fuzzygen verify`
on intact, corrupted and over-claiming generated files."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from fuzzygen import bound, cli, model, reference, tables
from fuzzygen.codegen import render
from fuzzygen.output import write_files

# A 7 x 7 gaussian controller on a 17 x 17 grid (its check-set maximum misses the worst point: the
# issue's example of a sampled claim being exceeded) and a 5 x 5 triangle one on a 33 x 33 grid.
GAUSS = {"kind": "gaussmf", "n": 7, "points": 17, "defuzz": "centroid", "seed": 42}
TRI = {"kind": "trimf", "n": 5, "points": 33, "defuzz": "centroid", "seed": 43}
# the table scheme "mesh" on a held-out 7 x 7 gaussian controller (meshes sized to 0.2 % of range)
GAUSS_MESH = {"kind": "gaussmf", "n": 7, "points": 17, "defuzz": "centroid", "seed": 44,
              "scheme": "scheme: mesh, tolerance: {percent: 0.2}, "}


def _controller_yaml(kind: str, n: int, points: int, defuzz: str, seed: int, scheme: str = "") -> str:
    rng = np.random.default_rng(seed)
    centres = np.linspace(-1, 1, n)
    names = [f"T{i}" for i in range(n)]

    def terms(indent: str) -> str:
        lines = []
        for name, c in zip(names, centres):
            if kind == "gaussmf":
                lines.append(f"{indent}{name}: {{mf: gaussmf, params: [{c:.6f}, {0.9 / (n - 1):.6f}]}}")
            else:
                w = 2 / (n - 1)
                lines.append(f"{indent}{name}: {{mf: trimf, params: [{max(-1, c - w):.6f}, {c:.6f}, {min(1, c + w):.6f}]}}")
        return "\n".join(lines)

    rows = []
    for j in range(n):
        row = [names[min(n - 1, max(0, (i + j) // 2 + int(rng.integers(-1, 2))))] for i in range(n)]
        rows.append(f"          {names[j]}: [{', '.join(row)}]")
    var = "        scale: 1.0\n        universe: {min: -1.0, max: 1.0, points: 201}\n        terms:\n"
    return (f"fuzzygen: 1\nname: held{seed}\ncontrol_period_s: 0.2\ncontrollers:\n  c:\n    inputs:\n"
            f"      e:\n        role: error\n{var}{terms('          ')}\n"
            f"      de:\n        role: rate\n{var}{terms('          ')}\n"
            f"    outputs:\n      u:\n        defuzzify: {defuzz}\n{var}{terms('          ')}\n"
            f"    rules:\n      table:\n        rows: de\n        columns: e\n        cells:\n" + "\n".join(rows) +
            f"\n    table: {{{scheme}points: [{points}, {points}], dtype: [float32, q15], check_points: 2000}}\n")


# The mesh controller's tests run under the slow marker (CI, make test-slow): generating its meshes
# and verifying them four times takes ~110 s of one worker, the largest share of make test; the
# shipped meshes are verified by `make verify` on every make test, and gauss7 / tri5 keep the
# corrupted-entry and lowered-claim rejections there.
@pytest.fixture(scope="module", params=[GAUSS, TRI, pytest.param(GAUSS_MESH, marks=pytest.mark.slow)],
                ids=["gauss7", "tri5", "gauss7-mesh"])
def generated(request, tmp_path_factory):
    d = tmp_path_factory.mktemp("gen")
    src = d / "ctrl.yaml"
    src.write_text(_controller_yaml(**request.param))
    system = model.load_system(src)
    reports = tables.tabulate(system)
    write_files(render(system, reports), d / "out")
    return src, d / "out", system, reports


def test_bound_holds_on_points_the_search_never_saw(generated):
    """The recorded Q15 / float32 bounds against 100,000 random points and 30,000 around the worst one."""
    _, _, system, reports = generated
    rng = np.random.default_rng(2026)
    for r in reports:
        c = r.controller
        e = np.concatenate([rng.uniform(-1, 1, 100_000), np.clip(r.surfaces[0].bound_q15.where[0]
                                                                   + rng.normal(0, 0.01, 30_000), -1, 1)])
        de = np.concatenate([rng.uniform(-1, 1, 100_000), np.clip(r.surfaces[0].bound_q15.where[1]
                                                                    + rng.normal(0, 0.01, 30_000), -1, 1)])
        truth = reference.evaluate_fast(c, e, de)
        for s in r.surfaces:
            t = truth[s.surface.output.name]
            q = np.abs(s.lookup_q15(e, de) - t).max()
            f = np.abs(s.lookup_f32(e, de) - t).max()
            assert q <= s.bound_q15.value and f <= s.bound_f32.value
            # the bound is not vacuous: within rho + 2 % of what the search found
            assert s.bound_q15.value <= s.bound_q15.found * 1.02 + s.bound_q15.rho + 1e-12
            assert s.bound_q15.value >= s.q15.max and s.bound_f32.value >= s.f32.max
            assert s.bound_q15.open_boxes == 0


def test_header_and_manifest_state_the_bound(generated):
    _, out, system, reports = generated
    h = (out / f"{system.name}_tables.h").read_text()
    man = json.loads((out / f"{system.name}.json").read_text())
    for r in reports:
        for s in r.surfaces:
            m = re.search(rf"_{s.name.upper()}_MAX_ERR_Q15 ([0-9.e+-]+)f", h)
            assert m and float(m.group(1)) >= s.bound_q15.value * (1 - 1e-7)
            assert man["surfaces"][s.name]["bound_q15"]["value"] >= s.bound_q15.value


def test_verify_accepts_the_generated_files(generated, capsys):
    src, out, _, _ = generated
    assert cli.main(["verify", str(src), str(out), "-q"]) == 0


def test_verify_rejects_a_corrupted_table_entry(generated, tmp_path, capsys):
    src, out, system, reports = generated
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    c = bad / f"{system.name}_tables.c"
    text = c.read_text()
    # one Q15 entry in the middle of the table, moved by twice the claimed error (toward zero
    # when that keeps it inside int16)
    start = text.index("static const int16_t")
    body = text.index("{", start) + 1
    values = text[body:text.index("};", body)].split(",")
    k = len(values) // 2 + 3
    s = reports[0].surfaces[0]
    delta = int(2 * s.claim_q15 / (s.surface.span / 32768)) + 1
    v = int(values[k])
    values[k] = f" {v - delta if v > 0 else v + delta}"
    c.write_text(text[:body] + ",".join(values) + text[text.index("};", body):])
    assert cli.main(["verify", str(src), str(bad), "-q"]) == 1
    err = capsys.readouterr().err
    assert f"{system.name}_tables.h:" in err and "MAX_ERR_Q15" in err and "errs by" in err


def test_verify_rejects_a_lowered_claim(generated, tmp_path, capsys):
    src, out, system, reports = generated
    bad = tmp_path / "low"
    shutil.copytree(out, bad)
    h = bad / f"{system.name}_tables.h"
    name = reports[0].surfaces[0].name.upper()
    text = h.read_text()
    m = re.search(rf"(_{name}_MAX_ERR_F32 )([0-9.e+-]+)f", text)
    lowered = float(m.group(2)) * 0.97  # below the bound but perhaps above every sample
    h.write_text(text[:m.start(2)] + f"{lowered:.9g}" + text[m.end(2):])
    man = json.loads((bad / f"{system.name}.json").read_text())
    man["surfaces"][reports[0].surfaces[0].name]["bound_f32"]["value"] = float(f"{lowered:.9g}")
    (bad / f"{system.name}.json").write_text(json.dumps(man))
    assert cli.main(["verify", str(src), str(bad), "-q"]) == 1
    err = capsys.readouterr().err
    assert "MAX_ERR_F32" in err and ("not confirmed" in err or "errs by" in err)


def test_verify_refuses_files_of_another_controller_version(generated, tmp_path, capsys):
    src, out, _, _ = generated
    changed = tmp_path / "ctrl.yaml"
    changed.write_text(src.read_text().replace("control_period_s: 0.2", "control_period_s: 0.25"))
    assert cli.main(["verify", str(changed), str(out), "-q"]) == 1
    assert "not generated from this version" in capsys.readouterr().err


def test_box_bound_is_exact_for_a_linear_error():
    """On a plane the corner values and slopes give the exact maximum (kappa aside)."""
    ax = np.linspace(0, 1, 5)
    ay = np.linspace(0, 2, 3)
    gx, gy = np.meshgrid(ax, ay)
    d = 0.5 * gx - 0.25 * gy
    ub = bound._box_bounds(ax, ay, d, 1.0)
    # the box [0.75, 1] x [0, 1]: corner max 0.5, slopes 0.5 and 0.25 -> 0.5 + (0.5 * 0.25 + 0.25 * 1) / 2
    assert ub[0, 3] == pytest.approx(0.5 + (0.5 * 0.25 + 0.25 * 1) / 2)
    assert (ub >= np.abs(d).max() - 1e-12).any()


def _mesh_records(text: str):
    """(start, end) of the first Q15 interval-record array's body and its records."""
    start = text.index("static const fz_mesh_seg_q15_t")
    body = text.index("{", start) + 1
    end = text.index("};", body)
    return body, end, re.findall(r"\{(\d+)u, (\d+)u, (\d+)u, (\d+)u\}", text[body:end])


@pytest.mark.parametrize("field", ["pmul", "off"])
def test_verify_rejects_a_corrupted_mesh_record(field, generated, tmp_path, capsys):
    """The assembly reads fields the Python mirror does not (pmul's flag, the data offsets): a
    record that disagrees with its axis is refused, not just a wrong value."""
    src, out, system, _ = generated
    c = out / f"{system.name}_tables.c"
    text = c.read_text()
    if "static const fz_mesh_seg_q15_t" not in text:
        pytest.skip("not a mesh")
    body, end, recs = _mesh_records(text)
    fast = re.search(r"static const fz_mesh_q15_t \w+ = \{\s*(\d+)u,", text).group(1) != "0"
    if field == "off" and not fast:
        pytest.skip("the assembly does not take this mesh: off carries only the diagonal halves")
    st, pm, off, rc = (int(v) for v in recs[1])
    new = (f"{{{st}u, {pm ^ 0x8000}u, {off}u, {rc}u}}" if field == "pmul" else f"{{{st}u, {pm}u, {off ^ 1}u, {rc}u}}")
    old = f"{{{st}u, {pm}u, {off}u, {rc}u}}"
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    seg = text[body:end]
    (bad / c.name).write_text(text[:body] + seg.replace(old, new, 1) + text[end:])
    assert cli.main(["verify", str(src), str(bad), "-q"]) == 1
    err = capsys.readouterr().err
    assert f"{system.name}_tables.c" in err and ("pmul field" in err or "fast-path fields" in err)
