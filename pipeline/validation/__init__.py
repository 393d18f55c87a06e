"""Validation of grasps: re-simulation and robustness, replay's grasps file, pose-diverse demos."""
