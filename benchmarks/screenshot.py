"""Screenshots of the plugin for the README: a 2D before/after and a 3D view.

    xvfb-run -a -s "-screen 0 1920x1080x24" .venv/bin/python benchmarks/screenshot.py docs/

- ``screenshot.png``: the thesis benchmark simulation (4,000 frames) opened through the plugin's reader,
  corrected with the Drift correction widget (Bayesian shift smoother), before | after side by side with their
  FRC resolution, the drift trace against the truth below.
- ``screenshot_3d.png``: a 3D simulation with axial drift corrected with RCC ("Correct z" on), napari's 3D
  view of the corrected Points coloured by z, the x, y and z trace below.

Each run waits for the widget's worker, then saves ``viewer.screenshot(canvas_only=False)`` (canvas and docks).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

WINDOW_PX = (1600, 1000)
TIMEOUT_S = 300


def _pump(seconds: float = 1.0) -> None:
    from qtpy.QtWidgets import QApplication

    end = time.time() + seconds
    while time.time() < end:
        QApplication.processEvents()
        time.sleep(0.02)


def _run(widget) -> None:
    widget.estimate_button.native.click()
    deadline = time.time() + TIMEOUT_S
    while widget.runner.alive and time.time() < deadline:
        _pump(0.1)
    if widget.correction is None:
        raise RuntimeError(f"the estimate did not finish: {widget.status.value}")


def _viewer_with_widget(path: str):
    import napari

    viewer = napari.Viewer(show=True)
    viewer.window.resize(*WINDOW_PX)
    viewer.open(path, plugin="napari-smlm-drift")
    _, widget = viewer.window.add_plugin_dock_widget("napari-smlm-drift", "Drift correction")
    return viewer, widget


def screenshot_2d(out: Path, folder: Path) -> str:
    from smlm_drift.simulate import simulate_preset

    paths = simulate_preset("thesis", rng=1, n_frames=4000).write(folder / "thesis", overwrite=True)
    viewer, widget = _viewer_with_widget(paths["locs"])
    widget.method.value = "smss-bayes"
    _run(widget)
    widget.view.value = "side by side"
    _pump(2.0)
    viewer.screenshot(str(out), canvas_only=False)
    status = f"{widget.status.value} | {widget.frc_label.value}"
    viewer.close()
    return status


def screenshot_3d(out: Path, folder: Path) -> str:
    from smlm_drift.simulate import simulate

    sim = simulate(n_frames=3000, locs_per_frame=8, drift="smooth", drift_max_nm=150, three_d=True,
                   z_range_nm=800.0, z_drift_max_nm=60.0, n_filaments=8, field_nm=6000, rng=4)
    paths = sim.write(folder / "cell3d", overwrite=True)
    viewer, widget = _viewer_with_widget(paths["locs"])
    widget.method.value = "rcc"
    _run(widget)
    viewer.layers[f"{widget.correction.name} corrected render"].visible = False  # the Points, in depth
    viewer.dims.ndisplay = 3
    viewer.reset_view()
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera  # napari >= 0.9: scene.camera
    camera.angles = (-25.0, 40.0, 60.0)  # tilted, so z reads as depth
    camera.zoom *= 1.2
    _pump(2.0)
    viewer.screenshot(str(out), canvas_only=False)
    status = widget.status.value
    viewer.close()
    return status


def main(folder: str) -> int:
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as data:
        print(f"{target / 'screenshot.png'}: {screenshot_2d(target / 'screenshot.png', Path(data))}")
        print(f"{target / 'screenshot_3d.png'}: {screenshot_3d(target / 'screenshot_3d.png', Path(data))}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs"))
