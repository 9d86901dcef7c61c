"""Hypothesis fuzzing of the readers under a memory limit (issue 20, "done when").

Hostile files under 10 MB (CSV with wild values and long headers, ``.smlm``
zips with lying manifests, HDF5 declaring huge datasets, Picasso YAML of any
type) are read by a worker process whose address space is capped at its size
after start-up plus ``ALLOCATION_LIMIT_BYTES`` (``RLIMIT_AS``).  Every file
must give a table or our clear error: never another exception (exit code 3 on
the command line), never a ``MemoryError`` (an allocation over the limit).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
import zipfile

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

#: Memory a read may allocate beyond the worker's start-up size (bytes): "no allocation over ~1 GB".
ALLOCATION_LIMIT_BYTES = 2**30
#: Largest input generated (bytes): "inputs under 10 MB".
MAX_INPUT_BYTES = 10 * 10**6
FUZZ = settings(max_examples=50, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

WORKER = r"""
import json, os, resource, sys, warnings
import numpy as np
from smlm_drift import LocalizationFileError, read_localizations
import smlm_drift.io.picasso, smlm_drift.io.decode, smlm_drift.io.smap, smlm_drift.io.smlm_zip  # loaded before the cap

warnings.simplefilter("ignore")
def vm_bytes():
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
limit = vm_bytes() + int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
print(json.dumps("ready"), flush=True)
for line in sys.stdin:
    request = json.loads(line)
    try:
        if request.get("allocate"):
            np.ones(request["allocate"], dtype=np.uint8)
            outcome = "allocated"
        else:
            locs = read_localizations(request["path"])
            outcome = "table" if len(locs) and np.all(np.isfinite(locs.x_nm)) and locs.frame.min() >= 0 else "bad table"
    except (LocalizationFileError, FileNotFoundError):
        outcome = "our error"
    except MemoryError:
        outcome = "MemoryError"
    except BaseException as exc:
        outcome = f"{type(exc).__name__}: {exc}"
    print(json.dumps(outcome), flush=True)
"""


class Worker:
    """A reader process with a capped address space, fed one path per line."""

    def __init__(self, limit_bytes: int = ALLOCATION_LIMIT_BYTES) -> None:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "NUMBA_NUM_THREADS": "1"}
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER, str(limit_bytes)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        assert self._reply() == "ready"

    def _reply(self) -> str:
        line = self.proc.stdout.readline()
        if not line:
            raise AssertionError(f"the worker died (rc {self.proc.wait()}): {self.proc.stderr.read()[-2000:]}")
        return json.loads(line)

    def ask(self, **request) -> str:
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        return self._reply()

    def read(self, path) -> str:
        size = os.path.getsize(path)
        assert size < MAX_INPUT_BYTES, f"generated input of {size} bytes"
        return self.ask(path=str(path))

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz_memory")


def _path(folder, suffix):
    return folder / f"f{uuid.uuid4().hex}{suffix}"


def _assert_clean(outcome):
    assert outcome in ("table", "our error"), outcome


def test_the_limit_is_enforced(worker):
    """The check can fail: an allocation over the limit is reported, a small one is not."""
    assert worker.ask(allocate=2 * ALLOCATION_LIMIT_BYTES) == "MemoryError"
    assert worker.ask(allocate=64 * 2**20) == "allocated"


def _narrow_picasso(path, *, rows, written=4096):
    """A Picasso file declaring `rows` rows of 8 bytes (frame u4, x and y i2), only the first `written` stored."""
    with h5py.File(path, "w") as fh:
        data = fh.create_dataset("locs", shape=(rows,), dtype=[("frame", "u4"), ("x", "i2"), ("y", "i2")],
                                 chunks=(4096,))
        block = np.zeros(written, dtype=data.dtype)
        block["x"], block["y"] = 100, 200
        data[:written] = block
    path.with_suffix(".yaml").write_text("Pixelsize: 100\n")
    return path


#: A narrow table's rows: 6 M rows of 8 bytes declare 48 MB but take ~115 bytes each (~690 MB) to read.
NARROW_ROWS = 6_000_000


@pytest.mark.parametrize(("limit_bytes", "outcome"), [(400 * 2**20, "our error"), (ALLOCATION_LIMIT_BYTES, "table")])
def test_a_narrow_table_is_read_only_when_memory_suffices(folder, limit_bytes, outcome):
    """The memory check counts what reading costs (~115 B a row), not the file's 8 B a row: with 400 MiB left,
    48 MB declared (an eighth of it) used to pass the check and then fail with MemoryError; with 1 GiB the
    table is read.  A fresh worker each: memory a read leaves reserved counts against the next one."""
    path = _narrow_picasso(_path(folder, "_locs.hdf5"), rows=NARROW_ROWS)
    fresh = Worker(limit_bytes=limit_bytes)  # its read() checks the file is under MAX_INPUT_BYTES
    try:
        assert fresh.read(path) == outcome
    finally:
        fresh.close()


# ------------------------------------------------------------------ strategies
wild_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e8, 1e9, 1e19, 2**63, 2.5, 1e307, -1e308]),
    st.integers(-10, 10**6),
)
_NAMES = ['"frame"', '"x [nm]"', '"y [nm]"', '"z [nm]"', '"uncertainty [nm]"', '"x [px]"', '"x [um]"', "id", '"x [m]"']
csv_names = st.one_of(
    st.lists(st.sampled_from(_NAMES[3:]), max_size=3, unique=True).map(lambda extra: _NAMES[:3] + extra),  # valid
    st.lists(st.sampled_from(_NAMES), min_size=1, max_size=6),  # anything
)


@FUZZ
@given(names=csv_names, n_rows=st.integers(1, 3000), wild=st.lists(st.tuples(st.integers(0, 2999), st.integers(0, 5),
                                                                              wild_number), max_size=5),
       extra_columns=st.sampled_from([0, 0, 20, 20_000]))
def test_csv_tables(worker, folder, names, n_rows, wild, extra_columns):
    rng = np.random.default_rng(n_rows)
    table = np.column_stack([np.sort(rng.integers(1, 500, n_rows)).astype(float)]
                            + [rng.uniform(0, 10_000, n_rows) for _ in names[1:]])
    for row, col, value in wild:
        if row < n_rows and col < len(names):
            table[row, col] = value
    header = ",".join(names + [f"c{i}" for i in range(extra_columns)])
    path = _path(folder, ".csv")
    with open(path, "w") as fh:
        fh.write(header + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")
    _assert_clean(worker.read(path))


manifest_value = st.one_of(st.none(), st.integers(-5, 10**12), st.text(max_size=5), st.lists(st.integers(), max_size=3))


@FUZZ
@given(kind=st.sampled_from(["consistent", "lying"]), rows=st.one_of(st.integers(0, 10**12), manifest_value),
       small_rows=st.integers(0, 10**6), payload=st.integers(0, 16 * 2**20),
       headers=st.one_of(st.just(["frame", "position_x", "position_y"]), manifest_value,
                         st.lists(st.sampled_from(["frame", "position_x", "position_y", "position_z", "w"]), max_size=5)),
       dtype=st.sampled_from(["int32", "float32", "float64", "uint64", "bogus"]), drop_formats=st.booleans())
def test_smlm_zips_with_lying_manifests(worker, folder, kind, rows, small_rows, payload, headers, dtype, drop_formats):
    if kind == "consistent":  # a well-formed file whose entry holds what the manifest says (zeros: highly compressed)
        headers, rows, drop_formats = ["frame", "position_x", "position_y"], small_rows, False
        dtype = "float32" if dtype == "bogus" else dtype
        payload = rows * 3 * np.dtype(dtype).itemsize
    count = len(headers) if isinstance(headers, list) else 3
    fmt = {"type": "table", "mode": "binary", "headers": headers, "dtype": [dtype] * count}
    manifest = {"formats": {} if drop_formats else {"t": fmt},
                "files": [{"name": "t.bin", "type": "table", "format": "t", "rows": rows}]}
    path = _path(folder, ".smlm")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("manifest.json", json.dumps(manifest))
        with zf.open("t.bin", "w", force_zip64=True) as fh:  # zeros: deflate shrinks them ~1000x (a zip bomb)
            block = bytes(2**20)
            for start in range(0, payload, len(block)):
                fh.write(block[: payload - start])
    _assert_clean(worker.read(path))


@FUZZ
@given(layout=st.sampled_from(["picasso", "decode", "smap"]), rows=st.integers(0, 10**10),
       stored=st.integers(0, 50_000), dtype=st.sampled_from(["f4", "f8", "u8", "i2"]),
       px_size=st.one_of(wild_number, st.lists(wild_number, min_size=2, max_size=2), st.text(max_size=4)))
def test_hdf5_declaring_any_size(worker, folder, layout, rows, stored, dtype, px_size):
    path = _path(folder, {"picasso": ".hdf5", "decode": ".h5", "smap": ".mat"}[layout])
    written = min(rows, stored)
    chunk = max(min(rows, 4096), 1)
    rng = np.random.default_rng(rows % 2**32)

    def dataset(group, name, width=None):
        shape = (rows,) if width is None else (rows, width)
        data = group.create_dataset(name, shape=shape, dtype=dtype, chunks=(chunk,) + shape[1:] if rows else None)
        if written:
            data[:written] = rng.uniform(0, 500, (written,) + shape[1:]).astype(dtype)

    with h5py.File(path, "w") as fh:
        if layout == "picasso":
            data = fh.create_dataset("locs", shape=(rows,), dtype=[("frame", "u4"), ("x", dtype), ("y", dtype)],
                                     chunks=(chunk,) if rows else None)
            if written:
                data[:written] = np.zeros(written, dtype=data.dtype)
            path.with_suffix(".yaml").write_text(f"Pixelsize: {json.dumps(px_size) if not isinstance(px_size, float) else px_size}\n")
        elif layout == "decode":
            dataset(fh, "data/xyz", 3)
            dataset(fh, "data/frame_ix")
            meta = fh.create_group("meta")
            meta.attrs["xy_unit"] = "px"
            try:
                meta.attrs["px_size"] = px_size
            except (TypeError, ValueError):
                meta.attrs["px_size"] = "garbage"
        else:
            for key in ("frame", "xnm", "ynm"):
                dataset(fh, f"saveloc/loc/{key}", 1)
    _assert_clean(worker.read(path))


yaml_value = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True), st.text(max_size=8),
                       st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@FUZZ
@given(pixel=yaml_value, frames=yaml_value, extra=st.sampled_from(["", "---\n", "--- !!python/object:os.system {}\n",
                                                                    "x: &a [1]\ny: [*a, *a]\n", "- 1\n- 2\n"]))
def test_picasso_yaml_of_any_type(worker, folder, shared_data, pixel, frames, extra):
    import yaml

    path = _path(folder, "_locs.hdf5")
    path.write_bytes((shared_data / "picasso-testdata/testdata_locs.hdf5").read_bytes())
    path.with_suffix(".yaml").write_text(yaml.safe_dump({"Pixelsize": pixel, "Frames": frames}) + extra)
    _assert_clean(worker.read(path))
