"""Error terms chosen by held-out evidence: grouped CV inside the training samples.

A term enters the model only when it lowers the grouped-CV mean 3D error of
the samples it was not fitted to by at least ``MIN_GAIN`` (relative) and the
improvement is significant across the groups, corrected for the number of
candidates tried (``Evidence``), in three stages on the training samples only:

1. physical switches (``SWITCHES``): the gravity compliance (joints 2 and 3 of a
   UR-type arm, ``gravity.compliance_joints``),
   the thermal growth (when the samples carry a temperature) and the base
   drift over time (when they carry time stamps); forward selection, each
   candidate scored by full nonlinear geometric fits on every inner fold;
2. joint-periodic errors (cyclic transmission and encoder errors): pairs
   (joint, order), forward selection on the linearised problem with one
   exchange pass (``harmonic_selection``: a pair whose period its joint's
   range does not cover must bring more); then each switch is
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

from calib_lib import progress
from calib_lib.calibrate.evidence import MIN_GAIN, Evidence
from calib_lib.calibrate.harmonic_selection import select_harmonics
from calib_lib.calibrate.models.base import predict_samples
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import SWITCHES, Terms
from calib_lib.folds import random_group_folds
from calib_lib.io import StaticSamples

INNER_FOLDS = 5
FAMILIES = (*SWITCHES, "harmonics", "kernel")  # what an ablation adds or removes


@dataclass(frozen=True)
class Selection:
    """The chosen terms and the evidence: one row per decision (``Evidence.judge``).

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
    evidence = Evidence(samples.group, min_gain)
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
        terms = select_harmonics(fits, terms, evidence)
        if terms.harmonics:
            terms = _recheck_switches(fits, terms, switches, evidence)
    hyperparameters = None
    if kernel and "kernel" in allowed:
        terms, hyperparameters = _select_kernel(samples, robot, terms, evidence)
    return Selection(terms, evidence.steps, hyperparameters)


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


def _select_kernel(samples, robot, terms, evidence: Evidence):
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
