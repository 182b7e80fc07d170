"""Atomic file writes.

A file is written to a temporary sibling, flushed to disk and renamed over
the target with :func:`os.replace`, so a run that is interrupted or fails
half-way leaves the previous file whole (or no file), never a truncated one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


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
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text):
    """Write *text* (UTF-8) to *path* atomically, see :func:`write_bytes`."""
    write_bytes(path, text.encode("utf-8"))
