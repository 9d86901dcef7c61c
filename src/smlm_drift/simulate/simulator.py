"""``simulate``: localization tables with known drift.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.z_precision import Z_UNCERTAINTY_COLUMN
from smlm_drift.simulate import drift_models, structures
from smlm_drift.simulate.blinking import blink
from smlm_drift.simulate.presets import preset_parameters
from smlm_drift.simulate.truth import SimulationTruth
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:  # pandas loads when a data frame is made
    import pandas as pd

__all__ = ["Simulation", "simulate", "simulate_preset", "simulation_paths"]

Structure = Literal["filaments", "clusters", "origami", "image"]
DriftModel = Literal["random_walk", "smooth", "step", "linear", "none"]


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated acquisition: the localizations and the truth behind them."""

    locs: LocalizationTable
    truth: SimulationTruth

    def table_with_truth(self) -> LocalizationTable:
        """The localizations with the truth as extra columns ``site`` and ``event``."""
        locs = self.locs
        extra = {name: locs.columns[name] for name in locs.extra_columns}
        extra.update({"site": self.truth.site, "event": self.truth.event})
        return LocalizationTable.from_arrays(
            frame=locs.frame,
            x_nm=locs.x_nm,
            y_nm=locs.y_nm,
            z_nm=locs.z_nm,
            uncertainty_nm=locs.uncertainty_nm,
            extra=extra,
            pixel_size_nm=locs.pixel_size_nm,
            n_frames=locs.n_frames,
            metadata=dict(locs.metadata),
        )

    def write(self, prefix: str | os.PathLike, *, overwrite: bool = False) -> dict[str, str]:
        """Write ``PREFIX_locs.csv`` (ThunderSTORM, frames from 1, with ``site``/``event`` columns),
        ``PREFIX_drift.csv`` (true drift, same frame numbering) and ``PREFIX_sites.csv``.

        Returns the paths written, by kind.
        """
        import pandas as pd

        from smlm_drift.io import write_localizations
        from smlm_drift.io._atomic import atomic_path

        paths = simulation_paths(prefix)
        if not overwrite:
            existing = [p for p in paths.values() if os.path.exists(p)]
            if existing:
                raise FileExistsError(f"{existing[0]!r} exists; choose another prefix or pass overwrite=True (--overwrite)")
        write_localizations(self.table_with_truth(), paths["locs"], format="thunderstorm")
        self.truth.drift.to_csv(paths["drift"], frame_origin=1, overwrite=overwrite)
        sites = self.truth.sites_nm
        names = ["x_nm", "y_nm", "z_nm"][: sites.shape[1]]
        with atomic_path(paths["sites"]) as tmp:
            pd.DataFrame(sites, columns=names).rename_axis("site").to_csv(tmp)
        return paths


def simulation_paths(prefix: str | os.PathLike) -> dict[str, str]:
    """The files :meth:`Simulation.write` writes for `prefix`, by kind."""
    prefix = os.fspath(prefix)
    return {"locs": f"{prefix}_locs.csv", "drift": f"{prefix}_drift.csv", "sites": f"{prefix}_sites.csv"}


def _make_sites(
    structure: Structure, *, rng: np.random.Generator, field_nm: float, n_filaments: int, site_spacing_nm: float,
    n_clusters: int, sites_per_cluster: int, cluster_radius_nm: float, n_origami: int, origami_spacing_nm: float,
    image: npt.ArrayLike | None, image_pixel_nm: float, sites_per_pixel: float,
) -> np.ndarray:
    if structure == "filaments":
        return structures.filament_sites(n_filaments=n_filaments, field_nm=field_nm, spacing_nm=site_spacing_nm, rng=rng)
    if structure == "clusters":
        return structures.cluster_sites(n_clusters=n_clusters, sites_per_cluster=sites_per_cluster,
                                        cluster_radius_nm=cluster_radius_nm, field_nm=field_nm, rng=rng)
    if structure == "origami":
        return structures.origami_sites(n_origami=n_origami, spacing_nm=origami_spacing_nm, field_nm=field_nm, rng=rng)
    if structure == "image":
        if image is None:
            raise ValueError("structure='image' needs image=<2D mask array>")
        return structures.image_sites(image, pixel_nm=image_pixel_nm, sites_per_pixel=sites_per_pixel, rng=rng)
    raise ValueError(f"structure must be one of filaments, clusters, origami, image; got {structure!r}")


def _make_drift(
    model: DriftModel, *, n_frames: int, n_axes: int, rng: np.random.Generator, drift_step_nm: float,
    drift_max_nm: float, step_nm: float, step_frame: int | None, velocity_nm_per_frame: tuple[float, ...],
) -> np.ndarray:
    if model == "random_walk":
        return drift_models.random_walk_drift(n_frames=n_frames, n_axes=n_axes, step_nm=drift_step_nm, rng=rng)
    if model == "smooth":
        return drift_models.smooth_drift(n_frames=n_frames, n_axes=n_axes, max_nm=drift_max_nm, rng=rng)
    if model == "step":
        return drift_models.step_drift(n_frames=n_frames, n_axes=n_axes, max_nm=drift_max_nm, step_nm=step_nm,
                                       step_frame=step_frame, rng=rng)
    if model == "linear":
        return drift_models.linear_drift(n_frames=n_frames, n_axes=n_axes, velocity_nm_per_frame=velocity_nm_per_frame)
    if model == "none":
        return np.zeros((n_frames, n_axes))
    raise ValueError(f"drift must be one of {drift_models.DRIFT_MODELS}; got {model!r}")


def simulate(
    *,
    structure: Structure = "filaments",
    n_frames: int = 10_000,
    field_nm: float = 10_000.0,
    locs_per_frame: float = 10.0,
    on_time_frames: float = 2.0,
    sigma_nm: float = 10.0,
    sigma_spread: float = 0.0,
    drift: DriftModel = "random_walk",
    drift_step_nm: float = 4.0,
    drift_max_nm: float = 300.0,
    step_nm: float = 100.0,
    step_frame: int | None = None,
    velocity_nm_per_frame: tuple[float, ...] = (0.02, -0.01, 0.0),
    three_d: bool = False,
    z_range_nm: float = 600.0,
    sigma_z_nm: float | None = None,
    z_drift_max_nm: float = 50.0,
    z_jitter_step_nm: float = 0.0,
    z_scatter_nm: float | None = None,
    n_filaments: int = 10,
    site_spacing_nm: float = 5.0,
    n_clusters: int = 200,
    sites_per_cluster: int = 12,
    cluster_radius_nm: float = 30.0,
    n_origami: int = 100,
    origami_spacing_nm: float = 20.0,
    image: npt.ArrayLike | None = None,
    image_pixel_nm: float = 10.0,
    sites_per_pixel: float = 1.0,
    pixel_size_nm: float = 100.0,
    rng: np.random.Generator | int | None = None,
) -> Simulation:
    """Simulate an SMLM acquisition with known drift (the thesis's §5-1).

    Parameters
    ----------
    structure : {"filaments", "clusters", "origami", "image"}
        Layout of the binding sites: microtubule-like splines (`n_filaments`,
        sites every `site_spacing_nm`), nanoclusters (`n_clusters` of
        `sites_per_cluster` within `cluster_radius_nm`), origami grids
        (`n_origami` 3x4 grids at `origami_spacing_nm`), or sites sampled from a
        mask `image` with pixels of `image_pixel_nm` (`sites_per_pixel`).
    n_frames : int
        Number of frames.
    field_nm : float
        Side of the square field of view (nm).
    locs_per_frame : float
        Mean number of localizations per frame.
    on_time_frames : float
        Mean on-time (frames) of a binding event; ≥ 1.  STORM ~1-2, DNA-PAINT ~5+.
    sigma_nm : float
        Mean lateral localization error (std per axis, nm).
    sigma_spread : float
        Relative spread (log-normal std) of the per-localization error; 0 = all equal.
    drift : {"random_walk", "smooth", "step", "linear", "none"}
        Drift model: random walk with per-frame steps N(0, `drift_step_nm`);
        smooth thermal-like drift with maximum excursion `drift_max_nm`; smooth
        plus a jump of `step_nm` at `step_frame`; constant `velocity_nm_per_frame`.
    three_d : bool
        Give sites z positions within ±`z_range_nm`/2, axial error `sigma_z_nm`
        (default 2 × `sigma_nm`) and a smooth z drift of at most `z_drift_max_nm`.  The table then
        carries the axial precision of every localization as column ``uncertainty_z [nm]``.
    z_jitter_step_nm : float
        With `three_d`: a random walk with per-frame steps N(0, `z_jitter_step_nm`) added to the z drift
        (focus jitter, e.g. of a focus lock, on the slow focus drift); 0 = none.
    z_scatter_nm : float, optional
        Scatter of the sites about the smooth z surface (see :func:`~smlm_drift.simulate.structures.add_z`;
        default 0.15 × `z_range_nm`).
    pixel_size_nm : float
        Camera pixel size recorded in the table (positions are in nm).
    rng : Generator or seed, optional
        Source of randomness; the same seed gives the same data.

    Returns
    -------
    Simulation
        ``.locs`` (LocalizationTable, frames 0-based) and ``.truth``.
    """
    parameters = {k: v for k, v in locals().items() if k not in ("rng", "image")}
    rng = np.random.default_rng(rng)
    for name, value in {"n_frames": n_frames, "field_nm": field_nm, "sigma_nm": sigma_nm,
                        "pixel_size_nm": pixel_size_nm}.items():
        if not (value > 0):
            raise ValueError(f"{name} must be > 0, got {value}")
    if int(n_frames) != n_frames:
        raise ValueError(f"n_frames must be a whole number, got {n_frames}")
    if sigma_spread < 0:
        raise ValueError(f"sigma_spread must be >= 0, got {sigma_spread}")
    if not z_jitter_step_nm >= 0:
        raise ValueError(f"z_jitter_step_nm must be >= 0, got {z_jitter_step_nm}")
    n_frames = int(n_frames)
    sites = _make_sites(structure, rng=rng, field_nm=field_nm, n_filaments=n_filaments, site_spacing_nm=site_spacing_nm,
                        n_clusters=n_clusters, sites_per_cluster=sites_per_cluster, cluster_radius_nm=cluster_radius_nm,
                        n_origami=n_origami, origami_spacing_nm=origami_spacing_nm, image=image,
                        image_pixel_nm=image_pixel_nm, sites_per_pixel=sites_per_pixel)
    if three_d:
        sites = structures.add_z(sites, z_range_nm=z_range_nm, rng=rng, z_scatter_nm=z_scatter_nm)
    n_axes = sites.shape[1]
    d = _make_drift(drift, n_frames=n_frames, n_axes=2, rng=rng, drift_step_nm=drift_step_nm, drift_max_nm=drift_max_nm,
                    step_nm=step_nm, step_frame=step_frame, velocity_nm_per_frame=velocity_nm_per_frame)
    if three_d:
        if drift == "linear":
            dz = drift_models.linear_drift(n_frames=n_frames, n_axes=3, velocity_nm_per_frame=velocity_nm_per_frame)[:, 2:]
        else:
            dz = drift_models.smooth_drift(n_frames=n_frames, n_axes=1, max_nm=z_drift_max_nm, rng=rng)
        if z_jitter_step_nm > 0:  # drawn only then: the data of every other setting stay as they were
            dz = dz + drift_models.random_walk_drift(n_frames=n_frames, n_axes=1, step_nm=z_jitter_step_nm, rng=rng)
        d = np.column_stack([d, dz])
    blinks = blink(n_sites=len(sites), n_frames=n_frames, locs_per_frame=locs_per_frame,
                   on_time_frames=on_time_frames, rng=rng)
    n = len(blinks.frame)
    if sigma_spread > 0:
        sigma = sigma_nm * np.exp(rng.normal(-0.5 * sigma_spread**2, sigma_spread, n))
    else:
        sigma = np.full(n, float(sigma_nm))
    noise = rng.standard_normal((n, n_axes))
    noise[:, :2] *= sigma[:, None]
    sigma_z = None
    if three_d:
        sigma_z = (2.0 * sigma_nm if sigma_z_nm is None else sigma_z_nm) * sigma / sigma_nm
        noise[:, 2] *= sigma_z
    observed = sites[blinks.site] + d[blinks.frame] + noise
    axes = ("x", "y", "z")[:n_axes]
    truth = SimulationTruth(
        drift=DriftResult(frames=np.arange(n_frames), drift_nm=d, axes=axes, method="truth", parameters=parameters),
        sites_nm=sites,
        site=blinks.site,
        event=blinks.event,
        parameters=parameters,
    )
    locs = LocalizationTable.from_arrays(
        frame=blinks.frame,
        x_nm=observed[:, 0],
        y_nm=observed[:, 1],
        z_nm=observed[:, 2] if three_d else None,
        uncertainty_nm=sigma,
        extra={Z_UNCERTAINTY_COLUMN: sigma_z} if sigma_z is not None else None,
        pixel_size_nm=pixel_size_nm,
        n_frames=n_frames,
        metadata={"simulation": parameters},
    )
    return Simulation(locs=locs, truth=truth)


def simulate_preset(name: str, *, rng: np.random.Generator | int | None = None, **overrides: Any) -> Simulation:
    """Simulate with a named preset (see ``PRESETS``), optionally overriding parameters."""
    return simulate(**preset_parameters(name, **overrides), rng=rng)
