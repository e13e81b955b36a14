"""Readers and writers of dataset files; everything returned is in SI units (s, rad, m).

One module per format: csv_streams (generic CSV), rtde (UR RTDE recordings),
rosbag (ROS 1/2 bags), spatial_analyzer (SA point exports), poses (static
poses), dataset (dataset.yaml), truth (simulated truth files), jacobi (the
real UR5 dataset's CSV).
Every problem with a user's file raises DatasetError naming the file.
"""

from calib_lib.lazy import entries

#: public name -> the module of this package that holds it; each is imported on first
#: use, so reading a joints CSV imports neither the bag readers nor pandas
_ENTRIES = {
    "DatasetError": "calib_lib.errors",
    "read_joint_angles": "csv_streams",
    "read_joint_conditions": "csv_streams",
    "write_positions": "csv_streams",
    "load_dataset": "dataset",
    "write_dataset_yaml": "dataset",
    "read_poses": "poses",
    "write_poses": "poses",
    "Dataset": "records",
    "JointStream": "records",
    "StaticSamples": "records",
    "TrackerStream": "records",
    "read_joints": "streams",
    "read_tracker": "streams",
    "write_joints": "streams",
    "write_tracker": "streams",
}

__all__ = [
    "DatasetError",
    "Dataset",
    "JointStream",
    "TrackerStream",
    "StaticSamples",
    "load_dataset",
    "read_joints",
    "read_tracker",
    "read_poses",
    "write_joints",
    "write_tracker",
    "write_poses",
    "write_dataset_yaml",
    "read_joint_angles",
    "read_joint_conditions",
    "write_positions",
]


__getattr__, __dir__ = entries(
    __name__, {n: m if "." in m else f"{__name__}.{m}" for n, m in _ENTRIES.items()}
)
