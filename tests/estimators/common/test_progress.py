"""Progress callbacks with and without the phase, and cancellation at the next checkpoint."""

import pytest

from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.estimators.common.progress import prefixed, report
from smlm_drift.simulate import simulate


def test_report_passes_the_phase_only_to_callbacks_that_take_it():
    two, three = [], []
    report(lambda done, total: two.append((done, total)), 1, 4, "emissions")
    report(lambda done, total, phase: three.append((done, total, phase)), 1, 4, "emissions")
    report(None, 1, 4, "nothing happens")
    inner = prefixed(lambda done, total, phase: three.append((done, total, phase)), "smss-bayes: first pass: rcc")
    report(inner, 2, 9, "correlating segment pairs")
    assert two == [(1, 4)]
    assert three == [(1, 4, "emissions"), (2, 9, "smss-bayes: first pass: rcc: correlating segment pairs")]


class _Cancel(Exception):
    pass


@pytest.fixture(scope="module")
def sim():
    return simulate(n_frames=600, locs_per_frame=20, on_time_frames=3, drift="smooth", drift_max_nm=80,
                    n_filaments=8, field_nm=5000, rng=7)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_reports_phases_and_stops_at_the_checkpoint_after_cancel(method, sim):
    phases = []
    estimate_drift(sim.locs, method=method, progress=lambda done, total, phase: phases.append(phase))
    assert phases and all(isinstance(p, str) and p for p in phases)
    # cancel at every checkpoint in turn: nothing runs past the checkpoint that raised
    for stop_at in sorted({0, len(phases) // 2, len(phases) - 1}):
        calls = []

        def cancel(done, total, phase, stop_at=stop_at):
            calls.append(phase)
            if len(calls) > stop_at:
                raise _Cancel

        with pytest.raises(_Cancel):
            estimate_drift(sim.locs, method=method, progress=cancel)
        assert len(calls) == stop_at + 1


def test_smss_bayes_names_its_phases(sim):
    phases = []
    estimate_drift(sim.locs, method="smss-bayes", max_iter=2, progress=lambda d, t, phase: phases.append(phase))
    text = " | ".join(phases)
    for expected in ("smss-bayes: first pass: rcc: correlating segment pairs", "smss-bayes: links, bins",
                     "smss-bayes: EM iteration 1 of 2: reference density",
                     "smss-bayes: EM iteration 2 of 2: emissions (", "smss-bayes: EM iteration 2 of 2: forward-backward"):
        assert expected in text
