"""Model specifications: the method and fit options each model label means.

One table for the CLI (``calib fit``), the workbook steps and the comparison:

- ``options(method, ...)``: the keyword arguments of ``models.fit`` for a
  method from plain values (seed, search, cv, robust, compliance); each
  method takes only the ones it uses;
- ``SPECS``: label -> ``Spec`` (method and fixed options) of every model a
  run fits; ``label_options(label, seed, cv)`` gives (method, fit options);
- ``LABELS``: the comparison's labels in the reports' order (the paper's
  models first); ``SIMPLER_FIRST``: the same labels from the fewest fitted
  quantities to the most, the order that breaks a tie between equally good
  models (``evaluate.recommendation``).

The comparison's MLS-SVR searches its hyperparameters by groups (the honest
held-out protocol), whatever search the paper protocol of notebook 02 uses.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Spec:
    """A model label: its method and the options it fixes (search: MLS-SVR's only)."""

    method: str
    compliance: bool = False
    robust: bool | str = False
    search: str = "grouped"


SPECS = {
    "nominal": Spec("nominal"),
    "mlssvr": Spec("mlssvr"),
    "geometric": Spec("geometric"),
    "geometric+compliance": Spec("geometric", compliance=True),
    "geometric+robust": Spec("geometric", robust=True),
    "hybrid": Spec("hybrid", compliance=True),
    "auto": Spec("auto"),
}
LABELS = ("nominal", "mlssvr", "geometric", "geometric+compliance", "hybrid", "auto")
# nominal: 6 registration values; geometric: the identifiable chain, +2 compliances;
# auto: geometric plus each term that its CV found worth it; hybrid: a kernel residual
# map beside the chain, always; mlssvr: a kernel map on 40 regressors per axis, no chain
SIMPLER_FIRST = (
    "nominal",
    "geometric",
    "geometric+robust",
    "geometric+compliance",
    "auto",
    "hybrid",
    "mlssvr",
)


def options(
    method: str,
    seed: int = 0,
    search: str = "shuffled",
    cv: int = 10,
    robust: bool | str = False,
    compliance: bool = False,
) -> dict:
    """The fit options of ``method`` (``models.fit``) from plain values.

    seed: the method's random folds (mlssvr, auto); search, cv: the
    MLS-SVR hyperparameter search; robust (False, True, "soft_l1", "huber"),
    compliance: the geometric and hybrid options.
    """
    if method == "nominal":
        return {}
    if method == "mlssvr":
        return {"search": search, "cv": cv, "seed": seed}
    if method == "geometric":
        return {"robust": robust, "compliance": compliance}
    if method == "hybrid":  # its grouped folds are contiguous: no seed
        return {"robust": robust, "compliance": compliance}
    if method == "auto":
        return {"seed": seed}
    methods = sorted({spec.method for spec in SPECS.values()})
    raise ValueError(f"method: expected one of {', '.join(methods)}, got {method!r}")


def label_options(label: str, seed: int = 0, cv: int = 10) -> tuple[str, dict]:
    """(method, fit options) of a model label."""
    if label not in SPECS:
        raise ValueError(f"model label: expected one of {', '.join(SPECS)}, got {label!r}")
    spec = SPECS[label]
    values = {"robust": spec.robust, "compliance": spec.compliance}
    return spec.method, options(spec.method, seed, spec.search, cv, **values)
