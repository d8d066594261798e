# A walk without a push on the Unitree G1 (drake-dcm robots g1): the paper's first
# scenario (paper_fig2) scaled to the robot, without its push, its height change and
# its limited contact surface. Lengths scale with the CoM height (0.62 m against the
# paper's 0.85 m: x 0.73), times with its square root (x 0.85, equal Froude numbers);
# the feet stand under the G1's hips (0.24 m apart), the sole is the G1's.
name: g1_walk
description: "Unitree G1: 6 steps of 0.25 m (SSP 0.6 s, DSP 0.15 s), CoM 0.62 m, no push"
robot:                   # the MPC's model of the G1
  mass: 33.3
  foot_length: 0.19
  foot_width: 0.06
  hdot_max: 17.0         # the paper's 90 N.m scaled by mass and length is 24; the G1's budget caps it
  h_max: 2.8             # 12 N.m.s scaled by mass and length^1.5
  leg_reach: 0.44
gait:
  initial_dsp: 1.0
  ssp: 0.6
  middle_dsp: 0.15
  final_dsp: 1.5
  left_foot: [0.0, 0.12]
  right_foot: [0.0, -0.12]
  footsteps:
    - {side: left, position: [0.25, 0.12]}
    - {side: right, position: [0.5, -0.12]}
    - {side: left, position: [0.75, 0.12]}
    - {side: right, position: [1.0, -0.12]}
    - {side: left, position: [1.25, 0.12]}
    - {side: right, position: [1.25, -0.12]}
height:
  com_height: 0.62
mpc:
  mode: cop+steps+cmp
  period: 0.01
  horizon_samples: 100
  preview_steps: 3
  step_limits:
    max_forward: 0.33
    max_backward: 0.18
    min_width: 0.14
    max_width: 0.36
    com_distance: 0.44
humanoid:
  robot: g1              # its description sets the controller's gains and the swing
