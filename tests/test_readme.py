"""Every shell command of README.md (and of the docs/*.md blocks marked ```sh runnable), in order,
in a fresh copy of the repository: a README command that fails as printed is a failing test.

The copy holds the tracked and untracked-but-not-ignored files of this tree (what a fresh clone of
it would hold), with ``.venv`` pointing at the running virtualenv (``make`` is told that it is set
up) and the copy's packages first on ``PYTHONPATH``, so the commands run the copy's code. ``make
test`` and ``make test-slow`` are left out: the latter is what runs this test.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

#: README commands not run here, and why.
SKIPPED = {"make test": "make test-slow runs this test (and make test the rest of the suite)"}


def blocks(text: str, runnable_only: bool) -> list[str]:
    """The commands of the ```sh blocks (``sh runnable`` only, if asked), continuation lines joined."""
    out = []
    for info, body in re.findall(r"^```([^\n]*)\n(.*?)^```", text, re.S | re.M):
        words = info.split()
        if not words or words[0] != "sh" or (runnable_only and "runnable" not in words[1:]):
            continue
        cmd = ""
        for line in body.splitlines():
            cmd += line[:-1] + " " if line.endswith("\\") else line
            if not line.endswith("\\"):
                if cmd.strip() and not cmd.strip().startswith("#"):
                    out.append(cmd.strip())
                cmd = ""
    return out


def commands() -> list[tuple[str, str]]:
    """(source, command) in run order: the README, then docs/*.md in name order."""
    out = [("README.md", c) for c in blocks((ROOT / "README.md").read_text(), runnable_only=False)]
    for doc in sorted((ROOT / "docs").glob("*.md")):
        out += [(f"docs/{doc.name}", c) for c in blocks(doc.read_text(), runnable_only=True)]
    return out


def test_extraction():
    """The extractor sees the README's blocks: the quick start first, the lvs sample inputs before
    the commands that read them, nothing from other languages' blocks."""
    cmds = [c for _, c in commands()]
    assert cmds[0].startswith("make firmware") and cmds[1].startswith("make test") and cmds[2].startswith(". .venv/bin/activate")
    first = {key: next(i for i, c in enumerate(cmds) if key in c) for key in
             ("-o out/cal/", "lvs calibrate out/cal/listing.csv", "-o out/dive.mp4", "lvs measure --video out/dive.mp4")}
    assert first["-o out/cal/"] < first["lvs calibrate out/cal/listing.csv"]
    assert first["-o out/dive.mp4"] < first["lvs measure --video out/dive.mp4"]
    assert not any(c.startswith(("fuzzygen:", "name:", "#include")) for c in cmds)
    assert sum(src.startswith("docs/") for src, _ in commands()) >= 2


def _fresh_copy(dest: Path) -> Path:
    repo = dest / "fuzzygen"
    try:
        files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"],
                               capture_output=True, check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: no way to tell a fresh clone's files")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            (repo / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / f)
    return repo


@pytest.mark.slow
def test_every_readme_command_runs_in_a_fresh_copy(tmp_path):
    venv = Path(sys.prefix)
    if not (venv / "bin" / "fuzzygen").exists() or sys.prefix == sys.base_prefix:
        pytest.skip("not running from a virtualenv with fuzzygen installed (make test sets one up)")
    repo = _fresh_copy(tmp_path)
    (repo / ".venv").symlink_to(venv, target_is_directory=True)
    cmds = commands()
    script = ["set -e -o pipefail", "make() { command make -o .venv/.installed \"$@\"; }"]
    ran = []
    for i, (src, cmd) in enumerate(cmds):
        if any(cmd.startswith(s) for s in SKIPPED):
            continue
        ran.append((src, cmd))
        script += [f"echo {len(ran) - 1} > \"$STATE\"", f"echo '+ {cmd.replace(chr(39), chr(39) + chr(92) + chr(39) + chr(39))}' >&2", cmd]
    script.append("echo done > \"$STATE\"")
    (tmp_path / "readme.sh").write_text("\n".join(script) + "\n")
    from fuzzygen import cbind

    env = {k: v for k, v in os.environ.items() if not k.startswith(("FUZZYGEN_", "PYTEST_", "VIRTUAL_ENV"))}
    env.update(STATE=str(tmp_path / "state"), PYTHONPATH=str(repo), FUZZYGEN_CACHE=str(cbind.cache_root()),
               MPLBACKEND="Agg")
    proc = subprocess.run(["bash", str(tmp_path / "readme.sh")], cwd=repo, env=env, capture_output=True, text=True,
                          timeout=1800)
    state = (tmp_path / "state").read_text().strip() if (tmp_path / "state").exists() else "0"
    if state != "done":
        src, cmd = ran[int(state)]
        pytest.fail(f"{src}: command {int(state) + 1} of {len(ran)} failed (exit {proc.returncode}): {cmd}\n"
                    f"--- stderr (tail) ---\n{proc.stderr[-3000:]}\n--- stdout (tail) ---\n{proc.stdout[-1500:]}")
    assert proc.returncode == 0
    # the commands ran the copy's code and wrote the copy's outputs
    assert (repo / "out" / "dive.mp4").is_file() and (repo / "out" / "calib.yaml").is_file()
    assert (repo / "build" / "arduino" / "FuzzygenOpenROV" / "library.properties").is_file()
    from conftest import FIGURES

    FIGURES.append(f"README walk-through: {len(ran)} commands ran in a fresh copy "
                   f"({sum(s.startswith('docs/') for s, _ in ran)} from docs/), {len(cmds) - len(ran)} skipped (make test)")
