"""Binding-site layouts: filaments (microtubule-like), clusters, origami grids, image masks.

Every function returns site positions in nm, shape (n_sites, 2) or (n_sites, 3).


References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["filament_sites", "cluster_sites", "origami_sites", "image_sites", "add_z"]

#: Control points per filament: enough bends to look like microtubules, few enough to stay smooth.
_FILAMENT_CONTROL_POINTS = 6


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (value > 0):
            raise ValueError(f"{name} must be > 0, got {value}")


def filament_sites(
    *, n_filaments: int, field_nm: float, spacing_nm: float, rng: np.random.Generator
) -> np.ndarray:
    """Sites at a fixed spacing along smooth random splines crossing the field.

    Each filament is a cubic spline through control points that run from one
    edge region to the opposite one with random lateral wander, so filaments
    cross and bend like microtubules.  Sites outside ``[0, field_nm]^2`` are dropped.
    """
    from scipy.interpolate import CubicSpline

    _check_positive(n_filaments=n_filaments, field_nm=field_nm, spacing_nm=spacing_nm)
    out = []
    t = np.linspace(0.0, 1.0, _FILAMENT_CONTROL_POINTS)
    for _ in range(int(n_filaments)):
        angle = rng.uniform(0, np.pi)
        direction = np.array([np.cos(angle), np.sin(angle)])
        centre = rng.uniform(0.2, 0.8, 2) * field_nm
        start, end = centre - direction * field_nm * 0.75, centre + direction * field_nm * 0.75
        normal = np.array([-direction[1], direction[0]])
        wander = rng.normal(0, 0.12 * field_nm, _FILAMENT_CONTROL_POINTS)
        wander[[0, -1]] *= 0.3
        control = start + np.outer(t, end - start) + np.outer(wander, normal)
        spline = CubicSpline(t, control, axis=0)
        dense_t = np.linspace(0, 1, 4000)
        dense = spline(dense_t)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
        s = np.arange(rng.uniform(0, spacing_nm), arc[-1], spacing_nm)
        points = spline(np.interp(s, arc, dense_t))
        inside = np.all((points >= 0) & (points <= field_nm), axis=1)
        out.append(points[inside])
    sites = np.concatenate(out) if out else np.empty((0, 2))
    if len(sites) == 0:
        raise ValueError("no filament crossed the field; increase n_filaments or field_nm")
    return sites


def cluster_sites(
    *,
    n_clusters: int,
    sites_per_cluster: int,
    cluster_radius_nm: float,
    field_nm: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Nanoclusters: cluster centres uniform in the field, sites Gaussian around them (std = radius / 2)."""
    _check_positive(n_clusters=n_clusters, sites_per_cluster=sites_per_cluster, cluster_radius_nm=cluster_radius_nm,
                    field_nm=field_nm)
    margin = 2 * cluster_radius_nm
    centres = rng.uniform(margin, field_nm - margin, (int(n_clusters), 2))
    offsets = rng.normal(0, cluster_radius_nm / 2, (int(n_clusters), int(sites_per_cluster), 2))
    return (centres[:, None, :] + offsets).reshape(-1, 2)


def origami_sites(
    *, n_origami: int, rows: int = 3, columns: int = 4, spacing_nm: float = 20.0, field_nm: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """DNA-origami-like grids (``rows`` x ``columns`` sites at ``spacing_nm``), randomly placed and rotated."""
    _check_positive(n_origami=n_origami, rows=rows, columns=columns, spacing_nm=spacing_nm, field_nm=field_nm)
    gy, gx = np.mgrid[0:rows, 0:columns]
    grid = np.column_stack([gx.ravel(), gy.ravel()]) * spacing_nm
    grid = grid - grid.mean(axis=0)
    margin = spacing_nm * max(rows, columns)
    centres = rng.uniform(margin, field_nm - margin, (int(n_origami), 2))
    angles = rng.uniform(0, 2 * np.pi, int(n_origami))
    rot = np.stack([np.stack([np.cos(angles), -np.sin(angles)], -1), np.stack([np.sin(angles), np.cos(angles)], -1)], -2)
    return (centres[:, None, :] + np.einsum("nij,sj->nsi", rot, grid)).reshape(-1, 2)


def image_sites(
    mask: npt.ArrayLike, *, pixel_nm: float, sites_per_pixel: float = 1.0, rng: np.random.Generator
) -> np.ndarray:
    """Sites sampled from a binary (or weighted) image, the thesis's bitmap route.

    Parameters
    ----------
    mask : array_like, shape (n_rows, n_columns)
        Non-zero pixels hold sites; values weight the expected number of sites.
        Row index is y, column index is x.
    pixel_nm : float
        Size of one image pixel in the sample (nm).
    sites_per_pixel : float
        Expected number of sites per pixel of weight 1 (Poisson); sites are
        uniform within their pixel, which avoids the thesis's pixelation.
    """
    mask = np.asarray(mask, dtype=float)
    if mask.ndim != 2:
        raise ValueError(f"mask must be a 2D image, got shape {mask.shape}")
    if np.any(mask < 0) or not np.any(mask > 0):
        raise ValueError("mask must be non-negative with at least one non-zero pixel")
    _check_positive(pixel_nm=pixel_nm, sites_per_pixel=sites_per_pixel)
    counts = rng.poisson(mask * sites_per_pixel)
    iy, ix = np.nonzero(counts)
    reps = counts[iy, ix]
    iy, ix = np.repeat(iy, reps), np.repeat(ix, reps)
    jitter = rng.uniform(0, 1, (len(ix), 2))
    return np.column_stack([ix + jitter[:, 0], iy + jitter[:, 1]]) * pixel_nm


def add_z(sites: np.ndarray, *, z_range_nm: float, rng: np.random.Generator,
          z_scatter_nm: float | None = None) -> np.ndarray:
    """Give 2D sites a z coordinate: a smooth surface across the field plus scatter, within ±z_range_nm/2.

    Parameters
    ----------
    sites : ndarray of shape (n_sites, 2)
        Lateral site positions (nm).
    z_range_nm : float
        Full z range of the sites (nm).
    rng : Generator
    z_scatter_nm : float, optional
        Half-width of the uniform scatter of each site about the surface (nm).  Default 0.15 × `z_range_nm`
        (sites scattered in z); a few nm gives filaments that rise and fall smoothly through the field, with
        the surface taking 0.5 × `z_range_nm` − `z_scatter_nm` either side.
    """
    _check_positive(z_range_nm=z_range_nm)
    span = np.ptp(sites, axis=0) + 1.0
    phase = rng.uniform(0, 2 * np.pi, 2)
    surface = np.sin(2 * np.pi * sites[:, 0] / span[0] + phase[0]) * np.cos(np.pi * sites[:, 1] / span[1] + phase[1])
    if z_scatter_nm is None:
        z = 0.35 * z_range_nm * surface + rng.uniform(-0.15, 0.15, len(sites)) * z_range_nm
    else:
        if not 0 <= z_scatter_nm < 0.5 * z_range_nm:
            raise ValueError(f"z_scatter_nm must be in [0, z_range_nm / 2 = {0.5 * z_range_nm}), got {z_scatter_nm}")
        z = (0.5 * z_range_nm - z_scatter_nm) * surface + rng.uniform(-1.0, 1.0, len(sites)) * z_scatter_nm
    return np.column_stack([sites, z])
