# Unitree G1, the example-robot-data package's 29-DoF g1_29dof_rev_1_0.urdf: 33.3 kg,
# 1.3 m, a third of SURENA III's mass. The URDF declares no transmissions; the prepared
# copy actuates the 12 leg, 3 waist and 8 shoulder/elbow joints and welds the 6 wrist
# joints. The sole frames are new frames under the ankle-roll links at the centre of the
# foot's contact rectangle (the URDF's 4 foot spheres span x -0.05..0.12 m, y +-0.025..0.03
# m, their bottoms 0.035 m under the ankle; the foot mesh spans x -0.066..0.142 m).
name: g1
description: "Unitree G1 (example-robot-data g1_29dof_rev_1_0.urdf), 23 actuated joints, wrists welded"
model:
  file: package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
  packages:
    - {name: example-robot-data, distribution: example-robot-data,
       path: cmeel.prefix/share/example-robot-data}
base_body: pelvis
torso_body: torso_link
feet:
  left: {frame: left_sole, body: left_ankle_roll_link, offset: [0.035, 0.0, -0.035]}
  right: {frame: right_sole, body: right_ankle_roll_link, offset: [0.035, 0.0, -0.035]}
sole:
  length: 0.19
  width: 0.06
joints:
  legs:                               # hip pitch, hip roll, hip yaw, knee, ankle pitch, ankle roll
    left: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
           left_ankle_pitch_joint, left_ankle_roll_joint]
    right: [right_hip_pitch_joint, right_hip_roll_joint, right_hip_yaw_joint, right_knee_joint,
            right_ankle_pitch_joint, right_ankle_roll_joint]
    hip_pitch: 0
    knee: 3
    ankle_pitch: 4
    knee_flexion: 1
  torso: [waist_yaw_joint, waist_roll_joint, waist_pitch_joint]
  arms: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint,
         left_elbow_joint, right_shoulder_pitch_joint, right_shoulder_roll_joint,
         right_shoulder_yaw_joint, right_elbow_joint]
  locked:
    - {name: left_wrist_roll_joint, value: 0.0}
    - {name: left_wrist_pitch_joint, value: 0.0}
    - {name: left_wrist_yaw_joint, value: 0.0}
    - {name: right_wrist_roll_joint, value: 0.0}
    - {name: right_wrist_pitch_joint, value: 0.0}
    - {name: right_wrist_yaw_joint, value: 0.0}
actuation:                            # the order of Unitree's motor armatures
  armature_leg: 0.02
  armature_upper: 0.005
standing:
  method: ik
  stance_width: 0.24                  # the feet under the hips (hip roll axes 0.233 m apart)
  max_com_height: 0.66
  min_knee: 0.3
  nominal:                            # knees bent, elbows bent, arms slightly abducted
    - {name: left_hip_pitch_joint, value: -0.3}
    - {name: left_knee_joint, value: 0.6}
    - {name: left_ankle_pitch_joint, value: -0.3}
    - {name: right_hip_pitch_joint, value: -0.3}
    - {name: right_knee_joint, value: 0.6}
    - {name: right_ankle_pitch_joint, value: -0.3}
    - {name: left_shoulder_roll_joint, value: 0.2}
    - {name: left_elbow_joint, value: 0.9}
    - {name: right_shoulder_roll_joint, value: -0.2}
    - {name: right_elbow_joint, value: 0.9}
upper_body: {hdot_max: 0.0, h_max: 0.0}   # computed
wbc:
  all_joint_limits: true
  posture_min_height: 0.45
  posture_max_height: 0.66
# the target ends 5 mm under the ground, as the shipped humanoid's: ending on the ground
# lands the feet closer to the plan, but g1_comparison's lateral recovery steps, at the
# ankles' roll range (+-0.26 rad) on the narrow sole, then lose its lateral push
swing: {apex: 0.05, touchdown_depth: 0.005}
damping: {leg: 5.0, upper: 1.0}
fall: {pelvis_height: 0.35, tilt_deg: 45.0}
pd_gains: {kp_leg: 300.0, kd_leg: 8.0, kp_upper: 60.0, kd_upper: 2.0}
