# Franka Emika Panda with the Franka Hand (two prismatic fingers), the arm of ACRONYM, GraspGen,
# MimicGen and robomimic. Model: pybullet_data's franka_panda/panda.urdf (Apache-2.0, from
# Franka Emika's franka_ros). Values marked (urdf) are the model file's, (datasheet) Franka
# Emika's Panda datasheet, (kuka) kept from the paper's kuka_wsg50 so that search behaves as
# there, (measured) measured in pybullet with the model (see each note).
# The mug at budget 1,500: 471 validated grasps in 121 cells, robustness 0.78, 669 per CPU-hour
# (benchmarks/results/README.md, "Robots beyond the paper's").
name: franka_panda
kind: parallel
model: franka_panda/panda.urdf
# The base stands 0.15 m behind the table's near edge (y -0.2), turned to face +y, the table's
# depth: the object, 0.5 m in front of it, is in the middle of the arm's reach (0.855 m).
base_position: [0.0, -0.35, -0.23375]
base_orientation: [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
arm_joints: [0, 1, 2, 3, 4, 5, 6]
# The "ready" pose of franka_ros / MoveIt: hand 0.3 m in front of the base, fingers down.
initial_arm_positions: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
ik_rest_pose: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
arm_forces: [87, 87, 87, 87, 12, 12, 12]    # N·m (urdf, datasheet)
arm_max_velocity: 0.5                       # rad/s (kuka); the Panda allows 2.175-2.61
# The TCP: link 11, panda_grasptarget (0.105 m beyond the hand's flange, at the finger tips),
# the IK target and the behaviour descriptor. In its frame the fingers point along +z and
# close along y.
ik_link: 11
# Finger joints 9 and 10 (prismatic, 0-0.04 m each; the URDF's <mimic> is ignored by pybullet,
# so both are commanded): open 0.04, closed 0.
fingers:
  9: [0.04, 0.0]
  10: [0.04, 0.0]
finger_force: 70.0                          # N per finger (datasheet: 70 N continuous)
finger_max_velocity: 0.2                    # m/s (urdf)
finger_damping: 0.5                         # (kuka)
finger_lateral_friction: 1.0                # (kuka)
contact_links: [8, 9, 10]                   # panda_hand and both fingers
disabled_collision_pairs: []
upper_arm_links: [-1, 0, 1, 2, 3, 4]        # base to link 5: the hand never touches them
# The object prior (--prior object), TCP frame: approach along +z, pinch 1.5 cm inside the tips.
approach_axis: [0.0, 0.0, 1.0]
grasp_centre: [0.0, 0.0, -0.015]
# The grasp prior (--prior grasp), TCP frame (measured by `python -m pipeline robot-check
# franka_panda`: rays between the finger pads, open and closed): the pads span z -0.045 to
# +0.008 in this frame, 7.8-8.2 cm apart open, touching closed.
grasp:
  centre: [0.0, 0.0, -0.015]
  approach_axis: [0.0, 0.0, 1.0]
  closing_axis: [0.0, 1.0, 0.0]
  max_opening: 0.078                        # m between the open pads (measured)
  min_opening: 0.0                          # the closed pads touch (measured)
  max_payload: 3.0                          # kg (datasheet payload)
episode_sim_steps: 2000                     # (kuka)
hold_control_steps: 25                      # (kuka)
# make dataset's evaluations when --budget is not given, sized for about 30 min on 2 cores: the
# mug, 418 validated grasps in 120 cells, 28.7 min; the drill, 320 in 83 cells, 16.9 min
# (benchmarks/results/robots/); 5,000 takes about an hour.
default_budget: 1500
# The waypoint box, world frame, for the TCP (the finger tips, unlike the Kukas' flange): from
# 1 cm above the table top to 45 cm above it, around the object.
workspace:
  low: [-0.3, -0.1, -0.22375]
  high: [0.3, 0.4, 0.21625]
# Summed |torque| per control step, negated: the first six mug successes spent 20.9-30.2 k
# (measured with `pipeline evaluate`; the Kukas' (ref) bounds are -30 k to -10 k).
energy_bounds: [-32000.0, -18000.0]
object_position: [0.0, 0.15]                # (kuka)
table_top_z: -0.23375                       # (kuka)
