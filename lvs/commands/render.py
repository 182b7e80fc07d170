"""``lvs render``: synthetic frames with ground truth."""

from __future__ import annotations

import csv
import io
import itertools
from pathlib import Path

from fuzzygen.cliutil import OldSpelling

from ..errors import LvsError
from .common import add_config_options, config_from

#: what ``-o PATH`` writes, by its suffix; any other path (no suffix, an existing directory, a
#: trailing slash) is a directory of frames with their listing.csv
FRAME_SUFFIXES = (".jpg", ".jpeg", ".png")
VIDEO_FOURCC = {".mp4": "mp4v", ".avi": "MJPG"}


def _floats(text):
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise LvsError(f"expected comma-separated numbers, got {text!r}") from None


#: lvs.render.Scene's defaults, copied so that `lvs render --help` imports neither numpy nor OpenCV
#: (tests/test_newcomer.py checks they match)
SCENE_DEFAULTS = {"spot_mm": 2.0, "divergence_mrad": 1.0, "brightness": 40.0, "attenuation_per_m": 0.1,
                  "blur_px": 0.8, "read_noise_dn": 1.5, "shot_gain": 0.05, "texture_contrast": 0.3,
                  "texture_mm": 4.0, "ambient_rgb": (10.0, 32.0, 30.0), "jpeg_quality": 90}


def _colour(text):
    from ..render import LASER_RGB

    if text in LASER_RGB:
        return text
    vals = _floats(text)
    if len(vals) != 3 or min(vals) < 0:
        raise LvsError(f"--colour must be one of {', '.join(LASER_RGB)} or R,G,B "
                       f"(relative, >= 0), got {text!r}")
    return tuple(vals)


def add_parser(sub):
    """Register the subcommand."""
    p = sub.add_parser("render", help="render synthetic frames (or a video) with ground truth",
                       description="Render a wall at a given distance and angle lit by "
                       "the two lasers, seen by the configured camera.  The ground truth "
                       "is written beside each image as JSON.  Several distances/angles "
                       "(comma lists) render a grid into the directory -o DIR with a listing.csv "
                       "usable by `lvs calibrate`, or into one video file -o FILE.mp4.")
    p.add_argument("--distance", default="1.0", metavar="M[,M...]",
                   help="perpendicular distance(s) from the laser midpoint (m)")
    p.add_argument("--psi", default=None, metavar="DEG[,DEG...]",
                   help="wall angle(s), 90 = perpendicular, > 90 nose to port (default 90)")
    p.add_argument("--family", metavar="NAME",
                   help="draw each frame's scene from a scene family of lvs.families "
                   "(wall, water, lighting, distractors, bubbles, camera and rig at random "
                   "from --seed; the angle too, so not with --psi); the options above then "
                   "only give the laser colour (a name)")
    p.add_argument("-o", "--output", metavar="FILE|DIR",
                   help="what to write: FILE.jpg / FILE.png one frame (and its truth JSON beside it); "
                   "FILE.mp4 / FILE.avi every frame as a video (in grid order: distances outer, "
                   "angles inner; a sample input for lvs measure --video); any other path a "
                   "directory of frames, their truth files and listing.csv")
    p.add_argument("--output-dir", dest="output_dir", action=OldSpelling, new="-o DIR")
    p.add_argument("--video", dest="video", action=OldSpelling, new="-o FILE.mp4")
    p.add_argument("--fps", type=float, default=5.0, help="frame rate of a video (default 5, the control rate)")
    p.add_argument("--colour", "--color", default="red", type=_colour,
                   help="laser colour: red, green, blue or R,G,B sensor response")
    p.add_argument("--spot-mm", type=float, default=SCENE_DEFAULTS["spot_mm"], help="beam FWHM at the laser")
    p.add_argument("--divergence-mrad", type=float, default=SCENE_DEFAULTS["divergence_mrad"],
                   help="beam divergence (FWHM growth, mrad)")
    p.add_argument("--brightness", type=float, default=SCENE_DEFAULTS["brightness"],
                   help="peak laser signal at zero range, units of 255 DN")
    p.add_argument("--attenuation", type=float, default=SCENE_DEFAULTS["attenuation_per_m"],
                   help="water attenuation of the laser light (1/m)")
    p.add_argument("--blur", type=float, default=SCENE_DEFAULTS["blur_px"], help="optical blur sigma (px)")
    p.add_argument("--noise", type=float, default=SCENE_DEFAULTS["read_noise_dn"],
                   help="read noise sigma (DN)")
    p.add_argument("--shot-gain", type=float, default=SCENE_DEFAULTS["shot_gain"],
                   help="photon-noise variance per DN")
    p.add_argument("--texture", type=float, default=SCENE_DEFAULTS["texture_contrast"],
                   help="wall texture contrast (relative albedo sigma)")
    p.add_argument("--texture-mm", type=float, default=SCENE_DEFAULTS["texture_mm"],
                   help="wall texture feature size (mm)")
    p.add_argument("--ambient", default=",".join(f"{v:g}" for v in SCENE_DEFAULTS["ambient_rgb"]),
                   metavar="R,G,B", help="ambient light on the wall (DN)")
    q = p.add_mutually_exclusive_group()
    q.add_argument("--jpeg-quality", type=int, default=SCENE_DEFAULTS["jpeg_quality"],
                   help="JPEG quality 1-100 (default %(default)s)")
    q.add_argument("--lossless", action="store_true", help="no JPEG compression (PNG)")
    p.add_argument("--width", type=int, help="image width (default: from the config)")
    p.add_argument("--height", type=int, help="image height (default: from the config)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    add_config_options(p)
    return p


def _target(args, n_frames: int) -> tuple[str, Path]:
    """(kind, path) that ``-o`` (or an old spelling) names: ``frame``, ``video`` or ``dir``."""
    given = [(flag, v) for flag, v in (("-o", args.output), ("--output-dir", args.output_dir),
                                       ("--video", args.video)) if v]
    if not given:
        raise LvsError("give -o FILE.jpg for one frame, -o DIR for a directory of frames "
                       "or -o FILE.mp4 for a video")
    if len(given) > 1:
        raise LvsError(f"give one output, not {' and '.join(f for f, _ in given)}")
    flag, text = given[0]
    path = Path(text)
    suffix = path.suffix.lower()
    if flag == "--output-dir":
        return "dir", path
    if flag == "--video" or suffix in VIDEO_FOURCC:
        if suffix not in VIDEO_FOURCC:
            raise LvsError(f"{flag} {text}: give a .mp4 or .avi file")
        return "video", path
    if text.endswith(("/", "\\")) or path.is_dir() or not suffix:
        return "dir", path
    if suffix not in FRAME_SUFFIXES:
        raise LvsError(f"-o {text}: give a .jpg or .png file (one frame), a .mp4 or .avi file "
                       "(a video) or a directory")
    if n_frames != 1:
        raise LvsError(f"-o {text} is one image, but {n_frames} frames are asked for: give a "
                       "directory (-o DIR) or a video (-o FILE.mp4)")
    return "frame", path


def run(args):
    """Run ``lvs render``; return the exit status."""
    from ..render import Scene, render

    cfg = config_from(args)
    cam = cfg.camera
    if args.width or args.height:
        cam = cam.scaled(args.width or cam.width, args.height or cam.height)
    if args.jpeg_quality is not None and not 1 <= args.jpeg_quality <= 100:
        raise LvsError("--jpeg-quality must be in 1..100")
    ambient = _floats(args.ambient)
    if len(ambient) != 3:
        raise LvsError("--ambient needs R,G,B")
    base = Scene(camera=cam, rig=cfg.rig, laser_rgb=args.colour, spot_mm=args.spot_mm,
                 divergence_mrad=args.divergence_mrad, brightness=args.brightness,
                 attenuation_per_m=args.attenuation, blur_px=args.blur,
                 read_noise_dn=args.noise, shot_gain=args.shot_gain,
                 texture_contrast=args.texture, texture_mm=args.texture_mm,
                 ambient_rgb=tuple(ambient),
                 jpeg_quality=None if args.lossless else args.jpeg_quality)
    if args.family is not None:
        return _run_family(args, cfg)
    dists, psis = _floats(args.distance), _floats(args.psi or "90")
    if not dists or not psis:
        raise LvsError("--distance and --psi need at least one value")
    ext = ".png" if args.lossless else ".jpg"
    grid = list(itertools.product(dists, psis))
    kind, out = _target(args, len(grid))
    if kind == "video":
        return _video(args, base, grid, out)
    if kind == "frame":
        d, psi = grid[0]
        frame = render(base, distance_m=d, psi_deg=psi, seed=args.seed)
        jpath = frame.save(out)
        print(f"wrote {out} and {jpath}")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    from fuzzygen.cliutil import progress

    for i, (d, psi) in enumerate(progress(grid, desc="render", unit="frame", quiet=args.quiet)):
        name = f"lvs_{i:04d}_d{d:.3f}_psi{psi:.1f}{ext}"
        render(base, distance_m=d, psi_deg=psi, seed=args.seed + i).save(out / name)
        rows.append((name, d, psi))
    _write_listing(out, rows)
    print(f"wrote {len(rows)} frame(s) and listing.csv to {out}")
    return 0


def _write_listing(out: Path, rows) -> None:
    """listing.csv (file, distance_m, psi_deg) of the frames written to ``out``: lvs calibrate's input."""
    from .. import fileio

    listing = io.StringIO()
    w = csv.writer(listing, lineterminator="\n")
    w.writerow(("file", "distance_m", "psi_deg"))
    w.writerows(rows)
    try:
        fileio.write_text(out / "listing.csv", listing.getvalue())
    except OSError as exc:
        raise LvsError(f"cannot write {out / 'listing.csv'}: {exc.strerror}") from None


def _video(args, base, grid, path: Path):
    """Render ``grid`` into the video file ``path`` (written beside, flushed, then renamed)."""
    import cv2

    from fuzzygen.cliutil import progress
    from fuzzygen.output import atomic_path

    from ..render import render

    fourcc = VIDEO_FOURCC[path.suffix.lower()]
    if args.fps <= 0:
        raise LvsError("--fps must be > 0")
    path.parent.mkdir(parents=True, exist_ok=True)
    size = (base.camera.width, base.camera.height)
    try:
        with atomic_path(path) as tmp:
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), args.fps, size)
            if not writer.isOpened():
                raise LvsError(f"cannot write video {path} (no {fourcc} encoder in this OpenCV)")
            try:
                for i, (d, psi) in enumerate(progress(grid, desc="render", unit="frame", quiet=args.quiet)):
                    writer.write(render(base, distance_m=d, psi_deg=psi, seed=args.seed + i).image)
            finally:
                writer.release()
    except OSError as exc:
        raise LvsError(f"cannot write video {path}: {exc.strerror}") from None
    print(f"wrote {len(grid)} frame(s) to {path}")
    return 0


def _run_family(args, cfg):
    """``lvs render --family``: frames of one scene family."""
    from .. import families
    from ..render import render

    if args.family not in families.FAMILIES:
        raise LvsError(f"unknown --family {args.family!r}; one of {', '.join(families.FAMILIES)}")
    if args.psi is not None:
        raise LvsError("--family draws the wall angle: leave out --psi")
    if args.colour not in families.COLOURS:
        raise LvsError(f"--family needs --colour {', '.join(families.COLOURS)}")
    dists = _floats(args.distance)
    if not dists or min(dists) <= 0:
        raise LvsError("--distance needs positive values")
    frames = []
    for i, d in enumerate(dists):
        sc, cam, rig = families.scene(args.family, args.colour, d, args.seed + i, cfg.camera, cfg.rig)
        frames.append((d, sc, cam, rig))
    kind, out = _target(args, len(frames))
    if kind == "video":
        raise LvsError("--family writes frames with their truth files: give -o FILE.jpg or -o DIR")
    if kind == "frame":
        d, sc, cam, rig = frames[0]
        jpath = render(sc).save(out)
        print(f"wrote {out} and {jpath} ({args.family}, psi {sc.psi_deg:.1f} deg)")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (d, sc, cam, rig) in enumerate(frames):
        name = f"lvs_{args.family}_{i:04d}_d{d:.3f}_psi{sc.psi_deg:.1f}.jpg"
        render(sc).save(out / name)
        rows.append((name, d, round(sc.psi_deg, 4)))
    _write_listing(out, rows)
    cam, rig = frames[0][2], frames[0][3]
    print(f"wrote {len(rows)} {args.family} frame(s) and listing.csv to {out}; camera fx "
          f"{cam.fx:g} px, principal point ({cam.cx:g}, {cam.cy:g}), lasers "
          f"{1000 * rig.right[0]:g}/{1000 * rig.left[0]:g} mm at {1000 * rig.right[1]:g} mm "
          "(the truth files hold them)")
    return 0
