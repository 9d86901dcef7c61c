"""The Simulate widget: a preset plus its main parameters -> layers that carry the truth."""

from __future__ import annotations

from typing import TYPE_CHECKING

from magicgui.widgets import ComboBox, Container, FloatSpinBox, PushButton, SpinBox

from smlm_drift._napari.layers import table_layer_data
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.simulate import PRESETS, simulate_preset

if TYPE_CHECKING:
    import napari


class SimulateWidget(Container):
    """Simulate an acquisition with known drift and add it to the viewer (render + points + truth)."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        self.viewer = napari_viewer
        self.preset = ComboBox(label="preset", choices=sorted(PRESETS), value="thesis",
                               tooltip="The kind of sample and acquisition (the 3D presets have z); choosing one "
                                       "loads its values into the controls below")
        self.n_frames = SpinBox(label="frames", min=10, max=1_000_000, value=10_000,
                                tooltip="Length of the acquisition (camera frames)")
        self.locs_per_frame = FloatSpinBox(label="locs per frame", min=0.1, max=1000, value=10.0,
                                           tooltip="Mean number of localizations per frame")
        self.on_time_frames = FloatSpinBox(label="on-time (frames)", min=1.0, max=1000, value=2.0,
                                           tooltip="Mean time a molecule stays on (frames): blinking dyes 1 to "
                                                   "3, DNA-PAINT binding events longer")
        self.sigma_nm = FloatSpinBox(label="sigma (nm)", min=0.1, max=200, value=10.0,
                                     tooltip="Mean lateral localization error: its std per axis (nm)")
        self.drift = ComboBox(label="drift", choices=["random_walk", "smooth", "step", "linear", "none"],
                              value="random_walk",
                              tooltip="The drift model: random walk, smooth thermal-like, smooth with a jump, "
                                      "linear, or none (then the 3D presets have no z drift either)")
        self.seed = SpinBox(label="seed", min=0, max=2**31 - 1, value=0,
                            tooltip="Seed of the random numbers: the same seed and values give the same data")
        self.run_button = PushButton(text="Simulate")
        super().__init__(widgets=[self.preset, self.n_frames, self.locs_per_frame, self.on_time_frames,
                                  self.sigma_nm, self.drift, self.seed, self.run_button])
        self.preset.changed.connect(self._load_preset)
        self.run_button.changed.connect(self.run)
        self._load_preset(self.preset.value)

    def _load_preset(self, name: str) -> None:
        p = PRESETS[name]
        self.n_frames.value = p["n_frames"]
        self.locs_per_frame.value = p["locs_per_frame"]
        self.on_time_frames.value = p["on_time_frames"]
        self.sigma_nm.value = p["sigma_nm"]
        self.drift.value = p["drift"]

    def run(self, *_: object) -> list:
        """Simulate and add the layers; returns them."""
        from napari.utils.notifications import show_error

        extra = {}
        if self.drift.value == "none" and PRESETS[self.preset.value].get("three_d", False):
            extra["z_drift_max_nm"] = 0.0  # "none" is no drift at all: the 3D presets' own z drift too
        try:
            sim = simulate_preset(self.preset.value, rng=int(self.seed.value), n_frames=int(self.n_frames.value),
                                  locs_per_frame=float(self.locs_per_frame.value),
                                  on_time_frames=float(self.on_time_frames.value), sigma_nm=float(self.sigma_nm.value),
                                  drift=self.drift.value, **extra)
        except ValueError as exc:
            show_error(f"simulation failed: {exc}")
            return []
        name = f"sim {self.preset.value} seed {self.seed.value}"
        return [getattr(self.viewer, f"add_{kind}")(data, **kwargs)
                for data, kwargs, kind in table_layer_data(sim.locs, name=name, metadata={TRUTH_KEY: sim.truth.drift})]
