"""Colour by z: two clusters at the two ends of the z range render in the two end colours of the colormap."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift._napari.zcolour import Z_COLORMAP, z_colour_render, z_colours, z_limits_nm


def test_clusters_take_the_colour_of_their_z():
    from napari.utils.colormaps import ensure_colormap

    n = 200
    x = np.r_[np.full(n, 100.0), np.full(n, 900.0)]
    z = np.r_[np.full(n, -400.0), np.full(n, 400.0)]
    locs = LocalizationTable.from_arrays(frame=np.zeros(2 * n, int), x_nm=x, y_nm=np.full(2 * n, 500.0), z_nm=z)
    image, origin, limits = z_colour_render(locs, pixel_nm=50.0, blur_nm=0.0)
    assert limits == (-400.0, 400.0) and image.shape[-1] == 3 and image.max() <= 1.0
    ends = ensure_colormap(Z_COLORMAP).map(np.array([0.0, 1.0]))[:, :3]
    row = int((500.0 - origin[0]) // 50)
    left, right = image[row, int((100.0 - origin[1]) // 50)], image[row, int((900.0 - origin[1]) // 50)]
    np.testing.assert_allclose(left / left.max(), ends[0] / ends[0].max(), atol=1e-5)
    np.testing.assert_allclose(right / right.max(), ends[1] / ends[1].max(), atol=1e-5)
    assert image[row, int((500.0 - origin[1]) // 50)].sum() == 0.0  # nothing between them


def test_z_colours_clip_outside_the_limits_and_2d_tables_are_refused():
    colours = z_colours(np.array([-1e4, 1e4]), (0.0, 1.0))
    np.testing.assert_allclose(colours, z_colours(np.array([0.0, 1.0]), (0.0, 1.0)))
    flat = LocalizationTable.from_arrays(frame=[0], x_nm=[0.0], y_nm=[0.0])
    with pytest.raises(ValueError, match="needs a table with z"):
        z_limits_nm(flat)
