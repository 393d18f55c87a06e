"""The hand families by the robot YAML's ``kind``: the only hand-specific code of the library.

A robot description names its family (``kind: wsg50``); the family (``family.HandFamily``)
knows how that hand's model is made and loaded, its joints, targets, contact links, genome
genes and YAML keys. A new hand of a known family needs a YAML; a new family, one class here.
"""

from __future__ import annotations

from pipeline.sim.hands.family import HandFamily
from pipeline.sim.hands.parallel import ParallelGripper, UrdfParallelGripper
from pipeline.sim.hands.synergy import SynergyHand

#: Every family, by ``kind`` (the order of the schema's error message).
FAMILIES: dict[str, HandFamily] = {
    "wsg50": ParallelGripper("wsg50", frozen_joint="gripper_to_arm"),
    "allegro": SynergyHand("allegro", root_link="palm_link", root_com="-0.0093 0 -0.0475"),
    "parallel": UrdfParallelGripper("parallel"),
}
