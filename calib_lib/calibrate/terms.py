"""Error terms of the geometric model beyond geometry: names, checks and basis functions.

Each term is optional and adds one block of parameters to the measurement
model (``calib_lib.calibrate.measurement``), appended after the geometry:

- joint-periodic errors, one pair per (joint j, order k): the arm's joint
  angle is the reading plus ``a_jk sin(k q_j) + b_jk cos(k q_j)`` (rad),
  parameters ``h{j}_{k}s`` (a) and ``h{j}_{k}c`` (b). Order 1 is the
  eccentricity of an encoder disc or of the output bearing; higher orders
  are the cyclic transmission error of the gear stages (a harmonic drive's
  flexspline and wave generator give multiples of the reduction's tooth
  counts per output turn);
- temperature: one coefficient ``kappa`` (1/K): every length of the arm and
  the tool grows by kappa (T - T_ref), i.e. the base-frame tool position is
  scaled by 1 + kappa (T - T_ref) about the base origin (exact for a uniform
  growth; aluminium links: 23 ppm/K). T (deg C) is the sample's measured
  temperature, T_ref the mean over the training samples;
- time drift: the robot base moves slowly in the tracker frame during the
  recording (floor and stand warming up): a rotation-vector rate
  ``drift_rx, drift_ry, drift_rz`` (rad/h) applied about the tracker
  origin, exp([r (t - t_ref)]x), and a translation rate ``drift_x, drift_y,
  drift_z`` (m/h), linear in the sample time t about t_ref, the mean over
  the training samples.

The gravity compliance (rad per N m) is the first such block: one parameter
``c{j}`` per joint j of ``gravity.compliance_joints`` (``c2, c3`` of a UR-type
arm; of another chain the joints its stated mass model loads most), the
joint turning by c_j tau_j under the gravity torque tau of
``calib_lib.robot.gravity`` (``compliance_names``). ``Terms`` names the
blocks a model has (and whether the kernel residual of ``models.hybrid``
sits on top): the one value that the fit's options, the measurement model,
the choice of ``auto`` and the model files all use.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from calib_lib.robot import gravity
from calib_lib.robot.robots import Robot

if TYPE_CHECKING:
    import pandas as pd

    from calib_lib.calibrate.domain import Domain

MAX_ORDER = 200  # harmonic orders beyond this are far above the joints' encoder/gear periods
THERMAL_NAMES = ("kappa",)
DRIFT_NAMES = ("drift_rx", "drift_ry", "drift_rz", "drift_x", "drift_y", "drift_z")
SECONDS_PER_HOUR = 3600.0
SWITCHES = ("compliance", "temperature", "drift")  # the terms that are on or off


@dataclass(frozen=True)
class Terms:
    """The error terms of a model beyond the geometry and base transform.

    compliance, temperature, drift: whether the compliances (``compliance_names``),
    kappa and the drift rates are parameters; harmonics: (joint from 1, order)
    pairs of joint-periodic errors; kernel: the kernel residual of ``models.hybrid`` on top (no
    parameter of the measurement model).
    """

    compliance: bool = False
    temperature: bool = False
    drift: bool = False
    harmonics: tuple[tuple[int, int], ...] = ()
    kernel: bool = False

    def names(self, robot: Robot) -> list[str]:
        """Names of the terms' parameters on the robot: compliance, joint-periodic, thermal,
        drift."""
        return (
            (compliance_names(robot) if self.compliance else [])
            + harmonic_names(self.harmonics)
            + (list(THERMAL_NAMES) if self.temperature else [])
            + (list(DRIFT_NAMES) if self.drift else [])
        )

    def geometric_options(self) -> dict:
        """Options of ``GeometricModel.fit`` for these terms (the ones in use)."""
        out = {name: True for name in SWITCHES if getattr(self, name)}
        if self.harmonics:
            out["harmonics"] = self.harmonics
        return out

    def label(self) -> str:
        parts = ["geometric", *(name for name in SWITCHES if getattr(self, name))]
        if self.harmonics:
            parts.append(f"{len(self.harmonics)} joint-periodic")
        if self.kernel:
            parts.append("kernel")
        return " + ".join(parts)

    def to_dict(self) -> dict:
        return {
            **{name: getattr(self, name) for name in SWITCHES},
            "harmonics": [list(pair) for pair in self.harmonics],
            "kernel": self.kernel,
        }

    @classmethod
    def from_dict(cls, spec, n_joints: int = 6) -> Terms:
        """The Terms of ``to_dict``; ValueError naming what is wrong (``check_harmonics``)."""
        keys = (*SWITCHES, "harmonics", "kernel")
        if not isinstance(spec, dict) or set(spec) != set(keys):
            raise ValueError(f"terms: expected the keys {', '.join(keys)}")
        for name in (*SWITCHES, "kernel"):
            if not isinstance(spec[name], bool):
                raise ValueError(f"terms: {name}: expected true or false, got {spec[name]!r}")
        flags = {name: spec[name] for name in (*SWITCHES, "kernel")}
        return cls(**flags, harmonics=check_harmonics(spec["harmonics"], n_joints))


NO_TERMS = Terms()  # the geometry and base transform alone


def compliance_names(robot: Robot) -> list[str]:
    """``c{j}`` per joint j of ``gravity.compliance_joints``: its compliance in rad/(N m)."""
    return [f"c{j}" for j in gravity.compliance_joints(robot)]


def is_compliance(name: str) -> bool:
    """Whether a parameter name is a compliance of ``compliance_names``."""
    return re.fullmatch(r"c[1-9][0-9]*", name) is not None


def check_harmonics(pairs, n_joints: int = 6) -> tuple[tuple[int, int], ...]:
    """(joint, order) pairs as a tuple of int pairs; ValueError naming what is wrong.

    Joints count from 1; orders are positive integers up to ``MAX_ORDER``; no
    pair may repeat.
    """
    try:
        raw = [tuple(p) for p in pairs]
    except TypeError:
        raise ValueError(f"harmonics: expected (joint, order) pairs, got {pairs!r}") from None
    out = []
    for pair in raw:
        ok = len(pair) == 2 and all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) for v in pair
        )
        if not ok:
            raise ValueError(f"harmonics: {pair!r} is not a (joint, order) pair of integers")
        joint, order = int(pair[0]), int(pair[1])
        if not 1 <= joint <= n_joints:
            raise ValueError(f"harmonics: joint {joint} is not one of 1..{n_joints}")
        if not 1 <= order <= MAX_ORDER:
            raise ValueError(f"harmonics: order {order} of joint {joint} is not in 1..{MAX_ORDER}")
        if (joint, order) in out:
            raise ValueError(f"harmonics: ({joint}, {order}) is listed twice")
        out.append((joint, order))
    return tuple(out)


def harmonic_names(pairs) -> list[str]:
    """``h{j}_{k}s``, ``h{j}_{k}c`` per pair: the sine and cosine amplitudes (rad)."""
    return [f"h{j}_{k}{part}" for j, k in pairs for part in "sc"]


def harmonic_basis(q, pairs) -> np.ndarray:
    """(N, 2H) values sin(k q_j), cos(k q_j) per pair, in ``harmonic_names`` order."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    columns = []
    for joint, order in pairs:
        angle = order * q[:, joint - 1]
        columns += [np.sin(angle), np.cos(angle)]
    return np.column_stack(columns) if columns else np.zeros((len(q), 0))


def harmonic_columns(per_joint, q, pairs) -> np.ndarray:
    """(N, 3, 2H): d / d amplitudes of a quantity whose d / d q_j is per_joint (N, 3, n).

    A pair's amplitudes act through its joint angle: d q_j / d a_jk = sin(k q_j),
    d q_j / d b_jk = cos(k q_j) (``harmonic_basis``); q: (N, n) readings in rad.
    """
    joints = [joint - 1 for joint, _ in pairs for _ in "sc"]
    return per_joint[:, :, joints] * harmonic_basis(q, pairs)[:, None, :]


def harmonic_angles(q, pairs, coefficients, measured: Domain | None = None) -> np.ndarray:
    """Joint angle errors (N, n) in rad of the pairs' amplitudes (2H,) (``harmonic_names``).

    measured: the model's domain; a pair whose period its joint's range covers fewer than
    COVERED_PERIODS times (``Domain.admits``) is held at its value at the nearest measured reading
    (``Domain.nearest``) outside that range.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    terms = harmonic_basis(q, pairs)
    if measured is not None:
        held = [
            column
            for h, (j, k) in enumerate(pairs)
            if not measured.admits(j, k)
            for column in (2 * h, 2 * h + 1)
        ]
        if held:
            terms[:, held] = harmonic_basis(measured.nearest(q), pairs)[:, held]
    terms = terms * np.asarray(coefficients, dtype=float)
    for h, (joint, _) in enumerate(pairs):
        out[:, joint - 1] += terms[:, 2 * h] + terms[:, 2 * h + 1]
    return out


def condition(values, n: int, what: str, reference: float, unit: float = 1.0) -> np.ndarray:
    """(values - reference) / unit as (n,) floats; zeros when values is None.

    ValueError when values are not n finite numbers (``what`` names them).
    """
    if values is None:
        return np.zeros(n)
    values = np.asarray(values, dtype=float)
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise ValueError(f"{what}: expected {n} finite values, got shape {values.shape}")
    return (values - reference) / unit


def thermal_table(chain, kappa: float, std_error: float) -> pd.DataFrame:
    """Growth per kelvin (um/K) of each nonzero link length and of the tool point.

    chain: the nominal parameters of ``kinematics.param_names`` (d and a
    of each joint, the tool point last); kappa (1/K) and its standard error.
    One row per length: length_m, growth_um_per_k, std_error_um_per_k, and
    the row ``strain (ppm/K)`` with kappa itself.
    """
    import pandas as pd  # tables only: a model's fit and predictions need none

    chain = np.asarray(chain, dtype=float)
    rows = chain[:-3].reshape(-1, 5)
    lengths = {}
    for i, (_, d, a, _, _) in enumerate(rows, start=1):
        lengths |= {f"d{i}": abs(d), f"a{i}": abs(a)}
    lengths = {k: v for k, v in lengths.items() if v > 1e-6}
    lengths["tool"] = float(np.linalg.norm(chain[-3:]))
    table = pd.DataFrame(
        {
            "length_m": list(lengths.values()),
            "growth_um_per_k": [kappa * v * 1e6 for v in lengths.values()],
            "std_error_um_per_k": [std_error * v * 1e6 for v in lengths.values()],
        },
        index=pd.Index(list(lengths), name="length"),
    )
    table.loc["strain (ppm/K)"] = [np.nan, kappa * 1e6, std_error * 1e6]
    return table
