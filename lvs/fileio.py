"""Atomic file writes (the project's one helper, :func:`fuzzygen.output.atomic_write`).

A file is written to a temporary sibling, flushed to disk and renamed over
the target with :func:`os.replace`, so a run that is interrupted or fails
half-way leaves the previous file whole (or no file), never a truncated one.
"""

from __future__ import annotations

from fuzzygen.output import atomic_write


def write_bytes(path, data):
    """Write *data* to *path* atomically.

    Parameters
    ----------
    path : str or Path
    data : bytes

    Raises
    ------
    OSError
        When the file cannot be written; *path* is then unchanged and the
        temporary file removed.
    """
    atomic_write(path, bytes(data))


def write_text(path, text):
    """Write *text* (UTF-8) to *path* atomically, see :func:`write_bytes`."""
    write_bytes(path, text.encode("utf-8"))
