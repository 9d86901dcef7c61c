"""Warnings of an inner step reach the caller under the caller's name."""

import warnings

import pytest

from smlm_drift.estimators.common.messages import relay_warnings


def test_inner_warnings_are_reissued_with_the_prefix_once():
    with pytest.warns(RuntimeWarning) as record:
        with relay_warnings("smss-bayes: first pass (rcc)"):
            warnings.warn("segment merged", RuntimeWarning)
            warnings.warn("segment merged", RuntimeWarning)
            warnings.warn("window too small", RuntimeWarning)
    messages = [str(w.message) for w in record]
    assert messages == ["smss-bayes: first pass (rcc): segment merged", "smss-bayes: first pass (rcc): window too small"]


def test_nothing_is_issued_without_inner_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with relay_warnings("x"):
            pass
