"""Error terms chosen by held-out evidence: grouped CV inside the training samples.

A term enters the model only when it lowers the grouped-CV mean 3D error of
the samples it was not fitted to by at least ``MIN_GAIN`` (relative) and the
improvement is significant across the groups, corrected for the number of
candidates tried (``_Evidence``), in three stages on the training samples only:

1. physical switches (``SWITCHES``): the gravity compliance (joints 2 and 3 of a
   UR-type arm, ``gravity.compliance_joints``),
   the thermal growth (when the samples carry a temperature) and the base
   drift over time (when they carry time stamps); forward selection, each
   candidate scored by full nonlinear geometric fits on every inner fold;
2. joint-periodic errors (cyclic transmission and encoder errors): pairs
   (joint, order) for orders 1 to ``MAX_ORDER`` (a pair whose period the
   samples' range of its joint covers fewer than ``domain.COVERED_PERIODS``
   times must bring ``UNCOVERED_GAIN``: ``gains_needed``, ``uncovered_orders``;
   the step takes the largest gain beyond its need), forward selection scored on
   the linearised problem: for each inner fold the stage-1 model's residuals
   are regressed on its free parameters' Jacobian columns plus the
   candidates' columns (d p / d q_j) sin(k q_j), (d p / d q_j) cos(k q_j)
   (one Gauss-Newton step of the joint fit, exact to first order); the
   Gram matrices are formed once, and one block elimination per fold and
   step scores all the hundreds of candidates; one exchange pass then tries
   the other orders of each chosen joint in its place; then each switch is
   judged again beside the chosen joint-periodic terms (nonlinear fits):
   dropped when it no longer passes the rule (the periodic terms can absorb
   what it did), added when it now does (large periodic errors can hide it
   in stage 1);
3. the kernel residual (``models.kernel_residual``) on the residuals of the
   stage-2 model: its hyperparameters by the hybrid's grouped-CV search, then its
   held-out errors at the best point (the same grouped folds) against the
   residuals' own, with every grid point counted as a candidate; above
   ``kernel_residual.MAX_EXACT`` samples through landmarks
   (``mlssvr.nystrom``), so that its cost grows linearly with the samples,
   and the step names them.

The procedure itself is what an outer cross-validation scores
(``evaluate.validation`` with method ``auto``): every choice is made again
inside each outer training part, so the figure reported for ``auto`` is a
held-out figure of the whole procedure.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import ndtri  # the standard normal quantile, as scipy.stats.norm.ppf

from calib_lib import progress
from calib_lib.calibrate.domain import COVERED_PERIODS, Domain
from calib_lib.calibrate.models.base import predict_samples
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import SWITCHES, Terms, harmonic_columns
from calib_lib.folds import random_group_folds
from calib_lib.io import StaticSamples

MIN_GAIN = 0.01  # relative drop of the inner-CV error a term must bring
UNCOVERED_GAIN = 0.05  # ... a joint-periodic term its range does not cover (domain.admits)
ALPHA = 0.05  # false-acceptance rate of one stage's step, over all its candidates
MAX_ORDER = 40  # highest order of a joint-periodic error tried (per revolution)
MAX_HARMONICS = 20  # pairs (joint, order) at most: 40 parameters
INNER_FOLDS = 5
FAMILIES = (*SWITCHES, "harmonics", "kernel")  # what an ablation adds or removes


@dataclass(frozen=True)
class Selection:
    """The chosen terms and the evidence: one row per decision (``_Evidence.judge``).

    steps: dicts with stage, candidate (the best of its step), error_um
    (inner-CV mean 3D error with it), before_um (without it), gain, z,
    z_needed and accepted; kernel: gamma, lam, p of the kernel residual's
    search when it was kept (the final fit reuses them).
    """

    terms: Terms
    steps: list = field(default_factory=list)
    kernel: dict | None = None


def available_switches(samples: StaticSamples) -> list[str]:
    """The switches the samples can support (temperature, drift need their channels)."""
    out = ["compliance"]
    if samples.channels.temperature is not None:
        out.append("temperature")
    if samples.time is not None:
        out.append("drift")
    return out


def select_terms(
    samples: StaticSamples,
    robot,
    seed: int = 0,
    inner_folds: int = INNER_FOLDS,
    min_gain: float = MIN_GAIN,
    kernel: bool = True,
    allowed=FAMILIES,
) -> Selection:
    """Choose the terms by grouped CV on these (training) samples.

    Args:
        samples: the training samples (never the held-out ones).
        robot: nominal robot with the dataset's tool point.
        seed, inner_folds: the inner grouped folds.
        min_gain: relative drop of the inner-CV error a term must bring.
        kernel: consider the kernel residual (stage 3).
        allowed: the term families that may be chosen (an ablation removes one).
    """
    if not allowed:
        return Selection(Terms())
    fits = _InnerFits(samples, robot, random_group_folds(samples.group, inner_folds, seed))
    evidence = _Evidence(samples.group, min_gain)
    terms = Terms()
    current = fits.errors(terms)
    switches = [s for s in available_switches(samples) if s in allowed]
    candidates = list(switches)
    while candidates:
        tried = progress.each(candidates, "auto: switches tried")
        scored = {c: fits.errors(replace(terms, **{c: True})) for c in tried}
        best = min(scored, key=lambda c: scored[c].mean())
        if not evidence.judge("switch", best, current, scored[best], len(scored)):
            break
        terms, current = replace(terms, **{best: True}), scored[best]
        candidates.remove(best)
    if "harmonics" in allowed:
        terms = _select_harmonics(fits, terms, evidence)
        if terms.harmonics:
            terms = _recheck_switches(fits, terms, switches, evidence)
    hyperparameters = None
    if kernel and "kernel" in allowed:
        terms, hyperparameters = _select_kernel(samples, robot, terms, evidence)
    return Selection(terms, evidence.steps, hyperparameters)


class _Evidence:
    """The rule a candidate term must pass, and the record of every decision.

    A candidate is accepted when its held-out errors are lower than without
    it by at least ``min_gain`` (relative, mean 3D) and the improvement is
    significant across the groups: the per-group paired differences of the
    held-out errors have z = mean / (sd / sqrt(G)) above the one-sided
    normal quantile of ALPHA / (candidates tried) (Bonferroni: a stage that
    tries 240 joint-periodic candidates needs z >= 3.5). Samples of one
    group share its errors (one dwell), so groups, not samples, are counted.
    """

    def __init__(self, groups, min_gain: float):
        self.groups = np.unique(np.asarray(groups), return_inverse=True)[1]
        self.min_gain = min_gain
        self.steps: list[dict] = []

    def judge(
        self, stage: str, candidate, before, after, tried: int, min_gain: float | None = None
    ) -> bool:
        """Record and decide one candidate; before, after: per-sample held-out errors (m);
        min_gain: this candidate's own (default the evidence's)."""
        count = np.bincount(self.groups)
        d = np.bincount(self.groups, before - after) / count
        gain = float(np.mean(before - after) / np.mean(before))
        sd = float(np.std(d, ddof=1)) if len(d) > 1 else 0.0
        z = float(np.mean(d) / (sd / np.sqrt(len(d)))) if sd > 0 else 0.0
        needed = float(ndtri(1 - ALPHA / max(tried, 1)))
        min_gain = self.min_gain if min_gain is None else min_gain
        accepted = gain >= min_gain and z >= needed
        self.steps.append(
            {
                "stage": stage,
                "candidate": str(candidate),
                "error_um": float(np.mean(after)) * 1e6,
                "before_um": float(np.mean(before)) * 1e6,
                "gain": gain,
                "z": z,
                "z_needed": needed,
                "gain_needed": min_gain,
                "accepted": bool(accepted),
            }
        )
        return accepted


class _InnerFits:
    """The geometric fit of each inner training part, made once per set of terms."""

    def __init__(self, samples: StaticSamples, robot, folds):
        self.samples, self.robot, self.folds = samples, robot, folds
        self._models: dict = {}

    def model(self, terms: Terms, k: int) -> GeometricModel:
        """The geometric model of ``terms`` fitted without inner fold k."""
        if (terms, k) not in self._models:
            train = np.setdiff1d(np.arange(len(self.samples)), self.folds[k])
            options = terms.geometric_options()
            self._models[terms, k] = GeometricModel.fit(
                self.samples.subset(train), self.robot, **options
            )
        return self._models[terms, k]

    def errors(self, terms: Terms) -> np.ndarray:
        """Per-sample inner-CV 3D errors (N,) in m of the geometric model with these terms."""
        out = np.empty(len(self.samples))
        for k, test in enumerate(self.folds):
            held = self.samples.subset(test)
            out[test] = np.linalg.norm(
                held.xyz - predict_samples(self.model(terms, k), held), axis=1
            )
        return out


def _recheck_switches(fits: _InnerFits, terms: Terms, candidates, evidence) -> Terms:
    """The switches judged again beside the harmonics: each one on is dropped when it no
    longer earns its place, each one off is added when it now does (large periodic
    errors can hide a smaller effect in stage 1, or absorb what a switch did)."""
    for name in candidates:
        current = fits.errors(terms)
        other = replace(terms, **{name: not getattr(terms, name)})
        errors = fits.errors(other)
        if getattr(terms, name):
            if not evidence.judge("switch recheck", f"{name} kept", errors, current, 1):
                terms = other
        elif evidence.judge("switch recheck", f"{name} added", current, errors, len(candidates)):
            terms = other
    return terms


def harmonic_candidates(n_joints: int, max_order: int = MAX_ORDER) -> list[tuple[int, int]]:
    """Every (joint from 1, order) pair tried by stage 2."""
    return [(j, k) for j in range(1, n_joints + 1) for k in range(1, max_order + 1)]


def gains_needed(pairs, measured: Domain, min_gain: float = MIN_GAIN) -> np.ndarray:
    """(len(pairs),) the relative gain each pair must bring: min_gain where the measured range
    of its joint covers its period COVERED_PERIODS times (``Domain.admits``), UNCOVERED_GAIN where
    not (such a term is held outside the range: ``terms.harmonic_angles``)."""
    return np.array([min_gain if measured.admits(j, k) else UNCOVERED_GAIN for j, k in pairs])


def uncovered_orders(measured: Domain, max_order: int = MAX_ORDER) -> list[str]:
    """Per joint whose measured range covers some orders' periods fewer than COVERED_PERIODS
    times, one line saying which, and what stage 2 and the model do with them."""
    lines = []
    for j, span in enumerate(measured.span, start=1):
        if span <= 0:
            lines.append(f"joint {j}: did not move: no joint-periodic term of it can be chosen")
        elif (lowest := measured.lowest_order(j)) > 1:
            orders = f"orders 1-{min(lowest - 1, max_order)}" if lowest > 2 else "order 1"
            lines.append(
                f"joint {j}: its measured range of {span:.3f} rad covers fewer than "
                f"{COVERED_PERIODS:g} periods of {orders}: such a term must lower the error "
                f"by {UNCOVERED_GAIN:.0%} (not {MIN_GAIN:.0%}), and outside the range it is "
                "held at its value at the nearest measured reading"
            )
    return lines


@dataclass(frozen=True)
class _LinearFold:
    """One inner fold of the linearised problem: Gram matrix of the training rows, test rows."""

    gram: np.ndarray
    rhs: np.ndarray
    test: np.ndarray  # indices of the test rows
    test_columns: np.ndarray
    test_residual: np.ndarray
    n_geometric: int

    def error(self, chosen: list[int]) -> np.ndarray:
        """3D errors (m) of the test rows with the candidates ``chosen`` (column pairs)."""
        extra = [self.n_geometric + 2 * c + s for c in chosen for s in (0, 1)]
        index = np.r_[np.arange(self.n_geometric), extra].astype(int)
        gram = self.gram[np.ix_(index, index)]
        coef = np.linalg.solve(gram + 1e-12 * np.trace(gram) * np.eye(len(index)), self.rhs[index])
        return np.linalg.norm(self.test_residual - self.test_columns[:, :, index] @ coef, axis=1)

    def candidate_errors(self, chosen: list[int], candidates: list[int]) -> np.ndarray:
        """(n_test, K) 3D errors (m) of the test rows with each of K candidates added to
        ``chosen``: ``error(chosen + [c])`` for every c at once, by block elimination.

        With the chosen columns S and a candidate's pair c, the augmented normal
        equations give w = (G_cc - G_cS G_SS^-1 G_Sc)^-1 (r_c - G_cS x_S) for the pair
        and x_S - G_SS^-1 G_Sc w for the rest, so one solve with G_SS serves all K.
        The ridge is ``error``'s, 1e-12 trace with the pair's two unit diagonals.
        """
        extra = [self.n_geometric + 2 * c + s for c in chosen for s in (0, 1)]
        base = np.r_[np.arange(self.n_geometric), extra].astype(int)
        pair = (self.n_geometric + 2 * np.asarray(candidates)[:, None] + np.arange(2)).ravel()
        ridge = 1e-12 * (np.trace(self.gram[np.ix_(base, base)]) + 2.0)
        system = self.gram[np.ix_(base, base)] + ridge * np.eye(len(base))
        solved = np.linalg.solve(
            system, np.column_stack([self.rhs[base], self.gram[base][:, pair]])
        )
        x, A = solved[:, 0], solved[:, 1:]  # G_SS^-1 r_S, G_SS^-1 G_Sc (|S|, 2K)
        k = len(candidates)
        blocks = pair.reshape(k, 2)
        g_cs = self.gram[pair][:, base].reshape(k, 2, len(base))
        g_cc = self.gram[blocks[:, :, None], blocks[:, None, :]]  # (K, 2, 2)
        schur = g_cc + ridge * np.eye(2) - g_cs @ A.T.reshape(k, 2, -1).transpose(0, 2, 1)
        w = np.linalg.solve(schur, (self.rhs[blocks] - g_cs @ x)[..., None])[..., 0]  # (K, 2)
        fitted = self.test_columns[:, :, base] @ x  # (n_test, 3)
        shift = self.test_columns[:, :, pair] - self.test_columns[:, :, base] @ A  # (n, 3, 2K)
        delta = np.einsum("nikj,kj->nik", shift.reshape(*shift.shape[:2], k, 2), w)
        return np.linalg.norm((self.test_residual - fitted)[:, :, None] - delta, axis=1)


def _linear_folds(fits: _InnerFits, terms: Terms, pairs) -> list[_LinearFold]:
    samples = fits.samples
    out = []
    for k, test in enumerate(fits.folds):
        train = np.setdiff1d(np.arange(len(samples)), test)
        model = fits.model(terms, k)
        given = {"temperature": samples.channels.temperature, "time": samples.time}
        conditions = {key: given[key] for key in model.conditions}
        jac = model.measurement.jacobian(samples.q, model.values, **conditions)
        joints = model.measurement.joint_columns(jac)
        columns = np.concatenate(
            [jac[:, :, model.free], harmonic_columns(joints, samples.q, pairs)], axis=2
        )
        scale = np.linalg.norm(columns[train].reshape(-1, columns.shape[2]), axis=0)
        columns = columns / np.where(scale > 0, scale, 1.0)
        residual = samples.xyz - predict_samples(model, samples)
        rows = columns[train].reshape(-1, columns.shape[2])
        out.append(
            _LinearFold(
                gram=rows.T @ rows,
                rhs=rows.T @ residual[train].ravel(),
                test=test,
                test_columns=columns[test],
                test_residual=residual[test],
                n_geometric=int(model.free.sum()),
            )
        )
    return out


def _select_harmonics(fits: _InnerFits, terms, evidence: _Evidence) -> Terms:
    """Stage 2: forward selection of (joint, order) pairs on the linearised problem."""
    pairs = harmonic_candidates(fits.robot.n_joints)
    needed = gains_needed(pairs, Domain.of(fits.samples.q), evidence.min_gain)
    linear = _linear_folds(fits, terms, pairs)

    def errors(chosen):
        out = np.empty(len(fits.samples))
        for fold in linear:
            out[fold.test] = fold.error(chosen)
        return out

    def candidate_errors(chosen, untried):
        out = np.empty((len(fits.samples), len(untried)))
        for fold in linear:
            out[fold.test] = fold.candidate_errors(chosen, untried)
        return out

    chosen: list[int] = []
    current = errors(chosen)  # the linearised start: stage 1's errors up to rounding
    while len(chosen) < MAX_HARMONICS:
        untried = [c for c in range(len(pairs)) if c not in chosen]
        scored = candidate_errors(chosen, untried)  # (N, candidates)
        # the largest gain beyond its own need (the first of the best, in pair order)
        excess = 1.0 - scored.mean(axis=0) / current.mean() - needed[untried]
        column = int(np.argmax(excess))
        best = untried[column]
        name = f"joint {pairs[best][0]} order {pairs[best][1]}"
        accepted = evidence.judge(
            "joint-periodic", name, current, scored[:, column], len(untried), needed[best]
        )
        if not accepted:
            break
        chosen.append(best)
        current = scored[:, column]
    chosen = _exchange(chosen, pairs, errors, needed)
    return replace(terms, harmonics=tuple(pairs[c] for c in chosen))


def _exchange(chosen: list[int], pairs, errors, needed) -> list[int]:
    """One exchange pass: each chosen pair replaced by the other order of its joint that
    lowers the inner-CV error most (a forward search can take a neighbouring order
    while the others are missing); a pair that needs a larger gain (``needed``) must lower
    the error by the difference too."""
    chosen = list(chosen)
    for i, c in enumerate(chosen):
        current = errors(chosen).mean()
        others = [k for k, pair in enumerate(pairs) if pair[0] == pairs[c][0] and k not in chosen]
        excess = {
            k: errors(chosen[:i] + [k] + chosen[i + 1 :]).mean() / current
            - 1.0
            + max(needed[k] - needed[c], 0.0)
            for k in others
        }
        best = min(excess, key=excess.get, default=c)
        if excess.get(best, np.inf) < 0.0:
            chosen[i] = best
    return chosen


def _select_kernel(samples, robot, terms, evidence: _Evidence):
    """Stage 3: (terms, its gamma, lam, p or None): the kernel residual, kept when its
    held-out errors at the search's best point pass the evidence rule (the
    search's grid points count as the candidates tried)."""
    from calib_lib.calibrate.models.kernel_residual import kernel_heldout, kernel_search

    model = GeometricModel.fit(samples, robot, **terms.geometric_options())
    residual = samples.xyz - predict_samples(model, samples)
    search = kernel_search(samples.q, residual, samples.group)
    best = {k: float(search.best[k]) for k in ("gamma", "lam", "p")}
    predicted = kernel_heldout(samples.q, residual, samples.group, best)
    before = np.linalg.norm(residual, axis=1)
    after = np.linalg.norm(residual - predicted, axis=1)
    name = "kernel residual"
    if search.approximation:
        name += f" ({search.approximation})"
    accepted = evidence.judge("kernel", name, before, after, len(search.table))
    return replace(terms, kernel=accepted), best if accepted else None
