"""Frame sources: image files and directories, video files, cameras.

Each source yields ``(name, index, image, failure)`` tuples, where *failure*
is None or a ``(status, message)`` pair for a frame that could not be read.
Reading never raises for a bad frame; only an unusable *source* (a video
that cannot be opened, a directory without images) raises
:class:`lvs.errors.LvsError`.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import cv2
import numpy as np

from . import status as st
from .errors import LvsError

#: File name extensions treated as images when a directory is expanded.
IMAGE_EXTS = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff",
                        ".webp", ".ppm", ".pgm", ".pnm", ".jp2"})


def expand_paths(paths):
    """Expand directories to their image files (sorted, not recursive).

    Files are kept as given, whether or not they exist (a missing file gets
    a ``missing`` record later).

    Parameters
    ----------
    paths : iterable of str or Path

    Returns
    -------
    list of Path

    Raises
    ------
    LvsError
        If a directory holds no image file.
    """
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(f for f in p.iterdir()
                           if f.is_file() and f.suffix.lower() in IMAGE_EXTS)
            if not files:
                raise LvsError(f"directory {p} contains no image files "
                               f"({', '.join(sorted(IMAGE_EXTS))})")
            out.extend(files)
        else:
            out.append(p)
    return out


#: Largest frame decoded (width x height), checked from the file's header before decoding;
#: ``LVS_MAX_PIXELS`` in the environment or ``read_image(..., max_pixels=)`` changes it.
MAX_PIXELS = int(os.environ.get("LVS_MAX_PIXELS", 40_000_000))


def _tiff_size(data):
    """(width, height) of the first image of a TIFF or BigTIFF file, None when its IFD is unreadable."""
    bo = "<" if data[:2] == b"II" else ">"
    big = struct.unpack(bo + "H", data[2:4])[0] == 43
    if big:
        off = struct.unpack(bo + "Q", data[8:16])[0]
        n = struct.unpack(bo + "Q", data[off:off + 8])[0]
        entries, size, head = off + 8, 20, "HHQ"
    else:
        off = struct.unpack(bo + "I", data[4:8])[0]
        n = struct.unpack(bo + "H", data[off:off + 2])[0]
        entries, size, head = off + 2, 12, "HHI"
    dims = {}
    for k in range(min(n, 4096)):
        e = data[entries + k * size:entries + (k + 1) * size]
        tag, typ, _ = struct.unpack(bo + head, e[:size - (8 if big else 4)])
        if tag in (256, 257):
            val = e[size - (8 if big else 4):]
            fmt = {3: "H", 4: "I", 16: "Q"}.get(typ)
            if fmt is None:
                return None
            dims[tag] = struct.unpack(bo + fmt, val[:struct.calcsize(fmt)])[0]
    return (dims[256], dims[257]) if len(dims) == 2 else None


def header_size(data):
    """(width, height) from the header of a PNG, JPEG, BMP, GIF, PNM, TIFF or WebP file, or None
    when the format is not one of those (OpenCV's own pixel limit, set to the same figure, then
    applies) or the header is cut short.
    """
    try:
        if data[:8] == b"\x89PNG\r\n\x1a\n":
            return struct.unpack(">II", data[16:24])
        if data[:4] in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"):
            return _tiff_size(data)
        if data[:2] == b"BM":
            w, h = struct.unpack("<ii", data[18:26])
            return abs(w), abs(h)
        if data[:6] in (b"GIF87a", b"GIF89a"):
            return struct.unpack("<HH", data[6:10])
        if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
            kind = data[12:16]
            if kind == b"VP8X":
                return (int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1)
            if kind == b"VP8L":
                b = int.from_bytes(data[21:25], "little")
                return (b & 0x3FFF) + 1, ((b >> 14) & 0x3FFF) + 1
            if kind == b"VP8 ":
                w, h = struct.unpack("<HH", data[26:30])
                return w & 0x3FFF, h & 0x3FFF
        if data[:1] == b"P" and data[1:2] in b"123456":
            fields = data[2:200].split(b"#")[0].split()
            return int(fields[0]), int(fields[1])
        if data[:2] == b"\xff\xd8":
            i = 2
            while i + 9 < len(data):
                if data[i] != 0xFF:
                    i += 1
                    continue
                marker = data[i + 1]
                if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
                    i += 1 if marker == 0xFF else 2
                    continue
                seg = struct.unpack(">H", data[i + 2:i + 4])[0]
                if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                    h, w = struct.unpack(">HH", data[i + 5:i + 9])
                    return w, h
                i += 2 + seg
    except (struct.error, ValueError, IndexError):
        return None
    return None


def read_image(path, max_pixels=None):
    """Read an image file without raising.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    image : numpy.ndarray or None
        The decoded image (as stored: grey images stay single-channel).
    failure : tuple or None
        ``(status, message)`` when the file is missing or unreadable.
    """
    path = Path(path)
    if not path.exists():
        return None, (st.MISSING, f"file not found: {path}")
    if not path.is_file():
        return None, (st.UNREADABLE, f"not a regular file: {path}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, (st.UNREADABLE, f"cannot read {path}: {exc.strerror or exc}")
    if not data:
        return None, (st.UNREADABLE, f"file is empty: {path}")
    if data[:2] == b"\xff\xd8" and b"\xff\xd9" not in data[-64:]:
        return None, (st.UNREADABLE, f"truncated JPEG (no end-of-image marker): {path}")
    limit = MAX_PIXELS if max_pixels is None else max_pixels
    size = header_size(data)
    if size is not None and size[0] * size[1] > limit:
        return None, (st.BAD_SIZE, f"the header claims {size[0]} x {size[1]} pixels, over the limit of "
                      f"{limit:,} (LVS_MAX_PIXELS); not decoded: {path}")
    try:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        if "CV_IO_MAX_IMAGE_PIXELS" in str(exc):   # a format whose header is not parsed above
            return None, (st.BAD_SIZE, f"the decoder's header claims more than {limit:,} pixels "
                          f"(LVS_MAX_PIXELS); not decoded: {path}")
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "decoder error"
        return None, (st.UNREADABLE, f"not decodable ({msg[:120]}): {path}")
    except MemoryError:
        return None, (st.BAD_SIZE, f"too large to decode: {path}")
    if img is not None and img.shape[0] * img.shape[1] > limit:
        return None, (st.BAD_SIZE, f"{img.shape[1]} x {img.shape[0]} pixels, over the limit of {limit:,} "
                      f"(LVS_MAX_PIXELS): {path}")
    if img is None:
        return None, (st.UNREADABLE, f"not a decodable image (corrupt or unsupported "
                      f"format): {path}")
    return img, None


def from_paths(paths):
    """Yield frames from image files and directories.

    Parameters
    ----------
    paths : iterable of str or Path

    Yields
    ------
    tuple
        ``(name, 0, image_or_None, failure_or_None)``.
    """
    for p in expand_paths(paths):
        img, fail = read_image(p)
        yield str(p), 0, img, fail


def from_capture(cap, name, max_frames=None):
    """Yield frames from an opened ``cv2.VideoCapture``.

    Parameters
    ----------
    cap : cv2.VideoCapture
    name : str
        Source name for the records.
    max_frames : int, optional
        Stop after this many frames.

    Yields
    ------
    tuple
        ``(name, index, image, None)``.
    """
    i = 0
    try:
        while max_frames is None or i < max_frames:
            ok, img = cap.read()
            if not ok:
                break
            yield name, i, img, None
            i += 1
    finally:
        cap.release()


def from_video(path, max_frames=None):
    """Yield the frames of a video file.

    Raises
    ------
    LvsError
        If the file is missing or cannot be opened.
    """
    path = Path(path)
    if not path.exists():
        raise LvsError(f"video file not found: {path}")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise LvsError(f"cannot open video {path} (unsupported or corrupt)")
    return from_capture(cap, str(path), max_frames)


def from_camera(index, max_frames=None):
    """Yield frames from camera *index*.

    Raises
    ------
    LvsError
        If the camera cannot be opened.
    """
    cap = cv2.VideoCapture(int(index))
    if not cap.isOpened():
        raise LvsError(f"cannot open camera {index}")
    return from_capture(cap, f"camera:{index}", max_frames)
