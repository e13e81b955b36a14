name: robot-link-in-mm
kind: timeseries
robot: robot.yaml
tool_offset_m:
- 0.0
- 0.0
- 0.1695
joints:
  file: ../_base_recording/joints.csv
  format: csv
  angle_unit: rad
tracker:
  file: ../_base_recording/tracker.csv
  format: csv
  length_unit: mm
source: simulated
