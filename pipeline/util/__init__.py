"""Small shared utilities: atomic writes, locks, paths, the user-facing error, provenance,
statistics."""
