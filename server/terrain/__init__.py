"""Terrain datasets on disk, the training recipe, and collection in the simulator (§5.2)."""
