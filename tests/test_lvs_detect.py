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
