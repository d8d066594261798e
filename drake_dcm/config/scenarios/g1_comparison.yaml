# The paper's second scenario (paper_comparison) on the Unitree G1 (drake-dcm robots g1),
# scaled to the robot: lengths with the CoM height (0.62 m against 0.85 m: x 0.73), times
# with its square root (x 0.85), the pushes with the body weight: the paper's 220 N
# forward and 260 N lateral on 90 kg are 25 % and 29 % of the weight, 82 N and 95 N on
# the G1's 33.3 kg, for 0.1 s, 0.1 s into the first single support.
name: g1_comparison
description: "Unitree G1: 3 steps of 0.22 m, SSP 0.5 s; 0.1 s push of 25 % (fwd) / 29 % (lateral) of the weight on the first step"
robot:
  mass: 33.3
  foot_length: 0.19
  foot_width: 0.06
  hdot_max: 17.0         # scaled 24 N.m, capped at the G1's budget
  h_max: 2.8
  leg_reach: 0.44
gait:
  initial_dsp: 0.85
  ssp: 0.5
  middle_dsp: 0.17
  final_dsp: 1.7
  left_foot: [0.0, 0.12]
  right_foot: [0.0, -0.12]
  footsteps:
    - {side: left, position: [0.22, 0.12]}
    - {side: right, position: [0.44, -0.12]}
    - {side: left, position: [0.44, 0.12]}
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
push:
  force: [82.0, 0.0]     # 25 % of 33.3 kg x 9.81; lateral: [0, 95]
  start: 0.95
  duration: 0.1
humanoid:
  robot: g1              # its description sets the controller's gains and the swing
