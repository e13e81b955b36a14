"""The settings of one pipeline run, each with its single name, default and check.

``calib run``, ``report``, ``batch`` and ``fit`` generate their options from the
fields' metadata (``calib_lib.workbook.cli.options``), the notebooks' parameter
cells take the field names and their defaults from ``DEFAULTS``, and the
provenance record lists them: a knob's flag is its field name with ``_`` ->
``-`` (a boolean that is on by default: ``--no-<name>``), and
``RunSettings.__post_init__`` is its one check. Field metadata:

- ``help``: the option's help text (of a ``--no-<name>`` flag: what it goes without);
- ``fit``: ``calib fit`` takes it too (besides run, report and batch);
- ``sync``: the ``sync.SyncSettings`` field it sets (``sync_values``): a
  synchronisation setting, also an option of ``calib sync``;
- ``aliases``: other accepted flags (older command lines);
- ``choices``, ``type``, ``metavar``: of the option; a numeric field's ``type`` is a
  ``calib_lib.values.Number``, its one check (of the option's text and of the field).

This module imports neither NumPy nor ``calib_lib.sync``: building ``calib``'s
parser stays cheap.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from calib_lib.errors import UsageError
from calib_lib.paper import STATIC_SPEED_MM_S
from calib_lib.values import SEED, Number

SEARCHES = ("shuffled", "grouped")
# calib_lib.evaluate.validation.PROTOCOLS, spelled out so that calib --help imports no SymPy
PROTOCOLS = ("leave-one-group-out", "group-kfold", "split")


POSE_COUNT = Number(low=2, high=1000, whole=True)  # waypoints of one study dataset


def pose_counts_text(text: str) -> tuple[int, ...]:
    """'10,38,75' -> (10, 38, 75); '' -> () (no pose-count study); the option's type."""
    import argparse

    try:
        return tuple(POSE_COUNT(n) for n in text.split(",") if n.strip())
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected whole numbers separated by commas, each from 2 to 1000, got {text!r}"
        ) from None


def _knob(default, help: str, **metadata):
    """A settings field: its one default and its option's metadata."""
    return field(default=default, metadata={"help": help, **metadata})


@dataclass(frozen=True)
class RunSettings:
    """Every parameter of a run (the help texts, with units, are in the fields' metadata).

    seed: seed of the shuffled folds, the planner's candidates and the
        compensation targets.
    search: MLS-SVR hyperparameter search of the paper protocol (notebook 02):
        "shuffled" k-fold over all static points (the toolbox's) or "grouped".
    protocol: held-out protocol (``validation.PROTOCOLS``); "" chooses by
        dataset kind (``validation.default_protocol``: leave-one-group-out for
        recordings of at most ``cv`` waypoints, else group-kfold with ``cv``
        folds; the split column or group-kfold for static datasets).
    pose_counts: waypoint counts of notebook 04's simulated pose-count study
        (empty: no study; ``calib_lib.evaluate.pose_count.FULL_COUNTS`` is the full one).
    model: a calibrated model JSON (``calib fit``); an ISO 9283 test dataset is
        evaluated with it after calibration too ("": before calibration only).
        A relative path is made absolute here, against the working directory
        where the settings are made (the caller's, for ``calib``), so that the
        notebooks, which run in notebooks/, read the same file.
    ablation: notebook 04's ablation of the ``auto`` method (every error-term
        family added and removed, each variant cross-validated; a few minutes on
        1000 poses).
    threshold_mm_s, min_static, estimate_drift, average_dwells: the
        synchronisation of a recording (``sync.SyncSettings``, whose defaults
        these are; tests/workbook/test_cli_knobs.py holds them equal).
    """

    seed: int = _knob(
        0, "seed of the shuffled folds, the candidates and the targets", fit=True, type=SEED
    )
    search: str = _knob(
        "shuffled",
        "MLS-SVR hyperparameter search of the paper protocol",
        fit=True,
        choices=SEARCHES,
    )
    cv: int = _knob(
        10,
        "folds of the searches and of the group-kfold protocol",
        fit=True,
        type=Number(low=2, high=1000, whole=True),
    )
    threshold_mm_s: float = _knob(
        STATIC_SPEED_MM_S,
        "static when the tool speed is below this (mm/s)",
        fit=True,
        sync="threshold_mm_s",
        aliases=("--threshold",),
        type=Number("mm/s", 0, 1000, above=True),
    )
    min_static: int = _knob(
        0,
        "fewer static points of a recording is an error",
        fit=True,
        sync="min_static",
        type=Number(low=0, high=10**9, whole=True),
    )
    estimate_drift: bool = _knob(
        True,
        "the fit of the tracker clock's drift (its offset is always fitted)",
        fit=True,
        sync="estimate_drift",
        aliases=("--no-drift",),
    )
    average_dwells: bool = _knob(
        False, "one mean static sample per dwell", fit=True, sync="average_dwells"
    )
    protocol: str = _knob(
        "", "held-out protocol (default: by dataset kind)", choices=("", *PROTOCOLS)
    )
    pose_counts: tuple[int, ...] = _knob(
        (10, 38, 75),
        "waypoint counts of the simulated pose-count study ('' skips it)",
        type=pose_counts_text,
    )
    pose_scenario: str = _knob("paper", "simulated scenario of the pose-count study")
    candidates: int = _knob(
        500,
        "random candidate poses of the measurement plan",
        type=Number(low=1, high=10**6, whole=True),
    )
    compensation_targets: int = _knob(
        200, "targets of the compensation study", type=Number(low=1, high=10**6, whole=True)
    )
    model: str = _knob(
        "",
        "calibrated model JSON: an ISO 9283 test dataset is also evaluated after "
        "calibration with it",
    )
    ablation: bool = _knob(True, "the ablation of the auto method's error terms")

    def __post_init__(self):
        for n in self.pose_counts:
            POSE_COUNT.check("pose_counts", n)
        object.__setattr__(self, "pose_counts", tuple(int(n) for n in self.pose_counts))
        if self.model:
            object.__setattr__(self, "model", str(Path(self.model).expanduser().absolute()))
        if self.search not in SEARCHES:
            raise UsageError(f"search: expected one of {', '.join(SEARCHES)}, got {self.search!r}")
        if self.protocol and self.protocol not in PROTOCOLS:
            raise UsageError(
                f"protocol: expected one of {', '.join(PROTOCOLS)} or empty, got {self.protocol!r}"
            )
        for f in fields(self):
            if isinstance(f.metadata.get("type"), Number):
                f.metadata["type"].check(f.name, getattr(self, f.name))

    def parameters(self) -> dict:
        """The settings as plain JSON values (the provenance record's ``parameters``)."""
        values = asdict(self)
        values["pose_counts"] = list(self.pose_counts)
        return values

    def sync_values(self) -> dict:
        """The keyword arguments of ``sync.SyncSettings`` that these settings set."""
        return {
            f.metadata["sync"]: getattr(self, f.name) for f in fields(self) if "sync" in f.metadata
        }

    @classmethod
    def from_parameters(cls, values: dict) -> RunSettings:
        """Settings from ``parameters()`` (or any subset of the fields)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise UsageError(f"unknown run settings: {', '.join(unknown)}")
        return cls(**values)

    @classmethod
    def from_namespace(cls, namespace: dict) -> RunSettings:
        """Settings from the variables of a notebook's parameters cell (``globals()``);
        fields it does not define keep their defaults."""
        return cls(**{f.name: namespace[f.name] for f in fields(cls) if f.name in namespace})


DEFAULTS = RunSettings()
