"""The Drift correction dock scrolls: with the drift-trace dock open below it (as after every estimate) and
the method with the most options, each row keeps its height, the status shows every line of a long warning
(the last ones hold its fix), nothing is cut at the side, and a laptop's window is not made taller than its
screen (UX review: rows squeezed until unreadable, status 93 px tall for 122 px of text, window 1045 px tall
on a 768 px screen)."""

from widget_harness import open_file

#: A laptop screen's window (px).
LAPTOP = (1366, 768)
#: A warning as long as the review's (its fix at the end).
LONG_WARNING = (
    "Bayesian shift smoother (SMSS-Bayes): 1.04 s; std 3.29 nm; 1 warning: the drift covers frames 0..1,999 of "
    "the localizations' frames 0..2,499 (numbering of the localization file, first frame = 0): 1,204 of 5,006 "
    "localizations in 500 frames lie outside; the drift is extrapolated there (hold) - estimate the drift on "
    "the whole acquisition, or correct only the frames it covers (Bin length 1 frames, Grid pixel 6.70 nm)"
)


def _dock(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer(show=True)
    window = viewer.window._qt_window
    window.resize(*LAPTOP)
    open_file(viewer, sim_file["locs"])
    dock, widget = viewer.window.add_plugin_dock_widget("napari-smlm-drift", "Drift correction")
    widget.method.value = "smss-bayes"
    widget.trace.show()
    widget.set_status(LONG_WARNING, level="warning")
    _wait_for_layout(qtbot, widget)
    return window, dock, widget


def _wait_for_layout(qtbot, widget):
    """Until the queued layout passes have given every row a height and the content a width (a fixed 300 ms
    wait was too short on a loaded machine: a row still 0 px tall failed the height check in a CI rehearsal);
    a row laid out but squeezed still fails the checks below."""
    qtbot.wait(300)
    qtbot.waitUntil(lambda: widget.content.width() > 0
                    and all(control.row.native.height() > 0 for control in widget.panel.controls.values()),
                    timeout=10_000)


def test_rows_and_the_status_keep_their_height_with_the_trace_dock_open(make_napari_viewer, qtbot, sim_file):
    window, dock, widget = _dock(make_napari_viewer, qtbot, sim_file)
    assert widget.trace.is_docked and dock.widget() is widget.native  # napari docked the scroll area
    assert len(widget.panel.controls) >= 8
    for name, control in widget.panel.controls.items():
        row = control.row.native
        assert row.height() >= max(row.sizeHint().height(), row.minimumSizeHint().height()), name
        for part in (control.control, control.auto):
            if part is not None:  # the control itself, not only its row: an auto box capped the spin box
                native = part.native
                assert native.height() >= max(native.sizeHint().height(), native.minimumSizeHint().height()), name
    status = widget.status.native
    lines = status.heightForWidth(status.width()) / status.fontMetrics().lineSpacing()
    assert lines >= 3  # the test's warning is a long one at this width
    assert status.height() >= status.heightForWidth(status.width())
    assert window.height() <= LAPTOP[1]
    assert widget.native.verticalScrollBar().maximum() > 0  # it scrolls rather than squeezes


def test_nothing_is_cut_at_the_side(make_napari_viewer, qtbot, sim_file):
    window, dock, widget = _dock(make_napari_viewer, qtbot, sim_file)
    scroll = widget.native
    assert widget.content.width() <= scroll.viewport().width()
    assert widget.content.width() >= widget.content.minimumSizeHint().width()
    widget.method.value = "rcc"  # other rows, another width: the area follows
    _wait_for_layout(qtbot, widget)
    assert widget.content.width() <= scroll.viewport().width()
    assert widget.content.width() >= widget.content.minimumSizeHint().width()
