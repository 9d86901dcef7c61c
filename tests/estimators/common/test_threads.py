"""BLAS single-threaded while an estimator runs, restored after (estimators/common/threads.py)."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg  # noqa: F401 - SciPy's BLAS loaded, so that the limits below see it before the block
from threadpoolctl import threadpool_info, threadpool_limits

from smlm_drift import estimate_drift
from smlm_drift.estimators.common.threads import single_threaded_blas
from smlm_drift.simulate import simulate_preset


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_the_block_limits_every_blas_to_one_thread_and_restores_it():
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with single_threaded_blas():
            inside = _blas_threads()
        assert _blas_threads() == before
    assert len(inside) >= 2  # NumPy's and SciPy's own BLAS
    assert set(inside) == {1}


def test_the_block_covers_scipys_blas_when_scipy_was_not_loaded_yet():
    code = ("import sys, numpy; from threadpoolctl import threadpool_info; "
            "from smlm_drift.estimators.common.threads import single_threaded_blas\n"
            "assert 'scipy.linalg' not in sys.modules\n"
            "with single_threaded_blas():\n"
            "    print(sorted((lib['filepath'].split('/')[-2], lib['num_threads']) for lib in threadpool_info() "
            "if lib['user_api'] == 'blas'))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert "scipy.libs', 1" in out and "numpy.libs', 1" in out, out


@pytest.mark.parametrize("method", ["rcc", "plss-tracks"])
def test_estimate_drift_runs_with_single_threaded_blas_and_the_same_result(method):
    locs = simulate_preset("dna-paint", rng=3, n_frames=1500).locs
    seen = []
    with threadpool_limits(limits=2, user_api="blas"):
        result = estimate_drift(locs, method=method, progress=lambda done, total, phase="": seen.append(_blas_threads()))
        after = _blas_threads()
        again = estimate_drift(locs, method=method)
    assert seen and all(set(s) == {1} for s in seen)
    assert set(after) == {2}
    np.testing.assert_array_equal(result.drift_nm, again.drift_nm)
