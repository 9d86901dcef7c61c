"""Trust in a drift estimate without ground truth: the split-half error, the std's calibration, the data
checks and the quality report (docs/algorithms.md, "Quality report")."""

from smlm_drift.estimators.quality.report import attach_quality
from smlm_drift.estimators.quality.split_half import SplitHalf, split_events, split_half_error
from smlm_drift.estimators.quality.sufficiency import check_data, check_result, structure_revisits

__all__ = ["attach_quality", "SplitHalf", "split_events", "split_half_error", "check_data", "check_result",
           "structure_revisits"]
