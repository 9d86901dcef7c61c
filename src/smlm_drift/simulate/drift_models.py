"""Ground-truth drift traces: random walk (thesis), smooth thermal-like, step, linear.

Each returns an array of shape (n_frames, n_axes) in nm with ``d[0] = 0``.


References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np

__all__ = ["random_walk_drift", "smooth_drift", "step_drift", "linear_drift", "DRIFT_MODELS"]

DRIFT_MODELS = ("random_walk", "smooth", "step", "linear", "none")


def random_walk_drift(*, n_frames: int, n_axes: int, step_nm: float, rng: np.random.Generator) -> np.ndarray:
    """The thesis's model: relative drift per frame ~ N(0, step_nm) per axis, summed."""
    if step_nm < 0:
        raise ValueError(f"drift_step_nm must be >= 0, got {step_nm}")
    steps = rng.normal(0, step_nm, (n_frames, n_axes))
    steps[0] = 0
    return np.cumsum(steps, axis=0)


def smooth_drift(*, n_frames: int, n_axes: int, max_nm: float, rng: np.random.Generator) -> np.ndarray:
    """Thermal-like drift: a monotone-ish trend plus two slow oscillations per axis.

    Scaled so that the largest excursion from frame 0 over all axes is `max_nm`.
    """
    if max_nm < 0:
        raise ValueError(f"drift_max_nm must be >= 0, got {max_nm}")
    t = np.linspace(0, 1, n_frames)[:, None]
    direction = rng.normal(size=(1, n_axes))
    trend = direction * (1 - np.exp(-t * rng.uniform(1.5, 4.0, (1, n_axes)))) / 0.8
    osc = np.zeros((n_frames, n_axes))
    for _ in range(2):
        periods = rng.uniform(0.15, 0.8, (1, n_axes))
        amp = rng.uniform(0.05, 0.25, (1, n_axes))
        osc += amp * np.sin(2 * np.pi * t / periods + rng.uniform(0, 2 * np.pi, (1, n_axes)))
    d = trend + osc
    d -= d[0]
    peak = np.max(np.abs(d))
    return d * (max_nm / peak) if peak > 0 else d


def step_drift(
    *, n_frames: int, n_axes: int, max_nm: float, step_nm: float, step_frame: int | None, rng: np.random.Generator
) -> np.ndarray:
    """Smooth drift plus a sudden jump of `step_nm` (x; y gets half) at `step_frame` (default the middle)."""
    d = smooth_drift(n_frames=n_frames, n_axes=n_axes, max_nm=max_nm, rng=rng)
    k = n_frames // 2 if step_frame is None else int(step_frame)
    if not 0 < k < n_frames:
        raise ValueError(f"step_frame must be within 1..{n_frames - 1}, got {step_frame}")
    jump = np.zeros(n_axes)
    jump[0] = step_nm
    if n_axes > 1:
        jump[1] = -0.5 * step_nm
    d[k:] += jump
    return d


def linear_drift(*, n_frames: int, n_axes: int, velocity_nm_per_frame: tuple[float, ...]) -> np.ndarray:
    """Constant velocity (nm per frame per axis; missing axes 0)."""
    v = np.zeros(n_axes)
    given = np.asarray(velocity_nm_per_frame, dtype=float)[:n_axes]
    v[: len(given)] = given
    return np.arange(n_frames)[:, None] * v[None, :]
