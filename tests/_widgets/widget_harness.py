"""Driving the widgets as a user does: open a file, set a control, press a button, wait for the worker."""

from __future__ import annotations

PLUGIN = "napari-smlm-drift"
#: Longest a GUI test waits for a run (ms); runs here take well under a second to a few seconds.
WAIT_MS = 90_000


def open_file(viewer, path):
    return viewer.open(str(path), plugin=PLUGIN)


def add_table(viewer, locs, name, **metadata):
    """Add a table as the reader does (render + Points), with extra metadata (e.g. the truth)."""
    from smlm_drift._napari.layers import table_layer_data

    return [getattr(viewer, f"add_{kind}")(data, **kwargs)
            for data, kwargs, kind in table_layer_data(locs, name=name, metadata=metadata or None)]


def drift_widget(viewer, qtbot):
    from smlm_drift._widgets.drift_widget import DriftCorrectionWidget

    widget = DriftCorrectionWidget(viewer)
    qtbot.addWidget(widget.native)
    return widget


def wait_idle(qtbot, widget, timeout=WAIT_MS):
    """Wait until the widget's worker threads have all ended (a cancelled one included)."""
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=timeout)


def press(button):
    """Press a magicgui PushButton as a user does (a Qt click)."""
    button.native.click()


def run_estimate(qtbot, widget, method=None, **options):
    if method is not None:
        widget.method.value = method
    for name, value in options.items():
        widget.set_option(name, value)
    press(widget.estimate_button)
    wait_idle(qtbot, widget)
    assert widget.correction is not None, widget.status.value
    return widget.correction


def shown(widget):
    """Whether a control is shown (not hidden) in its widget; the viewer's window itself is not on screen."""
    return not widget.native.isHidden()
