"""Universal Robots RTDE recordings: ``timestamp actual_q_0 .. actual_q_5 ...``.

The RTDE client's record.py writes space-separated text, the ur_rtde recorder
comma-separated text with the same column names; the delimiter is detected from
the header. Timestamps are controller time in s, angles always rad; other
columns (target_q_*, actual_qd_*, actual_TCP_pose_*, ...) are ignored.
"""

from __future__ import annotations

from pathlib import Path

from calib_lib.files import write_text
from calib_lib.io.csv_streams import columns_array, frame_text, locators
from calib_lib.io.records import JointStream
from calib_lib.io.table import numbered_columns, read_table, require_columns
from calib_lib.io.validate import joint_stream, writer_arrays


def read_rtde(path: Path, n_joints: int) -> JointStream:
    """Joints (s, rad) from an RTDE recording."""
    table = read_table(path, delimiter=True)
    require_columns(table, ["timestamp"])
    names = numbered_columns(table, "actual_q_", 0, n_joints)
    cell, row = locators(table, names)
    return joint_stream(
        table.path, table.numeric("timestamp"), columns_array(table, names), "rad", cell, row
    )


def write_rtde(path: Path, t, q, n_joints: int, delimiter: str = " ") -> Path:
    """Write t (N,) s and q (N, n) rad as an RTDE recording (record.py style for ' ')."""
    t, q = writer_arrays(path, t, q, n_joints, "q")
    columns = {"timestamp": t} | {f"actual_q_{i}": q[:, i] for i in range(n_joints)}
    return write_text(path, frame_text(columns, sep=delimiter))
