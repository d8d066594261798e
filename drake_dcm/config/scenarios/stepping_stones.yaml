# Across seven stepping stones of 0.15 x 0.12 m, smaller than the foot, their tops at
# 0.05-0.15 m (0.10 +- 0.05) with gaps between them, from a start block 0.10 m high,
# with a push on a stone. Each foot lands on its own stone; the MPC may move a footstep
# only within its stone (its centre terrain.region_margin inside the stone's edges), and
# the CoP stays on the part of the foot that rests on the stone.
name: stepping_stones
description: "7 stepping stones of 0.15 x 0.12 m at 0.05-0.15 m with gaps, 0.1 s push on the third stone"
robot:
  mass: 90.0
  foot_length: 0.22
  foot_width: 0.13
  hdot_max: 90.0
  h_max: 12.0
  leg_reach: 0.60
gait:
  initial_dsp: 1.0
  ssp: 0.7
  middle_dsp: 0.25
  final_dsp: 1.5
  left_foot: [0.0, 0.1]                        # on the start block, z 0.10
  right_foot: [0.0, -0.1]
  footsteps:
    - {side: left, position: [0.30, 0.1]}      # stone 1, z 0.13
    - {side: right, position: [0.60, -0.1]}    # stone 2, z 0.07
    - {side: left, position: [0.90, 0.1]}      # stone 3, z 0.15
    - {side: right, position: [1.20, -0.1]}    # stone 4, z 0.05
    - {side: left, position: [1.50, 0.1]}      # stone 5, z 0.11
    - {side: right, position: [1.80, -0.1]}    # stone 6, z 0.14
    - {side: left, position: [1.80, 0.1]}      # stone 7, z 0.09
height:
  com_height: 0.75
terrain:
  boxes:
    - {center: [-0.125, 0.0], size: [0.55, 0.60], top: 0.10}
    - {center: [0.30, 0.1], size: [0.15, 0.12], top: 0.13}
    - {center: [0.60, -0.1], size: [0.15, 0.12], top: 0.07}
    - {center: [0.90, 0.1], size: [0.15, 0.12], top: 0.15}
    - {center: [1.20, -0.1], size: [0.15, 0.12], top: 0.05}
    - {center: [1.50, 0.1], size: [0.15, 0.12], top: 0.11}
    - {center: [1.80, -0.1], size: [0.15, 0.12], top: 0.14}
    - {center: [1.80, 0.1], size: [0.15, 0.12], top: 0.09}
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
  start: 2.9             # 0.1 s into the single support of footstep 3 (onto the third stone)
  duration: 0.1
