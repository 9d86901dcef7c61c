"""numba caching falls back to in-memory compilation when no folder can hold the cache (issue 20 item 12)."""

import os
import subprocess
import sys

KERNEL = """
from {decorator_module} import {decorator}
@{decorator}({options})
def add_one(x):
    return x + 1
"""


def _run_unwritable(tmp_path, source):
    """Import a module whose folder cannot get a __pycache__, with no writable user cache folder (works as root)."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "kernel.py").write_text(source)
    (package / "__pycache__").write_text("a file, so no cache folder can be made here")
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(blocker / "cache"), HOME=str(blocker), PYTHONDONTWRITEBYTECODE="1",
               PYTHONPATH=os.pathsep.join([str(package), *sys.path]))
    return subprocess.run([sys.executable, "-c", "import kernel; print(kernel.add_one(41))"], capture_output=True,
                          text=True, env=env, timeout=300)


def test_plain_cache_true_crashes_at_import_there(tmp_path):
    """The reproduction: numba.njit(cache=True) in a read-only install."""
    proc = _run_unwritable(tmp_path, KERNEL.format(decorator_module="numba", decorator="njit", options="cache=True"))
    assert proc.returncode != 0 and "no locator available" in proc.stderr


def test_njit_cached_falls_back_to_no_cache(tmp_path):
    proc = _run_unwritable(tmp_path, KERNEL.format(decorator_module="smlm_drift._jit", decorator="njit_cached",
                                                   options="fastmath=True"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "42"
    assert proc.stderr.count("cannot be cached") == 1 and "NUMBA_CACHE_DIR" in proc.stderr


def test_njit_cached_caches_where_it_can(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "kernel.py").write_text(KERNEL.format(decorator_module="smlm_drift._jit", decorator="njit_cached",
                                                     options=""))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package), *sys.path])}
    env.pop("NUMBA_CACHE_DIR", None)
    proc = subprocess.run([sys.executable, "-c", "import kernel; print(kernel.add_one(1))"], capture_output=True,
                          text=True, env=env, timeout=300)
    assert proc.returncode == 0 and "cannot be cached" not in proc.stderr
    assert any(name.endswith(".nbi") for name in os.listdir(package / "__pycache__"))
