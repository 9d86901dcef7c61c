"""The ``smlm-drift`` command line."""
