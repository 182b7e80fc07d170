"""Writing generated files safely: all or nothing, and only when the content changed."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import FuzzygenError


def stale_files(files: dict[str, str], directory: str | Path) -> list[str]:
    """Names in ``files`` whose copy in ``directory`` is missing or differs."""
    d = Path(directory)
    stale = []
    for name, text in sorted(files.items()):
        p = d / name
        try:
            if p.read_bytes() != text.encode("utf-8"):
                stale.append(name)
        except OSError:
            stale.append(name)
    return stale


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_files(files: dict[str, str], directory: str | Path) -> list[str]:
    """Write ``files`` into ``directory``: every file goes to a temporary sibling first and
    is renamed into place only after all were written, so an error leaves the old files whole.
    Unchanged files are not touched (their timestamps stay, so make does not rebuild).

    Returns the paths written.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FuzzygenError(f"cannot create output directory: {exc.strerror}", file=str(d)) from None
    todo = stale_files(files, d)
    temps: list[tuple[str, Path]] = []
    try:
        for name in todo:
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=d)
            with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(files[name])
            os.chmod(tmp, 0o666 & ~_umask())
            temps.append((name, Path(tmp)))
        for name, tmp in temps:
            os.replace(tmp, d / name)
    except OSError as exc:
        for _, tmp in temps:
            tmp.unlink(missing_ok=True)
        raise FuzzygenError(f"cannot write output: {exc.strerror}", file=str(exc.filename or d)) from None
    return [str(d / name) for name in todo]


def write_file(path: str | Path, text: str) -> None:
    """Write one file the same way (temporary sibling, then rename): a failed write leaves the
    old file whole."""
    p = Path(path)
    write_files({p.name: text}, p.parent)
