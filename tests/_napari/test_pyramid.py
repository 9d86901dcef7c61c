"""The render pyramid: 2 x 2 block sums against plain loops, and what napari shows of a large sparse render."""

import numpy as np
import pytest

from smlm_drift._napari.layers import level_zero, render_contrast_limits, render_layer_data, render_levels
from smlm_drift._napari.pyramid import PYRAMID_ABOVE_SIDE_PX, sum_pyramid


def _block_sums_by_loops(image):
    ny, nx = image.shape[:2]
    out = np.zeros(((ny + 1) // 2, (nx + 1) // 2, *image.shape[2:]))
    for i in range(ny):
        for j in range(nx):
            out[i // 2, j // 2] += image[i, j]
    return out


def test_each_level_is_the_2x2_block_sums_of_the_one_before_odd_sides_padded():
    rng = np.random.default_rng(0)
    image = rng.poisson(2.0, (7, 5)).astype(np.float32)
    levels = sum_pyramid(image, top_side_px=1)
    assert levels[0] is image
    assert [level.shape for level in levels] == [(7, 5), (4, 3), (2, 2), (1, 1)]
    for finer, coarser in zip(levels, levels[1:]):
        np.testing.assert_allclose(coarser, _block_sums_by_loops(finer))
    rgb = rng.uniform(0, 1, (5, 6, 3))
    np.testing.assert_allclose(sum_pyramid(rgb, top_side_px=3)[1], _block_sums_by_loops(rgb))


@pytest.mark.parametrize("shape", [(1025, 998), (2049, 3), (300, 301, 3)])
def test_every_level_keeps_every_count_down_to_the_top_side(shape):
    image = np.random.default_rng(1).poisson(0.05, shape).astype(np.int64)  # integers: exact sums
    levels = sum_pyramid(image, top_side_px=128)
    assert max(levels[-1].shape[:2]) <= 128 < max(levels[-2].shape[:2])
    for level in levels:
        assert level.sum() == image.sum()


def test_an_image_that_fits_is_its_own_single_level():
    image = np.ones((64, 64), np.float32)
    assert sum_pyramid(image, top_side_px=64) == [image]


@pytest.mark.parametrize(("image", "top", "match"), [(np.ones(5), 4, r"shape \(n_y, n_x\).*got \(5,\)"),
                                                    (np.ones((4, 4)), 0, "top_side_px must be >= 1, got 0")])
def test_bad_input_is_refused_with_what_was_received(image, top, match):
    with pytest.raises(ValueError, match=match):
        sum_pyramid(image, top_side_px=top)


def test_a_small_render_stays_a_plain_array():
    image = np.ones((PYRAMID_ABOVE_SIDE_PX, 10), np.float32)
    assert render_levels(image, rgb=False) is image


def test_a_sparse_render_sums_and_a_dense_one_averages_so_its_limits_suit_every_level():
    rng = np.random.default_rng(2)
    sparse = np.zeros((2100, 2100), np.float32)
    sparse[rng.integers(0, 2100, 30), rng.integers(0, 2100, 30)] = 5.0
    levels = render_levels(sparse, rgb=False)
    assert levels[0] is sparse and len(levels) == 4
    np.testing.assert_array_equal(levels[0], sparse)
    for level, sums in zip(levels[1:], sum_pyramid(sparse)[1:]):
        padded = np.pad(sums, 1)  # each texel the largest of the 3 x 3 around it
        widened = np.max([padded[i:i + sums.shape[0], j:j + sums.shape[1]] for i in range(3) for j in range(3)],
                         axis=0)
        np.testing.assert_array_equal(level, widened)  # each spot at least as bright as at level 0
    dense = rng.poisson(3.0, (2100, 2100)).astype(np.float32)
    levels = render_levels(dense, rgb=False)
    high = render_contrast_limits(dense)[1]
    for k, (level, sums) in enumerate(zip(levels, sum_pyramid(dense))):
        np.testing.assert_allclose(level, sums / 4**k, rtol=1e-6)
        assert np.percentile(level, 50) < high  # the same limits do not saturate the overview


def test_a_sparse_rgb_render_keeps_its_hue_within_0_1():
    image = np.zeros((1500, 1500, 3), np.float32)
    image[100:102, 200:202] = (0.8, 0.4, 0.0)  # one orange spot
    levels = render_levels(image, rgb=True)
    assert len(levels) == 3 and all(level.max() <= 1.0 for level in levels)
    spot = levels[2][25, 50]  # and its 3 x 3 neighbours
    np.testing.assert_array_equal(levels[2][24:27, 49:52], np.broadcast_to(spot, (3, 3, 3)))
    assert spot[0] == pytest.approx(1.0) and spot[1] == pytest.approx(0.5) and spot[2] == 0.0


def test_level_zero_reads_the_full_resolution():
    image = np.arange(12.0).reshape(3, 4)
    assert level_zero(image) is not None and np.array_equal(level_zero(image), image)
    assert np.array_equal(level_zero([image, image[::2, ::2]]), image)


#: The window of the screen test (px): napari's default on a 1920 x 1080 screen, a canvas of about 1100 x 950.
WINDOW = (1400, 1000)


def _brightness_at(viewer, camera, yx_nm):
    """The screen's brightness (sum of R, G, B) at each of `yx_nm` (world positions), the brightest within 2 px
    (a pixel of rounding either way), over that of the colormap's top."""
    shot = viewer.screenshot(canvas_only=True, flash=False)[..., :3].astype(float).sum(axis=-1)
    rows, cols = ((yx_nm - np.asarray(camera.center)[-2:]) * camera.zoom + np.array(shot.shape) / 2).T
    near = [shot[max(int(r) - 2, 0):int(r) + 3, max(int(c) - 2, 0):int(c) + 3] for r, c in zip(rows, cols)]
    return np.array([patch.max() if patch.size else 0.0 for patch in near]) / shot.max()


def test_a_large_sparse_render_shows_every_molecule_at_the_overview(make_napari_viewer, qtbot):
    """100 single molecules (one localization each, one isolated pixel of the render) over 39 um at 10 nm a
    pixel: a 3900 px render.  napari showed it single-scale by one texel in 16 at fit to view, so most
    molecules were not shown at all, others by zoom; as a pyramid it shows the level of the zoom, with every
    molecule's count in it, three texels wide (that level is shown shrunk up to 2 times)."""
    from smlm_drift import LocalizationTable

    rng = np.random.default_rng(4)
    centres = (np.arange(10) + 0.5) * 4096
    xy = np.stack(np.meshgrid(centres, centres), axis=-1).reshape(-1, 2) + rng.uniform(-1000, 1000, (100, 2))
    locs = LocalizationTable.from_arrays(frame=np.arange(100), x_nm=xy[:, 0], y_nm=xy[:, 1],
                                         uncertainty_nm=np.full(100, 10.0))
    data, kwargs, _ = render_layer_data(locs, pixel_nm=10.0, blur_nm=0.0)
    full = level_zero(data)
    assert max(full.shape) > 3 * PYRAMID_ABOVE_SIDE_PX
    viewer = make_napari_viewer(show=True)
    viewer.window._qt_window.resize(*WINDOW)
    layer = viewer.add_image(data, **kwargs)
    assert layer.multiscale
    viewer.reset_view()
    qtbot.wait(200)
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera
    overview = camera.zoom
    for zoom in (1.0, 0.9):  # napari's fit to view, and a little further out
        camera.zoom = overview * zoom
        qtbot.wait(200)
        brightness = _brightness_at(viewer, camera, xy[:, ::-1])
        assert np.all(brightness >= 0.5), f"at {zoom:g}x the fit-to-view zoom: {np.sort(brightness)[:5]}"
        assert layer.data_level > 0  # a coarser level than the full resolution, with every count in it
    # the displayed level has the brightest molecule's count, not a texel beside it
    iy, ix = np.unravel_index(np.argmax(full), full.shape)
    factor = 2**layer.data_level
    shown_level = np.asarray(layer.data[layer.data_level])
    assert shown_level[iy // factor, ix // factor] >= full[iy, ix]
