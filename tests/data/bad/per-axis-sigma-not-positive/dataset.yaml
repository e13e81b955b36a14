name: per-axis-sigma-not-positive
kind: static
robot: ur5
tool_offset_m:
- 0.0
- 0.0
- 0.1695
poses:
  file: poses.csv
  angle_unit: rad
  length_unit: mm
source: simulated
