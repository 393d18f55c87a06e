"""Simulation: scene, robots, controller and the grasp evaluation (pybullet)."""
