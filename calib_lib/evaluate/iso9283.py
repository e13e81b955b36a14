"""ISO 9283 pose accuracy AP and pose repeatability RP, before and after calibration.

ISO 9283:1998, "Pose accuracy (AP)": for a pose j with commanded position
(x_c, y_c, z_c) and n attained positions (x_i, y_i, z_i), the barycentre is
(x̄, ȳ, z̄), the means of the attained positions, and

    AP_x = x̄ - x_c,  AP_y = ȳ - y_c,  AP_z = z̄ - z_c,
    AP_p = sqrt(AP_x^2 + AP_y^2 + AP_z^2).

"Pose repeatability (RP)": with l_i the distance of attained position i to
the barycentre, l̄ = mean(l_i) and S_l = sqrt(sum (l_i - l̄)^2 / (n - 1)),

    RP_l = l̄ + 3 S_l.

Here the attained positions are the tracker's (a static dataset whose
poses.csv labels each row with ``pose`` and ``cycle``) and the commanded
position of a pose is a model's prediction for its rows' joint angles,
averaged over the rows (the same commanded joints give one position):
"before" the nominal model (nominal FK with its best-fit registration to
these measurements), "after" a calibrated model (its prediction, in the
tracker frame of its own calibration: the tracker must not have moved).
RP depends on the attained positions only, so it is the same before and
after. All results in mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd

from calib_lib.calibrate import models
from calib_lib.calibrate.models.nominal import NominalModel
from calib_lib.errors import DatasetError
from calib_lib.io import Dataset, StaticSamples
from calib_lib.io.poses import read_pose_labels
from calib_lib.robot.robots import Robot

MIN_CYCLES = 2  # S_l needs n - 1 > 0
STANDARD_CYCLES = 30
MAX_COMMANDED_SPREAD_M = 1e-3  # rows of one pose commanded further apart: not one pose
COLUMNS = ("n_cycles", "AP_p", "AP_x", "AP_y", "AP_z", "RP_l", "l_mean", "S_l")
INSIDE = "inside_measured_range"  # with a model's domain: 1 where a pose lies within it
#: the table's headers as a report shows them, each with its unit
HEADERS = {"pose": "pose", "stage": "stage", "n_cycles": "cycles"} | {
    c: f"{c} (mm)" for c in COLUMNS[1:]
}


@dataclass(frozen=True, eq=False)
class IsoTest:
    """A repeated-pose test: static samples, and per row its pose name and cycle."""

    samples: StaticSamples
    pose: np.ndarray
    cycle: np.ndarray
    robot: Robot
    name: str

    @cached_property
    def rows(self) -> dict[str, np.ndarray]:
        """Row indices of each pose (in file order), poses in the order they first appear."""
        index: dict[str, list[int]] = {}
        for k, name in enumerate(self.pose.tolist()):
            index.setdefault(name, []).append(k)
        return {name: np.array(rows) for name, rows in index.items()}

    @property
    def pose_names(self) -> list[str]:
        """Pose names in the order they first appear."""
        return list(self.rows)


def iso_test(dataset: Dataset) -> IsoTest | None:
    """The dataset as an ISO 9283 test, or None when its poses carry no pose/cycle columns."""
    if dataset.kind != "static" or dataset.spec["poses"].get("format", "csv") != "csv":
        return None
    labels = read_pose_labels(dataset.poses.path)
    if labels is None:
        return None
    return IsoTest(dataset.poses, *labels, dataset.robot, dataset.name)


def pose_accuracy(commanded, attained) -> np.ndarray:
    """(AP_x, AP_y, AP_z, AP_p) of one pose: commanded (3,), attained (n, 3), same unit."""
    ap = np.mean(attained, axis=0) - np.asarray(commanded)
    return np.append(ap, np.linalg.norm(ap))


def pose_repeatability(attained) -> np.ndarray:
    """(RP_l, l̄, S_l) of one pose from its attained positions (n, 3), n >= 2."""
    attained = np.asarray(attained, dtype=float)
    distance = np.linalg.norm(attained - attained.mean(axis=0), axis=1)
    mean = distance.mean()
    spread = np.sqrt(np.sum((distance - mean) ** 2) / (len(distance) - 1))
    return np.array([mean + 3 * spread, mean, spread])


@dataclass(frozen=True, eq=False)
class Iso9283Result:
    """Per pose and stage (before, after): ``table`` (iso9283.csv, mm), and for the figure
    the attained positions and the commanded position of each stage (m, tracker frame)."""

    name: str
    table: pd.DataFrame
    attained: dict
    commanded: dict

    def stage(self, stage: str) -> pd.DataFrame:
        """The rows of one stage, indexed by pose."""
        return self.table[self.table["stage"] == stage].set_index("pose")

    def markdown(self) -> str:
        """iso9283.md: a title, the summary (per pose, verdict, caveats), the table, how to
        read it."""
        lines = [
            f"# ISO 9283 pose accuracy and repeatability: {self.name}",
            "",
            verdict(self.table),
            "",
            *(f"- {line}" for line in caveats(self.table)),
            *([""] if caveats(self.table) else []),
            _markdown_table(per_pose(self.table)),
            "",
            "AP_p: distance from the commanded position to the barycentre of the attained "
            "positions; RP_l = mean distance to the barycentre + 3 sample standard deviations "
            "(ISO 9283, Pose accuracy and Pose repeatability). Before: nominal model with "
            "its best-fit registration; after: the calibrated model's prediction as the "
            "commanded position. RP does not depend on the model.",
            "",
            _markdown_table(shown(self.table), digits=4),
        ]
        return "\n".join(lines) + "\n"

    def notes(self) -> list[str]:
        """What limits the test's standing: fewer cycles per pose than the standard's."""
        return notes(self.table)

    def warnings(self) -> list[str]:
        """What says the after-calibration figures are not the robot's (``warnings``)."""
        return warnings(self.table)


def notes(table: pd.DataFrame) -> list[str]:
    """What limits a test's standing (its table of ``evaluate_iso9283``): other cycle counts
    per pose than the standard's 30."""
    cycles = sorted(set(table["n_cycles"]))
    if cycles == [STANDARD_CYCLES]:
        return []
    return [
        f"ISO 9283 asks for {STANDARD_CYCLES} cycles per pose; this test has "
        f"{', '.join(map(str, cycles))}."
    ]


def warnings(table: pd.DataFrame) -> list[str]:
    """What says the after-calibration figures are not the robot's: AP after above AP
    before at every pose (the model's tracker frame is not the test's), poses outside the
    model's measured ranges (column ``INSIDE``)."""
    if "after" not in set(table["stage"]):
        return []
    found = []
    before, after = (_stage(table, s)["AP_p"] for s in ("before", "after"))
    if (after > before).all():
        found.append(
            "AP after calibration exceeds AP before at every pose: was the tracker moved "
            "after the calibration? The model predicts in the tracker frame of its own "
            "calibration data (calib register fits it to a new set-up)."
        )
    if INSIDE in table:
        flags = _stage(table, "after")[INSIDE]
        outside = [str(pose) for pose, flag in flags.items() if flag == 0]
        if outside:
            found.append(
                f"{len(outside)} of {len(flags)} poses ({', '.join(outside)}) lie outside "
                "the model's measured range: the model extrapolates there"
            )
    return found


def caveats(table: pd.DataFrame) -> list[str]:
    """The warnings, then the notes: what a reader must know before the numbers."""
    return [*warnings(table), *notes(table)]


def _stage(table: pd.DataFrame, stage: str) -> pd.DataFrame:
    return table[table["stage"] == stage].set_index("pose")


def per_pose(table: pd.DataFrame) -> pd.DataFrame:
    """One row per pose: cycles, AP_p before and after (mm), RP_l (mm, the same for both)."""
    before = _stage(table, "before")
    out = pd.DataFrame(
        {"cycles": before["n_cycles"], "AP_p before (mm)": before["AP_p"]}, index=before.index
    )
    if "after" in set(table["stage"]):
        out["AP_p after (mm)"] = _stage(table, "after")["AP_p"]
    out["RP_l (mm)"] = before["RP_l"]
    if INSIDE in table:
        out["inside measured range"] = before[INSIDE].map({1: "yes", 0: "no"})
    return out.rename_axis("pose").reset_index()


def shown(table: pd.DataFrame) -> pd.DataFrame:
    """The table with its units in the headers (``HEADERS``), as a report shows it."""
    return table.rename(columns=HEADERS)


def verdict(table: pd.DataFrame) -> str:
    """One sentence: what the calibration did to AP_p over the poses, and RP_l (mm)."""
    before = _stage(table, "before")
    n, rp = len(before), before["RP_l"].max()
    repeat = f"RP_l up to {rp:.4f} mm (the robot's repeatability, the same before and after)"
    if "after" not in set(table["stage"]):
        return (
            f"Before calibration only (no calibrated model): AP_p "
            f"{before['AP_p'].min():.4f}-{before['AP_p'].max():.4f} mm over the {n} poses; "
            f"{repeat}."
        )
    after = _stage(table, "after")["AP_p"]
    lower = int((after < before["AP_p"]).sum())
    mean_b, mean_a = before["AP_p"].mean(), after.mean()
    change = 100 * (1 - mean_a / mean_b) if mean_b > 0 else 0.0
    how = f"{change:.0f} % lower" if change >= 0 else f"{-change:.0f} % higher"
    return (
        f"Calibration lowered AP_p at {lower} of {n} poses: mean {mean_b:.4f} mm before, "
        f"{mean_a:.4f} mm after ({how}), largest {before['AP_p'].max():.4f} -> "
        f"{after.max():.4f} mm; {repeat}."
    )


def _markdown_table(frame: pd.DataFrame, digits: int = 4) -> str:
    """A Markdown table of a frame (floats to ``digits`` decimals)."""

    def cell(value) -> str:
        return f"{value:.{digits}f}" if isinstance(value, float) else str(value)

    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * len(frame.columns)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


def _pose_rows(test: IsoTest, commanded: np.ndarray, stage: str) -> list[dict]:
    rows = []
    for name, index in test.rows.items():
        spread = np.linalg.norm(commanded[index] - commanded[index].mean(axis=0), axis=1).max()
        if spread > MAX_COMMANDED_SPREAD_M:
            raise DatasetError(
                test.samples.path,
                f"pose {name}: its rows' joint angles command positions "
                f"{1e3 * spread:.3f} mm apart; the rows of one pose need the same commanded joints",
            )
        attained = test.samples.xyz[index]
        ap = pose_accuracy(commanded[index].mean(axis=0), attained)
        rp = pose_repeatability(attained)
        values = dict(
            zip(
                ("AP_x", "AP_y", "AP_z", "AP_p", "RP_l", "l_mean", "S_l"),
                1e3 * np.r_[ap, rp],
                strict=True,
            )
        )
        rows.append({"pose": name, "stage": stage, "n_cycles": len(index), **values})
    return rows


def evaluate_iso9283(test: IsoTest | Dataset, model=None) -> Iso9283Result:
    """AP and RP per pose before (nominal + best-fit registration) and, with a model, after.

    Raises:
        DatasetError: the dataset is not an ISO test (no pose/cycle columns), a pose
            has fewer than 2 cycles, or its rows command different positions.
    """
    if isinstance(test, Dataset):
        folder = test.folder
        test = iso_test(test)
        if test is None:
            raise DatasetError(
                folder / "dataset.yaml",
                "not an ISO 9283 test: a static dataset whose poses.csv has pose and "
                "cycle columns (data/README.md)",
            )
    for name, rows in test.rows.items():
        n = len(rows)
        if n < MIN_CYCLES:
            raise DatasetError(
                test.samples.path,
                f"pose {name}: {n} cycle; repeatability needs at least {MIN_CYCLES}",
            )
    nominal = NominalModel.fit(test.samples, test.robot)
    stages = {"before": nominal.predict(test.samples.q)}
    if model is not None:
        stages["after"] = np.asarray(models.predict_samples(model, test.samples), dtype=float)
    rows = [row for stage, cmd in stages.items() for row in _pose_rows(test, cmd, stage)]
    table = pd.DataFrame(rows, columns=["pose", "stage", *COLUMNS])
    measured = getattr(model, "domain", None)
    if measured is not None:  # 1 where every row of the pose lies inside the model's ranges
        s = test.samples
        outside = measured.outside(s.q, s.channels.temperature, s.time)
        inside = {name: int(not outside[rows].any()) for name, rows in test.rows.items()}
        table[INSIDE] = table["pose"].map(inside)
    attained = {name: test.samples.xyz[rows] for name, rows in test.rows.items()}
    commanded = {
        stage: {name: cmd[rows].mean(axis=0) for name, rows in test.rows.items()}
        for stage, cmd in stages.items()
    }
    return Iso9283Result(test.name, table, attained, commanded)
