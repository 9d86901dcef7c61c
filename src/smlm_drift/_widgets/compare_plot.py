"""The plot of a comparison of methods: x, y (and z) each on its own axes against frame, every method drawn
alike in a colour of its own, the truth (when known) dashed in the text colour, each method's RMSE against
the truth in its legend label; the legend sits outside the axes, on the right.

No method is privileged, and the y-range follows the traces and the truth: the ±1 std bands are left out
(several overlapping bands are unreadable, and one method's wide band, PLSS's ±223 nm on a sample, would
tint the whole plot); a method whose spread exceeds its own error estimate says so in the widget's warnings.
"""

from __future__ import annotations

import numpy as np
from qtpy.QtWidgets import QWidget

from smlm_drift._napari.results import DriftSeries
from smlm_drift._widgets.drift_plot import FigureWidget, plot_colours

__all__ = ["ComparePlot", "METHOD_COLOURS", "METHOD_STYLES", "method_style", "legend_label"]

#: One colour per compared method (matplotlib's tab10 without its grey, which reads as the truth); more
#: methods than colours continue with the next line style, so no two methods are drawn alike.
METHOD_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
                  "#17becf")
METHOD_STYLES = ("-", (0, (4, 1.5)), (0, (1, 1)), (0, (4, 1, 1, 1)))
#: Room above and below the traces, as a fraction of their range.
Y_MARGIN = 0.06


def method_style(n: int) -> tuple[str, object]:
    """Colour and line style of the `n`-th compared method (distinct for any `n`)."""
    return METHOD_COLOURS[n % len(METHOD_COLOURS)], METHOD_STYLES[(n // len(METHOD_COLOURS)) % len(METHOD_STYLES)]


def legend_label(s: DriftSeries) -> str:
    """``"RCC 13.30"``: the method and its RMSE against the truth in nm (the legend's title says so; with z
    ``"RCC 13.30, z 5.10"``); the method alone without a truth."""
    if s.rmse_nm is None:
        return s.label
    z = f", z {s.rmse_z_nm:.2f}" if s.rmse_z_nm is not None else ""
    return f"{s.label} {s.rmse_nm:.2f}{z}"


class ComparePlot(FigureWidget):
    """The traces of compared methods, drawn by :meth:`show_series` (one series per method, in run order)."""

    def __init__(self, parent: QWidget | None = None, *, theme: str = "dark") -> None:
        super().__init__(parent, theme=theme, figsize=(6, 3.4), min_height=250, tick_size=7)
        self.legend = None
        self.show_series([])

    def set_theme(self, theme: str) -> None:
        """Follow napari's theme (dark, light)."""
        self.colours = plot_colours(theme)
        self.show_series(self.series)

    def show_series(self, series: list[DriftSeries]) -> None:
        """Draw `series`, one per method, each in its own colour (:func:`method_style`)."""
        self.series = list(series)
        fig, c = self.figure, self.colours
        fig.clear()
        fig.set_facecolor(c["background"])
        axes = [a for a in ("x", "y", "z") if any(a in s.axes for s in self.series)] or ["x", "y"]
        panels = {}
        for k, axis in enumerate(axes):
            ax = fig.add_subplot(len(axes), 1, k + 1, sharex=panels.get(axes[0]))
            self._style(ax)
            ax.set_ylabel(f"{axis} (nm)", color=c["text"], fontsize=8)
            if k < len(axes) - 1:
                ax.tick_params(labelbottom=False)
            panels[axis] = ax
        panels[axes[-1]].set_xlabel("frame", color=c["text"], fontsize=8)
        handles, labels = [], []
        for n, s in enumerate(self.series):
            colour, style = method_style(n)
            line = self._draw(s, panels, colour=colour, style=style)
            if line is not None:
                handles.append(line)
                labels.append(legend_label(s))
        truth = self._draw_truth(panels)
        if truth is not None:
            handles.append(truth)
            labels.append("truth")
        self.legend = None
        if handles:
            title = "RMSE vs truth (nm)" if any(s.rmse_nm is not None for s in self.series) else None
            self.legend = fig.legend(handles, labels, loc="outside right upper", fontsize=7, title=title,
                                     title_fontsize=7, facecolor=c["background"], edgecolor=c["grid"],
                                     labelcolor=c["text"], handlelength=2.2, borderaxespad=0.2)
            if title:
                self.legend.get_title().set_color(c["text"])
        else:
            panels[axes[0]].text(0.5, 0.5, "Compare methods to see their traces here", ha="center", va="center",
                                 transform=panels[axes[0]].transAxes, color=c["text"], fontsize=8)
        for axis, ax in panels.items():
            self._fit_y(ax, axis)
        self.canvas.draw_idle()

    def _draw(self, s: DriftSeries, panels: dict, *, colour: str, style) -> object:
        """The traces of one method; its first line, for the legend."""
        first = None
        for axis, ax in panels.items():
            if axis not in s.axes:
                continue
            j = s.axes.index(axis)
            lost = axis in s.unmeasured
            (line,) = ax.plot(s.frames, s.drift_nm[:, j], color=colour, linestyle=style, lw=1.1,
                              alpha=0.35 if lost else 0.95)
            first = first or line
        return first

    def _draw_truth(self, panels: dict) -> object:
        """The truth once per axis (the first series that has it: every method is compared with the same
        truth, offset-matched to its own mean, so they differ by a constant at most)."""
        s = next((s for s in self.series if s.truth_nm is not None), None)
        if s is None:
            return None
        first = None
        for axis, ax in panels.items():
            if axis in s.axes:
                (line,) = ax.plot(s.frames, s.truth_nm[:, s.axes.index(axis)], "--", color=self.colours["text"],
                                  lw=0.9, alpha=0.8)
                first = first or line
        return first

    @staticmethod
    def _fit_y(ax, axis: str) -> None:
        """The y-range of the lines (traces and truth) with a margin."""
        values = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
        values = [v[np.isfinite(v)] for v in values if v.size]
        values = [v for v in values if v.size]
        if not values:
            return
        low, high = min(float(v.min()) for v in values), max(float(v.max()) for v in values)
        pad = Y_MARGIN * (high - low) if high > low else 1.0
        ax.set_ylim(low - pad, high + pad)
