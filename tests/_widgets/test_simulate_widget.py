"""The Simulate widget adds a simulation with its truth."""

from napari.layers import Image, Points

from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift._widgets.simulate_widget import SimulateWidget


def test_simulate_widget_adds_layers_with_truth(make_napari_viewer):
    viewer = make_napari_viewer()
    widget = SimulateWidget(viewer)
    widget.preset.value = "storm"
    assert widget.n_frames.value == 20_000  # the preset's values are loaded
    widget.n_frames.value = 800
    layers = widget.run()
    assert isinstance(layers[0], Image) and isinstance(layers[1], Points)
    assert layers[1].metadata[TRUTH_KEY].n_frames == 800
