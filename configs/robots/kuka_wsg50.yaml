# Kuka iiwa + WSG50 parallel gripper ("kuka_wsg50_far" in the paper). Values marked (ref) are
# those of the authors' implementation (gym_envs kuka_wsg50_consts.py, robot_grasping.py).
name: kuka_wsg50
kind: wsg50
model: kuka_iiwa/kuka_with_gripper2.sdf     # from pybullet_data (zlib licence)
base_position: [-0.1, -0.5, -0.5]           # (ref)
base_orientation: [0.0, 0.0, 0.0, 1.0]
arm_joints: [0, 1, 2, 3, 4, 5, 6]
initial_arm_positions: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # arm vertical (ref)
arm_forces: [50, 100, 50, 50, 50, 50, 1]    # N·m (ref)
arm_max_velocity: 0.5                       # rad/s (ref)
ik_link: 6                                  # lbr_iiwa_link_7: IK target and behaviour descriptor (ref)
# The object prior (--prior object, pipeline/seeding/priors.py), in the IK link's frame: the fingers
# point along +z (tips 0.20 m out), they open along x, and sit 0.024 m off-axis in y.
approach_axis: [0.0, 0.0, 1.0]
grasp_centre: [0.0, 0.024, 0.19]            # between the finger tips
# The grasp prior (--prior grasp, pipeline/seeding/antipodal.py), IK link frame, as simulated
# (benchmarks/results/prior_diagnosis/gripper.json): the open fingers form a V, 21 cm apart at
# their tips (0.245 m out); closing, the tips swing 3 cm further out and stop 2-3 cm apart.
grasp:
  centre: [0.0, 0.024, 0.24]                # pinch point: just inside the open fingertips
  approach_axis: [0.0, 0.0, 1.0]
  closing_axis: [1.0, 0.0, 0.0]
  max_opening: 0.19                         # m between the open fingers at the centre
  min_opening: 0.025                        # m: the closed tips' gap; thinner is not pinched
  max_payload: 5.0                          # kg: 5 held, 6 not (benchmarks/gripper_limits.py)
ik_rest_pose: [-0.3339413562255018, 0.379227146702238, -0.8712221477875728, 1.2162870375730164,
               -0.20887871697148447, -0.9065636946584263, 0.00015004095036508916]   # (ref)
# Finger joints: index -> [open target, closed target] (ref: joint limits of the tuned SDF)
fingers:
  8: [-0.5, -0.05]
  10: [-0.3, 0.1]
  11: [0.5, 0.05]
  13: [0.3, -0.1]
finger_force: 10.0                          # (ref)
finger_max_velocity: 0.5                    # (ref)
finger_lateral_friction: 1.0                # (ref)
contact_links: [8, 9, 10, 11, 12, 13]       # links whose contact with the object is a touch (ref)
disabled_collision_pairs: [[8, 11], [10, 13]]   # (ref)
episode_sim_steps: 2000                     # T (ref)
hold_control_steps: 25                      # arm held still after the first touch (ref)
workspace:                                  # waypoint box, world frame (ref)
  low: [-0.5, -0.2, -0.2]
  high: [0.5, 0.5, 0.3]
energy_bounds: [-30000.0, -10000.0]         # summed |torque| per control step, negated (ref)
object_position: [0.0, 0.15]                # x, y of the object on the table (ref)
table_top_z: -0.23375                       # (ref: table at z -0.9835, top box 0.7435 + 0.00625)
