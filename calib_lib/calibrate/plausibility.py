"""Whether fitted parameters lie within their physical range.

A least-squares fit happily returns a value no robot can have when a term
absorbs an effect it does not model (a wrong tool offset, a mislabelled
joint, another error's signature). ``flags`` names every such value. A value
is flagged only when its whole 2-sigma interval (value +- 2 standard
errors; fixed parameters count as exact) lies outside the range, so noise
alone does not raise a flag.

Ranges (each a named constant with its reasoning):

- lengths (d, a, the tool point): a change over ``MAX_LENGTH_CHANGE_M``;
- angles (theta offsets, alpha, beta): a change over ``MAX_ANGLE_CHANGE_RAD``;
- compliances: negative (the arm bends upwards under its weight), or above
  ``MAX_COMPLIANCE``;
- the thermal coefficient: outside ``THERMAL_RANGE_PER_K``;
- joint-periodic errors: an amplitude sqrt(a^2 + b^2) over ``MAX_HARMONIC_RAD``;
- base drift rates: over ``MAX_DRIFT_RAD_PER_H`` or ``MAX_DRIFT_M_PER_H``.

The base transform (robot base to tracker) is wherever the tracker stands:
its only range is the tracker's, ``MAX_BASE_DISTANCE_M``
(``plausibility_findings`` checks it).
"""

from __future__ import annotations

import numpy as np

from calib_lib.calibrate import terms

#: UR5 factory calibrations change lengths by 0.1-0.4 mm (data/reference/
#: ur-factory-calibrations); 5 mm is beyond any manufacturing tolerance: a
#: wrong nominal model or tool offset in dataset.yaml, or an absorbed effect
MAX_LENGTH_CHANGE_M = 5e-3
#: factory twists and offsets are 0.3-3 mrad; 1 degree (17 mrad) is a wrong
#: joint zero or model, not a manufacturing error
MAX_ANGLE_CHANGE_RAD = np.radians(1.0)
#: a compliance of 1e-4 rad/(N m) is a joint stiffness of 1e4 N m/rad, 10x
#: below the harmonic drives of a UR5 (about 1e5 N m/rad): 40 N m of gravity
#: torque would deflect the tool by millimetres
MAX_COMPLIANCE = 1e-4
#: linear expansion of structural materials: steel 12, aluminium 23,
#: magnesium 26 ppm/K; 50 ppm/K is beyond any metal arm, below 0 shrinks
THERMAL_RANGE_PER_K = (0.0, 50e-6)
#: a harmonic drive's transmission error is about 1 arcmin (0.3 mrad) peak,
#: an encoder's eccentricity error less; 1 mrad is 1 mm at 1 m reach
MAX_HARMONIC_RAD = 1e-3
#: a base warming up moves by tens of um (urad) over an hour; a mm or mrad
#: per hour is a loose base or stand, not a drift to calibrate
MAX_DRIFT_M_PER_H = 1e-3
MAX_DRIFT_RAD_PER_H = 1e-3
#: laser trackers measure to 40-80 m (Leica AT960-LR: 80 m radius); a robot base
#: 100 m from the tracker is a units mix-up of the positions
MAX_BASE_DISTANCE_M = 100.0


def flags(names, values, nominal, std_errors) -> list[str]:
    """Per parameter: why it is implausible, or "".

    Args:
        names: parameter names (``measurement.names``).
        values: fitted values; nominal: nominal values (NaN where none:
            base transform and error terms); std_errors: NaN for fixed ones.
    """
    names = list(names)
    values = np.asarray(values, dtype=float)
    delta = values - np.asarray(nominal, dtype=float)
    se = np.nan_to_num(np.asarray(std_errors, dtype=float), nan=0.0)
    out = [""] * len(names)
    for k, name in enumerate(names):
        out[k] = _flag(name, values[k], delta[k], se[k])
    for k, name in enumerate(names):  # harmonic pairs: the amplitude of sine and cosine
        pair = k + 1 < len(names) and name.startswith("h") and names[k + 1] == name[:-1] + "c"
        if pair:
            amplitude = np.hypot(values[k], values[k + 1])
            error = np.hypot(se[k], se[k + 1])
            if amplitude - 2 * error > MAX_HARMONIC_RAD:
                text = (
                    f"amplitude {amplitude * 1e3:.2f} mrad over {MAX_HARMONIC_RAD * 1e3:g} mrad "
                    "(gear and encoder errors are smaller)"
                )
                out[k] = out[k + 1] = text
    return out


def _flag(name: str, value: float, delta: float, se: float) -> str:
    if terms.is_compliance(name):
        if value + 2 * se < 0:
            return "negative compliance: the joint would bend against gravity (absorbed effect?)"
        if value - 2 * se > MAX_COMPLIANCE:
            return f"compliance over {MAX_COMPLIANCE:g} rad/(N m): a stiffness below 1e4 N m/rad"
        return ""
    if name in terms.THERMAL_NAMES:
        low, high = THERMAL_RANGE_PER_K
        if value + 2 * se < low or value - 2 * se > high:
            return f"{value * 1e6:.1f} ppm/K outside {low * 1e6:g}-{high * 1e6:g} ppm/K"
        return ""
    if name in terms.DRIFT_NAMES:
        angular = name.startswith("drift_r")
        limit = MAX_DRIFT_RAD_PER_H if angular else MAX_DRIFT_M_PER_H
        if abs(value) - 2 * se > limit:
            return f"drift over {limit * 1e3:g} {'mrad' if angular else 'mm'}/h: a loose base?"
        return ""
    if np.isnan(delta):  # base transform, harmonic amplitudes (checked per pair)
        return ""
    if name.startswith(("theta", "alpha", "beta")):
        if abs(delta) - 2 * se > MAX_ANGLE_CHANGE_RAD:
            return f"changed by {np.degrees(delta):.2f} deg (over 1 deg: a wrong joint zero?)"
        return ""
    if abs(delta) - 2 * se > MAX_LENGTH_CHANGE_M:
        return f"changed by {delta * 1e3:.2f} mm (over 5 mm: a wrong nominal model or tool?)"
    return ""
