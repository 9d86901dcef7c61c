"""The heap reuse during an estimate (smlm_drift._heap): freed memory kept within it and given back outside,
nesting and threads (worker threads by the table's size), the switches that leave the allocator alone, and estimates that run within it and do not
depend on it.

What the allocator does with an 80 MB array depends on the process's history (free chunks left in the heap
by earlier work serve it wherever they are), so those checks run in a fresh interpreter each
(:func:`_in_fresh_process`); the checks of the estimate's own entry and exit run here."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from smlm_drift import _heap, estimate_drift
from smlm_drift._heap import ENVIRONMENT_SWITCH, heap_reuse_available, reused_heap
from smlm_drift.simulate import simulate_preset

#: Larger than glibc's largest mmap threshold (32 MB): outside the block such an array is a mapping of its own.
LARGE_BYTES = 80 * 2**20
#: Also above that threshold, but within one of a worker thread's heaps (64 MB), which cannot hold LARGE_BYTES.
THREAD_BYTES = 40 * 2**20

needs_glibc = pytest.mark.skipif(not heap_reuse_available(), reason="glibc Linux only")


def _rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def _freed_memory_kept(nbytes: int = LARGE_BYTES) -> bool:
    """Whether `nbytes` written and then freed stay with the process (to be reused) instead of going back to
    the system at once, as a mapping of their own does.  (Where they live does not say it: when the heap
    cannot grow in place, glibc maps its next part elsewhere.)"""
    a = np.ones(nbytes, dtype=np.uint8)  # written: resident
    written = _rss_mib()
    del a
    return written - _rss_mib() < 0.5 * nbytes / 2**20


def _hugepage() -> bool:
    """numpy's huge-page request for large arrays, as it is now."""
    from numpy._core import multiarray

    return bool(multiarray._get_madvise_hugepage())


#: The environment variables that switch the heap reuse off or leave parts of it alone.
SWITCHES = (ENVIRONMENT_SWITCH, "MALLOC_MMAP_MAX_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_",
            "MALLOC_TOP_PAD_", "GLIBC_TUNABLES", "NUMPY_MADVISE_HUGEPAGE")


def _in_fresh_process(check: str, **environment: str) -> None:
    """Run this module's function `check` in a new interpreter, with none of the ``SWITCHES`` set but those in
    `environment`; it must pass."""
    code = f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import test_heap; test_heap.{check}()"
    env = {k: v for k, v in os.environ.items() if k not in SWITCHES}
    done = subprocess.run([sys.executable, "-c", code], env={**env, **environment}, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def _applies_here(monkeypatch) -> int:
    """None of the ``SWITCHES`` set (for this test); 1 where the block changes the allocator in this thread,
    else 0 (the depth an estimate's progress callback sees)."""
    for key in SWITCHES:
        monkeypatch.delenv(key, raising=False)
    return int(heap_reuse_available() and threading.current_thread() is threading.main_thread())


def _check_kept_within_and_given_back_outside() -> None:
    before = _hugepage()
    assert not _freed_memory_kept()
    with reused_heap():
        assert _freed_memory_kept()
        assert not _hugepage()  # numpy's huge-page request is off within
    assert not _freed_memory_kept()
    assert _hugepage() == before  # and as it was after


def _check_nested_and_other_threads() -> None:
    with reused_heap():
        with reused_heap():
            assert _freed_memory_kept()
        assert _freed_memory_kept()  # the inner exit did not restore
        _in_thread(_enter_and_leave)
        assert _freed_memory_kept()  # nor did another thread's entry and exit
    assert not _freed_memory_kept()
    seen = []

    def enter():
        with reused_heap():
            seen.append(_hugepage())

    before = _hugepage()
    _in_thread(enter)
    assert seen == [before]  # a worker thread's entry leaves numpy's request alone
    assert not _freed_memory_kept()


def _check_worker_threads_by_table_size() -> None:
    seen = []

    def enter(localizations):
        with reused_heap(localizations=localizations):
            seen.append((localizations, _freed_memory_kept(THREAD_BYTES), _hugepage()))

    before = _hugepage()
    _in_thread(lambda: enter(100_000))  # napari's worker on the thesis preset: as in the main thread
    _in_thread(lambda: enter(_heap.THREAD_MAX_LOCALIZATIONS + 1))  # tables whose arrays outgrow a thread's heap
    _in_thread(lambda: enter(None))  # size not said
    assert seen == [(100_000, True, False), (_heap.THREAD_MAX_LOCALIZATIONS + 1, False, before), (None, False, before)]
    assert not _freed_memory_kept(THREAD_BYTES) and _hugepage() == before  # restored after the thread's block


def _check_left_alone() -> None:
    assert not heap_reuse_available()
    with reused_heap():
        assert not _freed_memory_kept()


def _check_user_hugepage_kept() -> None:
    before = _hugepage()
    with reused_heap():
        assert _freed_memory_kept()  # the allocator still keeps freed memory
        assert _hugepage() == before  # numpy's request as the user left it


def _enter_and_leave() -> None:
    with reused_heap():
        pass


def _in_thread(work) -> None:
    failed = []

    def run():
        try:
            work()
        except BaseException as exc:  # pragma: no cover - reported below
            failed.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    thread.join(30)
    assert not thread.is_alive() and not failed


@needs_glibc
def test_freed_memory_is_kept_within_and_given_back_outside():
    _in_fresh_process("_check_kept_within_and_given_back_outside")


@needs_glibc
def test_nested_entries_restore_at_the_last_exit_and_other_threads_change_nothing():
    _in_fresh_process("_check_nested_and_other_threads")


@needs_glibc
def test_worker_threads_reuse_the_heap_for_tables_that_fit_their_arena():
    _in_fresh_process("_check_worker_threads_by_table_size")


@needs_glibc
@pytest.mark.parametrize("variable, value", [(ENVIRONMENT_SWITCH, "0"), ("MALLOC_MMAP_MAX_", "65536"),
                                             ("MALLOC_TRIM_THRESHOLD_", "131072"),
                                             ("GLIBC_TUNABLES", "glibc.malloc.mmap_max=65536")])
def test_switched_off_or_user_settings_leave_the_allocator_alone(variable, value):
    _in_fresh_process("_check_left_alone", **{variable: value})


@needs_glibc
def test_numpy_hugepage_chosen_by_the_user_is_kept():
    _in_fresh_process("_check_user_hugepage_kept", NUMPY_MADVISE_HUGEPAGE="1")


@pytest.fixture(scope="module")
def paint_locs():
    return simulate_preset("dna-paint", rng=3, n_frames=1500).locs


@needs_glibc
def test_an_estimate_runs_within_it_and_gives_the_same_drift(monkeypatch, paint_locs):
    applies = _applies_here(monkeypatch)
    locs = paint_locs
    before = _hugepage()
    seen = []

    def progress(done, total, phase=""):
        if not seen:
            seen.append((_heap._depth, _hugepage()))

    on = estimate_drift(locs, method="smss-bayes", progress=progress)
    assert seen == ([(1, False)] if applies else [(0, before)])
    assert (_heap._depth, _hugepage()) == (0, before)
    monkeypatch.setenv(ENVIRONMENT_SWITCH, "0")
    seen.clear()
    off = estimate_drift(locs, method="smss-bayes", progress=progress)
    assert seen == [(0, before)]
    np.testing.assert_array_equal(on.drift_nm, off.drift_nm)
    np.testing.assert_array_equal(on.std_nm, off.std_nm)


@needs_glibc
def test_a_cancelled_estimate_restores_the_allocator(monkeypatch, paint_locs):
    applies = _applies_here(monkeypatch)
    locs = paint_locs
    before = _hugepage()
    seen = []

    def cancel(done, total, phase=""):
        seen.append(_heap._depth)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        estimate_drift(locs, method="smss-bayes", progress=cancel)
    assert seen == [applies]
    assert (_heap._depth, _hugepage()) == (0, before)
