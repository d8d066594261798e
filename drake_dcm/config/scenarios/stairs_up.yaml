# Up four stairs of 0.15 m rise and 0.30 m tread, one foot after the other onto each
# tread (a step-to gait: each tread takes both feet), with a push on the way.
# The treads are boxes on the floor; each footstep stands on the tread under it and may
# be moved by the MPC only within the tread, terrain.region_margin inside its edges.
name: stairs_up
description: "up 4 stairs (0.15 m rise, 0.30 m tread), step-to gait, 0.1 s push on the second tread"
robot:
  mass: 90.0
  foot_length: 0.22
  foot_width: 0.13
  hdot_max: 90.0
  h_max: 12.0
  leg_reach: 0.60
gait:
  initial_dsp: 1.0
  ssp: 0.8
  middle_dsp: 0.3
  final_dsp: 1.5
  left_foot: [0.0, 0.1]
  right_foot: [0.0, -0.1]
  footsteps:
    - {side: left, position: [0.35, 0.1]}      # tread 1, z 0.15
    - {side: right, position: [0.35, -0.1]}
    - {side: left, position: [0.65, 0.1]}      # tread 2, z 0.30
    - {side: right, position: [0.65, -0.1]}
    - {side: left, position: [0.95, 0.1]}      # tread 3, z 0.45
    - {side: right, position: [0.95, -0.1]}
    - {side: left, position: [1.25, 0.1]}      # the top landing, z 0.60
    - {side: right, position: [1.25, -0.1]}
height:
  com_height: 0.75
terrain:
  boxes:
    - {center: [0.35, 0.0], size: [0.30, 1.0], top: 0.15}
    - {center: [0.65, 0.0], size: [0.30, 1.0], top: 0.30}
    - {center: [0.95, 0.0], size: [0.30, 1.0], top: 0.45}
    - {center: [1.40, 0.0], size: [0.60, 1.0], top: 0.60}
  region_margin: 0.02
mpc:
  mode: cop+steps+cmp
  period: 0.01
  horizon_samples: 100
  preview_steps: 3
  step_limits:
    max_forward: 0.45
    max_backward: 0.25
    min_width: 0.16
    max_width: 0.40
    com_distance: 0.60
    max_rise: 0.25
    max_drop: 0.25
push:
  force: [100.0, 0.0]
  start: 4.5             # 0.1 s into the single support of footstep 4 (second tread)
  duration: 0.1
