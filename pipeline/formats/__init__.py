"""Dataset formats: writers (and, later, loaders) for the exported grasp demonstrations."""
