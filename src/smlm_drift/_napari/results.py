"""Drift results as layer data and plot series (no Qt, no napari import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from smlm_drift._napari.layers import AXIS_LABELS_2D, LayerDataTuple
from smlm_drift.drift import DriftResult
from smlm_drift.table import LocalizationTable

__all__ = ["TRUTH_KEY", "DRIFT_KEY", "DriftSeries", "drift_series", "unmeasured_axes", "links_layer_data",
           "likelihood_layer_data"]

#: Layer metadata key of the true drift (simulations and sample data).
TRUTH_KEY = "smlm_drift_truth"
#: Layer metadata key of the drift a corrected layer was made with.
DRIFT_KEY = "smlm_drift_drift"


@dataclass(frozen=True)
class DriftSeries:
    """What the drift plot draws: one curve per axis, an optional ±1 std band, an optional truth."""

    frames: np.ndarray  # in the file's own numbering
    axes: tuple[str, ...]
    drift_nm: np.ndarray  # (n_frames, n_axes)
    lower_nm: np.ndarray | None
    upper_nm: np.ndarray | None
    truth_nm: np.ndarray | None  # truth on the same frames, offset-matched to the estimate
    label: str
    unmeasured: tuple[str, ...] = ()  # axes the estimator returned as zero: not measured
    rmse_nm: float | None = None  # x and y against the truth, when it is known
    rmse_z_nm: float | None = None  # z against the truth, when both have z
    bump_frames: tuple[int, ...] = ()  # stage bumps the estimator followed, in the file's numbering


def unmeasured_axes(drift: DriftResult) -> tuple[str, ...]:
    """Axes whose drift is exactly zero at every frame of a multi-frame estimate.

    No estimator measures exactly zero drift on real data; an all-zero axis is what they return when no
    drift could be measured (and they warn), so the plot and the status say "not measured" instead of
    showing a flat trace as a result.
    """
    if drift.n_frames < 2:
        return tuple(drift.axes)
    return tuple(a for j, a in enumerate(drift.axes) if not np.any(drift.drift_nm[:, j]))


def drift_series(drift: DriftResult, *, truth: DriftResult | None = None, label: str | None = None) -> DriftSeries:
    """Plot series of a drift estimate; the truth (if any) is shifted to the estimate's mean per axis
    (a global offset is not identifiable, docs/algorithms.md, Conventions), and the RMSE against it is
    computed over the lateral axes (:func:`smlm_drift.metrics.drift_rmse_nm`)."""
    from smlm_drift.metrics import drift_rmse_nm

    d = drift.drift_nm
    lower = upper = None
    if drift.std_nm is not None and np.all(np.isfinite(drift.std_nm)):
        lower, upper = d - drift.std_nm, d + drift.std_nm
    t = None
    rmse = rmse_z = None
    if truth is not None:
        t = truth.at(drift.frames, axes=drift.axes)
        t = t - t.mean(axis=0) + d.mean(axis=0)
        rmse = drift_rmse_nm(drift, truth)
        if "z" in drift.axes and "z" in truth.axes:
            rmse_z = drift_rmse_nm(drift, truth, axes=("z",))
    return DriftSeries(frames=drift.frames + drift.frame_origin, axes=drift.axes, drift_nm=d, lower_nm=lower,
                       upper_nm=upper, truth_nm=t, label=label or drift.method, unmeasured=unmeasured_axes(drift),
                       rmse_nm=rmse, rmse_z_nm=rmse_z,
                       bump_frames=tuple(int(b["frame"]) + drift.frame_origin
                                         for b in drift.parameters.get("stage_bumps") or ()))


def links_layer_data(
    locs: LocalizationTable, links: np.ndarray, *, kept: np.ndarray | None = None, name: str = "links",
    max_links: int = 50_000,
) -> LayerDataTuple:
    """Vectors layer of links: from each link's first localization to its second, (y, x) nm.

    `kept` (bool per link) marks the links the estimator used; rejected ones (wrong links) are drawn red
    and carry ``rejected = True`` in the features.  At most `max_links` are drawn (evenly subsampled)
    so the viewer stays responsive.
    """
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    kept = np.ones(len(links), bool) if kept is None else np.asarray(kept, bool)
    if len(links) > max_links:
        pick = np.linspace(0, len(links) - 1, max_links).astype(int)
        links, kept = links[pick], kept[pick]
    start = np.column_stack([locs.y_nm[links[:, 0]], locs.x_nm[links[:, 0]]])
    end = np.column_stack([locs.y_nm[links[:, 1]], locs.x_nm[links[:, 1]]])
    data = np.stack([start, end - start], axis=1) if len(links) else np.zeros((0, 2, 2))
    kwargs: dict[str, Any] = {
        "name": name,
        "edge_width": 2.0,
        "edge_color": np.where(kept[:, None], [[0.0, 1.0, 1.0, 1.0]], [[1.0, 0.2, 0.2, 1.0]]) if len(links)
        else "cyan",
        "vector_style": "line",
        "units": ("nm", "nm"),
        "axis_labels": AXIS_LABELS_2D,
        "features": {"frame": locs.frame[links[:, 0]] + locs.frame_origin, "rejected": ~kept} if len(links)
        else {"frame": np.zeros(0), "rejected": np.zeros(0, bool)},
    }
    return (data, kwargs, "vectors")


def likelihood_layer_data(surface: np.ndarray, *, step_nm: float, name: str = "likelihood") -> LayerDataTuple:
    """Image layer of a likelihood surface over candidate shifts (centred on zero shift)."""
    surface = np.asarray(surface, dtype=float)
    h, w = surface.shape
    kwargs = {
        "name": name,
        "scale": (step_nm, step_nm),
        "translate": (-(h // 2) * step_nm, -(w // 2) * step_nm),
        "colormap": "viridis",
        "units": ("nm", "nm"),
    }
    return (surface - surface.max(), kwargs, "image")
