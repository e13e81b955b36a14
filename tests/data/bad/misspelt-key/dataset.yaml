name: misspelt-key
kind: timeseries
robot: ur5
joints:
  file: ../_base_recording/joints.csv
  format: csv
  angle_unit: rad
tracker:
  file: ../_base_recording/tracker.csv
  format: csv
  length_unit: mm
source: simulated
tool_offset:
- 0.0
- 0.0
- 0.1695
