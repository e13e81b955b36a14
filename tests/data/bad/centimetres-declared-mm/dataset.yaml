name: centimetres-declared-mm
kind: timeseries
robot: ur5
tool_offset_m:
- 0.0
- 0.0
- 0.1695
joints:
  file: ../_base_recording/joints.csv
  format: csv
  angle_unit: rad
tracker:
  file: tracker.csv
  format: csv
  length_unit: mm
source: simulated
