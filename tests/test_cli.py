"""The command-line convention of fuzzygen and lvs, checked against every --help and the README."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT
from fuzzygen import cliutil
from fuzzygen.cli import COMMANDS as FZ_COMMANDS, build_parser as fz_parser, main as fz_main
from lvs.cli import COMMANDS as LVS_COMMANDS, build_parser as lvs_parser, main as lvs_main

README = (ROOT / "README.md").read_text()


def _helps():
    """(prog, command) -> --help text, for every subcommand of both CLIs."""
    out = {}
    for prog, build, commands in (("fuzzygen", fz_parser, FZ_COMMANDS), ("lvs", lvs_parser, LVS_COMMANDS)):
        parser = build(None)
        sub = next(a for a in parser._actions if a.dest == "command")
        for name in commands:
            out[(prog, name)] = sub.choices[name].format_help()
        out[(prog, None)] = parser.format_help()
    return out


HELPS = _helps()


def _readme_table(first_header: str) -> list[list[str]]:
    lines = README.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[i + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def test_readme_exit_status_table_matches_every_help():
    rows = _readme_table("exit status")
    assert [int(r[0]) for r in rows] == sorted(cliutil.EXIT_STATUS)
    for code, meaning in rows:
        assert cliutil.EXIT_STATUS[int(code)].startswith(meaning.replace("`", "")), code
    for key, text in HELPS.items():
        flat = " ".join(text.split())
        for code, meaning in cliutil.EXIT_STATUS.items():
            assert f"{code} {' '.join(meaning.split())}" in flat, (key, code)


def test_readme_command_table_matches_every_help():
    rows = _readme_table("command")
    seen = set()
    for cmd, *cells in rows:
        prog, name = cmd.strip("`").split()
        assert (prog, name) in HELPS, f"README lists {prog} {name}, which does not exist"
        seen.add((prog, name))
        text = HELPS[(prog, name)]
        for flag in re.findall(r"`(-[-\w]+)`", " ".join(cells)):
            assert re.search(rf"(^|[\s,\[]){re.escape(flag)}([\s,=\]]|$)", text, re.M), (prog, name, flag)
        for positional in re.findall(r"`([A-Z][A-Za-z.]*)`", " ".join(cells)):
            assert positional in text, (prog, name, positional)
    assert seen == {k for k in HELPS if k[1] is not None}, "a command without a README row"


def test_common_flags_on_every_command():
    for key, text in HELPS.items():
        for flag in ("--debug", "-q, --quiet", "-h, --help"):
            assert flag in text, (key, flag)
        assert "(default: None)" not in text and "(default: False)" not in text, key
        assert len(re.findall(r"\(default", text)) == len(re.findall(r"\(default[^)]*\)", text)), key


def test_debug_and_quiet_before_or_after_the_command(capsys):
    assert fz_main(["paths"]) == 0
    assert "include" in capsys.readouterr().out
    for argv in (["-q", "paths"], ["paths", "-q"], ["--debug", "paths", "--quiet"], ["paths", "--debug", "-q"]):
        assert fz_main(argv) == 0, argv
        assert capsys.readouterr().out == "", argv
    # a command with its own -q keeps it; given before the command it reaches it too
    with pytest.raises(SystemExit) as exc:
        lvs_main(["-q", "render", "--distance", "1", "--bogus"])
    assert exc.value.code == cliutil.EXIT_USAGE


def test_exit_statuses(tmp_path, capsys):
    for main in (fz_main, lvs_main):
        with pytest.raises(SystemExit) as exc:
            main(["no-such-command"])
        assert exc.value.code == cliutil.EXIT_USAGE
    assert fz_main(["lint", str(tmp_path / "missing.yaml")]) == cliutil.EXIT_USER
    assert lvs_main(["calibrate", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "c.yaml")]) == cliutil.EXIT_USER
    err = capsys.readouterr().err
    assert "Traceback" not in err and "lvs: error:" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("fuzzygen: 1\nname: x\n")
    assert fz_main(["--debug", "lint", str(bad)]) == cliutil.EXIT_USER
    assert "Traceback" in capsys.readouterr().err


def test_help_and_version_import_no_heavy_module():
    """Only the running subcommand's module is imported: --help and --version load neither numpy nor
    scikit-fuzzy, OpenCV or matplotlib (their import is what made them slow; benchmarks/bench_cli.py
    times them)."""
    code = ("import sys\nfrom fuzzygen.cli import build_parser as f\nfrom lvs.cli import build_parser as l\n"
            "f(['--help']); f(['--version']); l(['--help']); l(['--version'])\n"
            "print(sorted(m for m in ('numpy', 'skfuzzy', 'cv2', 'matplotlib', 'scipy', 'tqdm') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    for argv in (["fuzzygen", "--version"], ["lvs", "--version"]):
        r = subprocess.run([sys.executable, "-m", *argv], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0 and r.stdout.strip() == f"{argv[0]} 0.1.0"


def test_constants_copied_into_the_parsers_match_their_modules():
    from fuzzygen import interop, meshgen
    from fuzzygen.cli import export, import_cmd, report
    from fuzzygen.interop import common

    assert tuple(export.FORMATS) == tuple(interop.FORMATS) == tuple(import_cmd.FORMATS)
    assert (import_cmd.DEFAULT_POINTS, import_cmd.DEFAULT_PERIOD_S) == (common.DEFAULT_POINTS, common.DEFAULT_PERIOD_S)
    assert (report.DEFAULT_TOLERANCE_US, report.DEFAULT_TOLERANCE_PCT, report.DEFAULT_BUDGET) == (
        meshgen.DEFAULT_TOLERANCE_US, meshgen.DEFAULT_TOLERANCE_PCT, meshgen.DEFAULT_BUDGET)


def test_progress_is_off_when_stderr_is_not_a_terminal(capsys):
    bar = cliutil.progress(range(3), desc="x")
    assert bar.disable and list(bar) == [0, 1, 2]
    assert capsys.readouterr().err == ""
