"""Step 01: clock offset and drift, resampled joints and static points of a recording."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from calib_lib import io, sync
from calib_lib.errors import DatasetError
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps.inputs import synchronised


@dataclass(frozen=True)
class Synchronisation:
    """What notebook 01 shows; the static dataset is in ``folder.static``."""

    dataset: io.Dataset
    folder: RunFolder
    result: sync.SyncResult
    stream_notes: tuple[str, ...]
    counts: pd.DataFrame

    def summary_line(self) -> str:
        clock = self.result.clock
        return (
            f"offset {clock.offset_s:.4f} s, drift {clock.drift_ppm:.2f} ppm, peak ratio "
            f"{clock.peak_ratio:.2f}; {self.result.counts['static']} static samples in "
            f"{self.result.groups} groups"
        )


def synchronise(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> Synchronisation:
    """Synchronise a recording into ``folder.static`` (reused when already there)."""
    if data.kind != "timeseries":
        raise DatasetError(
            data.folder / "dataset.yaml",
            f"synchronisation needs a timeseries dataset (joints and tracker); this one is "
            f"{data.kind}",
        )
    result = synchronised(data, folder, settings)
    notes = tuple(
        f"{s.path.name}: {len(s.t)} samples over {s.t[-1] - s.t[0]:.1f} s"
        + "".join(f"; {n}" for n in s.notes)
        for s in (data.joints, data.tracker)
    )
    counts = pd.Series(result.summary()["counts"], name="samples").to_frame()
    return Synchronisation(data, folder, result, notes, counts)
