"""Throughput of ``lvs measure`` on 1920x1080 frames, one core.

Two frame sets: the project's default scene (distances 0.3-3 m, angles
60-120 deg, JPEG) and frames of the held-out scene families
(:mod:`lvs.families`: water, distractors, another camera and rig, all
mixed; red, green and blue lasers), each measured with its own rig.  Times
the per-frame measurement (``Measurer.measure`` on decoded frames) and,
separately, JPEG decoding, with ``cv2.setNumThreads(1)``, and prints the
distribution per frame (median, p90, p99, worst) in wall-clock and CPU
time: the frame budget is for the worst frames, not the median.  The goal
is a p99 of the measurement within 1/60 s.

Run: ``python benchmarks/bench_lvs.py [--seconds S] [--family-frames N]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from lvs import families as fam  # noqa: E402
from lvs.config import load_config  # noqa: E402
from lvs.evaluate import _family_config  # noqa: E402
from lvs.measure import Measurer  # noqa: E402
from lvs.render import render  # noqa: E402

BUDGET_S = 1.0 / 60.0


def _time(fn, items, seconds):
    """Run fn over items repeatedly for about *seconds*; return per-call
    wall and CPU times (s)."""
    wall, cpu = [], []
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end or len(wall) < 3 * len(items):
        for it in items:
            c0, t0 = time.thread_time(), time.perf_counter()
            fn(it)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
    return np.array(wall), np.array(cpu)


def _line(label, t):
    q = np.percentile(t, [50, 90, 99]) * 1e3
    return (f"  {label:34s} median {q[0]:6.2f}  p90 {q[1]:6.2f}  p99 {q[2]:6.2f}  "
            f"worst {1e3 * t.max():6.2f} ms  (p99 -> {1e3 / q[2]:6.1f} fps, n={len(t)})")


def main(argv=None):
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="time per frame set")
    ap.add_argument("--family-frames", type=int, default=2,
                    help="frames per (held-out family, colour)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    cfg = load_config()
    scenes = [(0.3, 90), (0.5, 60), (0.7, 120), (1.0, 90), (2.0, 80), (3.0, 90)]
    frames = [render(distance_m=d, psi_deg=p, seed=i) for i, (d, p) in enumerate(scenes)]
    base = [(Measurer(cfg), f.image, np.frombuffer(f.encoded, np.uint8)) for f in frames]
    held = []
    meas_by_rig = {}
    rng = np.random.default_rng(0)
    for f in fam.HELD_OUT:
        for col in fam.COLOURS:
            for k in range(args.family_frames):
                D = float(rng.choice(fam.DISTANCES))
                sc, cam, rig = fam.scene(f, col, D, 900000 + k, cfg.camera, cfg.rig)
                if (cam, rig) not in meas_by_rig:
                    meas_by_rig[cam, rig] = Measurer(_family_config(cam, rig))
                fr = render(sc)
                held.append((meas_by_rig[cam, rig], fr.image, np.frombuffer(fr.encoded, np.uint8)))
    print(f"lvs benchmark: 1920x1080, cv2.setNumThreads(1), OpenCV {cv2.__version__}; "
          f"{len(base)} default-scene frames, {len(held)} held-out family frames")
    for label, items in (("default scene", base), ("held-out families", held)):
        statuses = [m.measure(img).status for m, img, _ in items]
        for m, img, _ in items[:3]:                         # warm-up
            m.measure(img)
        w, c = _time(lambda it: it[0].measure(it[1]), items, args.seconds)
        dw, dc = _time(lambda it: cv2.imdecode(it[2], cv2.IMREAD_COLOR), items, args.seconds / 2)
        print(f"{label} ({', '.join(f'{s} {statuses.count(s)}' for s in sorted(set(statuses)))}):")
        print(_line("measure, wall", w))
        print(_line("measure, CPU", c))
        print(_line("JPEG decode, CPU", dc))
        p99 = np.percentile(c, 99)
        print(f"  goal p99 measure CPU <= {1e3 * BUDGET_S:.1f} ms: "
              f"{'met' if p99 <= BUDGET_S else 'NOT met'} ({1e3 * p99:.2f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
