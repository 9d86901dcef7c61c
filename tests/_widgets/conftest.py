"""Fixtures and helpers of the widget harness: small simulated files with known drift (a few thousand
localizations), a real viewer, and ways to drive the widgets as a user does (set a control, press a button,
read the notifications)."""

from __future__ import annotations

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift.simulate import simulate



@pytest.fixture(scope="session")
def small_sim():
    """2D, 4,700 localizations over 800 frames, smooth drift of 120 nm."""
    return simulate(n_frames=800, locs_per_frame=6, drift="smooth", drift_max_nm=120, n_filaments=6,
                    field_nm=5000, rng=31)


@pytest.fixture(scope="session")
def sim3d():
    """3D, 3,700 localizations over 600 frames, smooth lateral and axial drift."""
    return simulate(n_frames=600, locs_per_frame=6, drift="smooth", drift_max_nm=100, n_filaments=6,
                    field_nm=5000, three_d=True, rng=32)


@pytest.fixture
def sim_file(small_sim, tmp_path):
    """The 2D simulation as ``sim_locs.csv`` (ThunderSTORM, nm, no pixel size) with ``sim_drift.csv``."""
    return small_sim.write(tmp_path / "sim")


@pytest.fixture
def sim3d_file(sim3d, tmp_path):
    return sim3d.write(tmp_path / "cell3d")


@pytest.fixture
def sparse_table():
    """The issue's example: about 100 localizations over 10,000 frames."""
    rng = np.random.default_rng(5)
    n = 100
    return LocalizationTable.from_arrays(frame=np.sort(rng.choice(10_000, n, replace=False)),
                                         x_nm=rng.uniform(0, 5000, n), y_nm=rng.uniform(0, 5000, n))


@pytest.fixture
def notifications():
    """The napari notifications shown during the test: a list of (severity, message)."""
    from napari.utils.notifications import notification_manager

    seen: list[tuple[str, str]] = []

    def record(event):
        seen.append((str(event.severity), str(event.message)))

    notification_manager.notification_ready.connect(record)
    yield seen
    notification_manager.notification_ready.disconnect(record)
