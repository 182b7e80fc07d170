"""``lvs calibrate``: fit intrinsics and laser offsets, write a calibration."""

from __future__ import annotations

import sys

from .common import add_config_options, config_from


def add_parser(sub):
    """Register the subcommand."""
    p = sub.add_parser("calibrate", help="calibrate from frames at known distances",
                       description="Fit fx, the principal point and the laser offsets "
                       "to frames of a wall at known distances (and angles), listed in "
                       "a CSV file: file,distance_m[,psi_deg].  The laser spacing is "
                       "fitted only when the angles vary; otherwise the configured "
                       "spacing is kept.")
    p.add_argument("listing", metavar="LISTING.csv", help="file,distance_m[,psi_deg] rows")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="calibration YAML to write")
    p.add_argument("--fit-spacing", choices=("auto", "yes", "no"), default="auto",
                   help="fit the laser spacing d_H (default: when psi varies)")
    p.add_argument("--tolerance-px", type=float, default=40.0,
                   help="distance allowed between a dot and its predicted image line "
                   "with the initial values (default 40 px)")
    add_config_options(p)
    return p


def run(args):
    """Run ``lvs calibrate``; return the exit status."""
    from .. import calibrate as cal

    from fuzzygen.cliutil import Stages

    cfg = config_from(args)
    listing = cal.read_listing(args.listing)
    with Stages("calibrate", quiet=args.quiet, prog="lvs") as stages:
        stages(f"detecting the dots in {len(listing)} frame(s)")
        samples, skipped = cal.observe(listing, cfg, args.tolerance_px)
    for name, why in skipped:
        print(f"lvs: skipped {name}: {why}", file=sys.stderr)
    with Stages("calibrate", quiet=args.quiet, prog="lvs") as stages:
        stages("fitting")
        res = cal.fit(samples, cfg, args.fit_spacing)
    for name, why in res.skipped:
        print(f"lvs: skipped {name}: {why}", file=sys.stderr)
    cal.write(args.output, res)
    c, r = res.config.camera, res.config.rig
    sig = res.config.calibration["sigma"]
    print(f"calibrated from {res.config.calibration['n_frames']} frame(s), "
          f"RMS residual {res.rms_px:.3f} px")
    print(f"  fx = {c.fx:.2f} +/- {sig['fx']:.2f} px, fy = {c.fy:.2f} px")
    print(f"  cx = {c.cx:.2f} +/- {sig['cx']:.2f} px, cy = {c.cy:.2f} +/- {sig['cy']:.2f} px")
    print(f"  right laser y, z = {r.right[0] * 1000:.2f}, {r.right[1] * 1000:.2f} mm")
    print(f"  left laser  y, z = {r.left[0] * 1000:.2f}, {r.left[1] * 1000:.2f} mm")
    print(f"  spacing d_H = {r.d_h * 1000:.2f} mm "
          f"({'fitted' if res.fit_spacing else 'held at configured value'})")
    print(f"written to {args.output}")
    return 0
