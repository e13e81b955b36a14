# The real UR5 dataset of Jacobi (2025), read in place: the CSV beside this file is
# the original, byte for byte (README.md and LICENSE beside it come with it).
# Format "jacobi": measured position = x_t,y_t,z_t - x_dif,y_dif,z_dif; joints
# joint_1..joint_6; group = step_order (data/README.md). tool_offset_m is the
# workbook's assumed tool point; the source does not state one.
name: ur5-jacobi2025
kind: static
robot: ur5
tool_offset_m: [0.0, 0.0, 0.031]
poses:
  file: 3D_UR5_uncalibrated_grid_cleaned.csv
  format: jacobi
  angle_unit: deg
  length_unit: mm
source: measured
citation: 'Jacobi, P. (2025), "A Hybrid Error Compensation Method for Enhancing the Pose Accuracy of Serial Industrial Robots", Master''s thesis, Tsinghua University; data: github.com/pauljac7700/serial_robots_datasets (MIT licence)'
# SHA-256 of the original CSV (from ../shared/datasets/ur5-jacobi2025, source
# commit 759068d of pauljac7700/serial_robots_datasets); tests/test_io.py checks it.
sha256:
  3D_UR5_uncalibrated_grid_cleaned.csv: 3de63c38b4338a1fb23437a9c6ecb7e0441a9e132fc055544619b8c580f767c0
