"""Step 01: clock offset and drift, resampled joints and static points of a recording.

``synchronise`` is notebook 01's (into the run folder's ``static/``, reused when
made with the same settings); ``synchronise_into`` is ``calib sync``'s (always
computed, written as ``<out>/<name>/``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from calib_lib import io, sync
from calib_lib.errors import DatasetError
from calib_lib.files import check_apart
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps.inputs import sync_settings, synchronised


@dataclass(frozen=True)
class Synchronisation:
    """What notebook 01 shows; the static dataset is in the folder ``static``."""

    dataset: io.Dataset
    static: Path
    result: sync.SyncResult
    stream_notes: tuple[str, ...]
    counts: pd.DataFrame

    def summary_line(self) -> str:
        clock, c = self.result.clock, self.result.counts
        return (
            f"offset {clock.offset_s:.4f} s, drift {clock.drift_ppm:.2f} ppm, peak ratio "
            f"{clock.peak_ratio:.2f}; {c['matched']} of {c['tracker_read']} tracker samples "
            f"matched ({c['dropped']} dropped), {c['static']} static samples in "
            f"{self.result.groups} groups"
        )


def _check_recording(data: io.Dataset) -> None:
    if data.kind != "timeseries":
        raise DatasetError(
            data.folder / "dataset.yaml",
            f"synchronisation needs a timeseries dataset (joints and tracker); this one is "
            f"{data.kind}",
        )


def _shown(data: io.Dataset, static: Path, result: sync.SyncResult) -> Synchronisation:
    notes = tuple(
        f"{s.path.name}: {len(s.t)} samples over {s.t[-1] - s.t[0]:.1f} s"
        + "".join(f"; {n}" for n in s.notes)
        for s in (data.joints, data.tracker)
    )
    counts = pd.Series(result.summary()["counts"], name="samples").to_frame()
    return Synchronisation(data, static, result, notes, counts)


def synchronise(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> Synchronisation:
    """Synchronise a recording into ``folder.static`` (reused when already there)."""
    _check_recording(data)
    return _shown(data, folder.static, synchronised(data, folder, settings))


def synchronise_into(dataset, out, settings: RunSettings) -> Synchronisation:
    """``calib sync``: the recording's static dataset as ``<out>/<name>/``, computed afresh;
    it replaces only an earlier static dataset there (``sync.save``)."""
    data = io.load_dataset(dataset)
    check_apart(out, [data.folder, *data.input_files])
    _check_recording(data)
    result = sync.synchronize(data.joints, data.tracker, data.robot, sync_settings(settings))
    return _shown(data, sync.save(result, data, Path(out) / data.name), result)
