# The paper's first scenario (Sec. IV-A, Fig. 2): CMP modulation without step
# adjustment, on limited contact surfaces, with a 15 cm CoM height change.
# Values the paper does not give are marked "(ours)".
name: paper_fig2
description: "5 steps of 0.4 m, 15 cm CoM height change, 250 N / 0.05 s forward push on the first step, steps fixed"
robot:
  mass: 90.0
  foot_length: 0.22      # (ours)
  foot_width: 0.13       # (ours)
  hdot_max: 90.0         # paper: Hdot reaches 70 N.m in this scenario
  h_max: 12.0            # (ours)
  leg_reach: 0.60        # (ours)
gait:
  initial_dsp: 2.16
  ssp: 0.84
  middle_dsp: 0.18
  final_dsp: 1.8
  left_foot: [0.0, 0.1]  # (ours)
  right_foot: [0.0, -0.1]
  contact_size: [0.10, 0.08]  # (ours) the "limited contact surface" (a rock) under each foot
  footsteps:
    - {side: left, position: [0.4, 0.1]}
    - {side: right, position: [0.8, -0.1]}
    - {side: left, position: [1.2, 0.1]}
    - {side: right, position: [1.6, -0.1]}
    - {side: left, position: [2.0, 0.1]}
height:
  com_height: 0.80       # (ours) standing CoM height
  change: -0.15          # the paper's 15 cm change (ours: lowering)
  change_steps: [2, 4]   # (ours) over steps 2..4
mpc:
  mode: cop+cmp          # step adjustment off: the footsteps are exact
  period: 0.01
  horizon_samples: 100
  preview_steps: 5
  horizon_time: 2.5      # (ours) s
  step_limits:
    max_forward: 0.50
    max_backward: 0.25
    min_width: 0.16
    max_width: 0.40
    com_distance: 0.60
push:
  force: [250.0, 0.0]
  start: 2.26            # 0.1 s into the first single support
  duration: 0.05
