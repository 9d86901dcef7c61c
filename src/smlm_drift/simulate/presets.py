"""Named parameter sets for :func:`smlm_drift.simulate.simulate`.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

__all__ = ["PRESETS", "preset_parameters"]

PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        # The thesis's Fig. 5-2 benchmark: 10 microtubules, 100 x 100 px at 100 nm/px, 10,000 frames,
        # 10 localizations per frame, on-time 2 frames, sigma 10 nm, random-walk drift 4 nm per frame.
        "thesis": MappingProxyType(
            {
                "structure": "filaments",
                "n_filaments": 10,
                "site_spacing_nm": 5.0,
                "field_nm": 10_000.0,
                "pixel_size_nm": 100.0,
                "n_frames": 10_000,
                "locs_per_frame": 10.0,
                "on_time_frames": 2.0,
                "sigma_nm": 10.0,
                "drift": "random_walk",
                "drift_step_nm": 4.0,
            }
        ),
        # DNA-PAINT-like: nanoclusters revisited for a long acquisition, long on-times, smooth drift (~0.9 M locs).
        "dna-paint": MappingProxyType(
            {
                "structure": "clusters",
                "n_clusters": 300,
                "sites_per_cluster": 12,
                "cluster_radius_nm": 40.0,
                "field_nm": 20_000.0,
                "pixel_size_nm": 130.0,
                "n_frames": 30_000,
                "locs_per_frame": 30.0,
                "on_time_frames": 5.0,
                "sigma_nm": 6.0,
                "sigma_spread": 0.3,
                "drift": "smooth",
                "drift_max_nm": 300.0,
            }
        ),
        # STORM-like: dense filaments, short on-times, smooth drift.
        "storm": MappingProxyType(
            {
                "structure": "filaments",
                "n_filaments": 30,
                "site_spacing_nm": 4.0,
                "field_nm": 15_000.0,
                "pixel_size_nm": 100.0,
                "n_frames": 20_000,
                "locs_per_frame": 20.0,
                "on_time_frames": 1.5,
                "sigma_nm": 12.0,
                "sigma_spread": 0.3,
                "drift": "smooth",
                "drift_max_nm": 200.0,
            }
        ),
        # Astigmatic 3D STORM: filaments rising and falling through +-300 nm (z scatter about the surface
        # 10 nm: the tube's cross-section), z precision 2.5x the lateral one, smooth focus drift of up to
        # 150 nm next to 200 nm of lateral drift (~0.2 M locs).
        "storm-3d": MappingProxyType(
            {
                "structure": "filaments",
                "n_filaments": 30,
                "site_spacing_nm": 4.0,
                "field_nm": 15_000.0,
                "pixel_size_nm": 100.0,
                "n_frames": 10_000,
                "locs_per_frame": 20.0,
                "on_time_frames": 1.5,
                "sigma_nm": 12.0,
                "sigma_spread": 0.3,
                "drift": "smooth",
                "drift_max_nm": 200.0,
                "three_d": True,
                "z_range_nm": 600.0,
                "z_scatter_nm": 10.0,
                "sigma_z_nm": 30.0,
                "z_drift_max_nm": 150.0,
            }
        ),
        # 3D DNA-PAINT: nanoclusters (z spread +-20 nm about a surface through +-300 nm), long on-times,
        # z precision 2.5x the lateral one, smooth drift (300 nm lateral, 120 nm focus; ~0.25 M locs).
        "dna-paint-3d": MappingProxyType(
            {
                "structure": "clusters",
                "n_clusters": 200,
                "sites_per_cluster": 12,
                "cluster_radius_nm": 40.0,
                "field_nm": 15_000.0,
                "pixel_size_nm": 130.0,
                "n_frames": 10_000,
                "locs_per_frame": 25.0,
                "on_time_frames": 5.0,
                "sigma_nm": 6.0,
                "sigma_spread": 0.3,
                "drift": "smooth",
                "drift_max_nm": 300.0,
                "three_d": True,
                "z_range_nm": 600.0,
                "z_scatter_nm": 20.0,
                "sigma_z_nm": 15.0,
                "z_drift_max_nm": 120.0,
            }
        ),
    }
)


def preset_parameters(name: str, **overrides: Any) -> dict[str, Any]:
    """Parameters of preset `name`, with `overrides` applied."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return {**PRESETS[name], **overrides}
