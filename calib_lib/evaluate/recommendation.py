"""Which model a run recommends: one rule for notebook 04, the summary page and the headline.

The lowest held-out mean 3D error, rounded to ``DIGITS`` decimals of um (0.1 um,
as the reports print it): a difference that the reports cannot show is no reason to
take the more complex model, so a tie goes to the simpler one
(``specs.SIMPLER_FIRST``). The nominal model is a candidate: when no
calibrated model predicts held-out poses better, the recommendation is not to
calibrate.
"""

from __future__ import annotations

from calib_lib.calibrate.models.specs import SIMPLER_FIRST

DIGITS = 1  # decimals of um: the reports print held-out errors to 0.1 um


def recommended(holdout: dict) -> str:
    """The recommended label of {label: held-out statistics with "mean3d_um" (um)}.

    The labels are model labels (``specs.SPECS``); ValueError for any other
    (the simulated ``noise_floor`` is no model) or for no label at all.
    """
    unknown = sorted(set(holdout) - set(SIMPLER_FIRST))
    if unknown or not holdout:
        raise ValueError(
            f"held-out statistics: expected model labels of {', '.join(SIMPLER_FIRST)}, "
            f"got {', '.join(unknown) if unknown else 'none'}"
        )
    return min(
        holdout,
        key=lambda label: (round(holdout[label]["mean3d_um"], DIGITS), SIMPLER_FIRST.index(label)),
    )
