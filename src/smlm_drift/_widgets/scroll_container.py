"""A vertical magicgui Container that scrolls in a napari dock.

When the dock gets less height than its rows need (the drift-trace dock open below it, a laptop screen), a
plain Container squeezes its rows until their values are cut and clips its word-wrapped texts, or makes the
window taller than the screen.  In a scroll area each row keeps its height and each text the height its
wrapped lines need, and the dock scrolls instead.
"""

from __future__ import annotations

from typing import Any

from magicgui.widgets import Container
from qtpy.QtCore import QEvent, QObject
from qtpy.QtWidgets import QFrame, QScrollArea, QWidget

__all__ = ["ScrollContainer"]


class _FollowContentWidth(QObject):
    """Keeps the scroll area at least as wide as its content needs, scroll bar included (it scrolls
    vertically only, so a narrower area would cut the rows at the right).  magicgui sets this width only when
    a row is added to the container itself, not when a row inside it grows (another method's options, a used
    value shown beside its control)."""

    def __init__(self, scroll: QScrollArea) -> None:
        super().__init__(scroll)
        self.scroll = scroll

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:
        if event.type() == QEvent.Type.LayoutRequest:  # the content's layout changed: its size may have too
            self.update()
        return False

    def update(self) -> None:
        content = self.scroll.widget()
        if content is not None:
            width = content.minimumSizeHint().width() + self.scroll.verticalScrollBar().sizeHint().width()
            if width != self.scroll.minimumWidth():
                self.scroll.setMinimumWidth(width)


class ScrollContainer(Container):
    """A vertical Container whose rows scroll when the dock is shorter than they are.

    Rows sit at their own height from the top (the space below the last one is left empty, not shared out);
    the area is as wide as the widest row needs.  Its ``native`` is the scroll area, which napari docks.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(scrollable=True, layout="vertical", **kwargs)
        scroll = self.root_native_widget
        scroll.setFrameShape(QFrame.Shape.NoFrame)
        content = scroll.widget()
        content.layout().addStretch()  # after the rows: rows appended later are inserted before it
        self._width = _FollowContentWidth(scroll)
        content.installEventFilter(self._width)
        self._width.update()

    @property
    def native(self) -> QWidget:
        """The scroll area around the rows (magicgui's ``root_native_widget``).  napari docks a widget's
        ``native``, which for a scrollable Container is the widget inside the scroll area, taken out of it when
        docked: napari 0.9 does not use ``root_native_widget`` (pyapp-kit/magicgui#431)."""
        return self.root_native_widget

    @property
    def content(self) -> QWidget:
        """The widget inside the scroll area, which holds the rows' layout."""
        return self.root_native_widget.widget()
