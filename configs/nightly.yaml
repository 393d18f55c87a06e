# Nightly regeneration: a small-budget `make dataset` for every domain, failing loudly when a
# domain falls below its thresholds. Raise the thresholds as measurements come in.
defaults:
  method: me_scs
  budget: 2000            # evaluations per domain
  n_ed: 200               # difficulty-stage random genomes
  robustness_trials: 3
  seed: 0
  min_validated_grasps: 1
  min_reproduction_rate: 0.99   # a search at full fidelity (--protocol paper)
  # The default fast protocol screens at reduced fidelity: the share of its successes that
  # hold at full fidelity (0.85 measured on kuka_wsg50/power_drill, benchmarks/results/throughput)
  min_screen_hold_rate: 0.5
domains:
  - {robot: kuka_wsg50, object: power_drill}
  - {robot: kuka_wsg50, object: chips_can}
  - {robot: kuka_wsg50, object: cracker_box, min_validated_grasps: 0}   # η_s ≈ 1e-5 (paper)
  - {robot: kuka_wsg50, object: mug}
  - {robot: kuka_wsg50, object: bowl, min_validated_grasps: 0}
  # A low object outside the paper's five (issue 31): the old default shipped 2 grasps at budget
  # 1500, the grasp prior with the waypoint closing 44 at budget 200.
  - {robot: kuka_wsg50, object: banana, min_validated_grasps: 50}
  - {robot: kuka_allegro, object: power_drill}
  - {robot: kuka_allegro, object: chips_can}
  - {robot: kuka_allegro, object: cracker_box, min_validated_grasps: 0}
  - {robot: kuka_allegro, object: mug}
  - {robot: kuka_allegro, object: bowl}
  # Robots beyond the paper's (issue 28): the Panda found 55 grasps of the mug at budget 300
  # (all 55 reproduced); the SO-101 93 of a golf ball at budget 1,500.
  - {robot: franka_panda, object: mug, min_validated_grasps: 50}
  - {robot: so101, object: golf_ball, min_validated_grasps: 50}
