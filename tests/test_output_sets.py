"""Output sets are all or nothing: injected failures at every write and rename, SIGKILLs at random
points (a handful here; benchmarks/kill_outputs.py does 100), and readers that refuse a set whose
files do not match its manifest."""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import pytest

from fuzzygen import fuzzing, output
from fuzzygen.errors import FuzzygenError


def _tree(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


def _sets():
    old = {"s_tables.h": "old h\n", "s_tables.c": "old c\n", "s_q15.c": "old q\n", "s.json": '{"sha256": "old"}'}
    new = {"s_tables.h": "new h\n", "s_tables.c": "new c\n", "s_q15.c": "new q\n", "s.json": '{"sha256": "new"}',
           "s_mesh.c": "new mesh\n"}
    return output.seal(old, "s.json"), output.seal(new, "s.json")


def test_sealed_set_roundtrip(tmp_path):
    old, new = _sets()
    output.write_files(old, tmp_path)
    assert output.verify_set(tmp_path, "s.json")["sha256"] == "old"
    output.write_files(new, tmp_path)
    assert output.verify_set(tmp_path, "s.json")["sha256"] == "new"
    (tmp_path / "s_tables.c").write_text("edited\n")
    assert output.verify_set(tmp_path, "s.json") is None


def test_manifest_is_renamed_last(tmp_path):
    old, new = _sets()
    output.write_files(old, tmp_path)
    steps = []
    output.write_files(new, tmp_path, fault=steps.append)
    renames = [s for s in steps if s.startswith("rename")]
    assert renames[-1] == "rename s.json" and all(s.startswith("write") for s in steps[:len(steps) - len(renames)])


@pytest.mark.parametrize("errno_", [28, 5])   # ENOSPC, EIO
def test_injected_failure_at_every_step_keeps_the_old_set(tmp_path, errno_):
    old, new = _sets()
    steps = []
    output.write_files(old, tmp_path / "probe")
    output.write_files(new, tmp_path / "probe", fault=steps.append)
    assert len(steps) == 2 * len(new)
    for k in range(len(steps)):
        d = tmp_path / f"d{k}"
        output.write_files(old, d)
        before = _tree(d)
        calls = []

        def fault(step, k=k):
            calls.append(step)
            if len(calls) == k + 1:
                raise OSError(errno_, os.strerror(errno_), str(d / step.split()[-1]))
        with pytest.raises(FuzzygenError, match="previous files were kept"):
            output.write_files(new, d, fault=fault)
        assert _tree(d) == before, f"step {steps[k]}"
        assert sorted(p.name for p in d.iterdir()) == sorted(before), f"temporaries left after {steps[k]}"


def test_disk_full_during_a_write_leaves_no_partial_temporary(tmp_path, monkeypatch):
    old, new = _sets()
    output.write_files(old, tmp_path)
    before = _tree(tmp_path)
    real = os.fsync
    n = {"calls": 0}

    def fsync(fd):
        n["calls"] += 1
        if n["calls"] == 3:
            raise OSError(28, "No space left on device")
        return real(fd)
    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(FuzzygenError):
        output.write_files(new, tmp_path)
    assert _tree(tmp_path) == before


def _killed_writer(d: Path, files: dict[str, str], delay: float) -> None:
    """Fork a writer of ``files`` into ``d`` (slowed down at every step) and SIGKILL it after ``delay``."""
    pid = os.fork()
    if pid == 0:
        try:
            output.write_files(files, d, fault=lambda step: time.sleep(0.01))
        finally:
            os._exit(0)
    time.sleep(delay)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)


def test_sigkill_at_random_points(tmp_path):
    """After a kill, recovery (what the next reader or writer does first) leaves the old set or
    the new one, whole, and no temporary; the next write then completes the new set."""
    old, new = _sets()
    rng = random.Random(17)
    seen = {"old": 0, "new": 0}
    for i in range(8):
        d = tmp_path / f"k{i}"
        output.write_files(old, d)
        _killed_writer(d, new, rng.uniform(0.0, 0.12))
        output.recover(d)
        assert not [p.name for p in d.iterdir() if p.name.startswith(output.TMP_PREFIX)]
        man = output.verify_set(d, "s.json")
        assert man is not None, sorted(p.name for p in d.iterdir())
        state = man["sha256"]
        seen[state] += 1
        want = old if state == "old" else new
        assert _tree(d) == {n: t.encode() for n, t in want.items()}
        output.write_files(new, d)
        assert output.verify_set(d, "s.json")["sha256"] == "new"
        assert not [p.name for p in d.iterdir() if p.name.startswith(output.TMP_PREFIX)]
    assert sum(seen.values()) == 8


def test_generated_sources_refuses_a_mixed_set(tmp_path, system, monkeypatch):
    """A whole set is used; a set with one file changed is not: the sources are generated afresh
    into the cache instead (that generation is stopped here, test_cached_generation_is_keyed_by_
    the_generator runs one)."""
    from fuzzygen import sil

    class Generating(Exception):
        pass

    def tabulate(_system):
        raise Generating

    gen = Path(__file__).resolve().parent.parent / "firmware" / "generated"
    d = tmp_path / "gen"
    d.mkdir()
    for p in gen.iterdir():
        (d / p.name).write_bytes(p.read_bytes())
    monkeypatch.setattr(sil.cbind, "cache_root", lambda: tmp_path / "cache")
    monkeypatch.setattr(sil.tables, "tabulate", tabulate)
    assert sil.generated_sources(system, d) == d / "openrov_tables.c"
    (d / "openrov_tables.c").write_text((d / "openrov_tables.c").read_text() + "/* older */\n")
    with pytest.raises(Generating):
        sil.generated_sources(system, d)


@pytest.mark.slow      # a sweep of mutated inputs, each through its command (~15 s)
def test_fuzz_short_run_has_no_tracebacks(tmp_path):
    """A few dozen mutated inputs of every kind (seeds 0-9; the long run uses 1000+)."""
    fuzzing.preload()
    results = {}
    for label, fn in (("controller", lambda w: fuzzing.fuzz_controllers(12, 0, w, timeout_s=120, keep_accepted=2)),
                      (".fis", lambda w: fuzzing.fuzz_interop(".fis", 20, 1, w, timeout_s=120)),
                      (".fcl", lambda w: fuzzing.fuzz_interop(".fcl", 20, 2, w, timeout_s=120)),
                      ("scenario", lambda w: fuzzing.fuzz_scenarios(3, 3, w, timeout_s=120)),
                      ("image", lambda w: fuzzing.fuzz_images(16, 4, w, per_dir=8, timeout_s=120))):
        w = tmp_path / label.strip(".")
        w.mkdir()
        results[label] = fn(w)
    for label, t in results.items():
        assert t.bad == 0, f"{t.line(label)}: {t.examples}"
        assert t.counts.get("error", 0) > 0, t.line(label)   # the mutations do reach the checks
    for d in results["controller"].accepted_dirs:
        assert fuzzing.compile_set(d) == []


def test_plausible_variants_compile_with_the_strict_flags(tmp_path):
    """Every set ``generate`` exits 0 for compiles with WARN -Werror (a few plausible variants, seed 0)."""
    fuzzing.preload()
    tally, failures, compiled = fuzzing.fuzz_accepted(4, 0, tmp_path, timeout_s=120)
    assert tally.bad == 0, tally.examples
    assert compiled >= 1 and failures == [], failures


def test_kill_harness_lands_its_injected_kills(tmp_path):
    """benchmarks/kill_outputs.py's in-run SIGKILLs reach the write phase of the real ``generate``
    (its hook once patched a name generate no longer looks up: none of 50 injected kills fired)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "kill_outputs", Path(__file__).resolve().parent.parent / "benchmarks" / "kill_outputs.py")
    kill_outputs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kill_outputs)
    fuzzing.preload()
    # seed 3: 12 write steps (6 writes, then 6 renames, the manifest last); the kills land after
    # the journal, so they leave temporaries that recovery rolls forward
    c = kill_outputs.kill_generate(4, random.Random(3), tmp_path)
    assert c["write_steps"] == 12
    assert c["injection_missed"] == 0, c
    assert c["refused"] == 0 and c["old"] + c["new"] == 4
    assert c["temporaries_left"] >= 1 and c["temporaries_left"] == c["cleaned_by_next_run"], c


def test_fuzzer_counts_a_temporary_left_by_a_finished_run(tmp_path):
    """The campaign's check that a run which finished (exit 0 or an error) left no ``.fzw-*``."""
    d = tmp_path / "out"
    d.mkdir()
    (d / "s.json").write_text("{}")
    ok = fuzzing.Outcome("accepted", 0, 0.1, 50.0)
    fuzzing._check_temporaries(ok, d)
    assert ok.kind == "accepted"
    (d / f"{output.TMP_PREFIX}123-s_tables.c").write_text("half")
    for kind in ("accepted", "error"):
        res = fuzzing.Outcome(kind, 0, 0.1, 50.0)
        fuzzing._check_temporaries(res, d)
        assert res.kind == "leftover" and "s_tables.c" in res.stderr
    t = fuzzing.Tally()
    t.add("x", res)
    assert t.bad == 1 and "leftover 1" in t.line("controller")
