"""``python -m smlm_drift.cli``: the ``smlm-drift`` command, where the console script is not on the PATH (a venv
not activated, a Jupyter terminal)."""

import sys

from smlm_drift.cli.main import main

sys.exit(main())
