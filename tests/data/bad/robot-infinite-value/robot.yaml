name: my-ur5
joint_names:
- joint_1
- joint_2
- joint_3
- joint_4
- joint_5
- joint_6
dh:
- d: 0.089159
  a: 0
  alpha: 1.5707963267948966
- d: 0
  a: -0.425
  alpha: 0
- d: 0
  a: -0.39225
  alpha: 0
- d: 0.10915
  a: 0
  alpha: 1.5707963267948966
- d: 0.09465
  a: 0
  alpha: -1.5707963267948966
- d: 0.0823
  a: 0
  alpha: 0
tool_offset_m: [0, 0, .inf]
