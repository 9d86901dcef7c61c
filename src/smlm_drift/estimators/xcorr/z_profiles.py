"""z drift from correlating the segments' z profiles (as SMAP does), after lateral correction.

Localizations are binned into coarse lateral cells; within each cell the
segments' z histograms are correlated along z only, and the correlations of
all cells are summed: ``C_ij(dz) = sum_cells sum_z H_i(c, z) H_j(c, z + dz)``.
All pairs are computed at once per frequency with one matrix product.
"""

from __future__ import annotations

import numpy as np
from scipy import fft

from smlm_drift.estimators.xcorr.fft_engine import peak_significance, refine_peaks
from smlm_drift.estimators.xcorr.segments import Segments
from smlm_drift.table import LocalizationTable

__all__ = ["z_pair_shifts"]

#: Lateral cell of the z profiles, in render pixels: coarse enough to keep cells few, fine enough to
#: keep unrelated structures apart.
LATERAL_CELL_RENDER_PX = 4.0
#: Axial bin in render pixels (axial precision is about twice the lateral one).
Z_PIXEL_RENDER_PX = 1.0
#: Scale (axial bins) of the high-pass applied to the z profiles.
HIGH_PASS_Z_PX = 4.0
#: Least peak significance of a z-profile correlation: the high-pass leaves side lobes about a third of
#: the peak, which inflate the robust spread, so the bar is lower than for 2D renders.
MIN_Z_PEAK_SIGNIFICANCE = 2.0
#: Search window as a fraction of the z extent of the data.
Z_WINDOW_FRACTION = 0.4


def z_pair_shifts(
    locs: LocalizationTable,
    segs: Segments,
    pairs: np.ndarray,
    *,
    xy_drift_nm: np.ndarray,
    render_nm: float,
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Shift ``z_j - z_i`` (nm) of each segment pair and whether it has a usable peak."""
    x = locs.x_nm - xy_drift_nm[:, 0]
    y = locs.y_nm - xy_drift_nm[:, 1]
    z = locs.z_nm
    cell_nm = LATERAL_CELL_RENDER_PX * render_nm
    z_pixel = Z_PIXEL_RENDER_PX * render_nm
    window_nm = max(Z_WINDOW_FRACTION * float(np.ptp(z)), 3 * z_pixel)
    cx = ((x - x.min()) / cell_nm).astype(np.int64)
    cy = ((y - y.min()) / cell_nm).astype(np.int64)
    cell_ids, cell = np.unique(cy * (cx.max() + 1) + cx, return_inverse=True)
    w = int(np.ceil(window_nm / z_pixel))
    nz = fft.next_fast_len(int(np.ceil(np.ptp(z) / z_pixel)) + 2 * w + 2, real=True)
    iz = np.clip(((z - z.min()) / z_pixel).astype(np.int64) + w, 0, nz - 1)
    n_cells = len(cell_ids)
    fz = fft.rfftfreq(nz)
    # one-pixel blur, and a high-pass that removes the broad pedestal of the z distribution itself, so the
    # correlation keeps only the sharp peak of matching structure
    gauss = np.exp(-2 * np.pi**2 * fz**2) * (1 - np.exp(-2 * np.pi**2 * (HIGH_PASS_Z_PX * fz) ** 2))
    spectra = np.empty((segs.n, n_cells, len(fz)), dtype=np.complex64)
    for s in range(segs.n):
        sel = segs.index == s
        hist = np.bincount(cell[sel] * nz + iz[sel], minlength=n_cells * nz).reshape(n_cells, nz).astype(np.float32)
        spectra[s] = fft.rfft(hist, axis=1) * gauss
    # cross-power summed over cells, for all segment pairs at once: G[f, i, j] = sum_c conj(F_i) F_j
    g = np.einsum("icf,jcf->fij", np.conj(spectra), spectra, optimize=True)
    corr = fft.irfft(g[:, pairs[:, 0], pairs[:, 1]], n=nz, axis=0)  # (nz, n_pairs)
    lags = np.arange(-w, w + 1) % nz
    profiles = corr[lags].T  # (n_pairs, 2w+1)
    stack = np.stack([0.5 * profiles, profiles, 0.5 * profiles], axis=1)  # a 3-row window per pair
    _, dz, inside = refine_peaks(stack)
    shifts = dz * z_pixel
    valid = inside & (peak_significance(profiles[:, None, :]) >= MIN_Z_PEAK_SIGNIFICANCE)
    return shifts, valid, {"z_pixel_nm": z_pixel, "z_window_nm": window_nm, "z_cell_nm": cell_nm}
