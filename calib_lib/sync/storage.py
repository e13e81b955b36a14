"""A synchronised recording saved as a static dataset folder, and loaded back."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import check_apart, staged_folder
from calib_lib.io.records import Channels
from calib_lib.sync.clock import ClockFit
from calib_lib.sync.settings import SyncSettings
from calib_lib.sync.static import SyncResult

OUTPUT_KIND = "static-dataset"  # the .calib-output marker of a folder written by save
ARRAYS = "sync_arrays.npz"


def save(result: SyncResult, dataset, folder) -> Path:
    """Write the static dataset of a synchronised recording as ``folder``.

    The folder holds poses.csv (time on the tracker clock in s, q1..q6 in rad,
    x, y, z in mm, group), dataset.yaml (kind static, the recording's name),
    sync.json (``SyncResult.summary``, the settings and the recording's folder)
    and sync_arrays.npz (everything else ``load`` needs to rebuild the result).
    It is staged and published by ``calib_lib.files.staged_folder`` (kind
    ``static-dataset``): it replaces only an earlier static dataset written
    here, and never is, contains or lies inside the recording's files.
    """
    from calib_lib import io

    final = Path(folder)
    check_apart(final, [dataset.folder, *dataset.input_files])
    with staged_folder(final, OUTPUT_KIND, replace=True) as tmp:
        io.write_poses(
            tmp / "poses.csv",
            result.q,
            result.xyz,
            group=result.group,
            time=result.time,
            angle_unit="rad",
            length_unit="mm",
            channels=result.channels,
        )
        spec = {
            "name": dataset.name,
            "kind": "static",
            "robot": dataset.robot_model,
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": dataset.source,
        }
        for key in ("tool_offset_m", "citation"):
            if dataset.spec.get(key) is not None:
                spec[key] = dataset.spec[key]
        io.write_dataset_yaml(tmp, spec)
        summary = result.summary() | {
            "settings": asdict(result.settings),
            "synchronised_from": str(dataset.folder),
        }
        (tmp / "sync.json").write_text(json.dumps(summary, indent=2) + "\n")
        np.savez(tmp / ARRAYS, **_arrays(result))
    return final


def _arrays(result: SyncResult) -> dict[str, np.ndarray]:
    clock = result.clock
    return {
        "lags_s": clock.lags_s,
        "correlation": clock.correlation,
        "window_centres_s": clock.window_centres_s,
        "window_offsets_s": clock.window_offsets_s,
        "time": result.time,
        "q": result.q,
        "xyz": result.xyz,
        "group": result.group,
        "tracker_speed": result.tracker_speed,
        "static": result.static,
    } | {
        f"channel_{name}": values
        for name, values in result.channels.as_dict().items()
        if values is not None
    }


def load(folder) -> SyncResult:
    """The SyncResult that ``save`` wrote into ``folder`` (DatasetError when unreadable)."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / "sync.json").read_text(encoding="utf-8"))
        with np.load(folder / ARRAYS, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        clock = ClockFit(
            summary["offset_s"],
            summary["drift_ppm"],
            summary["t_ref_s"],
            summary["peak_ratio"],
            *(
                arrays.pop(k)
                for k in ("lags_s", "correlation", "window_centres_s", "window_offsets_s")
            ),
        )
        saved = dict(summary["settings"])
        if "speed_threshold_mm_s" in saved:  # sync.json written before the knob had one name
            saved["threshold_mm_s"] = saved.pop("speed_threshold_mm_s")
        settings = SyncSettings(**saved)
        return SyncResult(
            clock,
            arrays["time"],
            arrays["q"],
            arrays["xyz"],
            arrays["group"],
            summary["counts"],
            settings,
            arrays["tracker_speed"],
            arrays["static"],
            Channels(
                **{k[len("channel_") :]: v for k, v in arrays.items() if k.startswith("channel_")}
            ),
        )
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DatasetError(
            folder, f"not a synchronised static dataset of calib sync ({err})"
        ) from None
