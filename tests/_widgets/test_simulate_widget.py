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


def test_no_drift_is_no_drift_in_z_too(make_napari_viewer):
    """'drift: none' on a 3D preset: the truth has no z drift either (it had the preset's 150 nm)."""
    import numpy as np

    viewer = make_napari_viewer()
    widget = SimulateWidget(viewer)
    widget.preset.value = "storm-3d"
    widget.n_frames.value = 300
    widget.drift.value = "none"
    truth = widget.run()[1].metadata[TRUTH_KEY]
    assert "z" in truth.axes
    assert np.all(truth.drift_nm == 0.0)


def test_every_control_says_what_it_is(make_napari_viewer):
    viewer = make_napari_viewer()
    widget = SimulateWidget(viewer)
    controls = [widget.preset, widget.n_frames, widget.locs_per_frame, widget.on_time_frames, widget.sigma_nm,
                widget.drift, widget.seed]
    assert all(control.tooltip for control in controls)
    assert "(nm)" in widget.sigma_nm.tooltip and "frames" in widget.on_time_frames.tooltip
