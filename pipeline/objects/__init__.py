"""Objects: the catalogue, mesh checks and decomposition, bounded geometry, and the cached,
simulation-ready assets ingestion makes."""
