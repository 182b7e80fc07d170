"""Build hook: the C core travels in the wheel.

The firmware tree (``firmware/``: the C core's headers and sources, the target programs, the
shipped controller and its generated files) sits beside the packages in the source tree, where
the Makefile builds it. ``build_py`` copies it into the wheel as ``fuzzygen/_firmware`` so an
installed fuzzygen finds it from the package (``fuzzygen.cbind.firmware_dir``). Everything else
is in ``pyproject.toml``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py as _build_py

HERE = Path(__file__).resolve().parent
#: Copied into the wheel: (folder under firmware/, file patterns).
FIRMWARE = (
    ("include", ("*.h",)),
    ("src", ("*.c", "*.S")),
    ("host", ("*.c",)),
    ("targets", ("*.c", "*.h", "*.cpp", "*.ld")),
    ("controllers", ("*.yaml",)),
    ("generated", ("*.c", "*.h", "*.inc", "*.json")),
)


class build_py(_build_py):
    def run(self):
        super().run()
        src = HERE / "firmware"
        if not src.is_dir():  # building from an sdist without it: nothing to copy
            return
        dest = Path(self.build_lib) / "fuzzygen" / "_firmware"
        if dest.exists():
            shutil.rmtree(dest)
        for sub, patterns in FIRMWARE:
            for pattern in patterns:
                for f in sorted((src / sub).rglob(pattern)):
                    target = dest / f.relative_to(src)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(f, target)


setup(cmdclass={"build_py": build_py})
