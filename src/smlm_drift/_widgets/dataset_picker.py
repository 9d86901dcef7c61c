"""A combo box of the viewer's data sets (one entry per table, not per layer) that follows the viewer: a newly
opened data set and the data set of the layer made active are selected by themselves."""

from __future__ import annotations

from typing import Any

from magicgui.widgets import ComboBox

from smlm_drift._napari.datasets import Dataset, dataset_of_layer, find_datasets

__all__ = ["DatasetPicker"]


class DatasetPicker(ComboBox):
    """Pick a data set of `viewer`; ``current()`` is the chosen :class:`~smlm_drift._napari.datasets.Dataset`."""

    def __init__(self, viewer: Any, *, label: str = "Localizations") -> None:
        self.viewer = viewer
        super().__init__(label=label, choices=self._choices, nullable=False,
                         tooltip="The localization table to correct: a file opened with this plugin, or a Points "
                                 "layer with a 'frame' feature (its render belongs to the same entry)")
        events = viewer.layers.events
        events.inserted.connect(self._inserted)
        events.removed.connect(self._refresh)
        events.reordered.connect(self._refresh)
        if hasattr(events, "renamed"):
            events.renamed.connect(self._refresh)
        viewer.layers.selection.events.active.connect(self._activated)
        self._refresh()
        active = viewer.layers.selection.active
        if active is not None:
            self._select_dataset_of(active)

    def datasets(self) -> list[Dataset]:
        return find_datasets(self.viewer.layers)

    def _choices(self, _widget: Any = None) -> list[str]:
        return [d.name for d in self.datasets()]

    def current(self) -> Dataset:
        """The chosen data set; ``ValueError`` (in words) when there is none."""
        for dataset in self.datasets():
            if dataset.name == self.value:
                return dataset
        raise ValueError("no localizations to correct: open a localization file (Open file…, or File > Open) or "
                         "a sample (File > Open Sample > SMLM Drift Correction)")

    def _refresh(self, *_: Any) -> None:
        self.reset_choices()

    def _select_dataset_of(self, layer: Any) -> None:
        dataset = dataset_of_layer(layer, self.datasets())
        if dataset is not None and dataset.name != self.value:
            self.value = dataset.name

    def _inserted(self, event: Any) -> None:
        self.reset_choices()
        self._select_dataset_of(event.value)

    def _activated(self, event: Any) -> None:
        if event.value is not None:
            self._select_dataset_of(event.value)
