# LeRobot's SO-101 follower arm (TheRobotStudio SO-ARM100 project, Apache-2.0): 5 arm joints and
# one revolute jaw, Feetech STS3215 servos. Model: the example-robot-data wheel's
# so_arm_description/urdf/so101.urdf. Values marked (urdf) are the model file's, (servo) the
# STS3215 datasheet's, (kuka) kept from the paper's kuka_wsg50 so that search behaves as there,
# (measured) measured in pybullet with the model (each note says how).
# Objects: small ones, as SO-101 owners grasp (the open jaw spans 6 cm at the pinch point). A
# golf ball (4.3 cm) at the default budget (2,500): 188 validated grasps in 66 cells, robustness
# 0.29, 268 per CPU-hour (benchmarks/results/README.md, "Robots beyond the paper's"); a foam
# brick (5.3 cm) is too wide.
name: so101
kind: parallel
model: package://example-robot-data/robots/so_arm_description/urdf/so101.urdf
# On the table, 22 cm behind the object, turned to face +y (at zero joints the arm points
# along its base's +x): top-down pinches are reachable from 0.5 to 5 cm above the table there
# (IK with the joint limits; higher, the wrist_flex limit tilts the jaw).
base_position: [0.0, -0.1, -0.23375]
base_orientation: [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
arm_joints: [0, 1, 2, 3, 4]                 # shoulder_pan … wrist_roll (joint 5 is the fixed TCP)
# The jaw 10 cm above the object, pointing down (IK, wrist_flex just inside its 1.658 limit).
initial_arm_positions: [0.0, -0.26, 0.17, 1.6, 1.57]
ik_rest_pose: [0.0, -0.26, 0.17, 1.6, 1.57]
# The URDF's effort 10 and velocity 10 are placeholders: 2.9 N·m is the STS3215's stall torque
# at 12 V (servo); the servo turns at about 4.7 rad/s.
arm_forces: [2.9, 2.9, 2.9, 2.9, 2.9]
# pybullet's maxJointVelocity caps every joint of the body, the jaw's too: 1.0 rad/s lets it
# close its 1.2 rad in about 1.2 s (robot-check measures it).
arm_max_velocity: 1.0
# The TCP: link 5, gripper_frame_link (at the jaw tips, (urdf)): the jaw points along +z of its
# frame; the moving jaw (joint 6) swings away along -x, the fixed jaw is part of link 4.
ik_link: 5
# The jaw: 1.5 rad open (swung clear of the space between the jaws: at 1.0 rad it still
# reaches 2 cm under the pinch point and lands on the object, measured), -0.1745 closed (its
# lower limit, (urdf): the jaws meet at 0).
fingers:
  6: [1.5, -0.1745]
finger_force: 2.9                           # N·m (servo)
finger_max_velocity: 2.0                    # rad/s: closes in about half a second
finger_damping: 0.5                         # (kuka)
finger_lateral_friction: 1.0                # (kuka)
contact_links: [4, 6]                       # gripper_link (with the fixed jaw), the moving jaw
disabled_collision_pairs: []
# The object prior (--prior object), TCP frame.
approach_axis: [0.0, 0.0, 1.0]
grasp_centre: [0.0, 0.0, -0.025]
# The grasp prior (--prior grasp), TCP frame (measured with rays between the jaws, as
# `python -m pipeline robot-check so101` does): the fixed jaw's inner face runs from x -0.003
# at the tip (z 0) to x -0.019 at z -0.04. The pinch point is 1.2 cm behind the tips: deeper,
# the tips reach under the table for objects a few cm tall. The moving jaw closes onto the
# fixed one (fixed_jaw): each pinch puts the object's near side 5 mm in front of the fixed
# face, at the centre below.
grasp:
  centre: [-0.008, 0.0, -0.012]             # on the fixed jaw's inner face
  approach_axis: [0.0, 0.0, 1.0]
  closing_axis: [1.0, 0.0, 0.0]             # the moving jaw's way, towards the fixed one
  fixed_jaw: true
  max_opening: 0.06                         # m: the jaw's reach across at the pinch point
  min_opening: 0.0                          # the jaws meet (measured)
episode_sim_steps: 2000                     # (kuka)
hold_control_steps: 50                      # 2.1 s: the jaw closes 1.7 rad at 1 rad/s
# make dataset's evaluations when --budget is not given, sized for about 30 min on 2 cores: a
# golf ball, 188 validated grasps in 66 cells, 23.2 min (at 5,000: 421 in 47 min;
# benchmarks/results/robots/).
default_budget: 2500
# The waypoint box, world frame, for the TCP: from 0.5 cm to 20 cm above the table top, around
# the object.
workspace:
  low: [-0.15, 0.0, -0.22875]
  high: [0.15, 0.27, -0.03375]
energy_bounds: [-3000.0, -500.0]            # summed |torque| per control step, negated
object_position: [0.0, 0.12]
table_top_z: -0.23375                       # (kuka)
# Demonstration cameras (--cameras front,wrist), sized to this arm: the Kuka's front camera,
# 0.8 m from the object, shows the SO-101 and a golf ball a few pixels tall; the wrist camera
# 15 cm beside the TCP looks past a 4 cm object. Chosen by looking at the pictures.
cameras:
  front_distance: 0.35
  front_pitch: -35.0
  wrist_side: 0.06
  wrist_ahead: 0.12
# The dataset in LeRobot's own SO-101 layout: what lerobot-record (lerobot 0.4.4, the version
# installed here; use_degrees) writes for --robot.type=so101_follower, so these demonstrations
# merge with real SO-101 recordings. One feature per motor, the arm joints 0-4 in degrees, the
# jaw (joint 6) 100 at its open target (1.5 rad) and 0 at its closed one (-0.1745 rad), 30 fps.
# robot_type is the recorder's robot.name: so_follower in 0.4.4 (its SO101Follower is
# SOFollower); earlier releases wrote so101_follower. Merging needs the same robot_type as the
# real recording's meta/info.json: set it to what yours says. Export only: search ignores it.
lerobot:
  robot_type: so_follower
  fps: 30
  arm_features: [shoulder_pan.pos, shoulder_lift.pos, elbow_flex.pos, wrist_flex.pos,
                 wrist_roll.pos]
  arm_unit: degrees
  gripper_feature: gripper.pos
  gripper_joint: 6
  gripper_scale: percent
