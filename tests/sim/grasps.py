"""Committed genomes that grasp and lift, per robot and object.

How they were found: ``python scripts/find_grasp_genomes.py ROBOT OBJECT --evals N --seed 0``
(waypoints sampled around the object with the gripper pointing down, successes mutated), keeping
the fittest success. They are regression anchors: if one stops grasping, the domain changed.
"""

GRASPS = {
    ("kuka_wsg50", "power_drill"): [  # eval 495 of 600, fitness 0.846
        -0.0293, -0.1394, 0.9125, 0.6129, -0.064, -0.1573, 0.0961, -0.1812, 0.2916, 0.4804,
        0.0807, -0.0604, -0.1222, -0.0683, 0.9323, 0.5296, -0.0329, -0.0236],
    ("kuka_wsg50", "mug"): [  # eval 381 of 400, fitness 0.864
        0.0183, -0.1612, 0.7501, 0.5185, -0.0002, -0.4349, -0.0393, -0.1439, 0.0562, 0.5013,
        -0.0087, -0.4349, -0.002, -0.1111, 0.9548, 0.4863, -0.0204, -0.4349],
    ("kuka_allegro", "mug"): [  # eval 3 of 150, fitness 0.602
        0.0296, -0.2355, 0.1786, 0.4393, 0.2333, -0.283, 0.0296, -0.2355, 0.578, 0.477, 0.2106,
        -0.283, -0.0289, -0.0616, 1.0, 0.3928, 0.1967, -0.283, 0.8543],
    # Mutant 13 of benchmarks/reflex_timing.py (σ = 0.1) of the grasp found by
    # find_grasp_genomes.py (eval 107 of 200): that one needed the reflex at the touch's
    # simulation step; this one grasps with the reflex on the control step, fitness 0.923.
    ("kuka_allegro", "bowl"): [
        -0.1325, -0.286, 0.1901, 0.5122, 0.1828, -0.2759, -0.1555060067291555, -0.1214,
        0.5714657978962925, 0.4707, 0.1995, -0.2246, -0.17953285465488286, -0.2723, 1.0, 0.4299,
        0.2687, -0.2528, -0.6136],
}

# Grasps of the robots added as data (issue 28), taken from a `pipeline dataset` run (fast
# protocol, budget 1,500, seed 0): the success with robustness 1.0 and the highest fitness. They
# close under the search's ``waypoint`` rule (WAYPOINT_GRASPS), not the palmar reflex alone.
WAYPOINT_GRASPS = {
    ("franka_panda", "mug"): [  # cell 9051, fitness 1.000, robustness 1.0
        0.36442388930025077, -0.02620917055148748, -0.3697427430034846, 0.5013088725596158,
        -0.048046515376531304, -0.4553325796880569, 0.21232310706394572, -0.0069992144358659554,
        -0.8773531601631026, 0.47870720618152773, -0.0742469432319828, -0.4800926801985373,
        0.20956852973637383, -0.0031216885118650235, -0.21921815296475367, 0.49404037189211303,
        -0.05443317687120788, -0.4485870040312582],
    ("so101", "golf_ball"): [  # cell 5851, fitness 1.000, robustness 1.0
        -0.32763523618695434, -0.024751476343026553, 0.30931067677139473, -0.4577042278416719,
        -0.013263927749666978, -0.4180521726444795, -0.2045604223255704, -0.26702961186731383,
        -0.8474732211875661, -0.45503225702520084, -0.014502763671437822, -0.4287551300768844,
        -0.1973540400370174, -0.16652982634187735, 0.7504184755201422, -0.522579366327923,
        -0.03408852861895964, -0.4258078620922356],
}

# All three waypoints in the far corner of the workspace: the gripper never reaches the object.
NEVER_TOUCHES = [-1.0, -1.0, 1.0, 0.0, 0.0, 0.0] * 3

# Gripper pointing forward (+y) at drill height, sweeping through the drill: it is hit, closes on
# nothing graspable and knocks it over. (Knocking an object *off* the table is out of reach: the
# waypoint box of both robots lies well inside the 1.8 × 0.8 m table.)
KNOCKS_OVER_DRILL = [0, -1, -0.6, -0.25, 0, 0, 0, 0.143, -0.6, -0.25, 0, 0,
                     0, 1, -0.6, -0.25, 0, 0]

# A user mesh: the 5 × 5 × 12 cm box of ``tests.meshes.box`` at the default density (600 kg/m³),
# found with scripts/find_grasp_genomes.py kuka_wsg50 box.stl --evals 200 (eval 71, fitness 0.912).
USER_BOX_WSG50 = [0.0272, -0.0728, 0.7581, 0.4971, 0.016, 0.3133, -0.012, -0.0684, 0.2479, 0.5198,
                  0.0172, 0.3133, -0.0819, -0.0595, 0.9153, 0.5541, 0.0278, 0.3133]
