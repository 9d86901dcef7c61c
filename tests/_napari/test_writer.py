"""The writers of File > Save Selected Layers: the table behind a render is written too (a file of more than
``POINTS_LIMIT`` localizations, and its correction, open as a render only); an image of no table is refused
in words."""

from __future__ import annotations

import numpy as np
import pytest

from smlm_drift import read_localizations
from smlm_drift._napari import layers as layers_module
from smlm_drift.simulate import simulate

PLUGIN = "napari-smlm-drift"


@pytest.fixture
def big_file(tmp_path, monkeypatch):
    """A simulation file that opens as a render only, as the files above the Points limit do."""
    sim = simulate(n_frames=300, locs_per_frame=5, drift="smooth", drift_max_nm=50, n_filaments=4,
                   field_nm=3000, rng=3)
    monkeypatch.setattr(layers_module, "POINTS_LIMIT", 100)
    return sim.write(tmp_path / "big")["locs"]


@pytest.mark.parametrize("suffix", [".csv", ".hdf5"])
def test_the_localizations_of_a_render_are_saved(make_napari_viewer, big_file, tmp_path, suffix):
    viewer = make_napari_viewer()
    layers = viewer.open(big_file, plugin=PLUGIN)
    assert [layer.name for layer in viewer.layers] == ["big_locs render"]  # no Points layer
    render = layers[0]
    render.metadata["pixel_size_nm"] = 100.0  # Picasso stores pixels: the ThunderSTORM source has no size
    viewer.layers.selection = {render}
    out = tmp_path / f"saved{suffix}"
    assert viewer.layers.save(str(out), selected=True, plugin=PLUGIN)
    back, original = read_localizations(out), read_localizations(big_file)
    assert len(back) == len(original)
    np.testing.assert_array_equal(back.frame, original.frame)
    np.testing.assert_allclose(back.x_nm, original.x_nm, atol=1e-3)
    np.testing.assert_array_equal(back.columns["site"], original.columns["site"])


def test_an_image_of_no_localizations_is_refused_in_words(make_napari_viewer, tmp_path):
    viewer = make_napari_viewer()
    image = viewer.add_image(np.zeros((3, 2)), name="camera frame")
    viewer.layers.selection = {image}
    out = tmp_path / "frame.csv"
    with pytest.raises(RuntimeError, match="'camera frame' is not a render of localizations"):
        viewer.layers.save(str(out), selected=True, plugin=PLUGIN)
    assert not out.exists()
