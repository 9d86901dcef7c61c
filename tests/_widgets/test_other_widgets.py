"""Simulate and Compare-methods widgets in a real viewer."""

import numpy as np

from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift._widgets.compare_widget import CompareMethodsWidget
from smlm_drift._widgets.simulate_widget import SimulateWidget


def test_simulate_widget_adds_layers_with_truth(make_napari_viewer):
    viewer = make_napari_viewer()
    widget = SimulateWidget(viewer)
    widget.preset.value = "storm"
    assert widget.n_frames.value == 20_000  # the preset's values are loaded
    widget.n_frames.value = 800
    layers = widget.run()
    assert [l._type_string for l in layers] == ["image", "points"]
    truth = layers[1].metadata[TRUTH_KEY]
    assert truth.n_frames == 800


def test_compare_widget_table_and_traces(make_napari_viewer, qtbot, small_sim):
    from smlm_drift._napari.layers import points_layer_data

    viewer = make_napari_viewer()
    data, kwargs, _ = points_layer_data(small_sim.locs, name="sim")
    kwargs["metadata"][TRUTH_KEY] = small_sim.truth.drift
    viewer.add_points(data, **kwargs)
    widget = CompareMethodsWidget(viewer)
    qtbot.addWidget(widget)
    for m, box in widget.checks.items():
        box.setChecked(m in ("dcc", "rcc"))
    widget.compare()
    qtbot.waitUntil(lambda: len(widget.results) == 2, timeout=60_000)
    assert widget.table.rowCount() == 2
    rmse = [float(widget.table.item(r, 2).text()) for r in range(2)]
    assert all(np.isfinite(rmse)) and max(rmse) < 10.0
    assert len(widget.plot.series) == 2
