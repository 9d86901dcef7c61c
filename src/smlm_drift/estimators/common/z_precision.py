"""The axial (z) precision of a 3D table: from its z-uncertainty column, or measured from the z scatter of
consecutive-frame links (the same molecule seen twice: ``var(z_2 - z_1) = 2 sigma_z^2``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.table import LocalizationTable

__all__ = ["Z_UNCERTAINTY_COLUMN", "Z_UNCERTAINTY_COLUMNS", "ZPrecision", "z_uncertainty_nm", "z_precision_nm"]

#: Column in which the package writes the axial precision (nm); ThunderSTORM's own name for it.
Z_UNCERTAINTY_COLUMN = "uncertainty_z [nm]"
#: Columns read as the axial precision in nm, in this order.
Z_UNCERTAINTY_COLUMNS = (Z_UNCERTAINTY_COLUMN, "uncertainty_z_nm", "sigma_z [nm]")
#: Axial precision in lateral-precision units assumed when neither a column nor links measure it
#: (astigmatic 3D: about 2-3x the lateral precision).
FALLBACK_Z_OVER_LATERAL = 2.5
#: Fewest links whose z scatter is trusted as the measure of the axial precision.
MIN_LINKS_FOR_Z_PRECISION = 30
#: Median absolute deviation to standard deviation of a normal distribution.
MAD_TO_STD = 1.4826


@dataclass(frozen=True)
class ZPrecision:
    """Axial precision of a table.

    Attributes
    ----------
    sigma_nm : float
        Median axial precision (standard deviation, nm).
    per_loc_nm : ndarray of shape (n_locs,), or None
        Per-localization axial precision when the table has a column for it.
    source : {"column", "links", "assumed"}
        Where `sigma_nm` comes from.
    """

    sigma_nm: float
    per_loc_nm: np.ndarray | None
    source: str


def z_uncertainty_nm(locs: LocalizationTable) -> np.ndarray | None:
    """The per-localization axial precision (nm) from a column named as in ``Z_UNCERTAINTY_COLUMNS``, or None.

    Non-finite or non-positive entries are replaced by the median of the others; a column without any
    usable entry counts as absent.
    """
    for name in Z_UNCERTAINTY_COLUMNS:
        if name in locs.columns and name not in locs.roles.values():
            values = np.asarray(locs.columns[name], dtype=float)
            good = np.isfinite(values) & (values > 0)
            if not good.any():
                return None
            return np.where(good, values, float(np.median(values[good])))
    return None


def z_precision_nm(locs: LocalizationTable, *, links: np.ndarray, lateral_sigma_nm: float) -> ZPrecision:
    """Axial precision of a table with z.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations with z (nm).
    links : ndarray of int, shape (n_links, 2)
        Row pairs of consecutive-frame links (the same molecule in two frames).
    lateral_sigma_nm : float
        Median lateral precision (nm), for the fallback.

    Returns
    -------
    ZPrecision
        The column's median when the table has one; else the robust std of the links' z differences
        divided by sqrt(2) (a difference of two independent errors); else ``FALLBACK_Z_OVER_LATERAL`` x
        the lateral precision.
    """
    if not locs.has_z:
        raise ValueError("the table has no z column; the axial precision needs z positions")
    column = z_uncertainty_nm(locs)
    if column is not None:
        return ZPrecision(sigma_nm=float(np.median(column)), per_loc_nm=column, source="column")
    if len(links) >= MIN_LINKS_FOR_Z_PRECISION:
        dz = locs.z_nm[links[:, 1]] - locs.z_nm[links[:, 0]]
        mad = float(np.median(np.abs(dz - np.median(dz))))
        if mad > 0:
            return ZPrecision(sigma_nm=MAD_TO_STD * mad / np.sqrt(2.0), per_loc_nm=None, source="links")
    return ZPrecision(sigma_nm=FALLBACK_Z_OVER_LATERAL * float(lateral_sigma_nm), per_loc_nm=None, source="assumed")
