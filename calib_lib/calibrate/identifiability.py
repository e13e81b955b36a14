"""Which parameters a set of measurements can identify, and how well.

Everything works on an identification Jacobian J (N, 3, P) (d measured
position / d parameter, as ``MeasurementModel.jacobian`` gives) stacked into
(3N, P), with its columns scaled to unit length (so that the result does not
depend on units; a column that is numerically zero stays zero).

- ``select``: a deterministic minimal identifiable subset: parameters in a
  documented priority order (``measurement.priority``), each kept when its
  scaled column has a component of relative size > ``tol`` outside the span
  of the columns kept before it (Gram-Schmidt with a fixed order, i.e. QR
  with column pivoting by priority instead of by norm). A dropped parameter
  is reported with the kept parameters that explain its column.
- ``analyse``: singular values of the scaled Jacobian, numerical rank,
  condition number, the observability indices O1-O4, and the unidentifiable
  directions (right singular vectors of the vanishing singular values, named
  by their largest components).
- ``standard_errors``: sigma^2 (J'J)^-1 of the identified parameters from the
  residual variance.

Observability indices (Nahvi and Hollerbach 1996, "The noise amplification
index for optimal pose selection in robot calibration", ICRA), with
singular values s_1 >= ... >= s_m of the scaled Jacobian of m parameters
and N poses:

- O1 = (s_1 s_2 ... s_m)^(1/m) / sqrt(N) (Borm and Menq),
- O2 = s_m / s_1 (inverse condition number, Driels and Pathre),
- O3 = s_m (minimum singular value, Nahvi et al.),
- O4 = s_m^2 / s_1 (noise amplification index).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: relative size of the new component below which a column adds no direction
DEFAULT_TOL = 1e-3


def stacked(jac) -> np.ndarray:
    """(3N, P) from (N, 3, P); a 2-D array is returned as is."""
    jac = np.asarray(jac, dtype=float)
    return jac.reshape(-1, jac.shape[-1]) if jac.ndim == 3 else jac


def column_scaled(jac) -> tuple[np.ndarray, np.ndarray]:
    """(J with unit-length columns, the column norms); zero columns stay zero."""
    a = stacked(jac)
    norms = np.linalg.norm(a, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    return a / safe, norms


@dataclass(frozen=True)
class Selection:
    """Result of ``select``: the kept parameters and why the others were fixed.

    Attributes:
        names: all parameter names, in the Jacobian's column order.
        free: (P,) bool, the identifiable subset.
        residual: (P,) the relative size of each column's component outside
            the span of the kept columns before it (1 for the first, ~0 for
            an exact dependency).
        reasons: dropped name -> text naming the kept parameters it depends on.
    """

    names: tuple[str, ...]
    free: np.ndarray
    residual: np.ndarray
    reasons: dict

    @property
    def fixed_names(self) -> list[str]:
        return [n for n, f in zip(self.names, self.free, strict=True) if not f]

    @property
    def free_names(self) -> list[str]:
        return [n for n, f in zip(self.names, self.free, strict=True) if f]


def select(jac, names, order=None, tol: float = DEFAULT_TOL, always_fixed=()) -> Selection:
    """A minimal identifiable subset of parameters, chosen in a fixed priority order.

    Args:
        jac: (N, 3, P) or (3N, P) identification Jacobian.
        names: P parameter names of the columns.
        order: names in priority order (default: column order); names missing
            from it are considered after it, in column order.
        tol: a column is kept when its component outside the span of the
            columns kept before it has relative length > tol.
        always_fixed: names fixed whatever the data (e.g. by the user).
    """
    names = tuple(names)
    a, _ = column_scaled(jac)
    order = list(order or names)
    order += [n for n in names if n not in order]
    index = {n: k for k, n in enumerate(names)}
    basis = np.zeros((a.shape[0], 0))
    kept: list[int] = []
    free = np.zeros(len(names), dtype=bool)
    residual = np.zeros(len(names))
    reasons = {}
    for name in order:
        k = index[name]
        column = a[:, k]
        r = column.copy()
        for _ in range(2):  # Gram-Schmidt twice: orthogonal to working precision
            r -= basis @ (basis.T @ r)
        size = float(np.linalg.norm(r))
        residual[k] = size
        if name in always_fixed:
            reasons[name] = "fixed by the user"
        elif size > tol and np.linalg.norm(column) > 0:
            free[k] = True
            kept.append(k)
            basis = np.column_stack([basis, r / size])
        else:
            reasons[name] = _dependency(a, k, kept, names, size)
    return Selection(names, free, residual, reasons)


def _dependency(a, k, kept, names, size) -> str:
    """Text: the column k as a combination of the kept columns (largest terms)."""
    if np.linalg.norm(a[:, k]) == 0:
        return "no effect on the measured positions (zero column)"
    if not kept:
        return "no effect on the measured positions"
    basis = a[:, kept]
    coef = np.linalg.solve(basis.T @ basis, basis.T @ a[:, k])
    top = np.argsort(-np.abs(coef))[:3]
    terms = ", ".join(f"{names[kept[j]]} ({coef[j]:+.2f})" for j in top if abs(coef[j]) > 1e-3)
    return (
        f"not separable from the parameters before it (unexplained part {size:.1e}); "
        f"its effect is that of {terms or 'nothing'} (unit-scaled columns)"
    )


def observability(singular_values, n_poses: int) -> dict:
    """O1-O4 of singular values s_1 >= ... >= s_m (see the module docstring)."""
    s = np.sort(np.asarray(singular_values, dtype=float))[::-1]
    if s.size == 0 or s[-1] <= 0:
        return {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0}
    return {
        "O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(n_poses)),
        "O2": float(s[-1] / s[0]),
        "O3": float(s[-1]),
        "O4": float(s[-1] ** 2 / s[0]),
    }


@dataclass(frozen=True)
class Analysis:
    """Result of ``analyse`` for one Jacobian and one parameter subset.

    Attributes:
        names: the analysed parameters.
        singular_values: of the unit-column-scaled Jacobian, descending.
        rank: number of singular values above tol * s_1.
        condition: s_1 / s_rank of the kept (rank) part; inf if rank-deficient
            as a whole is reported in ``condition_all``.
        condition_all: s_1 / s_m over all analysed parameters.
        indices: O1-O4 over the analysed parameters.
        directions: one row per vanishing singular value: its value and the
            largest components of its right singular vector.
    """

    names: tuple[str, ...]
    singular_values: np.ndarray
    rank: int
    condition: float
    condition_all: float
    indices: dict
    directions: list

    def to_dict(self) -> dict:
        return {
            "parameters": list(self.names),
            "singular_values": self.singular_values.tolist(),
            "rank": self.rank,
            "condition": self.condition,
            "condition_all": self.condition_all,
            "observability": self.indices,
            "unidentifiable_directions": self.directions,
        }


def analyse(jac, names, subset=None, tol: float = DEFAULT_TOL, n_poses=None) -> Analysis:
    """Singular values, rank, condition, O1-O4 and null directions of a scaled Jacobian.

    Args:
        jac: (N, 3, P) or (3N, P).
        names: P names; subset: bool mask or names to analyse (default all).
        tol: singular values below tol * s_1 count as zero.
        n_poses: N of O1 (default: rows / 3).
    """
    names = list(names)
    if subset is None:
        mask = np.ones(len(names), dtype=bool)
    elif np.asarray(subset).dtype == bool:
        mask = np.asarray(subset)
    else:
        mask = np.isin(names, list(subset))
    a, _ = column_scaled(stacked(jac)[:, mask])
    used = [n for n, m in zip(names, mask, strict=True) if m]
    _, s, vt = np.linalg.svd(a, full_matrices=False)
    rank = int(np.sum(s > tol * s[0])) if s.size and s[0] > 0 else 0
    directions = []
    for j in range(rank, len(s)):
        v = vt[j]
        top = np.argsort(-np.abs(v))[:4]
        directions.append(
            {
                "singular_value": float(s[j]),
                "combination": {used[i]: round(float(v[i]), 3) for i in top if abs(v[i]) > 0.05},
            }
        )
    n = n_poses if n_poses is not None else a.shape[0] // 3
    return Analysis(
        names=tuple(used),
        singular_values=s,
        rank=rank,
        condition=float(s[0] / s[rank - 1]) if rank else float("inf"),
        condition_all=float(s[0] / s[-1]) if s[-1] > 0 else float("inf"),
        indices=observability(s, n),
        directions=directions,
    )


def standard_errors(jac, residuals, n_params=None) -> tuple[np.ndarray, float]:
    """(standard errors (P,), residual sigma) from sigma^2 (J'J)^-1.

    Args:
        jac: (N, 3, P) or (3N, P) Jacobian of the identified parameters at the solution.
        residuals: (N, 3) or (3N,) residuals (m).
        n_params: degrees of freedom used (default P).
    """
    a = stacked(jac)
    r = np.asarray(residuals, dtype=float).ravel()
    p = a.shape[1] if n_params is None else n_params
    dof = max(len(r) - p, 1)
    sigma = float(np.sqrt(r @ r / dof))
    scaled, norms = column_scaled(a)
    cov_scaled = np.linalg.pinv(scaled.T @ scaled)
    safe = np.where(norms > 0, norms, np.inf)
    cov = cov_scaled / np.outer(safe, safe)
    return sigma * np.sqrt(np.clip(np.diag(cov), 0, None)), sigma


def clustered_standard_errors(jac, residuals, groups) -> np.ndarray:
    """Standard errors (P,) of a least-squares fit whose samples come in correlated groups.

    Samples of one group (a dwell: about ten tracker samples of one visit)
    share the visit's error, so sigma^2 (J'J)^-1 would count them as
    independent and come out about sqrt(group size) too small. The cluster-
    robust sandwich (J'J)^-1 (sum_g J_g' u_g u_g' J_g) (J'J)^-1 does not
    assume that; u_g = (I - H_gg)^(-1/2) r_g undoes the shrinking of a
    group's residuals by its own leverage H_gg (Bell and McCaffrey's CR2,
    which keeps the estimate unbiased with a few dozen groups).

    Args:
        jac: (N, k, P) Jacobian rows of each sample; residuals: (N, k); groups: (N,).
    """
    jac = np.asarray(jac, dtype=float)
    residuals = np.asarray(residuals, dtype=float).reshape(len(jac), -1)
    scaled, norms = column_scaled(jac.reshape(-1, jac.shape[2]))
    safe = np.where(norms > 0, norms, np.inf)
    inverse = np.linalg.pinv(scaled.T @ scaled)
    scaled = scaled.reshape(jac.shape)
    meat = np.zeros_like(inverse)
    for label in np.unique(np.asarray(groups)):
        rows = np.asarray(groups) == label
        a = scaled[rows].reshape(-1, jac.shape[2])
        values, vectors = np.linalg.eigh(np.eye(len(a)) - a @ inverse @ a.T)
        adjust = (vectors / np.sqrt(np.clip(values, 1e-12, None))) @ vectors.T
        score = a.T @ (adjust @ residuals[rows].ravel())
        meat += np.outer(score, score)
    cov = inverse @ meat @ inverse / np.outer(safe, safe)
    return np.sqrt(np.clip(np.diag(cov), 0, None))
