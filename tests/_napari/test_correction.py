"""One correction as the widgets run it in their worker (no viewer): estimate, apply, layers, checks."""

import numpy as np
import pytest

from smlm_drift import DriftResult, apply_drift, drift_rmse_nm
from smlm_drift._napari.correction import FrcResolution, correct_dataset, correction_from_drift, frc_resolution
from smlm_drift._napari.results import DRIFT_KEY, TRUTH_KEY
from smlm_drift.simulate import simulate

#: RCC on this 6,000-localization simulation with 150 nm of smooth drift (nm).
TOL_RCC_NM = 15.0


@pytest.fixture(scope="module")
def sim():
    return simulate(n_frames=600, locs_per_frame=10, drift="smooth", drift_max_nm=150, n_filaments=6,
                    field_nm=5000, rng=11)


def test_correct_dataset_subtracts_the_estimate_and_builds_the_layers(sim):
    phases = []
    out = correct_dataset(sim.locs, name="cell", method="rcc", options={"segment_frames": 100},
                          truth=sim.truth.drift, progress=lambda done, total, phase: phases.append(phase))
    assert drift_rmse_nm(out.result, sim.truth.drift) < TOL_RCC_NM
    assert out.result.parameters["segment_frames"] == 100
    np.testing.assert_allclose(out.corrected.x_nm, apply_drift(sim.locs, out.result).x_nm)
    assert out.layer_names == ("cell corrected render", "cell corrected")
    for _, kwargs, _ in out.layers:
        assert kwargs["metadata"][DRIFT_KEY] is out.result and kwargs["metadata"][TRUTH_KEY] is sim.truth.drift
    assert "correcting and rendering" in phases and out.warnings == ()


def test_auto_is_resolved_with_its_reason_and_links_are_drawn(sim):
    out = correct_dataset(sim.locs, name="cell", method="auto", options={})
    assert out.method == out.result.parameters["auto"] and out.notes[0].startswith("Auto chose")
    links = correct_dataset(sim.locs, name="cell", method="plss", options={})
    assert links.layer_names[-1] == "cell links"
    assert len(links.layers[-1][0]) == len(links.result.diagnostics.links)


def test_correction_from_a_drift_file_warns_about_frames_it_does_not_cover(sim):
    drift = DriftResult(frames=np.arange(100), drift_nm=np.ones((100, 2)) * 5.0)
    out = correction_from_drift(sim.locs, drift, name="cell")
    assert out.method == "file" and any("covers frames 0..99" in w for w in out.warnings)
    np.testing.assert_allclose(out.corrected.x_nm, sim.locs.x_nm - 5.0)


def test_cancel_propagates_from_the_progress_callback(sim):
    class Stop(Exception):
        pass

    def stop(done, total, phase):
        if "correcting" in phase:
            raise Stop

    with pytest.raises(Stop):
        correct_dataset(sim.locs, name="cell", method="rcc", options={}, progress=stop)


def test_frc_resolution_is_the_metrics_curve_with_a_fixed_split(sim):
    from smlm_drift._napari.correction import FRC_MAX_PIXELS, FRC_PIXEL_NM
    from smlm_drift.metrics import frc_curve

    curve = frc_curve(sim.locs, pixel_nm=FRC_PIXEL_NM, rng=0, max_pixels=FRC_MAX_PIXELS)
    value = frc_resolution(sim.locs)
    assert value.nm == curve.resolution_nm == frc_resolution(sim.locs).nm  # same split every time
    assert value.finest_nm == pytest.approx(2 * FRC_PIXEL_NM, rel=0.01)  # a 5 µm field: 5 nm pixels
    assert value.text == f"{curve.resolution_nm:.1f} nm"
    assert np.isnan(frc_resolution(sim.locs.take(np.arange(500))).nm)  # too few to say


def test_frc_text_when_the_curve_never_falls_below_the_threshold():
    undefined = FrcResolution(nm=float("nan"), finest_nm=10.0)
    assert undefined.text == "not measurable"  # in plain words, with why
    assert undefined.why.startswith("the FRC curve never drops below 1/7 down to 10 nm (too few or too sparse")
    assert FrcResolution(nm=41.0, finest_nm=10.0).why == ""
    assert FrcResolution(nm=float("nan"), finest_nm=float("nan")).text.startswith("not computed (fewer than")
