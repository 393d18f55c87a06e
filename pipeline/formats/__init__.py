"""Dataset formats: the writers of the exported grasp demonstrations (LeRobot, robomimic HDF5,
MCAP, the scene folder), their PyTorch loaders, and what export owns in a dataset folder."""
