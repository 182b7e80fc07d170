"""Scene families for testing the detector on scenes it was not tuned on.

Each family draws the parameters of :class:`lvs.render.Scene` at random
from a seed: wall colour, texture and reflectance, water tint and
turbidity, lighting and vignetting, distractor lights and specular spots,
bubbles (on the beams and elsewhere), the laser colour and, for ``rig_b``,
another camera and rig.  :func:`scene` returns the scene and the camera /
rig the measuring configuration must be given (the rig is "written into
the configuration", as it would be on a real vehicle).

Tuning and held-out sets (fixed before the geometry-driven detector was
written; see ``docs/lvs.md``, *Scene families*):

* :data:`TUNING` families, seeds below :data:`HELD_OUT_FIRST_SEED`: may be
  looked at while choosing the detector's settings.
* :data:`HELD_OUT` families, seeds from :data:`HELD_OUT_FIRST_SEED` on:
  never used for tuning; the acceptance figures are measured on them.
"""

from __future__ import annotations

import math

import numpy as np

from .config import Camera, Rig
from .render import Scene, Spot, hit_ranges

#: Families used while tuning the detector (``rig_c``, cameras and rigs
#: drawn at random with long focal lengths, was added to fit how the
#: centroid error scales with the dot's size in the image; ``line_lights``,
#: lights of any colour placed on the laser lines and one beam blocked in
#: half the frames, to test that a light is not paired as a dot).
TUNING = ("base", "walls", "lighting", "bubbles", "rig_c", "line_lights")
#: Families kept out of all tuning (``one_beam`` was added after the line
#: search was written, and never used to tune it).
HELD_OUT = ("water", "distractors", "rig_b", "mixed", "one_beam")
#: Every family; the order seeds the draws (:func:`scene`), so new families
#: go at the end and the frames of the others stay the same.
FAMILIES = ("base", "walls", "lighting", "bubbles") + HELD_OUT + ("rig_c", "line_lights")
COLOURS = ("red", "green", "blue")
#: Wall distances (m) of the family grids.
DISTANCES = (0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0)
#: First seed of the held-out frames; tuning uses seeds below it.
HELD_OUT_FIRST_SEED = 100000
#: The acceptance set of issue 14: every :data:`HELD_OUT` family, colour
#: and distance at these seeds (2,100 frames, distractors and bubbles
#: included), fixed before the changes of ``docs/lvs.md`` (*Seeds
#: 240000-240019*) and measured once, at the end.
EVAL_SEEDS = range(240000, 240020)
#: The previous acceptance set (fixed before the psi margin, measured once
#: for accuracy and once for speed, then looked into: used, reported for
#: comparison only).
USED_EVAL_SEEDS = range(230000, 230020)
#: The acceptance set before that (fixed before the off-line tolerance
#: without the wide-dot term, measured twice and looked into): comparison
#: only.
OLDER_USED_EVAL_SEEDS = range(220000, 220020)
#: Earlier acceptance sets (fixed before the wide-dot sigma, measured three
#: times; fixed before the pair checks, measured four times): comparison
#: only.
OLDEST_USED_EVAL_SEEDS = range(210000, 210020)
FIRST_USED_EVAL_SEEDS = range(200000, 200020)
#: The tuning frames the pair checks were chosen on: :data:`TUNING`
#: families at these seeds (672 frames of base, walls, lighting and bubbles;
#: 1,008 with rig_c and line_lights, added later).
TUNING_SEEDS = range(0, 8)
#: Range bands (m) of the per-band tables.
BANDS = ((0.3, 0.7), (1.0, 1.5), (2.0, 3.0))

#: The other camera and rig (family ``rig_b``): f = 1400 px, principal point
#: off centre, lasers 60 mm apart and 20 mm below the optical axis.
CAMERA_B = Camera(1920, 1080, 1400.0, 1400.0, 1003.0, 571.0)
RIG_B_OFFSETS = ((0.030, 0.020), (-0.030, 0.020))
#: Ranges of the cameras and rigs drawn per (seed, colour) in the tuning
#: family ``rig_c`` (kept clear of ``rig_b``'s): focal length (px),
#: principal point offset from the image centre (px, either sign), half
#: the laser spacing and the lasers' height below the axis (m).
RIG_C_F = (1150.0, 1900.0)
RIG_C_PP = ((40.0, 90.0), (15.0, 50.0))
RIG_C_HALF = (0.035, 0.05)
RIG_C_HEIGHT = (0.025, 0.04)

_WALLS = ((0.8, 0.8, 0.8), (0.9, 0.35, 0.2), (0.35, 0.8, 0.4), (0.3, 0.45, 0.9),
          (0.9, 0.8, 0.3), (1.0, 1.0, 1.0), (0.6, 0.3, 0.5))
_WATERS = ((8.0, 40.0, 25.0), (6.0, 28.0, 40.0), (20.0, 24.0, 10.0), (12.0, 36.0, 34.0))
_LIGHTS = ((1.0, 1.0, 1.0), (1.0, 0.9, 0.6), (0.7, 0.9, 1.0), (1.0, 0.1, 0.05),
           (0.1, 1.0, 0.3), (0.1, 0.3, 1.0))


def _line_point(cam, laser, rng_m):
    ly, lz = laser
    return cam.cx + cam.fx * ly / rng_m, cam.cy + cam.fy * lz / rng_m


def _walls(r, kw):
    kw["wall_rgb"] = tuple(float(c) * r.uniform(0.4, 2.2) for c in _WALLS[r.integers(len(_WALLS))])
    kw["texture_contrast"] = float(r.uniform(0.1, 0.6))
    kw["texture_mm"] = float(r.uniform(2.0, 20.0))


def _water(r, kw):
    w = np.asarray(_WATERS[r.integers(len(_WATERS))]) * r.uniform(0.5, 2.0)
    kw["ambient_rgb"] = tuple(float(c) for c in w)
    kw["haze_rgb"] = tuple(float(c) for c in w * r.uniform(0.0, 1.2))
    kw["haze_gradient"] = float(r.uniform(0.0, 1.0))
    kw["attenuation_per_m"] = float(r.uniform(0.1, 0.5))


def _lighting(r, kw):
    kw["vignetting"] = float(r.uniform(0.0, 0.7))
    kw["light_gradient"] = (float(r.uniform(-1.0, 1.0)), float(r.uniform(-1.0, 1.0)))
    amb = np.asarray(kw.get("ambient_rgb", Scene.ambient_rgb), float)
    kw["ambient_rgb"] = tuple(float(c) for c in amb * r.uniform(0.2, 3.0))


def _distractors(r, kw, cam, lower_only=True):
    spots = list(kw.get("extras", ()))
    for _ in range(int(r.integers(1, 7))):
        u = float(r.uniform(0, cam.width))
        v = float(r.uniform(cam.cy if lower_only else 0, cam.height))
        if r.random() < 0.5:          # specular highlight of a lamp: white, clipped
            spots.append(Spot(u, v, float(r.uniform(1.0, 6.0)), (1.0, 1.0, 1.0),
                              float(r.uniform(300, 3000))))
        else:                          # a light of any colour, the lasers' included
            spots.append(Spot(u, v, float(r.uniform(1.5, 10.0)),
                              _LIGHTS[r.integers(len(_LIGHTS))], float(r.uniform(100, 2000))))
    kw["extras"] = tuple(spots)


def _line_lights(r, kw, cam, rig, L):
    """1-3 lights on the laser lines (within 3 px), at 0.6-1.4 times the
    wall's range on that beam: white clipped highlights or lights of any
    colour, the lasers' included."""
    spots = list(kw.get("extras", ()))
    for _ in range(int(r.integers(1, 4))):
        side = int(r.integers(2))
        rb = float(L[side] * r.uniform(0.6, 1.4))
        ly, lz = (rig.right, rig.left)[side]
        u, v = _line_point(cam, (ly, lz), rb)
        k = np.array([cam.fx * ly, cam.fy * lz])
        n = np.array([-k[1], k[0]]) / np.hypot(*k)
        off = float(r.uniform(-3.0, 3.0))
        u, v = u + off * n[0], v + off * n[1]
        if r.random() < 0.4:
            rgb, peak = (1.0, 1.0, 1.0), float(r.uniform(300, 3000))
        else:
            rgb, peak = _LIGHTS[r.integers(len(_LIGHTS))], float(r.uniform(100, 2000))
        spots.append(Spot(float(u), float(v), float(r.uniform(1.0, 5.0)), rgb, peak))
    kw["extras"] = tuple(spots)


def _bubbles(r, kw, cam, rig, L, laser_rgb):
    spots = list(kw.get("extras", ()))
    for _ in range(int(r.integers(1, 6))):
        if r.random() < 0.5:          # a bubble in a beam, nearer than the wall
            side = int(r.integers(2))
            rb = float(L[side] * r.uniform(0.25, 0.9))
            if rb < 0.12:
                continue
            u, v = _line_point(cam, (rig.right, rig.left)[side], rb)
            spots.append(Spot(u, v, float(r.uniform(1.0, 3.0)), laser_rgb,
                              float(r.uniform(30, 400))))
        else:                          # a bubble lit by the ambient light
            spots.append(Spot(float(r.uniform(0, cam.width)), float(r.uniform(cam.cy, cam.height)),
                              float(r.uniform(1.0, 4.0)), (0.8, 1.0, 1.0),
                              float(r.uniform(20, 150))))
    kw["extras"] = tuple(spots)


def scene(family, colour, distance_m, seed, base_camera, base_rig):
    """Draw one scene of *family*.

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    colour : str
        Laser colour (``red``, ``green``, ``blue``).
    distance_m : float
        Perpendicular wall distance (m); the angle is drawn in 50-130 deg.
    seed : int
    base_camera : lvs.config.Camera
    base_rig : lvs.config.Rig
        Camera and rig of the project's configuration (all families but
        ``rig_b``).

    Returns
    -------
    tuple
        (Scene, Camera, Rig): the scene and the camera and rig to measure
        it with.
    """
    from .render import LASER_RGB
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}")
    r = np.random.default_rng([seed, FAMILIES.index(family), COLOURS.index(colour)])
    psi = float(r.uniform(50.0, 130.0))
    cam, rig = base_camera, Rig(base_rig.right, base_rig.left, colour)
    if family in ("rig_b", "mixed"):
        cam = CAMERA_B
        rig = Rig(RIG_B_OFFSETS[0], RIG_B_OFFSETS[1], colour)
    elif family == "rig_c":
        f = float(r.uniform(*RIG_C_F))
        du, dv = (float(r.uniform(*lim)) * (1.0 if r.random() < 0.5 else -1.0) for lim in RIG_C_PP)
        cam = Camera(1920, 1080, f, f, 959.5 + du, 539.5 + dv)
        h, z = float(r.uniform(*RIG_C_HALF)), float(r.uniform(*RIG_C_HEIGHT))
        rig = Rig((h, z), (-h, z), colour)
    kw = {"laser_rgb": colour, "jpeg_quality": int(r.integers(70, 96)),
          "spot_mm": float(r.uniform(1.5, 3.0)), "divergence_mrad": float(r.uniform(0.5, 2.0)),
          "brightness": float(r.uniform(15.0, 60.0))}
    L = hit_ranges(distance_m, psi, rig)
    if family in ("walls", "mixed", "rig_c", "line_lights"):
        _walls(r, kw)
    if family in ("water", "rig_b", "mixed", "one_beam"):
        _water(r, kw)
    if family in ("lighting", "rig_b", "mixed", "rig_c"):
        _lighting(r, kw)
    if family in ("distractors", "mixed", "one_beam"):
        _distractors(r, kw, cam)
    if family == "one_beam":           # one beam blocked: one dot only
        kw["laser_gain"] = (0.0, 1.0) if r.random() < 0.5 else (1.0, 0.0)
    if family == "line_lights":
        if r.random() < 0.5:
            kw["laser_gain"] = (0.0, 1.0) if r.random() < 0.5 else (1.0, 0.0)
        _line_lights(r, kw, cam, rig, L)
    if family in ("bubbles", "mixed"):
        _bubbles(r, kw, cam, rig, L, LASER_RGB[colour])
    sc = Scene(distance_m=distance_m, psi_deg=psi, camera=cam, rig=rig,
               seed=int(r.integers(1 << 30)), **kw)
    return sc, cam, rig


def frames(families, colours=COLOURS, distances=DISTANCES, seeds=range(4)):
    """Yield (family, colour, distance, seed) over a grid."""
    for fam in families:
        for col in colours:
            for D in distances:
                for s in seeds:
                    yield fam, col, D, s


def psi_error_limit(sigma_psi, k=4.0):
    """|psi error| above which an ok frame counts as wrong (issue 14)."""
    return k * sigma_psi if math.isfinite(sigma_psi) else math.inf
