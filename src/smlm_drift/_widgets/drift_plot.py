"""A matplotlib dock that draws drift traces (x, y[, z] against frame), ±1 std bands and the truth."""

from __future__ import annotations

from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
from matplotlib.figure import Figure
from qtpy.QtWidgets import QVBoxLayout, QWidget

from smlm_drift._napari.results import DriftSeries

_COLOURS = {"x": "tab:blue", "y": "tab:orange", "z": "tab:green"}


class DriftPlot(QWidget):
    """Drift traces; :meth:`show_series` replaces what is drawn."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.figure = Figure(figsize=(5, 2.6), tight_layout=True)
        self.canvas = FigureCanvasQTAgg(self.figure)
        self.axes = self.figure.add_subplot(111)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.canvas)
        self.series: list[DriftSeries] = []
        self.setMinimumHeight(200)

    def show_series(self, series: list[DriftSeries]) -> None:
        self.series = list(series)
        ax = self.axes
        ax.clear()
        styles = ["-", "--", ":", "-."]
        for n, s in enumerate(self.series):
            for j, axis in enumerate(s.axes):
                colour = _COLOURS.get(axis)
                ax.plot(s.frames, s.drift_nm[:, j], styles[n % 4], color=colour, lw=1.2, label=f"{s.label} {axis}")
                if s.lower_nm is not None:
                    ax.fill_between(s.frames, s.lower_nm[:, j], s.upper_nm[:, j], color=colour, alpha=0.2, lw=0)
                if s.truth_nm is not None and n == 0:
                    ax.plot(s.frames, s.truth_nm[:, j], color="black", lw=0.8, alpha=0.7,
                            label="truth" if j == 0 else None)
        ax.set_xlabel("frame")
        ax.set_ylabel("drift (nm)")
        if self.series:
            ax.legend(fontsize=7, ncol=2, loc="best")
        self.canvas.draw_idle()
