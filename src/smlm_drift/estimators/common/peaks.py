"""Sub-pixel position of a sampled peak: the vertex of the parabola through the maximum and its neighbours."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["parabola_vertex", "gaussian_vertex"]


def parabola_vertex(a: npt.ArrayLike, b: npt.ArrayLike, c: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Vertex of the parabola through ``(-1, a), (0, b), (1, c)``: ``(offset, curvature)``.

    ``offset`` is in samples from the middle point, in ``[-0.5, 0.5]`` (a maximum of samples lies within
    half a sample of the middle one), and 0 where the parabola has no maximum (``curvature >= 0``) or
    the inputs are not finite; ``curvature = a - 2 b + c`` (negative at a maximum: for the log of a
    Gaussian of standard deviation ``s`` samples it is ``-1 / s^2``).  Element-wise on arrays.
    """
    a, b, c = (np.asarray(v) for v in (a, b, c))
    curvature = a - 2 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(curvature < 0, 0.5 * (a - c) / curvature, 0.0)
    return np.clip(np.nan_to_num(offset), -0.5, 0.5), curvature


def gaussian_vertex(a: npt.ArrayLike, b: npt.ArrayLike, c: npt.ArrayLike) -> np.ndarray:
    """Sub-sample offset of a peak through ``(-1, a), (0, b), (1, c)``: the parabola through the logs
    (exact for a sampled Gaussian) where all three are positive, through the values themselves otherwise;
    in ``[-0.5, 0.5]``."""
    a, b, c = (np.asarray(v) for v in (a, b, c))
    positive = (a > 0) & (b > 0) & (c > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        la, lb, lc = (np.where(positive, np.log(np.where(positive, v, 1.0)), v) for v in (a, b, c))
    return parabola_vertex(la, lb, lc)[0]
