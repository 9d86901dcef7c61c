"""Driving the widgets as a user does: open a file, set a control, press a button, answer a dialog, wait for
the worker."""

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


class Dialogs:
    """Stands in for the modal dialogs: records what they were asked, answers as the test says (`save`: the path
    chosen, or a function of the suggested one; `open_`: the file chosen; `pixel`: the pixel size, None for
    Cancel; `yes`: the answer to a yes/no question)."""

    def __init__(self, monkeypatch, *, save=None, open_=None, pixel=None, yes=None):
        from qtpy.QtWidgets import QFileDialog, QInputDialog, QMessageBox

        self.asked: dict[str, tuple] = {}

        def get_save(parent, title, start, filters, initial=""):
            self.asked["save"] = (title, start, filters, initial)
            return (save(start) if callable(save) else save or "", initial)

        def get_open(parent, title, folder, filters):
            self.asked["open"] = (title, folder, filters)
            return (open_ or "", "")

        def get_double(parent, title, text, value, low, high, decimals):
            self.asked["pixel"] = (title, text, value)
            return (pixel, True) if pixel is not None else (value, False)

        def question(parent, title, text, buttons, default):
            self.asked["question"] = (title, text, default)
            if yes is None:
                raise AssertionError(f"unexpected question {title!r}: {text}")
            return QMessageBox.StandardButton.Yes if yes else QMessageBox.StandardButton.No

        monkeypatch.setattr(QFileDialog, "getSaveFileName", staticmethod(get_save))
        monkeypatch.setattr(QFileDialog, "getOpenFileName", staticmethod(get_open))
        monkeypatch.setattr(QInputDialog, "getDouble", staticmethod(get_double))
        monkeypatch.setattr(QMessageBox, "question", staticmethod(question))
