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


def test_pair_shifts_do_not_depend_on_how_the_pairs_are_batched(monkeypatch):
    """The peak significance is computed per batch in the worker threads (it ran on all windows after the last
    checkpoint, 0.15-0.3 s a cancel waited on the thesis preset): one pair per batch and all pairs in one give
    the same shifts and significances, and a checkpoint follows every batch."""
    from smlm_drift.estimators.xcorr import fft_engine

    rng = np.random.default_rng(4)
    base = rng.uniform(0, 600, (400, 2))
    segment = np.repeat(np.arange(6), 400)
    positions = np.asfortranarray(np.concatenate([base + rng.normal(0, 3, base.shape) + 4.0 * s for s in range(6)]))
    spectra = render_spectra(positions, segment, 6, pixel_nm=10.0, blur_nm=12.0, pad_nm=100.0)
    pairs = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)])
    results, checkpoints = [], []
    for batch_bytes in (1, 1e12):  # one pair per batch; every pair of a first segment in one batch
        monkeypatch.setattr(fft_engine, "BATCH_BYTES", batch_bytes)
        calls = []
        results.append(fft_engine.pair_shifts(spectra, pairs, window_nm=80.0,
                                              progress=lambda done, total, phase: calls.append(done)))
        checkpoints.append(len(calls))
    one, whole = results
    np.testing.assert_array_equal(one.significance, whole.significance)
    np.testing.assert_array_equal(one.shifts_nm, whole.shifts_nm)
    np.testing.assert_array_equal(one.valid, whole.valid)
    assert checkpoints == [1 + len(pairs), 1 + 5]  # one before the work, one after each batch
    assert whole.valid.all()  # the pairs are measured: the check compares real peaks
    np.testing.assert_allclose(whole.shifts_nm[:, 0], 4.0 * (pairs[:, 1] - pairs[:, 0]), atol=2.0)
