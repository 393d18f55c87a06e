"""qd-grasp: grasp demonstrations from Quality-Diversity search in pybullet."""

__version__ = "0.1.0"
