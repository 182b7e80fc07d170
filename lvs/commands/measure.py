"""``lvs measure``: one record per frame."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import LvsError
from .common import add_config_options, config_from

# numpy, OpenCV and the measurement modules are imported by the functions that use them, so that
# `lvs measure --help` stays fast


def add_parser(sub):
    """Register the subcommand."""
    p = sub.add_parser("measure", help="measure distance and angle in frames",
                       description="Measure each frame: dot centroids, laser ranges, "
                       "psi, d, x, y, z with uncertainties and a status.  Exit status "
                       "1 when any frame failed hard (missing, unreadable, grey, bad "
                       "size); every frame still gets a record.")
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help="image files or directories of images")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--video", metavar="FILE", help="read frames from a video file")
    src.add_argument("--camera", metavar="N", type=int, help="read frames from camera N")
    p.add_argument("--max-frames", type=int, metavar="N",
                   help="stop after N frames (video/camera)")
    p.add_argument("--format", choices=("csv", "jsonl"), default="csv",
                   help="record format (default csv)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write records here (default stdout; the file is replaced when the run ends, "
                   "also on Ctrl-C, and left as it was when the command stops on an error)")
    p.add_argument("--annotate", metavar="DIR",
                   help="write annotated frames (mask, dots, figures) to DIR")
    p.add_argument("--controller", "--control", dest="control", metavar="YAML",
                   help="controller YAML file: run its C step (fuzzygen C bindings) on each "
                   "frame and add the step inputs and the three pulse widths to the record")
    p.add_argument("--depth", type=float, default=0.0, metavar="M",
                   help="vehicle depth given to the controller with --controller (m, positive down; "
                   "the LVS does not measure it)")
    p.add_argument("--depth-ref", type=float, default=None, metavar="M",
                   help="depth setpoint of the controller with --controller (m; default: --depth, "
                   "i.e. hold the current depth)")
    p.add_argument("--rescale", action="store_true",
                   help="accept frames of another size with the same aspect ratio by "
                   "scaling the intrinsics")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary on stderr")
    add_config_options(p)
    return p


def _sources(args):
    from .. import frames as fr

    given = sum(bool(x) for x in (args.paths, args.video, args.camera is not None))
    if given != 1:
        raise LvsError("give image PATHs, --video FILE or --camera N (exactly one)")
    if args.video:
        return fr.from_video(args.video, args.max_frames)
    if args.camera is not None:
        return fr.from_camera(args.camera, args.max_frames)
    fr.expand_paths(args.paths)        # fail early on an empty directory
    return fr.from_paths(args.paths)


def run(args):
    """Run ``lvs measure``; return the exit status."""
    import contextlib

    import cv2

    from fuzzygen.cliutil import progress
    from fuzzygen.output import atomic_open

    from .. import control
    from .. import fileio
    from ..annotate import annotate
    from ..measure import FIELDS, Measurer, failed
    from ..output import RecordWriter
    from ..track import Tracker

    cfg = config_from(args)
    controller = control.load_controller(args.control) if args.control else None
    depth = args.depth
    depth_ref = depth if args.depth_ref is None else args.depth_ref
    for name, v in (("--depth", depth), ("--depth-ref", depth_ref)):
        if v != v or v in (float("inf"), float("-inf")):
            raise LvsError(f"{name} must be a finite number of metres, got {v}")
    sources = _sources(args)
    ann_dir = None
    if args.annotate:
        ann_dir = Path(args.annotate)
        try:
            ann_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LvsError(f"cannot create annotation directory {ann_dir}: {exc}") from None
    fields = list(FIELDS) + (list(control.PULSE_FIELDS) if controller else [])
    meas = Measurer(cfg, rescale=args.rescale)
    n, hard, bad = 0, 0, []
    tracker = Tracker(cfg.tracking)
    seq = bool(args.video or args.camera is not None
               or any(Path(p).is_dir() for p in args.paths))
    gate = control.new_gate(cfg) if controller is not None and seq else None
    try:   # the records go to a temporary sibling, renamed over -o when the run ends
        sink = atomic_open(args.output, newline="") if args.output else contextlib.nullcontext(sys.stdout)
    except OSError as exc:
        raise LvsError(f"cannot write {args.output}: {exc}") from None
    with sink as out:
        writer = RecordWriter(out, args.format, fields)
        for name, idx, img, fail in progress(sources, desc="measure", unit="frame", quiet=args.quiet):
            if fail is not None:
                m = failed(fail[0], fail[1], name, idx)
            else:
                m = meas.measure(img, name, idx)
            # frames of a directory are in name order; their position in it is
            # the frame number for the tracker and the gate
            pos = idx if (args.video or args.camera is not None) else n
            if seq:
                tracker.update(m, pos)
            if controller is not None:
                # the outlier gate of the trust policy runs over a sequence only
                inputs = control.gated_step_inputs(m, gate, pos, cfg)
                rm, lm, vm = control.step(controller, inputs, depth, depth_ref)
                m.extra.update(inputs)
                m.extra.update({"depth_m": depth, "depth_ref_m": depth_ref, "rm_us": rm, "lm_us": lm, "vm_us": vm})
            writer.write(m.record())
            n += 1
            if m.hard_failure:
                hard += 1
            if not m.ok:
                bad.append(m)
            if ann_dir is not None and fail is None:
                pic = annotate(img, m, meas.last_detection, meas.last_blobs, cfg)
                stem = Path(name).stem if idx == 0 and not (args.video or args.camera is not None) \
                    else f"frame_{idx:06d}"
                ok, jpg = cv2.imencode(".jpg", pic)
                try:   # written whole or not at all, like every output
                    if not ok:
                        raise OSError(f"cannot encode {stem}_lvs.jpg")
                    fileio.write_bytes(ann_dir / f"{stem}_lvs.jpg", jpg.tobytes())
                except OSError as exc:
                    raise LvsError(f"cannot write {ann_dir / (stem + '_lvs.jpg')}: {exc}") from None
    if not args.quiet:
        if n == 0:
            print("lvs: no frames read", file=sys.stderr)
        elif bad:
            print(f"lvs: {len(bad)} of {n} frame(s) without a valid measurement "
                  f"({hard} failed hard):", file=sys.stderr)
            for m in bad[:50]:
                where = m.source + (f"[{m.frame}]" if args.video or args.camera is not None else "")
                print(f"  {where}: {m.status}: {m.message}", file=sys.stderr)
            if len(bad) > 50:
                print(f"  ... and {len(bad) - 50} more", file=sys.stderr)
    return 1 if hard else 0


