"""Every reader test runs twice: with pandas' parser and with pyarrow's, which reads plain numeric tables
when pandas is older than 3 (``io._common.ARROW_FOR_EXACT_FLOATS``); both must give the same tables and
the same errors."""

import pytest

from smlm_drift.io import _common


@pytest.fixture(autouse=True, params=["pandas parser", "pyarrow parser"])
def text_parser(request, monkeypatch):
    if request.param == "pyarrow parser":
        pytest.importorskip("pyarrow")
    monkeypatch.setattr(_common, "ARROW_FOR_EXACT_FLOATS", request.param == "pyarrow parser")
    return request.param
