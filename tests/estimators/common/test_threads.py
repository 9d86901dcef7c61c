"""BLAS single-threaded in the L-BFGS-B fits, restored after (estimators/common/threads.py)."""

import subprocess
import sys
from contextlib import nullcontext

import numpy as np
import pytest
import scipy.linalg  # noqa: F401 - SciPy's BLAS loaded, so that the limits below see it before the block
from threadpoolctl import threadpool_info, threadpool_limits

from smlm_drift.estimators.common import local_trend, threads
from smlm_drift.estimators.common.threads import single_threaded_blas
from smlm_drift.estimators.plss import track_solver


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_the_block_limits_every_blas_to_one_thread_and_restores_it():
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with single_threaded_blas():
            inside = _blas_threads()
        assert _blas_threads() == before == [2] * len(before)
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


@pytest.mark.parametrize("fit", ["whittle", "local trend"])
def test_the_fits_run_single_threaded_and_find_the_same_optimum(monkeypatch, fit):
    rng = np.random.default_rng(7)
    y = np.cumsum(np.cumsum(rng.normal(0, 0.01, 1500))) + rng.normal(0, 0.2, 1500)
    variance = np.full(1500, 0.04)
    run = (lambda: track_solver.whittle_fit(y, 0.04)) if fit == "whittle" else \
        (lambda: local_trend.local_trend_fits(y, variance))
    seen = []
    minimize = __import__("scipy.optimize", fromlist=["minimize"]).minimize
    monkeypatch.setattr("scipy.optimize.minimize", lambda *a, **k: seen.append(_blas_threads()) or minimize(*a, **k))
    with threadpool_limits(limits=2, user_api="blas"):
        limited = run()
        monkeypatch.setattr(threads, "single_threaded_blas", nullcontext)
        free = run()
    assert seen and all(set(s) == {1} for s in seen[:len(seen) // 2])
    assert all(set(s) == {2} for s in seen[len(seen) // 2:])
    assert repr(limited) == repr(free)  # every number to the last bit (repr round-trips floats)
