"""Segment renders and their spectra."""

import numpy as np
from scipy import fft

from smlm_drift.estimators.common.grid import histogram_grid, make_grid
from smlm_drift.estimators.xcorr.fft_engine import render_spectra


def test_each_spectrum_is_the_blurred_transform_of_its_segment_s_histogram():
    rng = np.random.default_rng(9)
    positions = np.asfortranarray(rng.uniform(0, 400, (3000, 2)))
    segment = rng.integers(0, 5, 3000)  # rows not grouped by segment
    spectra = render_spectra(positions, segment, 5, pixel_nm=10.0, blur_nm=12.0, pad_nm=50.0)
    grid = make_grid(positions, pixel_nm=10.0, pad_nm=50.0, fft_sizes=True)
    assert spectra.shape == grid.shape
    fy, fx = fft.fftfreq(grid.ny)[:, None], fft.rfftfreq(grid.nx)[None, :]
    gauss = np.exp(-2 * np.pi**2 * 1.2**2 * (fx**2 + fy**2)).astype(np.float32)
    for s in range(5):
        image = histogram_grid(positions[segment == s], grid).astype(np.float32)
        np.testing.assert_array_equal(spectra.spectra[s], (fft.rfft2(image) * gauss).astype(np.complex64))
