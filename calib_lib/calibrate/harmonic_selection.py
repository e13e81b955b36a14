"""Stage 2 of ``auto``'s choice (``selection``): joint-periodic terms on the linearised problem.

Pairs (joint, order) for orders 1 to ``MAX_ORDER``; a pair whose period the samples' range
of its joint covers fewer than ``domain.COVERED_PERIODS`` times must bring
``UNCOVERED_GAIN`` (``gains_needed``, ``uncovered_orders``), and each step takes the largest
gain beyond its need. For each inner fold the stage-1 model's residuals are regressed on
its free parameters' Jacobian columns plus the candidates' columns (d p / d q_j)
sin(k q_j), (d p / d q_j) cos(k q_j) (one Gauss-Newton step of the joint fit, exact to
first order); the Gram matrices are formed once, and one block elimination per fold and
step scores all the candidates (``_LinearFold``); one exchange pass then tries the other
orders of each chosen joint in its place.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calib_lib.calibrate.domain import COVERED_PERIODS, Domain
from calib_lib.calibrate.evidence import MIN_GAIN, Evidence
from calib_lib.calibrate.models.base import predict_samples
from calib_lib.calibrate.terms import Terms, harmonic_columns

UNCOVERED_GAIN = 0.05  # ... a joint-periodic term its range does not cover (domain.admits)
MAX_ORDER = 40  # highest order of a joint-periodic error tried (per revolution)
MAX_HARMONICS = 20  # pairs (joint, order) at most: 40 parameters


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


def _linear_folds(fits, terms: Terms, pairs) -> list[_LinearFold]:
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


def select_harmonics(fits, terms, evidence: Evidence) -> Terms:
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
