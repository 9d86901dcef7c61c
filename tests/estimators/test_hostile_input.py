"""Hostile input reaching the estimators (issue 20 items 4, 6, 12): one wild row, µm data read as nm, a frame
span of one outlier, no writable numba cache."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from smlm_drift import LocalizationTable, METHODS, drift_rmse_nm, estimate_drift
from smlm_drift.simulate import simulate

#: One wild row may change an estimate by at most this much (nm RMSE against the truth).
TOL_WILD_ROW_NM = 0.5
#: Methods that render or grid the localizations (plss links them; plss-tracks' RCC first pass warns as
#: "plss-tracks: first pass (rcc): ...").
GRID_METHODS = ("dcc", "mcc", "rcc", "smss1d", "smss2d", "smss-bayes")


@pytest.fixture(scope="module")
def sim():
    return simulate(n_frames=1000, locs_per_frame=30, drift="smooth", drift_max_nm=100, rng=21)


def _with_x(locs, row, value):
    x = locs.x_nm.copy()
    x[row] = value
    return LocalizationTable.from_arrays(frame=locs.frame, x_nm=x, y_nm=locs.y_nm, uncertainty_nm=locs.uncertainty_nm)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_one_wild_row_does_not_change_the_estimate(sim, method):
    """Item 4: x = 1e8 nm in one row took rcc from 1.0 to 63 nm (here ~1 to ~20 nm for every method)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clean = drift_rmse_nm(estimate_drift(sim.locs, method=method), sim.truth.drift)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        wild = drift_rmse_nm(estimate_drift(_with_x(sim.locs, 5, 1e8), method=method), sim.truth.drift)
    assert abs(wild - clean) < TOL_WILD_ROW_NM, (clean, wild)
    if method in GRID_METHODS:  # the row is left out of a render or grid: the warning says so
        assert any("lie far outside the others" in str(w.message) and "data row 6 (x = 1e+08" in str(w.message)
                   for w in caught), [str(w.message) for w in caught]


@pytest.mark.parametrize("method", ["auto", *sorted(METHODS)])
def test_um_data_labelled_nm_never_indexes_past_a_degenerate_correlation(sim, method):
    """Item 6: µm positions read as nm with an nm uncertainty column: IndexError in the sub-pixel peak (rc 3)."""
    locs = sim.locs
    um = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm / 1000, y_nm=locs.y_nm / 1000,
                                       uncertainty_nm=locs.uncertainty_nm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = estimate_drift(um, method=method)
        except ValueError:  # a clear refusal is fine; an IndexError is the bug
            return
    assert np.all(np.isfinite(result.drift_nm))


CAPPED_ESTIMATE = """
import resource, sys
import numpy as np
import smlm_drift as sd
rng = np.random.default_rng(0)
frames = np.sort(rng.integers(0, 2000, 20_000))
frames[-1] = 10**9
locs = sd.LocalizationTable.from_arrays(frame=frames, x_nm=rng.uniform(0, 5000, 20_000), y_nm=rng.uniform(0, 5000, 20_000))
with open("/proc/self/status") as fh:
    vm = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (vm + 2**30, vm + 2**30))  # the unfixed code would take 7.45 GiB
try:
    sd.estimate_drift(locs, method="rcc")
except ValueError as exc:
    print("refused:", exc)
except MemoryError:
    print("MemoryError")
"""


def test_frame_span_of_one_outlier_is_refused_before_allocating():
    """Item 4: one row at frame 1e9 allocated 7.45 GiB (rc 3).  Run under a 1 GiB cap, so the unfixed code
    fails with MemoryError instead of exhausting the machine."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", CAPPED_ESTIMATE], capture_output=True, text=True, env=env, timeout=600)
    assert proc.stdout.startswith("refused:") and "span 1,000,000,001 frames" in proc.stdout, proc.stdout + proc.stderr


def test_estimators_import_without_a_writable_numba_cache():
    """Item 12: with no writable cache folder, numba's cache=True crashed at import."""
    env = {**os.environ, "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator", "NUMBA_CACHE_DIR": "/dev/null/x"}
    code = ("import numpy as np, smlm_drift as sd; from smlm_drift.simulate import simulate; "
            "sim = simulate(n_frames=200, locs_per_frame=20, rng=1); "
            "print(sd.estimate_drift(sim.locs, method='smss-bayes').n_frames)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "200" and proc.stderr.count("cannot be cached") == 1
