"""Before / after views of a correction: the corrected data alone, the original alone, or both side by side in
napari's grid mode, with the FRC resolution of each in the canvas's text overlay.

napari's model only (works on a ``ViewerModel``).  Side by side hides every other layer (each visible layer
takes a grid cell) and puts them back when the view changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from smlm_drift._napari.layers import HIDDEN_POINTS_KEY

# an FRC resolution after the correction coarser than before by more than this is a warning: the quality
# report's own threshold, so that the dock and the command line agree
from smlm_drift.estimators.quality.report import FRC_WORSE_FRACTION

__all__ = ["VIEWS", "BeforeAfter", "frc_text", "frc_warning", "FRC_WORSE_FRACTION", "OVERLAY_COLUMNS",
           "overlay_lines"]

#: View name -> words for the picker.
VIEWS: dict[str, str] = {
    "after": "After (corrected)",
    "before": "Before (original)",
    "side by side": "Side by side: before | after",
}


def frc_text(before: Any, after: Any) -> str:
    """``"FRC resolution: before 52.7 nm, after 41.3 nm"`` from two
    :class:`~smlm_drift._napari.correction.FrcResolution` (``"…"`` for one still being computed); when either
    is not measurable, a second line says why (once)."""
    def word(value: Any) -> str:
        return "…" if value is None else value.text

    text = f"FRC resolution: before {word(before)}, after {word(after)}"
    why = next((value.why for value in (before, after) if value is not None and value.why), "")
    return f"{text}\nNot measurable: {why}." if why else text


#: Longest line (characters) of the canvas's text overlay: about 600 px at napari's default overlay font, so
#: it fits the canvas of a 1600 px wide window with the docks open (820 px; one line of the FRC text of both
#: views was cut off at its right edge).
OVERLAY_COLUMNS = 60


def overlay_lines(text: str, width: int = OVERLAY_COLUMNS) -> str:
    """`text` wrapped to lines of at most `width` characters (its own line breaks kept)."""
    import textwrap

    return "\n".join(wrapped for line in text.splitlines() for wrapped in (textwrap.wrap(line, width) or [""]))




def _got_worse(before: Any, after: Any) -> bool:
    if not (math.isfinite(after.nm) and math.isfinite(before.finest_nm)):
        return False  # after: sharper than the renders resolve, or no FRC computed
    if not math.isfinite(before.nm):  # before: sharper than the renders resolve; after: not
        return True
    return after.nm > before.nm * (1.0 + FRC_WORSE_FRACTION)


def frc_warning(before: Any, after: Any) -> str:
    """The warning, to show under :func:`frc_text`, when the correction made the FRC resolution worse (coarser
    after than before by more than ``FRC_WORSE_FRACTION``, or defined after but finer than the renders resolve
    before): the drift estimate is then probably wrong.  ``""`` otherwise, and while either is still being
    computed (None)."""
    if before is None or after is None or not _got_worse(before, after):
        return ""
    return ("Warning: the correction made the FRC resolution worse, so the drift estimate is probably not "
            "reliable. Try another method or check its options before saving.")


def _grid(viewer: Any) -> Any:
    canvas = getattr(viewer, "canvas", None)  # napari >= 0.9
    return canvas.grid if canvas is not None and hasattr(canvas, "grid") else viewer.grid


def _text_overlay(viewer: Any) -> Any:
    canvas = getattr(viewer, "canvas", None)
    return canvas.overlays.text if canvas is not None and hasattr(canvas, "overlays") else viewer.text_overlay


def _renders(layers: Sequence[Any]) -> list[Any]:
    from napari.layers import Image

    images = [layer for layer in layers if isinstance(layer, Image)]
    return images or list(layers)


class BeforeAfter:
    """Switches a viewer between the views of one correction (layers of the original and of the result)."""

    def __init__(self, viewer: Any) -> None:
        self.viewer = viewer
        self.view = "after"
        self._hidden: list[Any] = []  # layers side by side hid, to show again
        self._grid_before: tuple[bool, int] | None = None

    def show(self, view: str, *, before: Sequence[Any], after: Sequence[Any], text: str = "") -> None:
        """Show `view` (a key of ``VIEWS``) of the `before` and `after` layers."""
        if view not in VIEWS:
            raise ValueError(f"view must be one of {list(VIEWS)}, got {view!r}")
        self._leave_side_by_side()
        overlay = _text_overlay(self.viewer)
        if view == "side by side":
            shown = _renders(before)[:1] + _renders(after)[:1]
            self._hidden = [layer for layer in self.viewer.layers if layer.visible and layer not in shown]
            for layer in self._hidden:
                layer.visible = False
            for layer in shown:
                layer.visible = True
            grid = _grid(self.viewer)
            self._grid_before = (grid.enabled, grid.stride)
            grid.stride = 1  # the original (lower in the layer list) on the left
            grid.enabled = True
            # two short lines from the top left: one centred line of both was cut off at both edges
            overlay.text = overlay_lines(f"before (left) | after (right)\n{text}".rstrip())
            overlay.position = "top_left"
            overlay.visible = True
            self.viewer.reset_view()
        else:
            for layers, shown in ((before, view == "before"), (after, view == "after")):
                for layer in layers:
                    # Points hidden by default (too many to see the render through) are hidden with their view
                    # but shown again only if the user had shown them
                    hidden_by_default = layer.metadata.get(HIDDEN_POINTS_KEY, False)
                    layer.visible = shown and (layer.visible or not hidden_by_default)
            overlay.text = overlay_lines(text)
            overlay.visible = bool(text)
        self.view = view

    def _leave_side_by_side(self) -> None:
        if self._grid_before is not None:
            grid = _grid(self.viewer)
            grid.enabled, grid.stride = self._grid_before
            self._grid_before = None
        for layer in self._hidden:
            if layer in self.viewer.layers:
                layer.visible = True
        self._hidden = []

    def reset(self) -> None:
        """Leave side by side (grid off, hidden layers back) and clear the overlay text."""
        self._leave_side_by_side()
        overlay = _text_overlay(self.viewer)
        overlay.text, overlay.visible = "", False
        self.view = "after"
