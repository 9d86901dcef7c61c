name: napari-smlm-drift
display_name: SMLM Drift Correction
contributions:
  commands:
    - id: napari-smlm-drift.get_reader
      python_name: smlm_drift._napari.reader:get_reader
      title: Open localization table
    - id: napari-smlm-drift.write_thunderstorm
      python_name: smlm_drift._napari.writer:write_thunderstorm_points
      title: Save localizations as ThunderSTORM CSV
    - id: napari-smlm-drift.write_picasso
      python_name: smlm_drift._napari.writer:write_picasso_points
      title: Save localizations as Picasso HDF5
  readers:
    - command: napari-smlm-drift.get_reader
      accepts_directories: false
      filename_patterns: ["*.csv", "*.txt", "*.tsv", "*.hdf5", "*.h5", "*.mat", "*.smlm"]
  writers:
    - command: napari-smlm-drift.write_thunderstorm
      layer_types: ["points"]
      filename_extensions: [".csv"]
      display_name: ThunderSTORM CSV
    - command: napari-smlm-drift.write_picasso
      layer_types: ["points"]
      filename_extensions: [".hdf5"]
      display_name: Picasso HDF5
