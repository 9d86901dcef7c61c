"""The Compare methods dock scrolls: its rows (methods, options, buttons, table, status, plot) need more height
than a 1920 x 1080 window gives a dock, so a plain container made the window taller than the screen (1098 px
here, 1147 px with two methods' results on the thesis sample) and the plot's lower part was cut off; in a
scroll area every control is reached by scrolling and the window stays within the screen (UX review)."""

from qtpy.QtWidgets import QScrollArea
from widget_harness import open_file

#: A full HD screen's window (px).
FULL_HD = (1920, 1080)


def test_every_control_can_be_scrolled_into_view(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer(show=True)
    window = viewer.window._qt_window
    window.resize(*FULL_HD)
    open_file(viewer, sim_file["locs"])
    dock, widget = viewer.window.add_plugin_dock_widget("napari-smlm-drift", "Compare drift methods")
    qtbot.wait(300)  # the queued layout passes
    scroll = dock.widget()
    assert isinstance(scroll, QScrollArea) and scroll is widget.native  # napari docked the scroll area
    assert window.height() <= FULL_HD[1]
    viewport = scroll.viewport()
    assert scroll.widget().height() > viewport.height()  # the rows keep their height: they scroll
    assert scroll.verticalScrollBar().maximum() > 0
    last = [widget.compare_button, widget.table, widget.status]
    for control in [*(w.native for w in widget), *(w.native for w in last), widget.plot]:
        scroll.ensureWidgetVisible(control, 0, 0)
        qtbot.wait(10)
        top_left = control.mapTo(viewport, control.rect().topLeft())
        bottom_right = control.mapTo(viewport, control.rect().bottomRight())
        shown = viewport.rect()
        # wholly in view when it fits the viewport; a taller one at least from its top
        assert shown.contains(top_left) and (shown.contains(bottom_right) or control.height() > shown.height()), \
            control
