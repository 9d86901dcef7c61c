"""The drift-trace dock: created on demand, re-created after the user closed it (from the widget's button and
from napari's Window menu), following napari's theme.  The traces live here, not in the dock, so closing the
dock loses nothing."""

from __future__ import annotations

from typing import Any

from smlm_drift._widgets.drift_plot import DriftPlot

__all__ = ["TraceDock", "WINDOW_MENU_TEXT"]

#: The entry this plugin adds to napari's Window menu.
WINDOW_MENU_TEXT = "Drift trace (SMLM drift correction)"


def _camera(viewer: Any) -> Any:
    scene = getattr(viewer, "scene", None)  # napari >= 0.9 (viewer.camera is deprecated there)
    return scene.camera if scene is not None and hasattr(scene, "camera") else viewer.camera


#: A view zoomed in by more than this factor over napari's home view (all the layers fitted) is the user's.
ZOOMED_IN_FACTOR = 1.1


def _shows_home(viewer: Any) -> bool:
    """Whether `viewer`'s camera shows about its home view (what napari's *reset view* fits: all the layers), not
    a region the user zoomed into (by more than ``ZOOMED_IN_FACTOR``: a run's corrected layers widen the home
    view a little); the camera is left as it was."""
    camera = _camera(viewer)
    center, zoom = tuple(camera.center), float(camera.zoom)
    viewer.reset_view()
    home_zoom = float(camera.zoom)
    camera.center, camera.zoom = center, zoom
    return zoom <= ZOOMED_IN_FACTOR * home_zoom


class TraceDock:
    """Owns the traces and a :class:`DriftPlot` shown in a bottom dock of `viewer`'s window."""

    def __init__(self, viewer: Any, *, title: str) -> None:
        self.viewer = viewer
        self.title = title
        self.series: list = []
        self.subject = ""
        self.plot: DriftPlot | None = None
        self.dock: Any = None
        self.menu_action: Any = None
        menu = getattr(getattr(viewer, "window", None), "window_menu", None)
        if menu is not None:
            self.menu_action = menu.addAction(WINDOW_MENU_TEXT)
            self.menu_action.triggered.connect(self.show)
        viewer.events.theme.connect(self._theme_changed)

    @property
    def is_docked(self) -> bool:
        """Whether the plot sits in a dock of the window (napari takes it out when the dock is closed)."""
        return self.plot is not None and self.plot.parent() is not None

    def plot_series(self, series: list, *, subject: str = "") -> None:
        """Draw `series` (current run first), of the data set `subject` (named in the title), and show the dock."""
        self.series = list(series)
        self.subject = subject
        self.show()

    def show(self, *_: Any) -> DriftPlot:
        """Show the dock with the traces, creating it again if it was closed."""
        if self.plot is None:
            self.plot = DriftPlot(theme=str(self.viewer.theme))
        window = getattr(self.viewer, "window", None)
        if window is not None and not self.is_docked:
            fitted = _shows_home(self.viewer)
            self.dock = window.add_dock_widget(self.plot, name=self.title, area="bottom")
            # the dock takes its height from the canvas: fit the data to the smaller canvas once Qt has laid
            # it out (measured on the tests' 5 um field: 4,396 of its 5,006 nm were left in view); a region the
            # user zoomed into is theirs, and stays (it jumped back to the whole field at the first run)
            if fitted:
                from qtpy.QtCore import QTimer

                QTimer.singleShot(0, self.viewer.reset_view)
        if self.dock is not None:
            self.dock.show()
            self.dock.raise_()
        self.plot.subject = self.subject
        self.plot.show_series(self.series)
        return self.plot

    def _theme_changed(self, *_: Any) -> None:
        if self.plot is not None:
            self.plot.set_theme(str(self.viewer.theme))

    def close(self) -> None:
        """Remove the Window-menu entry (the widget is going away)."""
        if self.menu_action is not None:
            menu = getattr(self.viewer.window, "window_menu", None)
            if menu is not None:
                menu.removeAction(self.menu_action)
            self.menu_action = None
