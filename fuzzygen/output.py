"""Writing files safely: one atomic-write helper for the project, and sealed output sets.

* :func:`atomic_write` — one file: a temporary sibling, flushed to disk, renamed over the target
  (``lvs.fileio`` uses it too). A failure leaves the old file whole and no temporary.
* :func:`write_files` — a generated set: every changed file goes to a temporary sibling first;
  only when all are on disk are they renamed into place, the manifest (``<name>.json``) last.
  Once every new file is on disk a journal of the renames is written; a run killed after that
  is finished by the next reader or writer (:func:`recover`: roll forward), one killed before it
  is undone (its temporaries removed: the old set). The manifest records the SHA-256 of every
  other file of the set (:func:`seal`) and every reader verifies them (:func:`verify_set`), so a
  set that is neither (edited by hand, or recovery impossible) is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

from .errors import FuzzygenError

#: Temporaries are ``.fzw-<pid>-<name>``: a later run removes those of processes that are gone.
TMP_PREFIX = ".fzw-"


def stale_files(files: dict[str, str], directory: str | Path) -> list[str]:
    """Names in ``files`` whose copy in ``directory`` is missing or differs."""
    d = Path(directory)
    stale = []
    for name, text in sorted(files.items()):
        p = d / name
        try:
            if p.read_bytes() != _bytes(text):
                stale.append(name)
        except OSError:
            stale.append(name)
    return stale


def _bytes(text: str | bytes) -> bytes:
    return text if isinstance(text, bytes) else text.encode("utf-8")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(directory: str | Path) -> list[Path]:
    """Remove the temporaries of writers that died (SIGKILL) in ``directory``."""
    d = Path(directory)
    gone = []
    try:
        entries = list(d.iterdir())
    except OSError:
        return gone
    for p in entries:
        m = re.match(re.escape(TMP_PREFIX) + r"(\d+)-", p.name)
        if m and p.is_file() and not _pid_alive(int(m.group(1))):
            try:
                p.unlink()
                gone.append(p)
            except OSError:
                pass
    return gone


def _journal_path(d: Path) -> Path:
    return d / f"{TMP_PREFIX}{os.getpid()}-journal.json"


def recover(directory: str | Path) -> str | None:
    """Finish what a killed writer left in ``directory``: with its journal (all its temporaries
    were on disk, some renames done) the remaining renames are done (roll forward, the new set);
    without one its temporaries are removed (the old set). Returns "forward", "back" or None."""
    d = Path(directory)
    try:
        entries = list(d.iterdir())
    except OSError:
        return None
    done = None
    for j in entries:
        m = re.match(re.escape(TMP_PREFIX) + r"(\d+)-journal\.json\Z", j.name)
        if not m or _pid_alive(int(m.group(1))):
            continue
        try:
            renames = json.loads(j.read_text(encoding="utf-8"))["renames"]
            for tmp, name in renames:
                if "/" in tmp or "/" in name:
                    raise ValueError("not a journal of this directory")
                if (d / tmp).is_file():
                    os.replace(d / tmp, d / name)
            _fsync_dir(d)
            done = "forward"
        except (OSError, ValueError, KeyError, TypeError):
            pass
        j.unlink(missing_ok=True)
    if remove_stale_temporaries(d) and done is None:
        done = "back"
    return done


def _temp_path(target: Path) -> Path:
    return target.with_name(f"{TMP_PREFIX}{os.getpid()}-{target.name}")


def _write_temp(target: Path, data: bytes) -> Path:
    tmp = _temp_path(target)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_EXCL, 0o666 & ~_umask())
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, data: str | bytes) -> None:
    """Write one file atomically (temporary sibling, fsync, rename). Raises OSError; the old file
    is then whole and the temporary removed."""
    p = Path(path)
    tmp = _write_temp(p, _bytes(data))
    try:
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(p.parent)


class atomic_path:
    """``with atomic_path(path) as tmp:`` for writers that need a file name (a video writer, an
    image encoder): they write ``tmp``, a temporary sibling with ``path``'s suffix; when the block
    ends it is flushed to disk and renamed over ``path``. When the block raises, the temporary is
    removed and the old file is left whole."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise IsADirectoryError(21, "is a directory", str(self.path))
        self.tmp = _temp_path(self.path)

    def __enter__(self) -> Path:
        return self.tmp

    def __exit__(self, kind, exc, tb) -> None:
        try:
            if kind is not None:
                self.tmp.unlink(missing_ok=True)
                return
            fd = os.open(self.tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(self.tmp, self.path)
        except BaseException:
            self.tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.path.parent)


class atomic_open:
    """``with atomic_open(path) as fh:`` a text file written to a temporary sibling and renamed over
    ``path`` when the block ends (also on Ctrl-C: the records written so far are whole); when the
    block raises anything else the temporary is removed and the old file is left whole. Opening
    raises OSError (nothing changed)."""

    def __init__(self, path: str | Path, *, encoding: str = "utf-8", newline: str | None = None) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise IsADirectoryError(21, "is a directory", str(self.path))
        self.tmp = _temp_path(self.path)
        fd = os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_EXCL, 0o666 & ~_umask())
        self.fh = os.fdopen(fd, "w", encoding=encoding, newline=newline)

    def __enter__(self):
        return self.fh

    def __exit__(self, kind, exc, tb) -> None:
        try:
            if kind is not None and not issubclass(kind, KeyboardInterrupt):
                self.fh.close()
                self.tmp.unlink(missing_ok=True)
                return
            self.fh.flush()
            os.fsync(self.fh.fileno())
            self.fh.close()
            os.replace(self.tmp, self.path)
        except BaseException:
            self.fh.close()
            self.tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.path.parent)


# -- sealed sets ------------------------------------------------------------------------------

def sha256(data: str | bytes) -> str:
    return hashlib.sha256(_bytes(data)).hexdigest()


def seal(files: dict[str, str], manifest: str) -> dict[str, str]:
    """``files`` with the JSON ``manifest`` extended by ``"files": {name: sha256}`` of every
    other file of the set."""
    data = json.loads(files[manifest])
    data["files"] = {name: sha256(text) for name, text in sorted(files.items()) if name != manifest}
    out = dict(files)
    out[manifest] = json.dumps(data, indent=2, sort_keys=True) + "\n"
    return out


def verify_set(directory: str | Path, manifest: str) -> dict | None:
    """The manifest of the set in ``directory`` if every file it lists is present with the recorded
    SHA-256; None otherwise (missing, unsealed, or mixed after an interrupted write)."""
    d = Path(directory)
    recover(d)
    try:
        data = json.loads((d / manifest).read_text(encoding="utf-8"))
        listed = data["files"]
        for name, digest in listed.items():
            if "/" in name or name.startswith(".") or sha256((d / name).read_bytes()) != digest:
                return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return data


def write_files(files: dict[str, str], directory: str | Path, manifest: str | None = None,
                fault=None) -> list[str]:
    """Write the set ``files`` into ``directory`` (see the module docstring); ``manifest`` is the
    file renamed last (default: the only ``.json``). Unchanged files are not touched (their
    timestamps stay, so make does not rebuild). ``fault(step)`` is called before every write and
    rename (tests inject failures there). Returns the paths written.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FuzzygenError(f"cannot create output directory: {exc.strerror}", file=str(d)) from None
    if manifest is None:
        jsons = [n for n in files if n.endswith(".json")]
        manifest = jsons[0] if len(jsons) == 1 else None
    recover(d)
    todo = stale_files(files, d)
    if manifest in todo:  # the manifest last
        todo = [n for n in todo if n != manifest] + [manifest]
    temps: list[tuple[str, Path]] = []
    backups: dict[str, Path] = {}   # hard links to the old files: a failed rename puts them back
    journal = _journal_path(d)
    done: list[str] = []
    try:
        for name in todo:
            if fault:
                fault(f"write {name}")
            temps.append((name, _write_temp(d / name, _bytes(files[name]))))
        for name, _ in temps:
            if (d / name).is_file():
                bak = d / f"{TMP_PREFIX}{os.getpid()}-bak-{name}"
                try:
                    os.link(d / name, bak)
                    backups[name] = bak
                except OSError:
                    pass
        if temps:   # every new file is on disk: from here a killed run is rolled forward (recover)
            atomic_write(journal, json.dumps({"renames": [[t.name, n] for n, t in temps]}))
        for name, tmp in temps:
            if fault:
                fault(f"rename {name}")
            os.replace(tmp, d / name)
            done.append(name)
        _fsync_dir(d)
        journal.unlink(missing_ok=True)
    except BaseException as exc:
        journal.unlink(missing_ok=True)
        restored = 0
        for name in reversed(done):
            if name in backups:
                try:
                    os.replace(backups.pop(name), d / name)
                    restored += 1
                except OSError:
                    pass
            else:
                try:
                    (d / name).unlink()   # it did not exist before
                    restored += 1
                except OSError:
                    pass
        for _, tmp in temps:
            tmp.unlink(missing_ok=True)
        for bak in backups.values():
            bak.unlink(missing_ok=True)
        if not isinstance(exc, OSError):
            raise
        left = "" if restored == len(done) else f" ({len(done) - restored} of {len(todo)} files could not be " \
                                                  f"restored; the manifest's hashes no longer match them)"
        raise FuzzygenError(f"cannot write output: {exc.strerror or exc}; the previous files were kept{left}",
                            file=str(exc.filename or d)) from None
    for bak in backups.values():
        bak.unlink(missing_ok=True)
    return [str(d / name) for name in todo]


def write_file(path: str | Path, text: str) -> None:
    """Write one file atomically; a failure is a FuzzygenError and leaves the old file whole."""
    p = Path(path)
    try:
        if p.is_dir():
            raise IsADirectoryError(21, "is a directory", str(p))
        atomic_write(p, text)
    except OSError as exc:
        raise FuzzygenError(f"cannot write: {exc.strerror or exc}", file=str(p)) from None
