"""Hybrid calibration: the geometric model plus an rbf MLS-SVR on its residuals.

The geometric model (``models.geometric``) takes what physics explains; an
rbf-kernel MLS-SVR (``calib_lib.mlssvr``) maps the joint angles (rad) to the
remaining x, y, z residual (m), for the level III errors no parameter
describes (gear transmission errors, elasticity beyond the lumped model,
tracker-frame distortions). Its hyperparameters (gamma, lambda and the kernel
width p) come from grouped k-fold CV inside the training data, on a reduced
grid that keeps a fit of 1000 poses to a few seconds; when the best point lies
on an edge of the gamma or lambda axis, the grid is extended past that edge
(one step of its spacing at a time, up to ``MAX_EXTENSIONS`` times) and the
model says so (``KernelSearch.extended``). The kernel width p is not
extended: kernels narrower than its last value (correlation length 0.18
rad) interpolate between neighbouring poses and extrapolate wildly (a
search extended in p predicted 4.5 mm off at a held-out waypoint of the
simulated paper scenario). The residual targets are those of the geometric
fit to all training samples.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib import progress
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import StaticSamples, predict_samples, require_samples
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError, UsageError
from calib_lib.mlssvr import MLSSVR, grid_search, make_folds, nystrom
from calib_lib.robot.robots import Robot

#: reduced search grid: gamma = 2^(-9:4:11), lambda = 2^(-10:4:10) and kernel
#: widths p = 2^(-1:2:5) for joint angles in rad (correlation lengths
#: 1/sqrt(p) of 1.4 to 0.18 rad); residuals in mm
GAMMAS = 2.0 ** np.arange(-9, 12, 4)
LAMS = 2.0 ** np.arange(-10, 11, 4)
PS = 2.0 ** np.arange(-1, 6, 2)
SCALE = 1e3  # residuals are fitted in mm: the search's MSE in mm^2, alpha and b in mm
# (the fit is linear in the residuals, so the hyperparameters chosen do not depend on it)
MAX_EXACT = 2000  # training samples up to which the kernel residual is the exact MLS-SVR
LANDMARKS = 1000  # beyond: the Nystrom MLS-SVR through this many landmark samples
EXTENDED = ("gamma", "lam")  # the axes a search may extend
MAX_EXTENSIONS = 2  # rounds of steps past a grid edge, per search (flat CV surfaces wander)


@dataclass(frozen=True)
class KernelSearch:
    """The grouped-CV search of the kernel residual.

    best: gamma, lam, p and mse (mm^2) of the best point; table: every point
    tried; extended: what was extended past the reduced grid ("" if nothing);
    approximation: "" for the exact MLS-SVR, else its landmarks (``approximation``).
    """

    best: dict
    table: pd.DataFrame
    extended: str
    approximation: str = ""


def kernel_search(q, residual_m, groups, cv: int = 3) -> KernelSearch:
    """Grouped-CV grid search of the rbf MLS-SVR on residuals (m), extending edge optima.

    Args:
        q: (N, n) joint angles in rad; residual_m: (N, 3) m; groups: (N,) labels.
        cv: the grouped folds (contiguous groups: no seed).

    Every point the extensions can reach is scored at once (one eigendecomposition,
    or one set of landmark features, per fold and kernel width serves them all); the
    rounds then read the points of their grids from that table, as if each round
    had been a search of its own.
    """
    if cv < 2:
        raise UsageError(f"cv={cv}: the hybrid model's search needs at least 2 folds")
    folds = min(cv, len(np.unique(groups)))
    if folds < 2:
        raise DatasetError(
            None, "hybrid model: the search needs samples of at least 2 groups, got 1"
        )
    grids = {"gamma": GAMMAS, "lam": LAMS, "p": PS}
    reach = {name: _reach(values) if name in EXTENDED else values for name, values in grids.items()}
    scored = _scored_grid(q, residual_m * SCALE, groups, folds, reach)
    tables, notes = [], []
    while True:
        table = _points(scored, grids)
        tables.append(table)
        best = table.iloc[int(np.argmin(table["mse"].to_numpy()))]
        best = {name: float(2.0 ** best[f"log2_{name}"]) for name in grids} | {
            "mse": float(best["mse"])
        }
        edges = _edges(grids, best)
        if not edges or len(tables) > MAX_EXTENSIONS:  # the first search and the rounds
            break
        for name, side in edges:
            grids[name] = _extended(grids[name], side)
            notes.append(f"{name} to 2^{np.log2(grids[name][0 if side < 0 else -1]):g}")
    table = pd.concat(tables).drop_duplicates(["log2_gamma", "log2_lam", "log2_p"], keep="last")
    extended = "grid extended past its edge: " + ", ".join(notes) if notes else ""
    return KernelSearch(best, table.reset_index(drop=True), extended, approximation(len(q)))


def approximation(n: int) -> str:
    """How the kernel residual of n training samples is solved: "" (exact) or its landmarks."""
    return "" if n <= MAX_EXACT else f"Nystrom, {LANDMARKS} landmarks"


def _landmarks(q: np.ndarray) -> np.ndarray | None:
    """The landmarks of a search on q and of its fits (None: the exact MLS-SVR)."""
    return q[nystrom.landmark_rows(len(q), LANDMARKS)] if len(q) > MAX_EXACT else None


def _reach(values: np.ndarray) -> np.ndarray:
    """The grid with every point that MAX_EXTENSIONS rounds can add past either end."""
    for side in (-1, 1):
        for _ in range(MAX_EXTENSIONS):
            values = _extended(values, side)
    return values


def _scored_grid(q, residual_mm, groups, folds: int, grids: dict) -> pd.DataFrame:
    """CV mse (mm^2) of every grid point, exact up to MAX_EXACT samples, else Nystrom;
    one kernel width at a time (a progress line when it is slow), in the toolbox's order."""
    landmarks = _landmarks(q)
    test_folds = make_folds(len(q), folds, "grouped", groups)
    tables = []
    for p in progress.each(grids["p"], f"kernel residual search ({len(q)} samples): widths"):
        if landmarks is None:
            with warnings.catch_warnings():  # singular points get mse inf: never the best
                warnings.simplefilter("ignore", RuntimeWarning)
                table = grid_search(
                    q,
                    residual_mm,
                    kernel="rbf",
                    gammas=grids["gamma"],
                    lams=grids["lam"],
                    ps=[p],
                    cv=folds,
                    folds="grouped",
                    groups=groups,
                    progress=False,
                ).table
        else:
            table = nystrom.grid_table(
                q, residual_mm, test_folds, landmarks, grids["gamma"], grids["lam"], [p]
            )
        tables.append(table)
    order = ["log2_gamma", "log2_lam", "log2_p"]
    return pd.concat(tables).sort_values(order, kind="stable").reset_index(drop=True)


def _points(scored: pd.DataFrame, grids: dict) -> pd.DataFrame:
    """The rows of ``scored`` on the grids' points, in its (toolbox) order."""
    on = np.ones(len(scored), dtype=bool)
    for name, values in grids.items():
        on &= np.isin(scored[f"log2_{name}"].to_numpy(), np.log2(values))
    return scored[on].reset_index(drop=True)


def _svr(q, residual_mm, hyperparameters: dict, landmarks: np.ndarray | None) -> MLSSVR:
    """The rbf MLS-SVR of residuals (mm) at gamma, lam, p: exact, or through the landmarks."""
    if landmarks is None:
        return MLSSVR(kernel="rbf", **hyperparameters).fit(q, residual_mm)
    alpha, b = nystrom.fit(q, residual_mm, **hyperparameters, landmarks=landmarks)
    return MLSSVR.from_dual(landmarks, alpha, b, kernel="rbf", **hyperparameters)


def kernel_heldout(q, residual_m, groups, hyperparameters: dict, cv: int = 3) -> np.ndarray:
    """Grouped-CV predictions (N, 3) m of the residuals by the MLS-SVR at given gamma, lam, p.

    The folds and the landmarks are those of ``kernel_search`` (grouped, deterministic).
    """
    landmarks = _landmarks(q)
    predicted = np.empty_like(np.asarray(residual_m, dtype=float))
    folds = make_folds(len(q), min(cv, len(np.unique(groups))), "grouped", groups)
    for test in progress.each(folds, "kernel residual: held-out folds"):
        train = np.setdiff1d(np.arange(len(q)), test)
        svr = _svr(q[train], residual_m[train] * SCALE, hyperparameters, landmarks)
        predicted[test] = svr.predict(q[test]) / SCALE
    return predicted


def _edges(grids: dict, best: dict) -> list[tuple[str, int]]:
    """(name, -1 or +1) of each extendable axis whose best value is its lowest or highest."""
    out = []
    for name in EXTENDED:
        values = grids[name]
        if len(values) > 1 and np.isclose(best[name], values[0]):
            out.append((name, -1))
        elif len(values) > 1 and np.isclose(best[name], values[-1]):
            out.append((name, 1))
    return out


def _extended(values: np.ndarray, side: int) -> np.ndarray:
    """The grid with one more point of its log spacing past the low (-1) or high (+1) end."""
    step = values[1] / values[0]
    return np.r_[values[0] / step, values] if side < 0 else np.r_[values, values[-1] * step]


@dataclass(frozen=True, eq=False)
class HybridModel:
    """p = geometric(q) + Q MLS-SVR(q) / 1000 (m, tracker frame; Q = I as fitted).

    Attributes:
        geometric: the fitted geometric model.
        svr: the fitted rbf MLS-SVR (inputs q in rad, outputs residual in mm);
            ``hyperparameters`` gives its gamma, lam and p.
        search: the hyperparameter search (or None when they were given).
        residual_rotation: Q (3, 3), which turns the residual from the tracker
            frame of the fit into that of a later session (``registration``);
            None (the identity) for the fitted model.
    """

    geometric: GeometricModel
    svr: MLSSVR
    search: KernelSearch | None = None
    residual_rotation: np.ndarray | None = None
    method = "hybrid"

    @property
    def robot(self) -> Robot:
        return self.geometric.robot

    @property
    def terms(self) -> Terms:
        """The geometric part's terms, with the kernel residual."""
        return replace(self.geometric.terms, kernel=True)

    @property
    def conditions(self) -> tuple[str, ...]:
        """The sample conditions ``predict`` uses (those of the geometric part)."""
        return self.geometric.conditions

    @classmethod
    def fit(
        cls,
        samples: StaticSamples,
        robot: Robot,
        compliance: bool = False,
        robust: bool | str = False,
        cv: int = 3,
        gamma: float | None = None,
        lam: float | None = None,
        p: float | None = None,
        **terms,
    ) -> HybridModel:
        """Fit the geometric model, then the MLS-SVR to its residuals.

        Args:
            compliance, robust: options of the geometric model; ``terms``: its
                error terms (harmonics, temperature, drift).
            cv: grouped CV folds of the hyperparameter search.
            gamma, lam, p: give all three to skip the search.
        """
        require_samples(samples, 10, "the hybrid model")
        # one BLAS thread: the many small eigendecompositions of the search run
        # 10-20x faster than with threads competing for two cores
        with threadpool_limits(1, user_api="blas"):
            geometric = GeometricModel.fit(
                samples, robot, robust=robust, compliance=compliance, **terms
            )
            return cls._fit(geometric, samples, cv, gamma, lam, p)

    @classmethod
    def _fit(cls, geometric, samples, cv, gamma, lam, p) -> HybridModel:
        inliers = samples.subset(np.setdiff1d(np.arange(len(samples)), geometric.outliers))
        q = inliers.q
        residual_m = inliers.xyz - predict_samples(geometric, inliers)
        search = None
        if gamma is None or lam is None or p is None:
            search = kernel_search(q, residual_m, inliers.group, cv)
            gamma, lam, p = search.best["gamma"], search.best["lam"], search.best["p"]
        svr = _svr(q, residual_m * SCALE, {"gamma": gamma, "lam": lam, "p": p}, _landmarks(q))
        return cls(geometric, svr, search)

    def predict(self, q, temperature=None, time=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad.

        temperature (deg C) and time (s): conditions of the geometric part's terms.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        residual = self.svr.predict(q) / SCALE
        if self.residual_rotation is not None:
            residual = residual @ self.residual_rotation.T
        return self.geometric.predict(q, temperature, time) + residual

    @property
    def hyperparameters(self) -> dict:
        return {"gamma": self.svr.gamma, "lam": self.svr.lam, "p": self.svr.p}

    def to_dict(self) -> dict:
        """The model's spec; "residual_rotation" only for a re-registered model."""
        spec = {
            "method": self.method,
            "geometric": self.geometric.to_dict(),
            "svr": {
                **self.hyperparameters,
                "kernel": "rbf",
                "residual_unit": "mm",
                "X_fit": self.svr.X_fit_.tolist(),
                "alpha": self.svr.alpha_.tolist(),
                "b": self.svr.b_.tolist(),
            },
        }
        if self.residual_rotation is not None:
            spec["residual_rotation"] = self.residual_rotation.tolist()
        return spec

    @classmethod
    def from_dict(cls, spec: dict) -> HybridModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        geometric = GeometricModel.from_dict(fields.value(spec, "geometric"))
        s = fields.value(spec, "svr")
        fields.choice(s, "kernel", ("rbf",))
        fields.choice(s, "residual_unit", ("mm",))
        x_fit = fields.array(s, "X_fit", (None, geometric.robot.n_joints), 100.0)
        svr = MLSSVR.from_dual(
            x_fit,
            fields.array(s, "alpha", (len(x_fit), 3)),
            fields.array(s, "b", (3,), fields.MAX_POSITION_M * SCALE),
            gamma=fields.number(s, "gamma", 0.0, np.inf),
            lam=fields.number(s, "lam", 0.0, np.inf),
            kernel="rbf",
            p=fields.number(s, "p", 0.0, np.inf),
        )
        turned = None
        if spec.get("residual_rotation") is not None:
            turned = fields.rotation(spec, "residual_rotation")
        return cls(geometric, svr, residual_rotation=turned)
