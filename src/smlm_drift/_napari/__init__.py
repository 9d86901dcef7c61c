"""napari adapters without Qt: results and tables to layer data, reader/writer/sample entry points."""
