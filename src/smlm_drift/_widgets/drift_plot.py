"""The drift-trace plot: x, y (and z, on its own axes) against frame, ±1 std bands, the truth dashed in each
axis's colour with the RMSE in the title, the stage bumps followed as dashed vertical lines, earlier traces
kept for comparison; coloured from napari's theme.

The legend has a row per axis, in the order x, y (z under its own axes): the current estimate, its band, the
truth, then the earlier traces; the stage bumps on a row of their own.
"""

from __future__ import annotations

from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
from matplotlib.figure import Figure
from qtpy.QtWidgets import QVBoxLayout, QWidget

from smlm_drift._napari.results import DriftSeries

__all__ = ["DriftPlot", "FigureWidget", "AXIS_COLOURS", "plot_colours"]

#: One colour per axis, legible on dark and light backgrounds; the truth uses the same colour, dashed.
AXIS_COLOURS = {"x": "#4e9be8", "y": "#f28e2b", "z": "#59c26b"}
#: Line styles of the current trace and of earlier ones kept for comparison.
EARLIER_STYLES = (":", "-.", (0, (1, 3)))
#: Most entries in a row of the legend; an axis with more (many methods compared) continues on the next row.
LEGEND_COLUMNS = 5


def plot_colours(theme_name: str) -> dict[str, str]:
    """Background, text and grid colours of napari's theme `theme_name` (the dark theme when unknown)."""
    from napari.utils.theme import get_theme

    try:
        theme = get_theme(theme_name)
    except (KeyError, ValueError):
        theme = get_theme("dark")
    return {"background": theme.background.as_hex(), "text": theme.text.as_hex(),
            "grid": theme.foreground.as_hex(), "warning": theme.warning.as_hex()}


class FigureWidget(QWidget):
    """A matplotlib figure filling a Qt widget, coloured from napari's theme, for plots of drift series."""

    def __init__(self, parent: QWidget | None, *, theme: str, figsize: tuple[float, float], min_height: int,
                 tick_size: float = 8) -> None:
        super().__init__(parent)
        self.tick_size = tick_size
        self.figure = Figure(figsize=figsize, layout="constrained")
        self.canvas = FigureCanvasQTAgg(self.figure)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.canvas)
        self.series: list[DriftSeries] = []
        self.colours = plot_colours(theme)
        self.setMinimumHeight(min_height)

    def _style(self, ax) -> None:
        """Axes in the theme's colours: background, ticks, spines and grid."""
        c = self.colours
        ax.set_facecolor(c["background"])
        ax.tick_params(colors=c["text"], labelsize=self.tick_size)
        for spine in ax.spines.values():
            spine.set_color(c["grid"])
        ax.grid(True, color=c["grid"], lw=0.5, alpha=0.8)


class DriftPlot(FigureWidget):
    """The traces drawn by :meth:`show_series`: the first series is the current run, the others are earlier runs."""

    def __init__(self, parent: QWidget | None = None, *, theme: str = "dark") -> None:
        super().__init__(parent, theme=theme, figsize=(6, 2.8), min_height=220)
        self.title = ""
        self.subject = ""  # the data set the traces are of, at the end of the title
        self._others = "earlier"
        self._legend_rows: dict = {}  # axes -> {axis or "bump": [(handle, label), ...]}, in drawing order
        self.show_series([])

    def set_theme(self, theme: str) -> None:
        """Follow napari's theme (dark, light)."""
        self.colours = plot_colours(theme)
        self.show_series(self.series, others=self._others)

    def show_series(self, series: list[DriftSeries], *, others: str = "earlier") -> None:
        """Draw `series`: the current run first, then earlier ones (thinner, dotted; titled `others`)."""
        self.series = list(series)
        self._others = others
        fig, c = self.figure, self.colours
        fig.clear()
        fig.set_facecolor(c["background"])
        has_z = any("z" in s.axes for s in self.series)
        axes_xy = fig.add_subplot(2 if has_z else 1, 1, 1)
        panels = {"x": axes_xy, "y": axes_xy}
        if has_z:
            panels["z"] = fig.add_subplot(2, 1, 2, sharex=axes_xy)
        for ax in set(panels.values()):
            self._style(ax)
        self._legend_rows = {ax: {} for ax in panels.values()}
        for n, s in enumerate(self.series):
            self._draw(s, panels, current=n == 0, style=EARLIER_STYLES[(n - 1) % len(EARLIER_STYLES)],
                       name=self._name(n))
        bottom = panels.get("z", axes_xy)
        bottom.set_xlabel("frame", color=c["text"])
        axes_xy.set_ylabel("x, y drift (nm)", color=c["text"])
        if has_z:
            panels["z"].set_ylabel("z drift (nm)", color=c["text"])
        self.title = self._title()
        axes_xy.set_title(self.title, color=c["text"], fontsize=9, loc="left")
        for ax, rows in self._legend_rows.items():
            if rows:
                self._legend(ax, rows)
        if not self.series:
            axes_xy.text(0.5, 0.5, "Estimate a drift to see its trace here", ha="center", va="center",
                         transform=axes_xy.transAxes, color=c["text"])
        self.canvas.draw_idle()

    def _name(self, n: int) -> str:
        """How the `n`-th series is named in the legend and the title: its label, an earlier one's after
        ``others`` ("earlier: RCC"; numbered when several are kept, since a preview and the run before it
        have the same label)."""
        label = self.series[n].label
        if n == 0 or not self._others:
            return label
        number = f" {n}" if len(self.series) > 2 else ""
        return f"{self._others}{number}: {label}"

    def _entry(self, ax, key: str, handle, label: str) -> None:
        self._legend_rows[ax].setdefault(key, []).append((handle, label))

    def _draw(self, s: DriftSeries, panels: dict, *, current: bool, style, name: str) -> None:
        for axis in ("x", "y", "z"):  # the legend's rows in this order, whatever the series' column order
            if axis not in s.axes:
                continue
            j = s.axes.index(axis)
            ax = panels[axis]
            colour = AXIS_COLOURS.get(axis, self.colours["text"])
            lost = axis in s.unmeasured
            label = f"{name} {axis}" + (" (not measured)" if lost else "")
            (line,) = ax.plot(s.frames, s.drift_nm[:, j], linestyle="-" if current else style, color=colour,
                              lw=1.4 if current else 1.0, alpha=0.35 if lost else (1.0 if current else 0.7),
                              label=label)  # a keyword: a dash tuple is no format string (a fourth trace)
            self._entry(ax, axis, line, label)
            if current and s.lower_nm is not None:
                band = ax.fill_between(s.frames, s.lower_nm[:, j], s.upper_nm[:, j], color=colour, alpha=0.2,
                                       lw=0, label=f"{axis} ±1 std")
                self._entry(ax, axis, band, f"{axis} ±1 std")
            if current and s.truth_nm is not None:
                (truth,) = ax.plot(s.frames, s.truth_nm[:, j], "--", color=colour, lw=0.9, alpha=0.9,
                                   label=f"truth {axis}")
                self._entry(ax, axis, truth, f"truth {axis}")
        if current:
            for n, frame in enumerate(s.bump_frames):  # where the estimator let the drift jump
                for ax in set(panels.values()):
                    mark = ax.axvline(frame, color=self.colours["warning"], lw=0.8, ls="--", alpha=0.8,
                                      label="stage bump" if n == 0 and ax is panels["x"] else None)
                    if n == 0 and ax is panels["x"]:
                        self._entry(ax, "bump", mark, "stage bump")
        if current and s.unmeasured:
            panels["x"].text(0.01, 0.04, f"{', '.join(s.unmeasured)} not measured: the estimate is zero",
                             transform=panels["x"].transAxes, color=self.colours["warning"], fontsize=8)

    def _legend(self, ax, rows: dict) -> None:
        """A legend of `rows` (x, y, z, then the stage bumps), each row as one line of the legend (long ones
        continue on the next), read left to right."""
        from matplotlib.lines import Line2D

        c = self.colours
        ordered = [rows[key] for key in ("x", "y", "z", "bump") if key in rows]
        ncol = min(max(len(row) for row in ordered), LEGEND_COLUMNS)
        lines = [row[i:i + ncol] for row in ordered for i in range(0, len(row), ncol)]
        blank = (Line2D([], [], linestyle="none"), "")
        grid = [line + [blank] * (ncol - len(line)) for line in lines]
        # matplotlib fills a legend column by column: hand it the grid's columns, so its rows are the grid's
        entries = [grid[r][k] for k in range(ncol) for r in range(len(grid))]
        handles, labels = zip(*entries)
        legend = ax.legend(handles, labels, fontsize=7, ncol=ncol, loc="best", facecolor=c["background"],
                           edgecolor=c["grid"], labelcolor=c["text"])
        legend.get_frame().set_alpha(0.8)

    def _title(self) -> str:
        parts = []
        for n, s in enumerate(self.series):
            text = self._name(n)
            if s.rmse_nm is not None:
                z = f"; z {s.rmse_z_nm:.2f} nm" if s.rmse_z_nm is not None else ""
                text += f" (RMSE vs truth {s.rmse_nm:.2f} nm{z})"
            parts.append(text)
        return " | ".join(parts) + (f" · {self.subject}" if parts and self.subject else "")
