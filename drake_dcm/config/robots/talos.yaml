# TALOS (PAL Robotics), the example-robot-data package's talos_reduced_box.urdf: about
# 90 kg, the class of SURENA III. Its published URDF declares transmissions for 24 of
# its 32 revolute joints, STL collision meshes and mimic tags on fixed gripper joints;
# the prepared copy welds the head, the wrists (arm joints 5-7) and the grippers, and
# actuates the 12 leg, 2 torso and 8 shoulder/elbow joints. The feet touch the ground
# through 4 spheres at the corners of the URDF's foot box (0.21 x 0.13 m).
name: talos
description: "TALOS (example-robot-data talos_reduced_box.urdf), 22 actuated joints, head, wrists and grippers welded"
model:
  file: package://example-robot-data/robots/talos_data/robots/talos_reduced_box.urdf
  packages:
    - {name: example-robot-data, distribution: example-robot-data,
       path: cmeel.prefix/share/example-robot-data}
base_body: base_link
torso_body: torso_2_link
feet:
  left: {frame: left_sole_link}       # the URDF's sole links, 0.107 m under the ankles
  right: {frame: right_sole_link}
sole:
  length: 0.21                        # the URDF's foot collision box
  width: 0.13
joints:
  legs:                               # hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll
    left: [leg_left_1_joint, leg_left_2_joint, leg_left_3_joint, leg_left_4_joint,
           leg_left_5_joint, leg_left_6_joint]
    right: [leg_right_1_joint, leg_right_2_joint, leg_right_3_joint, leg_right_4_joint,
            leg_right_5_joint, leg_right_6_joint]
    hip_pitch: 2
    knee: 3
    ankle_pitch: 4
    knee_flexion: 1
  torso: [torso_1_joint, torso_2_joint]
  arms: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint,
         arm_right_1_joint, arm_right_2_joint, arm_right_3_joint, arm_right_4_joint]
  locked:
    - {name: head_1_joint, value: 0.0}
    - {name: head_2_joint, value: 0.0}
    - {name: arm_left_5_joint, value: 0.0}
    - {name: arm_left_6_joint, value: 0.0}
    - {name: arm_left_7_joint, value: 0.0}
    - {name: arm_right_5_joint, value: 0.0}
    - {name: arm_right_6_joint, value: 0.0}
    - {name: arm_right_7_joint, value: 0.0}
    - {name: gripper_left_joint, value: 0.0}
    - {name: gripper_right_joint, value: 0.0}
actuation:
  armature_leg: 0.1                   # reflected rotor inertia, kg m^2
  armature_upper: 0.05
standing:
  method: ik
  stance_width: 0.2                   # the paper scenarios' feet (hips 0.17 m apart)
  max_com_height: 0.88
  min_knee: 0.3
  nominal:                            # TALOS's "half-sitting" arms and legs
    - {name: leg_left_3_joint, value: -0.411354}
    - {name: leg_left_4_joint, value: 0.859395}
    - {name: leg_left_5_joint, value: -0.448041}
    - {name: leg_right_3_joint, value: -0.411354}
    - {name: leg_right_4_joint, value: 0.859395}
    - {name: leg_right_5_joint, value: -0.448041}
    - {name: arm_left_1_joint, value: 0.25847}
    - {name: arm_left_2_joint, value: 0.173046}
    - {name: arm_left_4_joint, value: -0.525366}
    - {name: arm_right_1_joint, value: -0.25847}
    - {name: arm_right_2_joint, value: -0.173046}
    - {name: arm_right_4_joint, value: -0.525366}
# The computed budget counts the torso and the arms only (drake-dcm robots talos: 21.6 N.m
# and 2.1 N.m.s about x, 39 N.m and 5.0 N.m.s about y); the whole-body controller also
# turns the trunk with the hips. TALOS is of SURENA III's class: the paper's values.
upper_body: {hdot_max: 90.0, h_max: 12.0}
wbc:
  all_joint_limits: true              # the ankles and the arms reach their stops walking
  posture_min_height: 0.55
  posture_max_height: 0.88
# a swing target ending 5 mm under the ground makes the heel strike while the foot still
# moves forward: the foot then rolls onto its toes and lands 1-2 cm short (paper_fig2)
swing: {apex: 0.06, touchdown_depth: 0.0}
damping: {leg: 20.0, upper: 5.0}
fall: {pelvis_height: 0.55, tilt_deg: 45.0}
