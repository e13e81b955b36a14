"""What an export says about itself: the model it holds, what that loses against the
recommended model held out, the terms no controller file holds, and implausible DH values.

``export_notes`` gives ``exports.write_all`` its two notes: which model the files hold
(with ``holdout_note``'s comparison where a run knows the held-out errors, and the terms
beyond the joint chain that ``calib compensate`` applies, ``beyond_chain``), and for the DH
files a warning of deltas beyond ``MAX_CONF_LENGTH_M`` or ``MAX_CONF_ANGLE_RAD``
(``controller_flags``): the FK they give is exact, but they are no physical link errors,
and a controller that rounds or range-checks them does not reproduce it.
"""

from __future__ import annotations

import math

from calib_lib.calibrate.exports import geometric_part, ur_deltas
from calib_lib.calibrate.terms import SWITCHES
from calib_lib.robot.robots import Robot

MAX_CONF_LENGTH_M = 1000.0  # a DH length delta of kilometres is no link error
MAX_CONF_ANGLE_RAD = math.radians(5.0)  # nor an angle delta over a few degrees


def beyond_chain(model) -> list[str]:
    """The terms of a model that calibration.conf and kinematics.yaml cannot hold (they
    write the joint chain only): compliance, thermal, drift, joint-periodic, kernel."""
    geo = geometric_part(model)
    terms = model.terms if model.method == "auto" else geo.terms
    extra = [n for n in SWITCHES if getattr(terms, n)]
    extra += ["joint-periodic"] if terms.harmonics else []
    extra += ["kernel residual"] if terms.kernel or model.method == "hybrid" else []
    return extra


def holdout_note(label: str, holdout: dict | None, recommended: str = "", extra=()) -> str:
    """Which model the exports hold and what it loses against the recommended one, held
    out; holdout: {label: statistics with "mean3d_um" (um)} of a run, None when unknown;
    extra: the recommended model's ``beyond_chain`` terms."""
    if not holdout or label not in holdout:
        return f"these files hold the {label} model"
    mine = holdout[label]["mean3d_um"]
    text = f"these files hold the {label} model (held-out mean 3D error {mine:.1f} um)"
    if recommended == label or recommended not in holdout:
        return text + (", the recommended model" if recommended == label else "")
    best = holdout[recommended]["mean3d_um"]
    text += f"; the recommended model, {recommended}, holds out {best:.1f} um"
    if recommended == "nominal":
        return text + ": no calibrated model predicts held-out poses better than the nominal"
    text += f": these files lose {mine - best:.1f} um ({mine / best:.1f} times its error)"
    if recommended == "mlssvr":
        return text + "; mlssvr maps joints to positions: no controller file holds it"
    if extra:
        text += (
            f"; its {', '.join(extra)} terms cannot be written into a controller's kinematics: "
            f"calib compensate models/{recommended}.json applies them to targets"
        )
    return text


def controller_flags(deltas: dict, robot: Robot | None = None) -> list[str]:
    """The DH deltas of ``ur_deltas`` beyond the controller-file limits, as text.

    With the nominal ``robot``, the theta deltas of a run of joints whose nominal axes are
    parallel (twist 0 or pi between them, UR joints 2-4) are judged by their sum, the net
    turn about the common axis direction: each alone is the DH artefact of the far common
    normals (UR's factory files carry about 1 rad each, summing to 1e-4 rad). Angles are
    judged modulo a turn."""
    flags = []
    for key, limit in (("delta_d", MAX_CONF_LENGTH_M), ("delta_a", MAX_CONF_LENGTH_M)):
        flags += [f"{key}[{j}] = {v:.4g} m" for j, v in enumerate(deltas[key], 1) if abs(v) > limit]
    runs = [] if robot is None else parallel_runs(robot)
    joints = range(1, len(deltas["delta_theta"]) + 1)
    alone = [j for j in joints if not any(j in run for run in runs)]
    for key, judged in (("delta_theta", alone), ("delta_alpha", joints)):
        flags += [
            f"{key}[{j}] = {v:.4g} rad ({math.degrees(v):.1f} deg)"
            for j in judged
            if abs(math.remainder(v := deltas[key][j - 1], 2 * math.pi)) > MAX_CONF_ANGLE_RAD
        ]
    for run in runs:
        total = math.remainder(sum(deltas["delta_theta"][j - 1] for j in run), 2 * math.pi)
        if abs(total) > MAX_CONF_ANGLE_RAD:
            joints = f"{run[0]}-{run[-1]}"
            flags.append(
                f"delta_theta[{joints}] sum = {total:.4g} rad ({math.degrees(total):.1f} deg)"
            )
    return flags


def parallel_runs(robot: Robot) -> list[tuple[int, ...]]:
    """Runs of consecutive joints (from 1) whose nominal axes are parallel: twist alpha of
    0 or pi (to 1e-9 rad) from each to the next."""
    runs, current = [], [1]
    for j, alpha in enumerate(robot.alpha[:-1], start=1):
        if abs(math.sin(alpha)) < 1e-9:
            current.append(j + 1)
        else:
            runs.append(tuple(current))
            current = [j + 1]
    runs.append(tuple(current))
    return [r for r in runs if len(r) > 1]


def flags_note(flags: list[str]) -> str:
    """The warning of implausible controller values, or "" without any."""
    if not flags:
        return ""
    return (
        f"WARNING: implausible values for a controller file: {', '.join(flags)} (limits "
        f"{MAX_CONF_LENGTH_M:g} m, {math.degrees(MAX_CONF_ANGLE_RAD):g} deg). The FK they give "
        "is exact (nearly parallel axes put the DH common normals far out and the offsets "
        "cancel), but they are no link errors: a controller that rounds or range-checks them "
        "will not reproduce it. Check the controller before loading, or compensate the "
        "program's targets with calib compensate instead"
    )


def export_notes(model, label: str = "", holdout=None, recommended: str = "", extra=()):
    """(holdout note, controller warning or "") of ``write_all``'s files."""
    label = label or model.method
    held = holdout_note(label, holdout, recommended, extra)
    own = beyond_chain(model)
    if own:  # what the files leave out of the model they hold
        held += (
            f"; they hold its joint chain, not its {', '.join(own)} terms: calib compensate "
            "with its model file applies them"
        )
    return held, flags_note(controller_flags(ur_deltas(model), model.robot))
