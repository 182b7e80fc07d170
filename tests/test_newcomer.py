"""What a new user meets first: fast ``--help`` of every subcommand, consistent flags, outputs that
are never half-written."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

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
