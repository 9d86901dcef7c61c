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
    - id: napari-smlm-drift.sample_thesis
      python_name: smlm_drift._napari.sample_data:thesis_sample
      title: Thesis benchmark simulation (with truth)
    - id: napari-smlm-drift.sample_dna_paint
      python_name: smlm_drift._napari.sample_data:dna_paint_sample
      title: DNA-PAINT-like simulation (with truth)
    - id: napari-smlm-drift.sample_beads
      python_name: smlm_drift._napari.sample_data:beads_sample
      title: Real bead time series (Tang 2024, CC0)
    - id: napari-smlm-drift.drift_widget
      python_name: smlm_drift._widgets.drift_widget:DriftCorrectionWidget
      title: Drift correction
    - id: napari-smlm-drift.simulate_widget
      python_name: smlm_drift._widgets.simulate_widget:SimulateWidget
      title: Simulate SMLM data
    - id: napari-smlm-drift.compare_widget
      python_name: smlm_drift._widgets.compare_widget:CompareMethodsWidget
      title: Compare drift methods
    - id: napari-smlm-drift.acquisition_widget
      python_name: smlm_drift._widgets.acquisition_widget:AcquisitionWidget
      title: Correct an acquisition in several files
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
    - command: napari-smlm-drift.write_thunderstorm
      layer_types: ["image"]
      filename_extensions: [".csv"]
      display_name: ThunderSTORM CSV (the localizations of a render)
    - command: napari-smlm-drift.write_picasso
      layer_types: ["image"]
      filename_extensions: [".hdf5"]
      display_name: Picasso HDF5 (the localizations of a render)
  sample_data:
    - key: thesis
      display_name: Thesis benchmark simulation (with truth)
      command: napari-smlm-drift.sample_thesis
    - key: dna-paint
      display_name: DNA-PAINT-like simulation (with truth)
      command: napari-smlm-drift.sample_dna_paint
    - key: beads
      display_name: Real bead time series (Tang 2024, CC0)
      command: napari-smlm-drift.sample_beads
  widgets:
    - command: napari-smlm-drift.drift_widget
      display_name: Drift correction
    - command: napari-smlm-drift.simulate_widget
      display_name: Simulate SMLM data
    - command: napari-smlm-drift.compare_widget
      display_name: Compare drift methods
    - command: napari-smlm-drift.acquisition_widget
      display_name: Acquisition in several files
  menus:
    napari/layers/transform:
      - command: napari-smlm-drift.drift_widget
      - command: napari-smlm-drift.acquisition_widget
    napari/layers/measure:
      - command: napari-smlm-drift.compare_widget
    napari/file/new_layer:
      - command: napari-smlm-drift.simulate_widget
