"""Qt widgets of the napari plugin (the only part of the package that imports Qt)."""
