"""Detector internals: the row-restricted masks and the ring fit."""

import dataclasses

import cv2
import numpy as np
import pytest

from lvs.config import load_config
from lvs.detect import _POW_X, _POW_Y, Detector, _ring_fit
from lvs.render import Spot, render

CFG = load_config()


def _masks_whole_region(det, roi):
    """The colour and white masks computed on every row of *roi*."""
    blur = cv2.GaussianBlur(roi, (det.ksize, det.ksize), 0) if det.ksize > 1 else roi
    return det._blurred_masks(blur)


@pytest.fixture(scope="module")
def frames():
    cam = CFG.camera
    # Spots on the first rows of the searched region, on the last image
    # rows, close together in rows (their blur kernels overlap), and one
    # with a white core.
    extras = (Spot(cam.cx + 300, cam.cy - 1, 2.0, peak_dn=600),
              Spot(cam.cx - 400, cam.height - 2, 2.0, peak_dn=500),
              Spot(cam.cx - 200, cam.cy + 150, 1.5, peak_dn=400),
              Spot(cam.cx + 200, cam.cy + 156, 1.5, peak_dn=400),
              Spot(cam.cx - 600, cam.cy + 250, 3.0, rgb=(1.0, 0.8, 0.8), peak_dn=3000))
    return [render(distance_m=0.6, psi_deg=100, seed=31, extras=extras).image,
            render(distance_m=0.3, psi_deg=90, seed=32).image]


@pytest.mark.parametrize("detection", [
    {},
    {"dominance_gain": 1.0, "blur_ksize": 7},
    {"blur_ksize": 1, "rgb_lower": (60, 0, 0), "rgb_upper": (255, 200, 200)},
])
def test_masks_match_the_whole_region(frames, detection):
    cfg = dataclasses.replace(CFG, detection=dataclasses.replace(CFG.detection, **detection))
    det = Detector(cfg)
    for i, image in enumerate(frames):
        roi = image[det.row0(image.shape[0]):]
        mask, white = det._masks(roi)
        ref_mask, ref_white = _masks_whole_region(det, roi)
        assert np.count_nonzero(ref_mask) > 0
        assert (np.count_nonzero(ref_white) > 0) == (i == 0)
        np.testing.assert_array_equal(mask, ref_mask)
        np.testing.assert_array_equal(white, ref_white)


def test_ring_fit_is_the_least_squares_fit():
    rng = np.random.default_rng(5)
    h, w = 23, 27
    x = np.linspace(-1.2, 1.1, w)
    y = np.linspace(-1.0, 1.3, h)
    r = np.hypot(x[None, :], y[:, None])
    ring = (r > 0.6) & (r < 1.0)
    values = rng.normal(50.0, 5.0, (h, w))
    px, py = x[:, None] ** np.arange(7), y[:, None] ** np.arange(7)
    mom = py.T @ ring @ px
    yy, xx = np.broadcast_arrays(y[:, None], x[None, :])
    for n in (6, 10):
        design = np.stack([xx[ring] ** i * yy[ring] ** j
                           for i, j in zip(_POW_X[:n], _POW_Y[:n])], axis=1)
        ref, *_ = np.linalg.lstsq(design, values[ring], rcond=None)
        C = _ring_fit(px, py, mom, ring * values, n)
        np.testing.assert_allclose(C[_POW_Y[:n], _POW_X[:n]], ref, rtol=1e-9, atol=1e-9)
        surface = py[:, :4] @ C @ px[:, :4].T
        np.testing.assert_allclose(surface[ring], design @ ref, rtol=1e-10)


def test_ring_median_is_numpys_median_of_the_masked_pixels():
    """The line search's background (per-channel median of a ring of a
    uint8 window, from histograms) equals numpy.median of the masked
    pixels, even and odd counts, views into a larger frame included; fewer
    than 8 pixels give None."""
    from lvs.detect import _ring_median
    rng = np.random.default_rng(5)
    frame = rng.integers(0, 256, (200, 200, 3), dtype=np.uint8)
    for t in range(400):
        h, w = (int(x) for x in rng.integers(3, 70, 2))
        y, x = (int(x) for x in rng.integers(0, 130, 2))
        win = frame[y:y + h, x:x + w] if t % 2 else \
            rng.integers(100, 103, (h, w, 3), dtype=np.uint8)
        ring = rng.random((h, w)) < rng.random()
        got = _ring_median(win, ring)
        if np.count_nonzero(ring) < 8:
            assert got is None
        else:
            assert got.dtype == np.float32
            np.testing.assert_array_equal(got, np.median(win[ring], axis=0).astype(np.float32))


def _flat_frame_with_dots(cfg, range_m=1.0, amp=150.0, sigma=2.0):
    """A dark grey wall quantised to two values (9 DN in a ring 150-500 px
    from the principal point, 8 DN elsewhere: along each laser's line a
    long flat stretch with lower values on both sides) with a Gaussian red
    dot on each laser's line at *range_m*."""
    cam = cfg.camera
    yy, xx = np.mgrid[0:cam.height, 0:cam.width]
    r = np.hypot(xx - cam.cx, yy - cam.cy)
    img = np.repeat(np.where((r >= 150) & (r <= 500), 9.0, 8.0)[..., None], 3, axis=2)
    dots = []
    for ly, lz in (cfg.rig.right, cfg.rig.left):
        u, v = cam.cx + cam.fx * ly / range_m, cam.cy + cam.fy * lz / range_m
        img[..., 2] += amp * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma ** 2))
        dots.append((u, v))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), dots


def test_line_search_on_a_flat_wall_finds_the_dots_without_warnings():
    """A flat stretch of the line profile longer than the prominence window
    is no peak: SciPy would give it prominence 0 and warn; the line search
    leaves such plateaus out and still finds both dots."""
    import warnings
    from scipy.signal import find_peaks
    img, dots = _flat_frame_with_dots(CFG)
    det = Detector(CFG)
    # the frame does hold such a plateau: without the plateau limit SciPy warns
    s, mx, my = det.line_search.lines[0][:3]
    prof = cv2.remap(img, mx, my, cv2.INTER_LINEAR)[..., 0].astype(np.float32).max(axis=0)
    with pytest.warns(RuntimeWarning, match="prominence of 0"):
        find_peaks(prof, prominence=1.0, wlen=int(CFG.detection.line_wlen_px))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cands = det.detect(img).candidates
    assert sorted(c.side for c in cands) == [0, 1]
    for c in cands:
        u, v = dots[c.side]
        assert abs(c.u - u) <= 1.0 and abs(c.v - v) <= 1.0
