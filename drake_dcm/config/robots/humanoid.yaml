# The shipped humanoid: a SURENA-III-like 90.5 kg biped of primitive shapes, 20 joints
# (drake_dcm/models/humanoid.sdf). Its SDF already has the sole frames, the sole contact
# spheres and the actuators, so it is loaded as it is (model.prepare: false).
name: humanoid
description: "shipped 90.5 kg humanoid of primitive shapes: 6 joints per leg, torso yaw/pitch, 3 per arm"
model:
  file: ../../models/humanoid.sdf     # relative to this file
  prepare: false
base_body: pelvis
torso_body: torso
feet:
  left: {frame: l_sole}               # frames of the SDF, at the sole centre under the ankle
  right: {frame: r_sole}
sole:
  length: 0.22
  width: 0.13
  sphere_radius: 0.005                # (the SDF's corner spheres)
joints:
  legs:
    left: [l_hip_yaw, l_hip_roll, l_hip_pitch, l_knee, l_ankle_pitch, l_ankle_roll]
    right: [r_hip_yaw, r_hip_roll, r_hip_pitch, r_knee, r_ankle_pitch, r_ankle_roll]
    hip_pitch: 2
    knee: 3
    ankle_pitch: 4
    knee_flexion: 1
  torso: [torso_yaw, torso_pitch]
  arms: [l_shoulder_pitch, l_shoulder_roll, l_elbow, r_shoulder_pitch, r_shoulder_roll, r_elbow]
standing:
  method: sagittal                    # planar legs: hip pitch, knee, ankle pitch in one plane
  stance_width: 0.2                   # the hips' lateral distance: feet under the hips
  max_com_height: 0.80                # legs 0.88 m hip to sole; higher means straight knees
  thigh: 0.40
  shank: 0.40
  ankle_height: 0.08
  nominal:                            # arms slightly abducted
    - {name: l_shoulder_roll, value: 0.1}
    - {name: l_elbow, value: -0.3}
    - {name: r_shoulder_roll, value: -0.1}
    - {name: r_elbow, value: -0.3}
upper_body:                           # the paper reports Hdot peaking at 70-90 N.m
  hdot_max: 90.0
  h_max: 12.0
# wbc: the walking set (drake_dcm.config.wbc.walking_wbc_params) is this robot's
swing: {apex: 0.06, touchdown_depth: 0.005}
damping: {leg: 20.0, upper: 5.0}
fall: {pelvis_height: 0.45, tilt_deg: 45.0}
pd_gains: {kp_leg: 2000.0, kd_leg: 60.0, kp_upper: 400.0, kd_upper: 15.0}
