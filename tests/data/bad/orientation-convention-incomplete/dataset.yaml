name: orientation-convention-incomplete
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
  orientation:
    form: euler
    sequence: xyz
    unit: deg
source: simulated
