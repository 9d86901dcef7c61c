"""Screenshot of the viewer with a corrected data set and the drift plot, for the README.

    xvfb-run -a .venv/bin/python benchmarks/screenshot.py docs/screenshot.png

Opens the bundled thesis simulation through the plugin, runs the Drift correction widget (RCC),
waits for the result and saves a screenshot of the whole window (canvas + docks).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def main(out: str) -> int:
    import napari
    from qtpy.QtWidgets import QApplication

    from smlm_drift._widgets.drift_widget import DriftCorrectionWidget
    from smlm_drift.simulate import simulate_preset

    viewer = napari.Viewer(show=True)
    viewer.window.resize(1400, 900)
    sim = simulate_preset("thesis", rng=1, n_frames=4000)
    paths = sim.write(Path(out).with_suffix("").as_posix() + "_data", overwrite=True)
    viewer.open(paths["locs"], plugin="napari-smlm-drift")
    widget = DriftCorrectionWidget(viewer)
    viewer.window.add_dock_widget(widget, name="Drift correction", area="right")
    widget.method_combo.setCurrentText("rcc")
    widget.estimate()
    deadline = time.time() + 120
    while (widget.result is None or widget.runner.running) and time.time() < deadline:
        QApplication.processEvents()
        time.sleep(0.05)
    for layer in viewer.layers:
        layer.visible = layer.name.endswith("corrected render")
    viewer.reset_view()
    for _ in range(20):
        QApplication.processEvents()
        time.sleep(0.05)
    viewer.screenshot(out, canvas_only=False)
    for suffix in ("_locs.csv", "_drift.csv", "_sites.csv"):
        Path(Path(out).with_suffix("").as_posix() + "_data" + suffix).unlink(missing_ok=True)
    print(f"wrote {out}: {widget.status.text()}")
    viewer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/screenshot.png"))
