# Kuka iiwa + Allegro right hand ("kuka_allegro_close" in the paper). The arm comes from
# pybullet_data (kuka_iiwa/model.urdf), the hand from the example-robot-data wheel (BSD); they are
# merged into one URDF in the cache with a fixed joint on the flange, so the hand cannot drift.
name: kuka_allegro
kind: allegro
model: kuka_iiwa/model.urdf
hand_model: robots/allegro_hand_description/urdf/allegro_right_hand.urdf
hand_mount_offset: 0.149                    # palm_link origin above lbr_iiwa_link_7 (flush on the flange;
                                            # (ref) 0.23 above its own iiwa14 link-7 frame, same world height)
ee_offset: 0.139                            # end-effector frame 1 cm below the palm origin (ref 0.22)
# The object prior (--prior object, pipeline/seeding/priors.py), in the end-effector frame: the palm
# faces +x (the fingers curl and the thumb closes towards +x), fingers extend along +z.
approach_axis: [1.0, 0.0, 0.0]              # palm normal
grasp_centre: [0.04, 0.0, 0.01]             # 3 cm in front of the palm, where the curled fingers
                                            # and the thumb meet (the palm's face is x 0.011)
# The reflex holds the arm 50 of the 150 control steps and the plan pauses meanwhile, so a
# touched rollout ends where waypoint 2 is planned: that one must already lift. At fast fidelity
# (benchmarks/allegro_prior.py, 100 genomes each): mug 10 successes with this layout, 0 with the
# default one (lift at waypoint 3), 0 uniform; power drill 2, 0, 0.
prior:
  early_lift: true                          # waypoint 2 inside and lifted, waypoint 3 higher
  far: 0.03                                 # waypoint 1: 3 cm outside ...
  drop: 0.05                                # ... and 5 cm low: the line to waypoint 2 meets the
  depth: 0.03                               #     surface near the sampled point
  lift: 0.12
  extra_lift: 0.08
  roll_spread: 0.5                          # rad about the roll nearest the start orientation
  table_clearance: 0.0                      # clear_points above the table top at waypoints 1, 2
  raise_to_clear: 0.1                       # an object under ~4 cm (fewer than 0.5 % of the
                                            # approaches clear the table): raised up to 10 cm
                                            # instead (outcome fidelity, 150 genomes: banana,
                                            # hammer, foam brick 0 -> 4, 3, 6 successes; a flat
                                            # 3 cm box needs 8 cm)
  # prior: low_table_clearance: -0.02 (the hand's points 2 cm into the table on such a low
  # object) doubled the successes on the four low tuning objects (150 genomes: 20 -> 39) but did
  # not carry to held-out ones (budget 1,500: lemon 13 -> 47 validated grasps, tuna can 20 -> 8,
  # pudding box 31 search successes -> 17): off by default (benchmarks/results/README.md)
  # pinch_centre: where the index and thumb tips meet (robot-check's pinch note); the object
  # prior then lays out pinches beside the palm layout (pipeline/seeding/pinch_prior.py), the
  # fast protocol closes an untouched hand at plan step 65 and its bandit learns each object's
  # share of pinches. Budget 1,500, seed 0, validated grasps per CPU-hour against the palm layout
  # alone (benchmarks/results/README.md, "kuka_allegro held out: pinches with the bandit"):
  # held-out median 51 -> 152 (12 objects: lemon 49 -> 444, tuna can 54 -> 220, sponge 9 -> 4);
  # mug 477 -> 616; power drill 543 -> 566, but 260 -> 184 grasps in the 1,500 evaluations.
  pinch_centre: [0.09, 0.045, 0.035]
  clear_points: [[0.13, 0.03, -0.08], [-0.03, 0.055, 0.14], [-0.03, -0.055, 0.14],
                 [-0.03, 0.0, 0.14], [0.0, 0.05, -0.1], [0.0, -0.05, -0.1]]  # thumb tip,
                                            # finger tips, palm's lower corners (open hand)
# The fast protocol (pipeline/stages/arguments.py) with the paper's physics in search: at 20 solver
# iterations only 56 % of this hand's successes held at full fidelity, and its search found
# fewer (benchmarks/results/throughput/kuka_allegro__mug__budget2000.json: fast vs fast_outcome).
# closing: waypoint and approach_shares: bandit are the pinch's (above).
fast_protocol: {fidelity: outcome, closing: waypoint, approach_shares: bandit}
waypoint_close_step: 65                     # the best of 50, 65, 75, 85 on tuning objects: the
                                            # reflex's 50-step hold must leave time for the lift
base_position: [0.0, -0.5, -0.5]            # (ref)
base_orientation: [0.0, 0.0, 0.0, 1.0]
arm_joints: [0, 1, 2, 3, 4, 5, 6]
initial_arm_positions: [-0.3339413562255018, 0.379227146702238, -0.8712221477875728,
                        1.2162870375730164, -0.20887871697148447, -0.9065636946584263,
                        3.141592653589793]  # rest pose, wrist at pi: palm facing the table (ref)
arm_forces: [176, 176, 110, 110, 110, 40, 40]   # URDF efforts of the (ref) iiwa 14
arm_max_velocity: 0.5                       # (ref)
ik_rest_pose: [-0.3339413562255018, 0.379227146702238, -0.8712221477875728, 1.2162870375730164,
               -0.20887871697148447, -0.9065636946584263, 0.00015004095036508916]   # (ref)
# Hand joints by example-robot-data name. Index 0-3, middle 4-7, ring 8-11, thumb 12-15.
hand_fixed: {"joint_0.0": 0.0, "joint_4.0": 0.0, "joint_8.0": 0.0, "joint_12.0": 1.396,
             "joint_13.0": 0.0}             # not actuated; thumb in opposition (ref)
fingers:
  index: ["joint_1.0", "joint_2.0", "joint_3.0"]
  middle: ["joint_5.0", "joint_6.0", "joint_7.0"]
  ring: ["joint_9.0", "joint_10.0", "joint_11.0"]
  thumb: ["joint_14.0", "joint_15.0"]
# The paper's six grasp primitives (gene 19 split uniformly into six parts).
primitives:
  - [index, thumb]
  - [middle, thumb]
  - [ring, thumb]
  - [index, middle, thumb]
  - [middle, ring, thumb]
  - [index, middle, ring, thumb]
finger_force: 6.0                           # N·m; the URDF allows 15, (ref) used 100 on effort-0 joints,
                                            # which is explosive on these 10-65 g links (SPEC §10)
finger_max_velocity: 1.0                    # (ref)
finger_limit_margin: 0.05                   # rad inside the joint limits for open/closed targets
finger_lateral_friction: 1.0
contact_links: hand                         # every link of the hand
disabled_collision_pairs: []
episode_sim_steps: 1500                     # (ref)
hold_control_steps: 50                      # (ref)
workspace:
  low: [-0.4, -0.1, -0.3]
  high: [0.4, 0.3, 0.1]
energy_bounds: [-25000.0, -5000.0]          # (ref)
object_position: [0.0, 0.1]                 # (ref)
table_top_z: -0.19375                       # (ref: table at z -0.9435)
