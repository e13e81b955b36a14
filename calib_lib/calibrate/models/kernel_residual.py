"""The hybrid's kernel residual: its grouped-CV search, held-out predictions and fit.

An rbf MLS-SVR (``calib_lib.mlssvr``) maps the joint angles (rad) to the
residuals of a geometric model (fitted in mm). Its hyperparameters (gamma,
lambda and the kernel width p) come from grouped k-fold CV inside the training
data, on a reduced grid; when the best point lies on an edge of the gamma or
lambda axis, the grid is extended past that edge (one step of its spacing at a
time, up to ``MAX_EXTENSIONS`` times) and the search says so
(``KernelSearch.extended``). The kernel width p is not extended: kernels
narrower than its last value (correlation length 0.18 rad) interpolate between
neighbouring poses and extrapolate wildly (a search extended in p predicted
4.5 mm off at a held-out waypoint of the simulated paper scenario).

Up to ``MAX_EXACT`` training samples the MLS-SVR is exact (O(N^3)); above, it
runs through ``LANDMARKS`` landmark samples (``mlssvr.nystrom``, O(N M^2)), so
that its cost grows linearly with the samples (``KernelSearch.approximation``).
"""

from __future__ import annotations

import hashlib
import warnings
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pandas as pd

from calib_lib import progress
from calib_lib.calibrate.models.fields import KERNEL_SCALE as SCALE
from calib_lib.errors import DatasetError, UsageError
from calib_lib.mlssvr import MLSSVR, grid_search, make_folds, nystrom

#: reduced search grid: gamma = 2^(-9:4:11), lambda = 2^(-10:4:10) and kernel
#: widths p = 2^(-1:2:5) for joint angles in rad (correlation lengths
#: 1/sqrt(p) of 1.4 to 0.18 rad); residuals in mm
GAMMAS = 2.0 ** np.arange(-9, 12, 4)
LAMS = 2.0 ** np.arange(-10, 11, 4)
PS = 2.0 ** np.arange(-1, 6, 2)
MAX_EXACT = 2000  # training samples up to which the kernel residual is the exact MLS-SVR
LANDMARKS = 1000  # beyond: the Nystrom MLS-SVR through this many landmark samples
EXTENDED = ("gamma", "lam")  # the axes a search may extend
MAX_EXTENSIONS = 2  # rounds of steps past a grid edge, per search (flat CV surfaces wander)
MEMO_SIZE = 16  # searches a process keeps, the most recent (each a table of a few hundred rows)


@dataclass(frozen=True)
class KernelSearch:
    """The grouped-CV search of the kernel residual.

    best: gamma, lam, p and mse (mm^2) of the best point; table: every point
    tried; extended: what was extended past the reduced grid ("" if nothing);
    approximation: "" for the exact MLS-SVR, else its landmarks (``approximation``).
    A search may be shared by several models (``kernel_search``): never change it.
    """

    best: dict
    table: pd.DataFrame
    extended: str
    approximation: str = ""

    def note(self) -> str:
        """What the search extended past its grid and its landmarks, or "" (neither)."""
        return "; ".join(n for n in (self.extended, self.approximation) if n)


_searches: OrderedDict[str, KernelSearch] = OrderedDict()  # content key -> search


def kernel_search(q, residual_m, groups, cv: int = 3) -> KernelSearch:
    """Grouped-CV grid search of the rbf MLS-SVR on residuals (m), extending edge optima.

    Args:
        q: (N, n) joint angles in rad; residual_m: (N, 3) m; groups: (N,) labels.
        cv: the grouped folds (contiguous groups: no seed).

    Every point the extensions can reach is scored at once (one eigendecomposition,
    or one set of landmark features, per fold and kernel width serves them all); the
    rounds then read the points of their grids from that table, as if each round
    had been a search of its own. A search of the same inputs made earlier in the
    process is returned again (``MEMO_SIZE``): auto's kernel stage and the
    ablation's "geometric + kernel" search the same residuals in every fold.
    """
    if cv < 2:
        raise UsageError(f"cv={cv}: the hybrid model's search needs at least 2 folds")
    q, residual_m = np.asarray(q, dtype=float), np.asarray(residual_m, dtype=float)
    labels = np.unique(np.asarray(groups), return_inverse=True)[1]  # the folds' partition
    key = _content_key(q, residual_m, labels, cv, MAX_EXACT, LANDMARKS, GAMMAS, LAMS, PS)
    search = _searches.pop(key, None) or _search(q, residual_m, groups, cv)
    _searches[key] = search  # the most recent last
    while len(_searches) > MEMO_SIZE:
        _searches.popitem(last=False)
    return search


def _content_key(*values) -> str:
    """SHA-256 of arrays (dtype, shape, bytes) and plain values, in order."""
    h = hashlib.sha256()
    for value in values:
        if isinstance(value, np.ndarray):
            value = np.ascontiguousarray(value)
            h.update(f"{value.dtype.str}{value.shape}".encode())
            h.update(value.tobytes())
        else:
            h.update(repr(value).encode())
    return h.hexdigest()


def _search(q, residual_m, groups, cv: int) -> KernelSearch:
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


def landmarks_of(q: np.ndarray) -> np.ndarray | None:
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
    landmarks = landmarks_of(q)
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


def fit_svr(q, residual_mm, hyperparameters: dict, landmarks: np.ndarray | None) -> MLSSVR:
    """The rbf MLS-SVR of residuals (mm) at gamma, lam, p: exact, or through the landmarks."""
    if landmarks is None:
        return MLSSVR(kernel="rbf", **hyperparameters).fit(q, residual_mm)
    alpha, b = nystrom.fit(q, residual_mm, **hyperparameters, landmarks=landmarks)
    return MLSSVR.from_dual(landmarks, alpha, b, kernel="rbf", **hyperparameters)


def kernel_heldout(q, residual_m, groups, hyperparameters: dict, cv: int = 3) -> np.ndarray:
    """Grouped-CV predictions (N, 3) m of the residuals by the MLS-SVR at given gamma, lam, p.

    The folds and the landmarks are those of ``kernel_search`` (grouped, deterministic).
    """
    landmarks = landmarks_of(q)
    predicted = np.empty_like(np.asarray(residual_m, dtype=float))
    folds = make_folds(len(q), min(cv, len(np.unique(groups))), "grouped", groups)
    for test in progress.each(folds, "kernel residual: held-out folds"):
        train = np.setdiff1d(np.arange(len(q)), test)
        svr = fit_svr(q[train], residual_m[train] * SCALE, hyperparameters, landmarks)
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
