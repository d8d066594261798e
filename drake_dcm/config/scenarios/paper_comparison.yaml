# The paper's second scenario (Sec. IV-B, Figs. 4-6): the proposed controller
# against the Griffin 2016 / Herdt 2010 baseline (mode cop+steps). 3 steps,
# 0.1 s pushes on the first step, CoM fixed at 0.85 m, 3-step preview, SURENA III's 90 kg.
# Values the paper does not give are marked "(ours)".
name: paper_comparison
description: "3 steps, initial DSP 1 s, SSP 0.6 s, middle DSP 0.2 s, final DSP 2 s; 0.1 s push on the first step"
robot:
  mass: 90.0
  foot_length: 0.22      # (ours) SURENA III-like sole, m
  foot_width: 0.13       # (ours)
  hdot_max: 90.0         # paper reports Hdot peaking at 70-90 N.m
  h_max: 12.0            # (ours) upper-body angular momentum budget, N.m.s
  leg_reach: 0.60        # (ours) max horizontal hip-to-foot distance at touchdown
gait:
  initial_dsp: 1.0
  ssp: 0.6
  middle_dsp: 0.2
  final_dsp: 2.0
  left_foot: [0.0, 0.1]  # (ours) stance width 0.2 m
  right_foot: [0.0, -0.1]
  footsteps:             # (ours) 0.3 m steps, the last one closing the stance
    - {side: left, position: [0.3, 0.1]}
    - {side: right, position: [0.6, -0.1]}
    - {side: left, position: [0.6, 0.1]}
height:
  com_height: 0.85
mpc:
  mode: cop+steps+cmp
  period: 0.01           # (ours) 100 Hz
  horizon_samples: 100   # (ours)
  preview_steps: 3
  step_limits:           # (ours) reachability, relative to the stance foot
    max_forward: 0.45
    max_backward: 0.25
    min_width: 0.16
    max_width: 0.40
    com_distance: 0.60   # eq. (15) bound l
push:
  force: [220.0, 0.0]    # the paper's forward case; lateral: [0, 260]
  start: 1.1             # 0.1 s into the first single support
  duration: 0.1
