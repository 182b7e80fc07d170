"""What a new user meets first: fast ``--help`` of every subcommand, consistent flags, outputs that
are never half-written."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from conftest import ROOT

HEAVY = ("numpy", "skfuzzy", "cv2", "matplotlib", "scipy", "tqdm", "yaml", "jinja2", "cffi")


def test_every_subcommand_help_imports_no_heavy_module():
    """``fuzzygen generate --help`` took 4 s and ``lvs calibrate --help`` 2.4 s when their modules
    imported numpy / scikit-fuzzy / OpenCV at the top: building the parser of any one subcommand
    (what ``CMD --help`` does) loads none of them."""
    code = ("import sys\n"
            "from fuzzygen.cli import build_parser as f, COMMANDS as FC\n"
            "from lvs.cli import build_parser as l, COMMANDS as LC\n"
            "bad = {}\n"
            "for build, commands in ((f, FC), (l, LC)):\n"
            "    for name in commands:\n"
            "        build([name, '--help'])\n"
            f"        heavy = sorted(m for m in {HEAVY!r} if m in sys.modules)\n"
            "        if heavy:\n"
            "            bad.setdefault(name, heavy)\n"
            "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "{}"


def test_render_defaults_copied_into_the_parser_match_the_scene():
    from lvs.commands.render import SCENE_DEFAULTS
    from lvs.render import Scene

    fields = {f.name: f.default for f in dataclasses.fields(Scene)}
    for name, value in SCENE_DEFAULTS.items():
        assert fields[name] == value, name


def test_a_plot_that_cannot_be_written_leaves_the_old_file_whole(tmp_path, monkeypatch):
    """The PNG is rendered in memory and written through fuzzygen.output.atomic_write: when the
    final rename fails, the previous plot is untouched and no temporary is left."""
    import os

    import matplotlib.pyplot as plt

    from fuzzygen.sim import plots

    target = tmp_path / "x_waveforms.png"
    target.write_bytes(b"old plot")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    try:
        plots._save(fig, target)
    except OSError:
        pass
    assert target.read_bytes() == b"old plot"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]
    monkeypatch.undo()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    plots._save(fig, target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_lvs_measure_output_is_replaced_whole_or_not_at_all(tmp_path, monkeypatch, capsys):
    """``lvs measure -o FILE`` used to truncate FILE first and write record by record: a run that
    stopped on an error left half a file where the user's records were."""
    from lvs import fileio
    from lvs.cli import main as lvs_main

    frames = tmp_path / "frames"
    assert lvs_main(["-q", "render", "--distance", "0.8,1.2", "-o", str(frames)]) == 0
    out = tmp_path / "records.csv"
    out.write_text("the user's records\n")

    calls = []
    real = fileio.write_bytes

    def fail_on_the_second(path, data):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real(path, data)

    monkeypatch.setattr(fileio, "write_bytes", fail_on_the_second)
    jpgs = sorted(str(p) for p in frames.glob("*.jpg"))
    argv = ["measure", *jpgs, "-o", str(out), "--annotate", str(tmp_path / "ann")]
    assert lvs_main(argv) == 1
    assert "No space left" in capsys.readouterr().err
    assert out.read_text() == "the user's records\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ann", "frames", "records.csv"]
    monkeypatch.undo()
    assert lvs_main(argv) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("source,frame,status")


#: the least each subcommand needs to parse
MINIMAL = {"generate": ["c.yaml"], "report": ["c.yaml"], "lint": ["c.yaml"], "simulate": ["fig14"],
           "campaign": [], "plot": [], "arduino": ["c.yaml", "-o", "lib"], "import": ["a.fis"],
           "export": ["c.yaml"], "verify": ["c.yaml", "gen"], "paths": [],
           "measure": ["a.jpg"], "calibrate": ["listing.csv", "-o", "calib.yaml"], "render": []}


def _parsers():
    from fuzzygen.cli import COMMANDS as FC, build_parser as fz
    from lvs.cli import COMMANDS as LC, build_parser as lvs

    assert set(FC) | set(LC) == set(MINIMAL), "a new subcommand: add it to MINIMAL"
    return [(fz, name) for name in FC] + [(lvs, name) for name in LC]


def test_quiet_and_debug_reach_every_command_from_either_side():
    for build, name in _parsers():
        rest = MINIMAL[name]
        for argv in (["-q", "--debug", name, *rest], [name, *rest, "--quiet", "--debug"],
                     ["--debug", name, *rest, "-q"]):
            args = build(argv).parse_args(argv)
            assert (args.quiet, args.debug) == (True, True), argv
        args = build([name, *rest]).parse_args([name, *rest])
        assert (args.quiet, args.debug) == (False, False), name


def test_the_same_flag_means_the_same_thing_in_every_help():
    """``-o`` writes a DIR or a FILE (the metavar says which); a run's figures are ``--plot DIR``,
    its metrics ``--json FILE``, annotated frames ``--annotate DIR``, no other option writes;
    ``--controller`` is always a controller YAML file (``--fpd NAME`` is one controller inside it)."""
    import argparse
    import re

    for build, name in _parsers():
        sub = next(a for a in build([name])._actions if a.dest == "command").choices[name]
        text = sub.format_help()
        for action in sub._actions:
            if action.help == argparse.SUPPRESS:          # an old spelling, hidden
                continue
            opts = set(action.option_strings)
            if "-o" in opts:
                assert opts == {"-o", "--output"}, (name, opts)
                assert action.metavar in ("DIR", "FILE", "FILE|DIR"), (name, action.metavar)
            # what a command writes has one of four names, each always a DIR or always a FILE
            writes = {o for o in opts if re.search(r"out|emit|dir|save|write|dump", o)} - {"-o", "--output"}
            assert not writes, (name, writes)
            for flag, metavar in (("--plot", "DIR"), ("--json", "FILE"), ("--annotate", "DIR")):
                if flag in opts:
                    assert action.metavar == metavar, (name, flag, action.metavar)
        assert set(re.findall(r"--controller[ =](\w+)", text)) <= {"YAML"}, name
        assert not re.findall(r"--fpd[ =](?!NAME\b)", text), name


def test_renamed_output_options_keep_their_old_spelling_with_a_note(capsys):
    from fuzzygen.cli import build_parser as fz
    import re

    from lvs.cli import build_parser as lv, main as lv_main

    for build, argv, dest, value, new in (
            (fz, ["report", "c.yaml", "--emit", "d"], "emit", "d", "-o DIR"),
            (lv, ["render", "--output-dir", "d"], "output_dir", "d", "-o DIR"),
            (lv, ["render", "--video", "v.mp4"], "video", "v.mp4", "-o FILE.mp4")):
        assert getattr(build(argv).parse_args(argv), dest) == value
        assert f"old spelling of {new}" in capsys.readouterr().err, argv
    for build, name, old in ((fz, "report", "--emit"), (lv, "render", "--output-dir"), (lv, "render", "--video")):
        sub = next(a for a in build([name])._actions if a.dest == "command")
        assert not re.search(rf"^\s+{old}\b", sub.choices[name].format_help(), re.M), (name, old)
    assert lv_main(["render", "-o", "x.jpg", "--output-dir", "d"]) == 1
    assert "error: give one output, not -o and --output-dir" in capsys.readouterr().err


def test_lvs_render_output_suffix_chooses_frame_video_or_directory(tmp_path, capsys):
    from lvs.cli import main

    assert main(["-q", "render", "--distance", "0.8", "--lossless", "-o", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").is_file() and (tmp_path / "f.json").is_file()
    assert main(["-q", "render", "--distance", "0.8,1.0", "--lossless", "-o", str(tmp_path / "grid")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "grid").iterdir()).count(".png") == 2
    assert (tmp_path / "grid" / "listing.csv").is_file()
    assert main(["-q", "render", "--distance", "0.8", "-o", str(tmp_path / "one.d") + "/"]) == 0
    assert (tmp_path / "one.d" / "listing.csv").is_file()
    assert main(["render", "--distance", "0.8,1.0", "-o", str(tmp_path / "x.jpg")]) == 1
    assert "2 frames are asked for" in capsys.readouterr().err and not (tmp_path / "x.jpg").exists()


def test_controller_name_is_the_old_spelling_of_fpd(capsys):
    from fuzzygen.cli import build_parser

    argv = ["lint", "c.yaml", "--fpd", "depth", "--controller", "distance"]
    assert build_parser(argv).parse_args(argv).names == ["depth", "distance"]
    assert "old spelling of --fpd NAME" in capsys.readouterr().err
    argv = ["export", "c.yaml", "--controller", "depth"]
    assert build_parser(argv).parse_args(argv).name == "depth"
    sub = next(a for a in build_parser(["export"])._actions if a.dest == "command")
    assert "--controller" not in sub.choices["export"].format_help()


class _Terminal:
    """A standard error that says it is a terminal (80 columns), recording what is written."""

    def __init__(self):
        import io

        self.buf = io.StringIO()

    def isatty(self):
        return True

    def write(self, s):
        return self.buf.write(s)

    def flush(self):
        pass

    def fileno(self):
        raise OSError("not a real terminal")


TINY = (ROOT / "README.md").read_text().split("```yaml\nfuzzygen: 1", 1)[1].split("```", 1)[0]


def test_stages_are_a_bar_on_a_terminal_a_log_elsewhere_and_nothing_under_quiet(monkeypatch, capsys):
    from fuzzygen.cliutil import Stages

    with Stages("generate") as s:
        s("sampling x")
    assert capsys.readouterr().err == "fuzzygen: sampling x\n"
    with Stages("generate", quiet=True) as s:
        s("sampling x")
    assert capsys.readouterr().err == ""
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    monkeypatch.setenv("COLUMNS", "80")
    with Stages("generate") as s:
        s("sampling x")
    assert "generate: sampling x [00:00]" in term.buf.getvalue()
    assert "fuzzygen: sampling" not in term.buf.getvalue()


def test_generate_and_arduino_show_their_stages_on_a_terminal(tmp_path, monkeypatch, capsys):
    """generate (5 s on the README's tiny controller, minutes with meshes), verify, arduino and
    lvs calibrate are made of stages: on a terminal the stage line with the elapsed time."""
    from fuzzygen.cli import main

    src = tmp_path / "tiny.yaml"
    src.write_text("fuzzygen: 1" + TINY)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    monkeypatch.setenv("COLUMNS", "120")
    assert main(["generate", str(src), "-o", str(tmp_path / "gen")]) == 0
    shown = term.buf.getvalue()
    assert "generate: bounding the error of dist over its domain [" in shown, shown
    assert "fuzzygen: sampling" not in shown
    assert main(["arduino", str(ROOT / "firmware" / "controllers" / "openrov.yaml"), "-o", str(tmp_path / "Lib")]) == 0
    assert "arduino: writing the library [" in term.buf.getvalue()
    monkeypatch.undo()
    assert main(["generate", str(src), "-o", str(tmp_path / "gen")]) == 0
    assert "fuzzygen: sampling dist (17x17 grid)\n" in capsys.readouterr().err


def test_help_defaults_join_a_closing_parenthesis():
    """``(m) (default: 1.0)`` read as noise: the default goes inside, ``(m; default: 1.0)``."""
    import re

    for build, name in _parsers():
        sub = next(a for a in build([name])._actions if a.dest == "command").choices[name]
        text = " ".join(sub.format_help().split())
        assert not re.search(r"\) \(default", text), (name, re.findall(r".{30}\) \(default[^)]*\)", text))
    sub = next(a for a in _parsers()[-1][0](["render"])._actions if a.dest == "command").choices["render"]
    assert "(m; default: 1.0)" in " ".join(sub.format_help().split())


def test_every_imported_package_is_declared_and_pinned():
    """Every third-party module fuzzygen and lvs import is a declared dependency (pillow was
    imported, not declared), and every declared one is pinned in constraints.txt, which make
    installs with (`pip install -c constraints.txt`), so regenerated files are reproducible."""
    import ast
    import importlib.metadata as md
    import re
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["dependencies"] + project["optional-dependencies"]["test"]
    canon = lambda n: re.sub(r"[-_.]+", "-", n).lower()   # noqa: E731
    names = {canon(re.match(r"[A-Za-z0-9_.-]+", d).group()) for d in declared}
    pinned = {canon(line.split("==")[0]) for line in (ROOT / "constraints.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    assert names <= pinned, f"declared, not pinned in constraints.txt: {sorted(names - pinned)}"
    assert "-c constraints.txt" in (ROOT / "Makefile").read_text()

    dist_of = md.packages_distributions()
    own = {"fuzzygen", "lvs"}
    used = set()
    for package in own:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    used |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    used.add(node.module.split(".")[0])
    third = {m for m in used - own if m not in sys.stdlib_module_names and m in dist_of}
    undeclared = {m: dist_of[m] for m in third if not {canon(d) for d in dist_of[m]} & names}
    assert not undeclared, f"imported but not declared in pyproject.toml: {undeclared}"
    assert {"numpy", "skfuzzy", "cv2", "PIL", "yaml", "tqdm"} <= third   # the scan sees them


def test_an_unknown_option_shows_the_usage_of_its_command(capsys):
    import pytest

    from fuzzygen.cli import main as fz_main
    from lvs.cli import main as lvs_main

    for main, argv, prog, extra in ((lvs_main, ["render", "--bogus"], "lvs render", "--bogus"),
                                    (fz_main, ["-q", "paths", "--nope", "x"], "fuzzygen paths", "--nope x")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith(f"usage: {prog} "), err
        assert f"{prog}: error: unrecognized arguments: {extra}" in err, err


def test_an_error_of_no_file_names_the_program(tmp_path, capsys):
    from fuzzygen.cli import main

    shipped = str(ROOT / "firmware" / "controllers" / "openrov.yaml")
    assert main(["export", shipped, "--fpd", "depth"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("fuzzygen: error: give the format with --to"), err
    # export's option is --to: the message does not send the user to import's --format
    assert main(["export", shipped, "--fpd", "depth", "-o", str(tmp_path / "x.txt")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{tmp_path / 'x.txt'}: error: give the format with --to fis|fcl"), err
    assert main(["lint", str(tmp_path / "missing.yaml")]) == 1
    assert capsys.readouterr().err.startswith(f"{tmp_path / 'missing.yaml'}: error: no such file")


def test_atomic_open_keeps_the_old_file_on_an_error_and_the_records_on_ctrl_c(tmp_path):
    import pytest

    from fuzzygen.output import atomic_open

    path = tmp_path / "r.csv"
    path.write_text("old\n")
    with pytest.raises(ValueError):
        with atomic_open(path) as fh:
            fh.write("half")
            raise ValueError
    assert path.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [path]
    with pytest.raises(KeyboardInterrupt):
        with atomic_open(path) as fh:
            fh.write("a\nb\n")
            raise KeyboardInterrupt
    assert path.read_text() == "a\nb\n" and sorted(tmp_path.iterdir()) == [path]
    with pytest.raises(IsADirectoryError):
        atomic_open(tmp_path)


def test_an_error_clears_the_stage_line_first(monkeypatch):
    """A user error raised in the middle of a stage prints on a clean line, not over the bar."""
    import argparse

    from fuzzygen import cliutil
    from fuzzygen.errors import FuzzygenError

    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    monkeypatch.setenv("COLUMNS", "80")

    def run(args):
        if args.bar:   # a bar driven by hand (as report's), open when the error comes
            bar = cliutil.progress(total=3, desc="report")
            bar.update(1)
            raise FuzzygenError("bad value", file="c.yaml", line=3)
        cliutil.Stages("generate")("sampling x")
        raise FuzzygenError("bad value", file="c.yaml", line=3)

    parser = argparse.ArgumentParser(prog="fuzzygen")
    cliutil.add_common(parser, top=True)
    parser.add_argument("--bar", action="store_true")
    parser.set_defaults(run=run)
    assert cliutil.run_main("fuzzygen", parser, [], (FuzzygenError,)) == cliutil.EXIT_USER
    shown = term.buf.getvalue()
    assert "generate: sampling x" in shown
    assert shown.rsplit("\r", 1)[1] == "c.yaml:3: error: bad value\n", repr(shown[-120:])
    assert not cliutil._OPEN_STAGES
    term.buf.truncate(0)
    assert cliutil.run_main("fuzzygen", parser, ["--bar"], (FuzzygenError,)) == cliutil.EXIT_USER
    shown = term.buf.getvalue()
    assert "report:" in shown
    assert shown.rsplit("\r", 1)[1] == "c.yaml:3: error: bad value\n", repr(shown[-120:])


def test_a_video_that_fails_half_way_leaves_the_old_file_whole(tmp_path, monkeypatch, capsys):
    """``lvs render -o FILE.mp4`` writes a temporary sibling, flushed and renamed at the end: a
    render that fails on its second frame leaves the previous video byte for byte, and no temporary."""
    import lvs.render
    from lvs.cli import main

    video = tmp_path / "dive.mp4"
    assert main(["-q", "render", "--distance", "1.0,0.8", "-o", str(video)]) == 0
    before = video.read_bytes()
    real, calls = lvs.render.render, []

    def failing(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(*a, **kw)

    monkeypatch.setattr(lvs.render, "render", failing)
    assert main(["render", "--distance", "1.2,1.0,0.8", "-o", str(video)]) == 1
    assert "cannot write video" in capsys.readouterr().err and len(calls) == 2
    assert video.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dive.mp4"]


def test_atomic_path_renames_on_success_and_removes_on_error(tmp_path):
    from fuzzygen.output import atomic_path

    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError
    assert target.read_bytes() == b"old" and sorted(tmp_path.iterdir()) == [target]
    with atomic_path(target) as tmp:
        assert tmp.suffix == ".bin" and tmp.parent == tmp_path
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]
