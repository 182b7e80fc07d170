"""Interoperability: MATLAB ``.fis`` and IEC 61131-7 FCL in and out.

A ``.fis`` or ``.fcl`` file holds one fuzzy inference system; fuzzygen maps it onto one FPD
controller (two inputs: error and rate). Both formats are read into the same intermediate
form (:class:`~fuzzygen.interop.common.FuzzySystem`), checked against what the controller
model can express (every construct that cannot be represented is a
:class:`~fuzzygen.errors.FuzzygenError` naming it and its line), then written as controller
YAML. Export goes the other way, from a validated controller.

Entry points: :func:`import_file` and :func:`export_controller`. See docs/interop.md.
"""

from __future__ import annotations

from pathlib import Path

from .. import limits
from ..errors import FuzzygenError
from .common import FuzzySystem, ImportOptions, from_controller, to_yaml

FORMATS = ("fis", "fcl")


def detect_format(path: str | Path, given: str | None = None) -> str:
    """``fis`` or ``fcl``, from ``given`` or the file extension."""
    if given:
        if given not in FORMATS:
            raise FuzzygenError(f"unknown format '{given}'; supported: {', '.join(FORMATS)}")
        return given
    ext = Path(path).suffix.lower().lstrip(".")
    if ext in FORMATS:
        return ext
    raise FuzzygenError(f"cannot tell the format from the extension '{Path(path).suffix}'; "
                        f"name the file .fis or .fcl or pass --format fis|fcl", file=str(path))


def read_text(path: str | Path) -> str:
    name = str(path)
    limits.check_size(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
        limits.check_text(text, name)
        return text
    except FileNotFoundError:
        raise FuzzygenError("no such file", file=name) from None
    except IsADirectoryError:
        raise FuzzygenError("is a directory", file=name) from None
    except UnicodeDecodeError as exc:
        raise FuzzygenError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=name) from None
    except OSError as exc:
        raise FuzzygenError(f"cannot read: {exc.strerror}", file=name) from None


def parse(text: str, fmt: str, name: str = "<string>") -> FuzzySystem:
    """Parse ``.fis`` or ``.fcl`` text into the intermediate form (syntax and structure only)."""
    if fmt == "fis":
        from . import fis

        return fis.parse(text, name)
    from . import fcl

    return fcl.parse(text, name)


def import_text(text: str, fmt: str, name: str = "<string>",
                options: ImportOptions | None = None) -> tuple[str, FuzzySystem]:
    """Parse and convert to controller YAML text. Returns ``(yaml_text, parsed_system)``."""
    fs = parse(text, fmt, name)
    return to_yaml(fs, options or ImportOptions()), fs


def import_file(path: str | Path, fmt: str | None = None,
                options: ImportOptions | None = None) -> tuple[str, FuzzySystem]:
    """Read a ``.fis`` / ``.fcl`` file and return ``(yaml_text, parsed_system)``."""
    return import_text(read_text(path), detect_format(path, fmt), str(path), options)


def export_controller(system, controller_name: str | None, fmt: str) -> str:
    """Write one controller of a validated :class:`~fuzzygen.model.System` as ``fmt`` text."""
    if fmt not in FORMATS:
        raise FuzzygenError(f"unknown format '{fmt}'; supported: {', '.join(FORMATS)}")
    controller = pick_controller(system, controller_name)
    fs = from_controller(system, controller)
    if fmt == "fis":
        from . import fis

        return fis.write(fs)
    from . import fcl

    return fcl.write(fs)


def pick_controller(system, name: str | None):
    """The controller called ``name``, or the only one; an error if ambiguous or unknown."""
    names = list(system.controllers)
    if name is None:
        if len(names) == 1:
            return system.controllers[names[0]]
        raise FuzzygenError(f"the file has {len(names)} controllers ({', '.join(names)}); "
                            f"a .fis or .fcl holds one: pick it with --fpd NAME",
                            file=system.source)
    if name not in system.controllers:
        raise FuzzygenError(f"no controller named '{name}' (controllers: {', '.join(names)})",
                            file=system.source)
    return system.controllers[name]


__all__ = ["FORMATS", "FuzzySystem", "ImportOptions", "detect_format", "export_controller",
           "import_file", "import_text", "parse", "pick_controller", "read_text"]
